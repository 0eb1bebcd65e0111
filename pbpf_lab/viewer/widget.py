"""The 3D view live in the page: :class:`SceneView`, meshcat's viewer fed over the widget's
own channel (an anywidget), so that it follows a field's sliders wherever widgets work.

Why not meshcat's live server (:mod:`pbpf_lab.viewer.live`): on Binder or a JupyterHub the
student's browser cannot reach the kernel's 127.0.0.1, and reaching it through
jupyter-server-proxy needs a server extension, a second process per view and meshcat's page
patched to open its websocket under the proxy's path. The widget's channel is already open
to every page that shows a widget (JupyterLab, Voilà, Binder, JupyterHub): no process, no
port, nothing to outlive the kernel (docs/viewer.md, measured there).

What travels: the whole scene once, as the meshcat commands the static page replays
(:func:`pbpf_lab.viewer.scene.draw`); then, per slider frame, only what moved: the surface's
heights (float32, one per vertex; the page recolours them through the colormap's table and
recomputes the normals) and the commands of the markers and paths
(:func:`pbpf_lab.viewer.scene.draw_moving`). meshcat's bundled viewer (0.85 MB, three.js
included) is sent once per page, when the first view asks for it.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from pathlib import Path

import anywidget
import matplotlib
import meshcat
import numpy as np
import traitlets

from ..errors import InputError
from .geometry import SceneData, ViewerSettings
from .scene import CommandList, draw, draw_moving, viewer_js

_JS = Path(__file__).with_name("scene_view.js")


@lru_cache(maxsize=1)
def viewer_script() -> bytes:
    """Meshcat's viewer as a classic script that defines ``self.MeshCat`` whatever module
    loader the page has (JupyterLab's and Voilà's pages may define ``define``).
    """
    return (
        "(function (define, exports, module) {\n"
        + viewer_js()
        + "\n})(undefined, undefined, undefined);\n"
    ).encode("utf-8")


def pack_commands(commands: list[bytes]) -> bytes:
    r"""Meshcat commands as one buffer: each prefixed by its length (uint32, little-endian).

    Examples
    --------
    >>> pack_commands([b"ab", b"c"])
    b'\x02\x00\x00\x00ab\x01\x00\x00\x00c'
    """
    return b"".join(struct.pack("<I", len(c)) + c for c in commands)


def colormap_table(name: str) -> bytes:
    """A matplotlib colormap's entries as RGB bytes, ``3 N`` of them: how the page colours a
    height (the entry :func:`pbpf_lab.viewer.geometry.colormap_rgb` would pick).
    """
    cmap = matplotlib.colormaps[name]
    rgb = np.asarray(cmap(np.arange(cmap.N)))[:, :3]
    return np.round(255 * rgb).astype(np.uint8).tobytes()


def _same_layout(a: SceneData, b: SceneData) -> bool:
    # What draw() sends and draw_moving() does not: equal, or the whole scene is sent again.
    return bool(
        a.surface.vertices.shape == b.surface.vertices.shape
        and np.array_equal(a.surface.vertices[:, :2], b.surface.vertices[:, :2])
        and np.array_equal(a.obstacles, b.obstacles)
        and (a.width_m, a.height_m, a.robot_radius_m, a.robot_height_m)
        == (b.width_m, b.height_m, b.robot_radius_m, b.robot_height_m)
        and np.isclose(a.surface.top_m, b.surface.top_m)
        and len(a.executed) == len(b.executed) == 0
        and len(a.key_poses) == len(b.key_poses) == 1
    )


class SceneView(anywidget.AnyWidget):
    """A 3D scene (:class:`~pbpf_lab.viewer.SceneData`) live in the page: drag to orbit,
    scroll to zoom, and :meth:`follow` moves it as the field's sliders move.

    Parameters
    ----------
    scene : SceneData, optional
        What to show first (:func:`~pbpf_lab.viewer.geometry.field_scene`,
        :func:`~pbpf_lab.viewer.build_scene`).
    settings : ViewerSettings
        Its ``colormap`` (the scene's surface must have been coloured with it) and
        ``height_px``.

    Attributes
    ----------
    scene : SceneData or None
        What the page shows (the last scene shown or followed).
    frames : int
        Frames sent since the last whole scene.
    sent_bytes : int
        Size of the last thing sent (a whole scene or a frame), bytes.

    Examples
    --------
    >>> from pbpf_lab.field import FieldParams
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.rollout import rollout
    >>> from pbpf_lab.viewer.geometry import field_scene
    >>> m = paper_map("map0")
    >>> def scene(kr):
    ...     p = FieldParams(ka=1.0, kr=kr, rho0_m=0.2)
    ...     path = rollout(m.workspace(), m.start_m, m.goal_m, p)
    ...     return field_scene(m.workspace(), m.start_m, m.goal_m, p, 0.03, path.path_m,
    ...                        reached=path.reached)
    >>> view = SceneView(scene(1e-5))
    >>> view.follow(scene(2e-5))            # only the heights and the paths travel
    >>> view.frames, view.sent_bytes < 60_000
    (1, True)
    """

    _esm = _JS.read_text(encoding="utf-8")
    _commands = traitlets.Bytes(b"").tag(sync=True)
    _scene_seq = traitlets.Int(0).tag(sync=True)
    _frame = traitlets.Dict().tag(sync=True)
    _lut = traitlets.Bytes(b"").tag(sync=True)
    height_px = traitlets.Int(480).tag(sync=True)

    def __init__(
        self, scene: SceneData | None = None, *, settings: ViewerSettings = ViewerSettings()
    ):
        super().__init__(height_px=settings.height_px, _lut=colormap_table(settings.colormap))
        self.layout.width = "100%"  # meshcat's canvas fills the widget's width
        self.settings = settings
        self.scene: SceneData | None = None
        self.frames, self.sent_bytes = 0, 0
        self.on_msg(self._message)
        if scene is not None:
            self.show(scene)

    def _message(self, widget, content, buffers) -> None:
        # The page asks for meshcat's viewer once (per page, not per view).
        if isinstance(content, dict) and content.get("type") == "viewer_js":
            self.send({"type": "viewer_js"}, [viewer_script()])

    def show(self, scene: SceneData) -> None:
        """Send the whole scene (replacing what the page shows)."""
        if not isinstance(scene, SceneData):
            raise InputError(f"expected a SceneData, got {type(scene).__name__}")
        vis = meshcat.Visualizer(window=CommandList())
        draw(vis, scene)
        packed = pack_commands(vis.window.commands)
        with self.hold_sync():
            self._commands = packed
            self._frame = {}
            self._scene_seq += 1
        self.scene, self.frames, self.sent_bytes = scene, 0, len(packed)

    def follow(self, scene: SceneData, caption: str = "", meta: dict | None = None) -> None:
        """Move the page's scene to ``scene``: only the surface's heights and the moving
        markers and paths travel when the rest is the same (else the whole scene does).
        ``caption`` is written over the view; ``meta`` (numbers, strings) goes with the frame
        for whoever checks the page (the field's gains, for the browser tests).
        """
        if not isinstance(scene, SceneData):
            raise InputError(f"expected a SceneData, got {type(scene).__name__}")
        whole = 0
        if self.scene is None or not _same_layout(self.scene, scene):
            self.show(scene)
            whole = self.sent_bytes
        vis = meshcat.Visualizer(window=CommandList())
        draw_moving(vis, scene)
        heights = scene.surface.vertices[:, 2].astype(np.float32).tobytes()
        commands = pack_commands(vis.window.commands)
        self.frames += 1
        self._frame = {
            "seq": self.frames,
            "heights": heights,
            "commands": commands,
            "top": float(scene.surface.top_m),
            "caption": str(caption),
            "meta": dict(meta or {}),
        }
        self.scene, self.sent_bytes = scene, whole + len(heights) + len(commands)
