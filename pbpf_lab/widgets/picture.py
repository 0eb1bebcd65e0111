"""A widget's picture that can be clicked: :class:`Picture`.

``ipywidgets.Image`` shows a JPEG but says nothing of clicks. This widget shows the same bytes
in an ``<img>`` and, while :attr:`Picture.clickable` is on, sends each click back as
fractions ``(x, y)`` of the picture's width and height (0 at the left and top), so the
kernel turns it into the figure's coordinates whatever size the page shows it at: how the
detection explorer lets a student click the floor's four corners on the camera's picture.
"""

from __future__ import annotations

from pathlib import Path

import anywidget
import traitlets

_JS = Path(__file__).with_name("picture.js")


class Picture(anywidget.AnyWidget):
    """A JPEG (or PNG) picture whose clicks reach the kernel.

    Attributes
    ----------
    value : bytes
        The encoded picture.
    format : str
        ``"jpeg"`` or ``"png"``.
    clickable : bool
        Whether clicks are sent (the cursor is a cross meanwhile).

    Examples
    --------
    >>> p = Picture()
    >>> got = []
    >>> p.on_click(lambda x, y: got.append((x, y)))
    >>> p.receive({"type": "click", "x": 0.25, "y": 0.5})   # as the page sends it
    >>> got
    [(0.25, 0.5)]
    >>> p.receive({"type": "click", "x": "left"})          # nonsense is ignored
    >>> len(got)
    1
    """

    _esm = _JS.read_text(encoding="utf-8")
    value = traitlets.Bytes(b"").tag(sync=True)
    format = traitlets.Unicode("jpeg").tag(sync=True)
    clickable = traitlets.Bool(False).tag(sync=True)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._on_click: list = []
        self.on_msg(lambda widget, content, buffers: self.receive(content))

    def on_click(self, callback) -> None:
        """Call ``callback(x, y)`` with each click, fractions of the width and height."""
        self._on_click.append(callback)

    def receive(self, content) -> None:
        """Handle a message from the page; anything but a click inside the picture is
        ignored (it is the page's, not the student's, mistake).
        """
        if not isinstance(content, dict) or content.get("type") != "click":
            return
        try:
            x, y = float(content["x"]), float(content["y"])
        except (KeyError, TypeError, ValueError):
            return
        if not (0.0 <= x <= 1.0 and 0.0 <= y <= 1.0):
            return
        for callback in self._on_click:
            callback(x, y)
