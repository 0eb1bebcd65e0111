"""The whole method in one widget: image → obstacles → field → evolution → robot (paper Fig. 2).

Tabs in the order of the method. The first finds the obstacles (:class:`DetectionExplorer`)
and places them on the floor (one scale, or the floor calibration made there by clicking four
points or with printed markers); the others work on *what it found*, in floor metres, with a
mission the student can change: the field
under sliders (:class:`FieldExplorer`), in 2D and live in 3D (one 3D view, kept across missions
and detections, so its camera stays where the student turned it), the PBPF planner, whose
recorded generations play back (:class:`EvolutionPlayer`), and the best plan in 3D with a robot
executing its commands with 2 % wheel noise (:class:`pbpf_lab.viewer.PotentialViewer`, a static
scene: no server). A tab is rebuilt when it is opened after the detection changed, so a noisier
camera or a loaded photo carries through to the path. A plan made for other obstacles or
another mission says so at the top of its tabs until *plan* is pressed again: a stale picture
never passes for the current one.
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING

from ..errors import PbpfLabError
from ..maps import MAP_NAMES, paper_map
from ..pbpf import PBPFSettings, plan
from ..workspace import parse_point
from .detection import DetectionExplorer
from .evolution import EvolutionPlayer
from .field import FieldExplorer

if TYPE_CHECKING:
    from ..pbpf import Plan
    from ..robot import Trajectory
    from ..viewer import PotentialViewer
    from .drive import DriveView

TABS = ("1 · obstacles", "2 · field", "3 · evolution", "4 · robot in 3D", "5 · drive")

#: Wheel-speed error of the robot that executes the plan in the 3D tab (as in the demo).
WHEEL_NOISE = 0.02
#: How often the overhead camera locates the robot and re-aims it (as in the demo), m.
RELOCALIZE_EVERY_M = 0.03

#: What the evolution and 3D tabs show before the first plan.
BEFORE_PLAN = (
    "Press <b>plan (PBPF)</b> above: the pseudo-bacterial GA evolves the field's "
    "gains on the obstacles of tab 1 for the mission typed above, and {what}"
)


class LabApp:
    """The walk-through's stages as tabs, each working on the one before.

    Parameters
    ----------
    map_name : str
        The bundled map to start from; its Table 2 mission is the default mission.
    planner : PBPFSettings, optional
        The settings of the planner the third tab runs (default: its defaults).
    seed : int
        The planner's seed (a new one per press of *plan*: seed, seed + 1, ...).

    Attributes
    ----------
    widget : ipywidgets.VBox
        The mission fields and the *plan* button over the tabs (the app displays itself as
        this).
    detection : DetectionExplorer
    field : FieldExplorer or None
        Made when its tab is first opened, remade when the detection or mission changed; its
        3D view (``field.scene3d``) is the same widget throughout.
    player : EvolutionPlayer or None
        Made by :meth:`run_planner` (the *plan* button).
    plan : Plan or None
    trajectory : Trajectory or None
        The simulated robot executing the plan's commands (when the plan reached the goal).
    viewer3d : PotentialViewer or None
        The plan in 3D, shown in the fourth tab.
    stale : bool
        The plan shown was made for other obstacles or another mission (its tabs say so).
    drive : DriveView or None
        The fifth tab: the robot driven to the goal with the camera in the loop (simulated
        over the bundled map), made when the tab is first opened.

    Examples
    --------
    >>> app = LabApp("map4")
    >>> app.tabs.selected_index = 1                    # open the field tab
    >>> app.field.workspace.n_obstacles                # the detected obstacles
    12
    >>> app.run_planner().reached
    True
    >>> app.goal.value = "0.5,0.6"                      # another mission: the plan is stale
    >>> app.stale
    True
    """

    def __init__(self, map_name: str = "map0", planner: PBPFSettings | None = None, seed: int = 0):
        import ipywidgets as w

        self.planner = PBPFSettings() if planner is None else planner
        self.seed = seed
        self.detection = DetectionExplorer(map_name)
        m = paper_map(map_name)
        self.start = w.Text(
            value=f"{m.start_m[0]:.3f},{m.start_m[1]:.3f}",
            description="start (m)",
            continuous_update=False,
        )
        self.goal = w.Text(
            value=f"{m.goal_m[0]:.3f},{m.goal_m[1]:.3f}",
            description="goal (m)",
            continuous_update=False,
        )
        self.message = w.HTML()
        self.field: FieldExplorer | None = None
        self.player: EvolutionPlayer | None = None
        self.plan: Plan | None = None
        self.trajectory: Trajectory | None = None
        self.viewer3d: PotentialViewer | None = None
        self._planned_for: tuple | None = None
        self._field_box, self._player_box, self._view3d_box = w.VBox(), w.VBox(), w.VBox()
        self.drive: DriveView | None = None  # the robot driven from the camera
        self._drive_box = w.VBox()
        # The field's 3D view sits in a box of its own, kept: a field rebuilt for a new mission
        # or detection replaces the 2D panel only, so the page keeps the same 3D view (its
        # WebGL context, its camera) and gets a frame, not a new scene.
        self._field_2d, self._field_3d = w.Box(), w.Box(layout=w.Layout(width="100%"))
        self._field_box.children = [self._field_2d, self._field_3d]
        self._stale_notes = (w.HTML(), w.HTML())
        self.plan_button = w.Button(description="plan (PBPF)", icon="play", button_style="primary")
        self.plan_button.on_click(lambda _: self.run_planner())
        self._player_box.children = [
            w.HTML(BEFORE_PLAN.format(what="its generations play back here."))
        ]
        self._view3d_box.children = [
            w.HTML(
                BEFORE_PLAN.format(
                    what="the best plan appears here in 3D: the potential surface, the planned and "
                    "the shortest paths, and a robot executing the plan's commands."
                )
            )
        ]
        self.tabs = w.Tab(
            children=[
                self.detection.widget,
                self._field_box,
                w.VBox([self._stale_notes[0], self._player_box]),
                w.VBox([self._stale_notes[1], self._view3d_box]),
                self._drive_box,
            ],
            titles=list(TABS),
        )
        self.widget = w.VBox(
            [w.HBox([self.start, self.goal, self.plan_button]), self.message, self.tabs]
        )
        self._built_for: tuple | None = None
        self._quiet = False
        self._drive_key: tuple | None = None
        self.tabs.observe(self._opened, names="selected_index")
        for c in (self.start, self.goal):
            c.observe(self._mission_changed, names="value")
        # A new map brings its own mission; any new detection may make the plan stale.
        self.detection.map_name.observe(self._new_map, names="value")
        self.detection.on_detection(lambda d: self._check_stale())

    def mission(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The start and goal typed in the fields, metres."""
        return parse_point(self.start.value, "start"), parse_point(self.goal.value, "goal")

    def _say(self, text: str = "", colour: str = "#d62728") -> None:
        self.message.value = f"<b style='color:{colour}'>{html.escape(text)}</b>" if text else ""

    def _key(self):
        return (self.detection.detection, self.start.value, self.goal.value)

    @property
    def stale(self) -> bool:
        """Whether the plan shown was made for other obstacles or another mission."""
        return self.plan is not None and self._planned_for != self._key()

    def _check_stale(self) -> None:
        note = ""
        if self.stale and self._planned_for is not None:
            d, start, goal = self._planned_for
            what = [
                w
                for w, old, new in (
                    ("the obstacles", d, self.detection.detection),
                    ("the start", start, self.start.value),
                    ("the goal", goal, self.goal.value),
                )
                if old != new
            ]
            note = (
                f"<div style='background:#fff3cd;padding:4px 8px;border-left:4px solid "
                f"#b86e00'><b>Out of date:</b> {' and '.join(what)} changed since this "
                f"plan (start {html.escape(start)}, goal {html.escape(goal)}). Press "
                "<b>plan (PBPF)</b> to plan again.</div>"
            )
        for n in self._stale_notes:
            n.value = note

    def _new_map(self, change) -> None:
        if change["new"] not in MAP_NAMES:
            return  # a picture: the mission stays as typed
        m = paper_map(change["new"])
        # Both fields change, then the field is rebuilt once (not once per field, the
        # first time with a goal from the old map).
        self._quiet = True
        try:
            self.start.value = f"{m.start_m[0]:.3f},{m.start_m[1]:.3f}"
            self.goal.value = f"{m.goal_m[0]:.3f},{m.goal_m[1]:.3f}"
        finally:
            self._quiet = False
        self._mission_changed()

    def _mission_changed(self, change=None) -> None:
        if self._quiet:
            return
        self._check_stale()
        self._built_for = None
        if self.tabs.selected_index == 1:
            self._build_field()
            return
        try:  # said at once, whichever tab is open
            self.mission()
            self._say()
        except PbpfLabError as exc:
            self._say(f"the mission cannot be used: {exc}")

    def _opened(self, change) -> None:
        if change["new"] == 1:
            self._build_field()
        elif change["new"] == 4:
            self._build_drive()

    def _build_drive(self) -> None:
        # The typed mission on the bundled map the camera is simulated over (kept while the
        # mission and map stay, so a drive under way is not replaced).
        from .drive import DriveView

        name = self.detection.map_name.value
        key = (name if name in MAP_NAMES else "map0", self.start.value, self.goal.value)
        if self.drive is not None and self._drive_key == key:
            return
        try:
            start, goal = self.mission()
            self.drive = DriveView(key[0], start, goal)
        except PbpfLabError as exc:
            self._say(f"the drive needs a valid mission: {exc}")
            return
        self._drive_key = key
        self._drive_box.children = [self.drive.widget]

    def _build_field(self) -> None:
        key = (self.start.value, self.goal.value)
        if (
            self._built_for is not None
            and self._built_for[0] is self.detection.detection
            and self._built_for[1] == key
        ):
            return
        try:
            start, goal = self.mission()
            last = self.field  # its 3D view is reused, ticked or not as the student left it
            self.field = FieldExplorer(
                self.detection.workspace(),
                start,
                goal,
                settings=self.planner.rollout,
                view3d=last.show_3d.value if last else True,
                scene_view=last.scene3d if last else None,
            )
        except PbpfLabError as exc:
            # The last good field stays on screen, under the message that says why.
            self._say(f"the field needs a valid mission: {exc}")
            return
        self._say()
        self._built_for = (self.detection.detection, key)
        self._field_2d.children = [self.field.panel]
        self._field_3d.children = [self.field.scene3d]

    def run_planner(self):
        """Plan on the detected obstacles with the typed mission; show its evolution.

        Returns the :class:`~pbpf_lab.pbpf.Plan`, or None when the mission is refused (the
        reason is shown above the tabs).
        """
        key = self._key()
        try:
            start, goal = self.mission()
            self.plan_button.disabled = True
            self._say(f"planning on {self.detection.detection.n_obstacles} obstacles ...", "#555")
            planned = plan(
                self.detection.workspace(),
                start,
                goal,
                self.planner,
                rng=self.seed,
                record=True,
            )
        except PbpfLabError as exc:
            self._say(f"cannot plan: {exc}")
            return None
        finally:
            self.plan_button.disabled = False
        self._say()
        self.plan, self._planned_for = planned, key
        used, self.seed = self.seed, self.seed + 1
        self.player = EvolutionPlayer(self.plan)
        self.player.generation.value = self.player.generation.max
        self._player_box.children = [self.player.widget]
        self._show_3d(used)
        return self.plan

    def _show_3d(self, seed: int) -> None:
        import ipywidgets as w

        from ..commands import path_to_commands
        from ..robot import RobotSettings, simulate
        from ..viewer import PotentialViewer  # meshcat: imported when first needed

        self.trajectory = None
        assert self.plan is not None  # shown only after a plan
        ws = self.plan.workspace
        if self.plan.reached:
            # The commands of the path pulled tight within its clearance, executed as the demo
            # does: wheel noise, the camera re-aiming the robot every few centimetres.
            commands = path_to_commands(
                self.plan.path_m, workspace=ws, robot_radius_m=self.plan.settings.robot_radius_m
            )
            robot = RobotSettings(wheel_noise=WHEEL_NOISE, relocalize_every_m=RELOCALIZE_EVERY_M)
            self.trajectory = simulate(commands, robot, rng=seed)
        self.viewer3d = viewer = PotentialViewer(self.plan, self.trajectory)
        if self.trajectory is not None:
            t = self.trajectory
            gap = t.clearance_m(ws, self.plan.settings.robot_radius_m)
            note = (
                f"the robot executes {len(commands)} commands with "
                f"{100 * WHEEL_NOISE:g} % wheel noise, the camera re-aiming it every "
                f"{100 * RELOCALIZE_EVERY_M:g} cm, and ends "
                f"{1000 * t.final_error_m:.0f} mm from the goal; "
                + (
                    f"it came within {1000 * gap:.1f} mm of an obstacle"
                    if gap >= 0
                    else f"it touched an obstacle ({1000 * -gap:.1f} mm deep)"
                )
                + "; play it under <i>Open Controls → Animations</i>"
            )
        else:
            note = "no path reached the goal: the trapped path is shown, and no robot runs"
        self._view3d_box.children = [w.HTML(viewer._repr_html_()), w.HTML(note)]
        self._check_stale()

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)
