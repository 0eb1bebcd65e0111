"""Drawing a :class:`~pbpf_lab.viewer.geometry.SceneData` with meshcat, and the static page.

:func:`draw` sends the scene to any ``meshcat.Visualizer``: one talking to a live server
(:mod:`pbpf_lab.viewer.live`) or one over a :class:`RecordingWindow`, which keeps the scene in
memory, as meshcat's server does, and writes it out as one self-contained HTML page
(:meth:`RecordingWindow.static_html`): no server, no network, no process. That page is what a
notebook shows, on Binder and under nbval alike.

Scene tree (under meshcat's ``/meshcat``): ``pbpf`` (shifted so the workspace is centred on
the origin, where meshcat's camera looks) holds ``surface``, ``floor``, ``obstacles/<i>/body``
and ``/inflated``, ``start``, ``goal``, ``via/<i>``, ``trap``, ``path``, ``optimal``,
``executed`` and ``robot`` (``body``, ``heading``), whose transform the animation drives.
"""

from __future__ import annotations

import base64
from functools import lru_cache
from pathlib import Path

import meshcat
import meshcat.animation
import meshcat.geometry as g
import numpy as np
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from .. import palette
from .geometry import SceneData, ribbon

ROOT = "pbpf"
PATH_COLOR = palette.as_int(palette.PATH)  # the 2D figures' colours
OPTIMAL_COLOR = palette.as_int(palette.OPTIMAL)
EXECUTED_COLOR = palette.as_int(palette.EXECUTED)
TRAP_COLOR = palette.as_int(palette.TRAP)
OBSTACLE_COLOR = palette.as_int(palette.OBSTACLE)
#: Where the camera starts, scene metres from the workspace's centre: south of it (image
#: bottom) and high above, so the first view is the image tilted away, the bowl's depth
#: visible, and the paths not hidden behind the obstacles' walls (as from lower down).
CAMERA_POSITION = (0.0, -0.7, 1.5)


def _upright(height: float, z0: float = 0.0, xy=(0.0, 0.0)) -> np.ndarray:
    # meshcat's (three.js's) cylinder stands along its local +Y: turn it to +Z and lift it
    # so its base is at z0.
    m = np.array(
        [[1.0, 0, 0, xy[0]], [0, 0, -1.0, xy[1]], [0, 1.0, 0, z0 + height / 2], [0, 0, 0, 1.0]]
    )
    return m


