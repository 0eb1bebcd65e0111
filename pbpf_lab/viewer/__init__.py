"""The potential field in 3D with meshcat: a face over the core (paper eq. 4-5, §3.3).

- :class:`PotentialViewer`: the capped potential ``U`` of a plan's field as a coloured
  surface, the obstacles as cylinders (their inflated radius faint), start, goal and
  via-points, the planned and the optimal paths draped on the surface, and the robot's
  trajectory animated. ``static_html()`` (and a notebook's display) is a standalone page that
  needs no server; ``serve()`` starts a live meshcat server on 127.0.0.1.
- :class:`SceneView`: the scene live in the page as a widget (meshcat's viewer fed over the
  widget's channel): it follows a field's sliders in JupyterLab, Voilà and on Binder.
- :mod:`~pbpf_lab.viewer.geometry`: the numbers (vertices, faces, colours, heights,
  keyframe transforms) as plain numpy, and :class:`ViewerSettings`.

The frame: scene ``(X, Y, Z) = (x, -y, height)`` from the image's ``(x, y)``, right-handed,
z up, so the scene seen from above is the camera's image (:mod:`pbpf_lab.viewer.geometry`).

The core never imports this package (nor meshcat). The 2D widgets import it only when a 3D
view is first asked for (the field's *3D view*, the app's 3D tab), so a notebook that never
shows one never loads meshcat.
"""

import warnings

with warnings.catch_warnings():
    # meshcat 0.3.2 (unmaintained) imports zmq.eventloop.ioloop, which pyzmq >= 17 deprecates.
    # The first import is here, so no student (nor a test run with -W error) sees it.
    warnings.filterwarnings("ignore", r"zmq\.eventloop\.ioloop is deprecated", DeprecationWarning)
    import meshcat  # noqa: F401

from .geometry import SceneData, SurfaceMesh, ViewerSettings, build_scene, field_scene  # noqa: E402
from .viewer import PotentialViewer  # noqa: E402
from .widget import SceneView  # noqa: E402

__all__ = [
    "PotentialViewer",
    "SceneData",
    "SceneView",
    "SurfaceMesh",
    "ViewerSettings",
    "build_scene",
    "field_scene",
]
