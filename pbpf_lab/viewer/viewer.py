"""The potential field in 3D (paper eq. 4-5) with the planned path and the robot tracking it
(§3.3): :class:`PotentialViewer`, a face over the core.

The view is built as numbers first (:func:`pbpf_lab.viewer.geometry.build_scene`), then drawn
with meshcat into an in-memory scene (:class:`pbpf_lab.viewer.scene.RecordingWindow`), which
a notebook shows as one self-contained page: that works in JupyterLab, on Binder and under
nbval, offline, with no server. :meth:`PotentialViewer.serve` adds a live meshcat server on
127.0.0.1 for a browser tab on the same machine (:mod:`pbpf_lab.viewer.live`).
"""

from __future__ import annotations

import dataclasses
import time

import meshcat

from ..errors import InputError, ServerError, SettingsError
from ..field import FieldParams
from .geometry import SceneData, ViewerSettings, build_scene
from .live import LiveServer
from .scene import RecordingWindow, draw


def _srcdoc_escape(html: str) -> str:
    # Inside a double-quoted attribute only & and " must be escaped (as meshcat does).
    return html.replace("&", "&amp;").replace('"', "&quot;")


class PotentialViewer:
    """The plan's potential surface, obstacles, paths and robot in 3D (meshcat).

    Parameters
    ----------
    plan : pbpf_lab.pbpf.Plan
        What to show: its field (the best gains, toward the goal), its path (reached or
        trapped: a trapped path ends at a red marker), the optimal path, the via-points.
    trajectory : pbpf_lab.robot.Trajectory, optional
        The robot's execution, animated (play, pause and scrub under *Animations* in the
        viewer's menu). Without it the robot stands at the start, facing the path.
    settings : ViewerSettings
        Grid, heights, colours, playback.
    **changes
        Fields of :class:`ViewerSettings` to change, e.g. ``shape=(30, 40)``.

    Attributes
    ----------
    scene : SceneData
        The numbers drawn (surface vertices, path heights, keyframes ...).
    seconds : float
        Time the last build took (field, mesh, drawing), s.
    url : str or None
        The live page while :meth:`serve` runs.

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.pbpf import plan
    >>> m = paper_map("map2")
    >>> v = PotentialViewer(plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False),
    ...                     shape=(20, 30))
    >>> html = v.static_html()          # a standalone page; a notebook shows it inline
    >>> v.scene.surface.vertices.shape, html.count("<script src=")
    ((600, 3), 0)
    """

    def __init__(
        self, plan, trajectory=None, *, settings: ViewerSettings = ViewerSettings(), **changes
    ):
        if not isinstance(settings, ViewerSettings):
            raise SettingsError(f"settings must be a ViewerSettings, got {type(settings).__name__}")
        if changes:
            names = {f.name for f in dataclasses.fields(ViewerSettings)}
            unknown = sorted(set(changes) - names)
            if unknown:
                raise SettingsError(
                    f"unknown viewer setting(s) {', '.join(unknown)}; "
                    f"known: {', '.join(sorted(names))}"
                )
            settings = dataclasses.replace(settings, **changes)
        self.plan, self.trajectory, self.settings = plan, trajectory, settings
        self._live: LiveServer | None = None
        self.params: FieldParams | None = None
        self._build(None)

    def _build(self, params: FieldParams | None) -> None:
        t0 = time.perf_counter()
        self.scene: SceneData = build_scene(self.plan, self.trajectory, self.settings, params)
        self._static = meshcat.Visualizer(window=RecordingWindow())
        draw(self._static, self.scene)
        if self._live is not None:
            draw(self._live.visualizer, self.scene)
        self.seconds = time.perf_counter() - t0

    def update(self, params: FieldParams) -> None:
        """Show the field of other gains (a slider's): the surface and the heights of
        everything on it are rebuilt, live if serving; the paths stay the plan's.
        """
        if not isinstance(params, FieldParams):
            raise InputError(f"params must be a FieldParams, got {type(params).__name__}")
        self.params = params
        self._build(params)

    def static_html(self) -> str:
        """The scene as one standalone HTML page (meshcat's viewer inlined, no network).

        About 1.2 MB with the default grid, of which 0.85 MB is meshcat's JavaScript. Save it
        to a file and open it in any browser, or let a notebook show it (``_repr_html_``).
        """
        return self._static.window.static_html()

    def _repr_html_(self) -> str:
        # Live: an iframe on the server (local JupyterLab only: on Binder the iframe would
        # point at the student's own 127.0.0.1). Otherwise the frozen scene, inline.
        h = self.settings.height_px
        style = "width: 100%; height: 100%; border: none"
        if self._live is not None and self._live.running:
            frame = f'<iframe src="{self._live.url}" style="{style}"></iframe>'
        else:
            frame = (
                f'<iframe srcdoc="{_srcdoc_escape(self.static_html())}" style="{style}"></iframe>'
            )
        return (
            f'<div style="height: {h}px; width: 100%; overflow: hidden; resize: both">{frame}</div>'
        )

    def __repr__(self) -> str:
        s = self.scene.surface
        live = f", live at {self.url}" if self.url else ""
        return (
            f"<PotentialViewer: {len(s.vertices)} vertices, {len(self.scene.path)}-point "
            f"path, {len(self.scene.key_poses)} robot keyframes{live}>"
        )

    # -- live mode -------------------------------------------------------------------------

    @property
    def url(self) -> str | None:
        """The live viewer's address while it serves, else None."""
        return self._live.url if self._live is not None and self._live.running else None

    def serve(self, timeout_s: float = 10.0) -> str:
        """Start a live meshcat server on 127.0.0.1, draw the scene there, return its URL.

        Open the URL in a browser on the same machine (or display the viewer in a local
        JupyterLab). Call :meth:`close`, or use the viewer as a context manager, to stop it;
        it also stops when the interpreter exits. Not for Binder: use :meth:`static_html`.

        Raises
        ------
        ServerError
            The server did not start or answer within ``timeout_s``.
        """
        if self.url is None:
            self.close()
            self._live = LiveServer(timeout_s)
            try:
                draw(self._live.visualizer, self.scene)
            except BaseException:
                self.close()
                raise
        url = self.url
        if url is None:
            raise ServerError("the meshcat server stopped as soon as it started")
        return url

    def close(self) -> None:
        """Stop the live server, if any (its whole process group); safe to call twice."""
        live, self._live = self._live, None
        if live is not None:
            live.close()

    def __enter__(self) -> PotentialViewer:
        self.serve()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