def _translation(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


#: Width of the path ribbons as a fraction of the workspace's larger side (1 cm on 1.74 m).
RIBBON_FRACTION = 0.006


def _path(points: np.ndarray, color: int, width_m: float, opacity: float = 1.0) -> g.Mesh:
    # A ribbon, not a meshcat Line: WebGL draws lines 1 px wide, lost over the surface.
    vertices, faces = ribbon(points, width_m)
    return g.Mesh(
        g.TriangularMeshGeometry(vertices, faces),
        g.MeshBasicMaterial(color=color, opacity=opacity, transparent=opacity < 1.0),
    )


def surface_object(scene: SceneData) -> g.Mesh:
    """The potential surface as a meshcat mesh with per-vertex colours."""
    s = scene.surface
    geom = g.TriangularMeshGeometry(s.vertices, s.faces, color=s.colors)
    return g.Mesh(geom, g.MeshLambertMaterial(vertexColors=True))


def robot_animation(
    scene: SceneData, vis: meshcat.Visualizer, fps: int = 30
) -> meshcat.animation.Animation:
    """The robot's keyframes: ``scene.key_poses`` at ``scene.key_times_s``.

    meshcat counts keys in frames of ``1/fps`` s; frames here are fractional
    (``t * fps``), so each key falls at its sample's time exactly.
    """
    anim = meshcat.animation.Animation(default_framerate=fps)
    robot = vis[ROOT]["robot"]
    for t, m in zip(scene.key_times_s, scene.key_poses, strict=True):
        with anim.at_frame(robot, float(t) * fps) as frame:
            frame.set_transform(np.array(m, dtype=np.float64))
    return anim


def draw(vis: meshcat.Visualizer, scene: SceneData, animate: bool = True) -> None:
    """Send the whole scene to ``vis`` (replacing what was under ``pbpf``)."""
    vis["/Grid"].set_property("visible", False)  # the floor outline replaces them
    vis["/Axes"].set_property("visible", False)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [CAMERA_POSITION[0], CAMERA_POSITION[2], -CAMERA_POSITION[1]]
    )
    root = vis[ROOT]
    root.delete()
    root.set_transform(_translation(-scene.width_m / 2, scene.height_m / 2, 0.0))
    root["surface"].set_object(surface_object(scene))
    w, h = scene.width_m, scene.height_m
    root["floor"].set_object(
        g.LineLoop(
            g.PointsGeometry(np.array([[0, w, w, 0], [0, 0, -h, -h], [0, 0, 0, 0]], np.float32)),
            g.LineBasicMaterial(color=0x888888),
        )
    )
    top = scene.surface.top_m
    for i, (x, y, r) in enumerate(scene.obstacles):
        node = root["obstacles"][str(i)]
        body_h = 1.08 * top  # pokes out of the plateau the capped U makes around it
        node["body"].set_object(g.Cylinder(body_h, r), g.MeshLambertMaterial(color=OBSTACLE_COLOR))
        node["body"].set_transform(_upright(body_h, 0.0, (x, y)))
        node["inflated"].set_object(
            g.Cylinder(top, r + scene.robot_radius_m),
            g.MeshLambertMaterial(color=OBSTACLE_COLOR, opacity=0.18, depthWrite=False),
        )
        node["inflated"].set_transform(_upright(top, 0.0, (x, y)))
    if len(scene.executed) >= 2:
        width = RIBBON_FRACTION * max(w, h)
        root["executed"].set_object(_path(scene.executed, EXECUTED_COLOR, 0.6 * width, 0.9))
    robot = root["robot"]
    r, rh = scene.robot_radius_m, scene.robot_height_m
    robot["body"].set_object(g.Cylinder(rh, r), g.MeshLambertMaterial(color=0xEEEEEE))
    robot["body"].set_transform(_upright(rh, 0.0))
    # The heading marker: a bar from the centre to the rim along the robot's +x.
    robot["heading"].set_object(
        g.Box([r, 0.3 * r, 0.2 * rh]), g.MeshLambertMaterial(color=TRAP_COLOR)
    )
    robot["heading"].set_transform(_translation(r / 2, 0.0, rh * 1.1))
    draw_moving(vis, scene)
    if animate and len(scene.key_poses) > 1:
        vis.set_animation(robot_animation(scene, vis), play=True, repetitions=1)


def draw_moving(vis: meshcat.Visualizer, scene: SceneData) -> None:
    """Send what a field's sliders move: the markers (start, goal, via-points, the trap), the
    planned and optimal paths and the robot's first pose, all draped on the surface.

    What :func:`draw` sends besides (surface, floor, obstacles, executed path, the robot's
    body) stays, so a live view sends this and the surface's heights alone
    (:class:`pbpf_lab.viewer.SceneView`). Markers and paths that are gone are deleted.
    """
    root = vis[ROOT]
    w, h = scene.width_m, scene.height_m
    marker = 0.02 + 0.01 * max(w, h)
    for name, p, color in (("start", scene.start, 0x2CA02C), ("goal", scene.goal, 0xFFD700)):
        root[name].set_object(g.Sphere(marker / 2), g.MeshLambertMaterial(color=color))
        root[name].set_transform(_translation(*p))
    root["via"].delete()
    for i, p in enumerate(scene.via_points):
        root["via"][str(i)].set_object(g.Sphere(marker / 3), g.MeshLambertMaterial(color=0x9467BD))
        root["via"][str(i)].set_transform(_translation(*p))
    if not scene.reached and len(scene.path):
        root["trap"].set_object(g.Sphere(marker / 2), g.MeshLambertMaterial(color=TRAP_COLOR))
        root["trap"].set_transform(_translation(*scene.path[-1]))
    else:
        root["trap"].delete()
    width = RIBBON_FRACTION * max(w, h)
    for name, points, color, opacity in (
        ("path", scene.path, PATH_COLOR, 1.0),
        ("optimal", scene.optimal, OPTIMAL_COLOR, 0.8),
    ):
        if len(points) >= 2:
            root[name].set_object(_path(points, color, width, opacity))
        else:
            root[name].delete()
    root["robot"].set_transform(np.array(scene.key_poses[0], dtype=np.float64))


