"""The colours every face draws with: 2D figures (matplotlib) and the 3D viewer (meshcat).

One definition, so a path is the same blue in a figure, a widget and the viewer. Plain hex
strings, free of any drawing library; :func:`as_int` gives the ``0xRRGGBB`` integers meshcat
takes.
"""

from __future__ import annotations

OBSTACLE = "#3b3b3b"
PATH = "#1f77b4"
OPTIMAL = "#2ca02c"
EXECUTED = "#ff7f0e"
TRAP = "#d62728"


def as_int(colour: str) -> int:
    """``"#rrggbb"`` as the integer ``0xRRGGBB``.

    Examples
    --------
    >>> hex(as_int(PATH))
    '0x1f77b4'
    """
    return int(colour.lstrip("#"), 16)
