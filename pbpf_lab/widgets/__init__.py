"""Interactive widgets of the walk-through (ipywidgets): a face over the core.

- :class:`DetectionExplorer`: a bundled map through a noisier, unevenly lit or blurred
  camera (eq. 2), or an image loaded or grabbed from a camera; its GMF correlation plane
  (eq. 7) with the threshold under a slider, the obstacles found, and LE, RE, DC (eq. 12-14)
  beside the paper's.
- :class:`FieldExplorer`: sliders over the potential field's gains (eq. 4-5) and the path
  they give, with a via-point to drag and the escape by virtual obstacles to switch on: the
  trap of the method, live.
- :class:`EvolutionPlayer`: the PBGA's generations of a recorded plan played back (eq. 6,
  11): the population, its best path and the fitness, generation by generation.

- :class:`BrowserCamera`: a picture from the student's own camera, taken in the browser
  (on Binder and a JupyterHub too), for :class:`DetectionExplorer`.

- :class:`LabApp`: the three as tabs in the order of the method, each working on what the
  one before found (the field and the planner run on the *detected* obstacles), and the
  best plan in 3D with the robot executing it (:mod:`pbpf_lab.viewer`).

Each widget draws on a matplotlib Agg figure whose artists are updated in place and shows
it as a JPEG (an ``ipywidgets.Image``), so it works in JupyterLab, on Binder and under nbval
without a matplotlib widget backend. Everything a widget shows is also an attribute (the
current path, grid, generation), so it can be driven and checked from code.


Each widget's module is imported when the widget is first asked for (PEP 562): a lab that
uses only :class:`FieldExplorer` does not load the detector, the camera and the app, which
kept about 40 MB more in every student's kernel.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

#: Where each widget lives.
_MODULES = {
    "BrowserCamera": ".camera",
    "DetectionExplorer": ".detection",
    "EvolutionPlayer": ".evolution",
    "FieldExplorer": ".field",
    "LabApp": ".app",
}

__all__ = ["BrowserCamera", "DetectionExplorer", "EvolutionPlayer", "FieldExplorer", "LabApp"]

if TYPE_CHECKING:  # for type checkers and editors: the names as if imported here
    from .app import LabApp
    from .camera import BrowserCamera
    from .detection import DetectionExplorer
    from .evolution import EvolutionPlayer
    from .field import FieldExplorer


def __getattr__(name: str):
    if name in _MODULES:
        value = getattr(import_module(_MODULES[name], __name__), name)
        globals()[name] = value  # once: later lookups do not come here
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_MODULES])
