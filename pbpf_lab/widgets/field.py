"""The potential field under sliders (paper eq. 4-5) and the path it gives: the trap, live.

Each change of a slider samples ``U`` and ``F`` on the display grid
(:func:`pbpf_lab.field.field_grid`), rolls the path out with the new gains
(:func:`pbpf_lab.rollout.rollout`) and redraws the view in place
(:class:`pbpf_lab.figures.planning.FieldView`): about 30-40 ms a frame. The dashed line is the
shortest collision-free path for the same robot (:mod:`pbpf_lab.optimal`), computed once.

With *3D view* ticked the same field and path also move in 3D under the picture
(:class:`pbpf_lab.viewer.SceneView`: the surface's heights and the paths sent to the page,
about 3 ms more a frame, after the picture has gone), showing the component the picture
shows: ``U`` or one of its terms.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import replace

import numpy as np

from ..field import FieldParams, field_grid
from ..figures.planning import COMPONENTS, FieldView, frame_workspace, plot_optimal
from ..optimal import optimal_path
from ..pbpf import PBPFSettings
from ..rollout import PathResult, RolloutSettings, rollout
from ..workspace import Workspace, check_mission
from ._base import FigureWidget, data_layer

#: What the 3D view's caption calls each component (the picture's title says the same).
CAPTIONS = {"potential": "U", "attractive": "U attractive", "repulsive": "U repulsive"}

#: Virtual obstacles allowed when "escape" is ticked (as the ``rho+escape`` variant of Table 2).
ESCAPE_VIRTUAL = 30


class FieldExplorer(FigureWidget):
    """Sliders over ``ka``, ``kr`` and ``rho0``, a via-point and the escape option, and the
    field and path they give.

    Parameters
    ----------
    workspace : Workspace
        Obstacles and bounds, metres.
    start_m, goal_m : (float, float)
        The mission (checked as the planner checks it).
    params : FieldParams
        The gains the sliders start at.
    settings : RolloutSettings
        Step, robot radius, budget, trap detection. "Escape" raises ``max_virtual`` to
        :data:`ESCAPE_VIRTUAL`.
    via_point_m : (float, float), optional
        Where the via-point starts (it is off until ticked). Default: the middle of the
        straight line from start to goal.
    shape : (int, int)
        Display grid of the field ``(rows, columns)``.
    view3d : bool
        Show the field in 3D too (the *3D view* box ticked).
    scene_view : SceneView, optional
        A 3D view already on the page, reused (it keeps its camera), as :class:`LabApp`
        does for a new mission.

    Attributes
    ----------
    widget : ipywidgets.VBox
        What a notebook displays (the explorer displays itself as this): :attr:`panel` over
        the 3D view.
    panel : ipywidgets.VBox
        The picture, the controls and the status line.
    ka, kr, rho0, via, via_x, via_y, escape, component, show_3d : ipywidgets
        The controls; setting their ``value`` from code redraws, as a drag does.
    scene3d : SceneView or None
        The 3D view, made when *3D view* is first ticked (meshcat is imported then).
    path : PathResult
        The path the current settings give.
    grid : FieldGrid
        The field shown.
    optimal : OptimalPath
    seconds : float
        Time of the last redraw.

    Examples
    --------
    >>> x = FieldExplorer.for_map("map0")
    >>> x.path.outcome.value                   # the paper's field runs into the U
    'stuck'
    >>> x.via_x.value, x.via_y.value = 0.98, 0.37
    >>> x.via.value = True                     # a via-point steers around it
    >>> x.path.outcome.value
    'reached'
    """

    def __init__(
        self,
        workspace: Workspace,
        start_m,
        goal_m,
        params: FieldParams = FieldParams(ka=1.0, kr=1e-5, rho0_m=0.2),  # noqa: B008 - frozen
        settings: RolloutSettings = RolloutSettings(),  # noqa: B008 - frozen
        *,
        via_point_m=None,
        shape: tuple[int, int] = (150, 200),
        view3d: bool = False,
        scene_view=None,
    ):
        import ipywidgets as w

        self.workspace, self.settings = workspace, settings
        self.start_m, self.goal_m = check_mission(
            workspace, start_m, goal_m, settings.robot_radius_m
        )
        self.optimal = optimal_path(workspace, self.start_m, self.goal_m, settings.robot_radius_m)
        ranges = PBPFSettings()  # the sliders span what the GA searches
        log = dict(
            base=10,
            continuous_update=True,
            readout_format=".2e",
            style={"description_width": "3.5em"},
            layout=w.Layout(width="24em"),
        )
        self.ka = w.FloatLogSlider(
            value=params.ka,
            min=np.log10(ranges.ka_range[0]),
            max=np.log10(ranges.ka_range[1]),
            step=0.05,
            description="ka",
            **log,
        )
        self.kr = w.FloatLogSlider(
            value=params.kr,
            min=np.log10(ranges.kr_range[0]),
            max=np.log10(ranges.kr_range[1]),
            step=0.05,
            description="kr",
            **log,
        )
        lin = dict(style={"description_width": "3.5em"}, layout=w.Layout(width="24em"))
        self.rho0 = w.FloatSlider(
            value=params.rho0_m,
            min=ranges.rho0_range_m[0],
            max=ranges.rho0_range_m[1],
            step=0.005,
            readout_format=".3f",
            description="ρ0 (m)",
            **lin,
        )
        vx, vy = (
            np.add(self.start_m, self.goal_m) / 2
            if via_point_m is None
            else np.asarray(via_point_m, dtype=float)
        )
        self.via = w.Checkbox(value=False, description="via-point", indent=False)
        self.via_x = w.FloatSlider(
            value=float(vx),
            min=0.0,
            max=workspace.width_m,
            step=0.005,
            readout_format=".3f",
            description="via x",
            **lin,
        )
        self.via_y = w.FloatSlider(
            value=float(vy),
            min=0.0,
            max=workspace.height_m,
            step=0.005,
            readout_format=".3f",
            description="via y",
            **lin,
        )
        self.escape = w.Checkbox(
            value=False, indent=False, description="escape traps with virtual obstacles"
        )
        self.component = w.ToggleButtons(
            options=list(COMPONENTS), value="potential", style={"button_width": "6.5em"}
        )
        self.show_3d = w.Checkbox(value=bool(view3d), indent=False, description="3D view")
        self.scene3d = scene_view
        self.seconds_3d, self._3d_due = 0.0, False

        self.figure = self._new_figure((6.4, 4.8))
        ax = self.figure.add_subplot()
        self.figure.subplots_adjust(left=0.1, right=0.98, bottom=0.1, top=0.93)
        self.view = FieldView(
            ax, workspace, self.goal_m, settings.robot_radius_m, shape, levels=12, contour_step=2
        )
        plot_optimal(self.optimal, ax=ax)
        frame_workspace(ax, workspace)

        controls = w.VBox(
            [
                self.ka,
                self.kr,
                self.rho0,
                w.HBox([self.via, self.escape]),
                self.via_x,
                self.via_y,
                self.component,
                self.show_3d,
            ]
        )
        self._box3d = w.Box(layout=w.Layout(width="100%"))
        self.panel = w.VBox([w.HBox([self.picture, controls]), self.status])
        self.widget = w.VBox([self.panel, self._box3d])
        for c in (self.ka, self.kr, self.rho0, self.via, self.escape, self.component):
            c.observe(self.update, names="value")
        self.show_3d.observe(self._toggle_3d, names="value")
        for c in (self.via_x, self.via_y):  # an unticked via-point changes nothing
            c.observe(self._via_moved, names="value")
        if self.show_3d.value or self.scene3d is not None:
            self._place_3d()
        self.update()

    def _dynamic_artists(self) -> list:
        # The field's image is under the obstacles and paths: the whole data layer redraws;
        # the axes, their tick labels and the title (most of a full draw) are kept.
        ax = self.view.ax
        return [a for a in data_layer(ax) if a is not ax.title]

    @classmethod
    def for_map(cls, name: str, **kwargs) -> FieldExplorer:
        """An explorer on one of the bundled maps with its Table 2 mission."""
        from ..maps import paper_map

        m = paper_map(name)
        return cls(m.workspace(), m.start_m, m.goal_m, **kwargs)

    @property
    def params(self) -> FieldParams:
        """The gains the sliders show."""
        return FieldParams(ka=self.ka.value, kr=self.kr.value, rho0_m=self.rho0.value)

    @property
    def via_points_m(self) -> np.ndarray:
        """The via-point, shape (1, 2), when ticked; else shape (0, 2)."""
        if not self.via.value:
            return np.zeros((0, 2))
        return np.array([[self.via_x.value, self.via_y.value]])

    def rollout_settings(self) -> RolloutSettings:
        """The rollout's settings with the escape option applied."""
        if self.escape.value:
            return replace(
                self.settings, max_virtual=max(self.settings.max_virtual, ESCAPE_VIRTUAL)
            )
        return self.settings

    def _via_moved(self, change=None) -> None:
        if self.via.value:
            self.update()

    def update(self, change=None) -> None:
        """Recompute the field and the path for the current controls and redraw."""
        t0 = time.perf_counter()
        p = self.params
        self.grid = field_grid(
            self.workspace, self.goal_m, p, self.settings.robot_radius_m, self.view.shape
        )
        label = self.view.show_field(self.grid, self.component.value)
        self.path: PathResult = rollout(
            self.workspace,
            self.start_m,
            self.goal_m,
            p,
            self.rollout_settings(),
            via_points_m=self.via_points_m,
        )
        self.view.show_path(self.path)
        if self.view.ax.get_title() != label:  # the gains are in the status line: a title
            self.view.ax.set_title(label, fontsize=10)  # costs 5 ms a frame to draw
            self._invalidate()
        self._show()
        self.seconds = time.perf_counter() - t0
        headline = f"{self.path.outcome.value}: {self.path.length_m:.3f} m"
        if self.path.reached and self.optimal.reached:
            headline += f", {self.path.length_m / self.optimal.length_m:.3f} x the optimum"
        timing = f"redrawn in {1e3 * self.seconds:.0f} ms"
        if self.show_3d.value:
            # The 3D frame is made after this line is sent: the time is the last one's.
            timing += f", last 3D frame {1e3 * self.seconds_3d:.0f} ms"
        self._say(
            self.path.reached,
            headline,
            f"kr/ka = {p.kr / p.ka:.2e}, rho0 = {p.rho0_m:.3f} m; {self.path.reason} ({timing})",
        )
        self._follow_3d_soon()

    def scene_3d(self, settings=None):
        """The current field, path, optimum and via-point as 3D numbers
        (:func:`pbpf_lab.viewer.geometry.field_scene`; meshcat is imported), the surface
        showing the component the picture shows (``U`` or one term).
        """
        from ..viewer.geometry import ViewerSettings, field_scene

        settings = replace(settings or ViewerSettings(), component=self.component.value)

        return field_scene(
            self.workspace,
            self.start_m,
            self.goal_m,
            self.params,
            self.settings.robot_radius_m,
            self.path.path_m,
            reached=self.path.reached,
            optimal_m=self.optimal.path_m if self.optimal.reached else None,
            via_points_m=self.via_points_m,
            settings=settings,
        )

    def _toggle_3d(self, change=None) -> None:
        if self.show_3d.value or self.scene3d is not None:
            self._place_3d()
        self._follow_3d_soon()

    def _place_3d(self) -> None:
        # Hidden, not removed: the page keeps its view (and the camera where the student
        # turned it), and draws nothing while it cannot be seen.
        view = self._view_3d()
        view.layout.display = None if self.show_3d.value else "none"
        self._box3d.children = [view]

    def _view_3d(self):
        if self.scene3d is None:
            from ..viewer import SceneView  # meshcat: imported when first needed

            self.scene3d = SceneView()
        return self.scene3d

    def _follow_3d_soon(self) -> None:
        # In a kernel, after the slider's message has been handled: the picture and the status
        # line leave first (ipykernel's I/O thread gets the GIL), and frames asked for in the
        # meantime make one. Without a running event loop (a script, a test): now.
        if not self.show_3d.value:
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            self._follow_3d()
            return
        if not self._3d_due:
            self._3d_due = True
            loop.call_soon(self._follow_3d)

    def _follow_3d(self) -> None:
        self._3d_due = False
        if not self.show_3d.value:
            return  # closed: nothing computed, nothing sent
        t0 = time.perf_counter()
        scene = self.scene_3d()
        p = self.params
        caption = (
            f"{CAPTIONS[self.component.value]} of ka = {p.ka:.2e}, kr = {p.kr:.2e}, "
            f"ρ0 = {p.rho0_m:.3f} m; path {self.path.outcome.value}"
        )
        self._view_3d().follow(
            scene,
            caption,
            {
                "ka": p.ka,
                "kr": p.kr,
                "rho0_m": p.rho0_m,
                "outcome": self.path.outcome.value,
                "component": self.component.value,
            },
        )
        self.seconds_3d = time.perf_counter() - t0