class RecordingWindow:
    """A stand-in for meshcat's server window: keeps the scene in memory, like the server's
    tree, and renders it as one standalone HTML page. Use it as
    ``meshcat.Visualizer(window=RecordingWindow())``.

    Examples
    --------
    >>> vis = meshcat.Visualizer(window=RecordingWindow())
    >>> vis["box"].set_object(g.Box([0.1, 0.1, 0.1]))
    >>> html = vis.window.static_html()
    >>> html.startswith("<!DOCTYPE html>") and "handle_command_bytearray" in html
    True
    """

    web_url = None

    def __init__(self) -> None:
        self.tree = SceneTree()

    def send(self, command) -> None:
        """Record one meshcat command (the server's bookkeeping, without its websockets)."""
        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data["path"].split("/") if p]
        kind = data["type"]
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()

    def commands(self) -> list[bytes]:
        """The recorded commands in the order a viewer must replay them."""
        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def static_html(self) -> str:
        """The scene as a standalone page: meshcat's viewer inlined, the commands embedded."""
        return static_page(self.commands())


class CommandList:
    """A stand-in for meshcat's server window that keeps the commands sent, packed (msgpack),
    in order, deletes included: what a live view sends over its widget's channel. Use it as
    ``meshcat.Visualizer(window=CommandList())``.

    Examples
    --------
    >>> vis = meshcat.Visualizer(window=CommandList())
    >>> vis["box"].delete()
    >>> [umsgpack.unpackb(c)["type"] for c in vis.window.commands]
    ['delete']
    """

    web_url = None

    def __init__(self) -> None:
        self.commands: list[bytes] = []

    def send(self, command) -> None:
        """Keep ``command`` as the bytes a live viewer would have been sent."""
        self.commands.append(umsgpack.packb(command.lower()))


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>pbpf_lab: the potential field in 3D</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
// Draw only while the view can be seen. meshcat renders every animation frame; inline in a
// notebook (a same-origin frame, which the browser never throttles) its software WebGL
// would keep a core busy while the student drags a slider elsewhere on the page.
(function () {{
  var raf = window.requestAnimationFrame.bind(window), seen = true, held = [];
  window.requestAnimationFrame = function (cb) {{
    if (seen) return raf(cb);
    held.push(cb);
    return 0;
  }};
  new IntersectionObserver(function (entries) {{
    seen = entries[entries.length - 1].isIntersecting;
    if (seen) held.splice(0).forEach(function (cb) {{ raf(cb); }});
  }}).observe(document.documentElement);
}})();
</script>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function (commands) {{
  // Decoded and applied in order, synchronously: meshcat's own static page fetch()es data:
  // URLs, which resolve asynchronously and which some pages' security policies refuse.
  for (var k = 0; k < commands.length; k++) {{
    var s = atob(commands[k]), a = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
    viewer.handle_command_bytearray(a);
  }}
}})([
{commands}
]);
</script>
</body>
</html>
"""


@lru_cache(maxsize=1)
def viewer_js() -> str:
    """Meshcat's viewer (three.js included), as shipped in its wheel: about 0.85 MB, read
    once.
    """
    return (Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js").read_text(encoding="utf-8")


def static_page(commands: list[bytes]) -> str:
    """A standalone HTML page that replays meshcat ``commands`` (msgpack bytes)."""
    encoded = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in commands)
    return _PAGE.format(viewer_js=viewer_js(), commands=encoded)
