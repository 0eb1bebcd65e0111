"""The whole method, image to motion commands (paper Fig. 2): detect, plan, track.

1. **Obstacle detection** (:func:`pbpf_lab.detection.detect`): GMF correlation, peaks,
   radii (eq. 1-3, 7-10); the obstacles cross into metres once, on the floor the calibration
   describes (:func:`pbpf_lab.floor_detection.locate`; one scale without one), as a
   :class:`~pbpf_lab.workspace.Workspace`.
2. **Path planning** (:func:`pbpf_lab.experiment.run_experiment`): the PBPF run ``runs``
   times with seeds ``seed, seed + 1, ...`` (eq. 4-6, 11), the shortest successful run kept
   and replayed with its history recorded, the optimum beside it.
3. **Path tracking** (:mod:`pbpf_lab.shortcut`, :mod:`pbpf_lab.commands`,
   :mod:`pbpf_lab.robot`): the best path, simplified within its
   clearance into few shortcuts, becomes rotate-and-advance commands, executed by a
   differential-drive robot; its trajectory is checked against the real obstacles (whether
   the robot touched one, and its smallest clearance).

Each stage's refusal is re-raised with the stage named (``"detect: ..."``), keeping its type.
A mission whose every run fails is not an error: the result says so (``outcome``), and has
no commands, since a failure is never turned into a motion program.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import platform
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from . import __version__, checks
from .commands import Commands, CommandSettings, path_to_commands
from .detection import Detection, DetectionSettings, detect
from .errors import PbpfLabError, SettingsError
from .experiment import MAX_RUNS, ExperimentResult, Progress, run_experiment
from .floor import FloorMap
from .floor_detection import FloorCalibration, FloorDetection, detect_on_floor, locate
from .metrics import Score, score
from .pbpf import PBPFSettings, Plan
from .pose import Sighting, detect_with_robot
from .robot import RobotSettings, Trajectory, simulate
from .rollout import Outcome
from .scale import ImageScale
from .workspace import METRES_PER_PX, check_mission


@dataclass(frozen=True)
class PipelineSettings:
    """Every stage's settings, passed whole.

    Attributes
    ----------
    detection : DetectionSettings
        The vision stage.
    planner : PBPFSettings
        The planning stage (gene set, GA, rollout, robot radius).
    runs : int
        Independent PBPF runs. Default 30, as in the paper's Table 2.
    seed : int
        Seed of run 0 (run ``i`` uses ``seed + i``); also seeds the robot's wheel noise.
        Default 0.
    commands : CommandSettings
        Initial heading, merge tolerance and shortcut margin of the motion commands.
    robot : RobotSettings
        The differential-drive robot that executes them (open loop by default; camera
        feedback with ``relocalize_every_m``).
    """

    detection: DetectionSettings = DetectionSettings()
    planner: PBPFSettings = PBPFSettings()
    runs: int = 30
    seed: int = 0
    commands: CommandSettings = CommandSettings()
    robot: RobotSettings = RobotSettings()

    def __post_init__(self) -> None:
        checks.setting(self, "runs", checks.integer, lo=1, hi=MAX_RUNS)
        checks.setting(self, "seed", checks.integer, lo=0)
        for name, kind in (
            ("detection", DetectionSettings),
            ("planner", PBPFSettings),
            ("commands", CommandSettings),
            ("robot", RobotSettings),
        ):
            if not isinstance(getattr(self, name), kind):
                raise SettingsError(f"{name} must be a {kind.__name__}")

    def to_dict(self) -> dict:
        """JSON-ready form (every field, nested settings included)."""
        return {
            "detection": dataclasses.asdict(self.detection),
            "planner": self.planner.to_dict(),
            "runs": self.runs,
            "seed": self.seed,
            "commands": dataclasses.asdict(self.commands),
            "robot": dataclasses.asdict(self.robot),
        }


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """What each stage produced, and whether the robot has a way to the goal.

    Attributes
    ----------
    outcome : Outcome
        ``REACHED`` when the best run reached the goal (commands were made and executed),
        else the best run's failure (``STUCK``, ``UNREACHABLE``, ...): the planner's
        :class:`~pbpf_lab.rollout.Outcome`, a string enum (``== "reached"`` holds too).
    reason : str
        A sentence saying what happened.
    detection : Detection
    experiment : ExperimentResult
        Every run, with statistics and the optimum.
    plan : Plan
        The best run replayed with its generations recorded.
    commands : Commands or None
        None when no run reached the goal.
    trajectory : Trajectory or None
        The robot executing the commands; None without commands.
    score : Score or None
        Detection against the true obstacles, when they were given.
    truth_px : ndarray or None
        Those true obstacles ``(x_px, y_px, r_px)``.
    floor : FloorDetection
        The obstacles placed on the floor, and the calibration that placed them (one scale
        when none was given): what the planner planned around.
    robot : Sighting or None
        The robot found by its marker (``robot_marker``), its chassis kept out of the
        obstacles; None when no marker was asked for.
    """

    outcome: Outcome
    reason: str
    detection: Detection
    experiment: ExperimentResult
    plan: Plan
    commands: Commands | None
    trajectory: Trajectory | None
    settings: PipelineSettings
    floor: FloorDetection | None = None
    score: Score | None = None
    truth_px: np.ndarray | None = None
    seconds: float = 0.0
    timings_s: dict = field(default_factory=dict)
    robot: Sighting | None = None

    @property
    def reached(self) -> bool:
        """Whether the planned path reached the goal."""
        return self.outcome is Outcome.REACHED

    @functools.cached_property  # the report and report.json ask for it several times
    def commanded_clearance_m(self) -> float:
        """How far the commanded polyline (the shortcuts) keeps from the obstacles inflated
        by the robot's radius, m; ``nan`` without commands, ``inf`` without obstacles.
        """
        if self.commands is None:
            return float("nan")
        return self.experiment.workspace.path_clearance_m(
            self.commands.vertices_m, self.experiment.settings.robot_radius_m
        )

    @functools.cached_property  # every pose against every obstacle: once, not per caller
    def executed_clearance_m(self) -> float:
        """The smallest distance between the robot's disk and any obstacle along the executed
        trajectory, m: negative where it touched one; ``nan`` without a trajectory, ``inf``
        without obstacles.
        """
        if self.trajectory is None:
            return float("nan")
        return self.trajectory.clearance_m(
            self.experiment.workspace, self.experiment.settings.robot_radius_m
        )

    @property
    def touched(self) -> bool | None:
        """Whether the executing robot touched an obstacle (None without a trajectory)."""
        if self.trajectory is None:
            return None
        return bool(self.executed_clearance_m < 0)

    def to_dict(self) -> dict:
        """The ``report.json`` content: each stage as its own command prints it, and more."""
        return {
            "outcome": self.outcome.value,
            "reason": self.reason,
            "detect": self.detection.to_dict() if self.floor is None else self.floor.to_dict(),
            "score": None if self.score is None else self.score.to_dict(),
            "plan": {"map": None, **self.experiment.to_dict()},
            "commands": None
            if self.commands is None
            else {
                **self.commands.to_dict(),
                "n_commands": len(self.commands),
                "clearance_m": self.commanded_clearance_m,
            },
            "tracking": None
            if self.trajectory is None
            else {
                **self.trajectory.to_dict(),
                "clearance_m": self.executed_clearance_m,
                "touched": self.touched,
            },
            **(
                {}
                if self.robot is None
                else {"robot": self.robot.to_dict(), "robot_reason": self.robot.reason}
            ),
            "settings": self.settings.to_dict(),
            "versions": versions(),
            "seconds": self.seconds,
            "timings_s": dict(self.timings_s),
        }


def versions() -> dict:
    """Versions of pbpf_lab, Python and the libraries whose numbers it depends on."""
    import cv2
    import numba
    import scipy

    return {
        "pbpf_lab": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "opencv": cv2.__version__,
        "numba": numba.__version__,
    }


@contextlib.contextmanager
def _stage(name: str) -> Iterator[None]:
    """Re-raise a stage's refusal with the stage named, keeping its type."""
    try:
        yield
    except PbpfLabError as exc:
        raise type(exc)(f"{name}: {exc}") from None


def run_pipeline(
    image,
    start_m,
    goal_m,
    *,
    template=None,
    radius_px: float | None = None,
    background=None,
    metres_per_px: float | ImageScale = METRES_PER_PX,
    obstacle_diameter_m: float | None = None,
    settings: PipelineSettings = PipelineSettings(),
    calibration: FloorCalibration | None = None,
    truth_px=None,
    executor=None,
    workers: int | None = None,
    progress: Progress | None = None,
    robot_marker: int | None = None,
) -> PipelineResult:
    """Run the method end to end: image → obstacles → path → motion commands.

    Parameters
    ----------
    image : path or array
        The overhead view (see :func:`pbpf_lab.detection.detect`).
    start_m, goal_m : (float, float)
        The mission in metres, image frame (x right, y down).
    template, radius_px, background, metres_per_px, obstacle_diameter_m
        As for :func:`pbpf_lab.detection.detect` (the scale may be measured from the
        picture: the obstacles' known diameter, or two points given as an
        :class:`~pbpf_lab.scale.ImageScale`).
    settings : PipelineSettings
        Every stage's settings.
    calibration : FloorCalibration, optional
        The camera's lens and the floor's plane (:mod:`pbpf_lab.floor`): the obstacles are
        placed on the floor in metres and the planner works there (the mission in floor
        metres). None: one scale for the whole frame (``metres_per_px``).
    truth_px : array_like, shape (n, 3), optional
        The true obstacles, when known: the detection is scored against them (LE, RE).
    executor, workers, progress
        As for :func:`pbpf_lab.experiment.run_experiment`.
    robot_marker : int, optional
        The robot's ArUco marker (``DICT_4X4_50``): its pose is reported and its chassis
        filled from the floor before detection (:func:`pbpf_lab.pose.detect_with_robot`).

    Returns
    -------
    PipelineResult

    Raises
    ------
    ImageError, TemplateError, SettingsError, MissionError
        A stage refused its input; the message starts with the stage's name.

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> m = paper_map("map4")
    >>> r = run_pipeline(m.image_path, m.start_m, m.goal_m,
    ...                  settings=PipelineSettings(runs=2), workers=1)
    >>> r.outcome.value, r.detection.n_obstacles, bool(r.trajectory.final_error_m < 1e-9)
    ('reached', 12, True)
    """
    t0 = time.perf_counter()
    timings = {}
    if not isinstance(settings, PipelineSettings):
        raise SettingsError("settings must be a PipelineSettings")
    robot = None
    with _stage("detect"):
        kw = dict(
            radius_px=radius_px,
            background=background,
            obstacle_diameter_m=obstacle_diameter_m,
            settings=settings.detection,
        )
        if calibration is None:
            if robot_marker is None:
                detection = detect(image, template, metres_per_px=metres_per_px, **kw)
            else:
                detection, robot = detect_with_robot(
                    image, robot_marker, template=template, metres_per_px=metres_per_px, **kw
                )
            h, w = detection.image_shape
            floor = locate(detection, FloorMap.from_scale(detection.metres_per_px, (w, h)))
        else:
            if not isinstance(calibration, FloorCalibration):
                raise SettingsError("calibration must be a FloorCalibration")
            scale = None if calibration.calibrates_floor else metres_per_px
            floor = detect_on_floor(
                image, calibration, template, metres_per_px=scale, robot_marker=robot_marker, **kw
            )
            detection, robot = floor.detection, floor.robot
        if truth_px is not None:
            truth_px = np.array(truth_px, dtype=float).reshape(-1, 3)
        found = (
            None if truth_px is None else score(detection.obstacles_px, truth_px, detection.plane)
        )
    timings["detect"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    with _stage("plan"):
        workspace = floor.workspace()
        start, goal = check_mission(workspace, start_m, goal_m, settings.planner.robot_radius_m)
        experiment = run_experiment(
            workspace,
            start,
            goal,
            settings.planner,
            runs=settings.runs,
            seed=settings.seed,
            executor=executor,
            workers=workers,
            progress=progress,
        )
        best = experiment.replay(record=True)  # the shortest run again, its history kept
    timings["plan"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    commands = trajectory = None
    if best.reached:
        with _stage("track"):
            commands = path_to_commands(
                best.path_m, settings.commands, workspace, settings.planner.robot_radius_m
            )
            trajectory = simulate(commands, settings.robot, rng=settings.seed)
        clear = trajectory.clearance_m(workspace, settings.planner.robot_radius_m)
        touch = (
            f"touched an obstacle (by {-1000 * clear:.1f} mm)"
            if clear < 0
            else "touched nothing"
            + (
                f", {1000 * clear:.1f} mm from the nearest obstacle at the closest"
                if np.isfinite(clear)
                else ""
            )
        )
        how = "with camera feedback" if settings.robot.feedback else "open loop"
        reason = (
            f"{floor.n_obstacles} obstacles; best of {settings.runs} runs (seed "
            f"{experiment.best_run.seed}) {best.length_m:.3f} m, "
            f"{best.ratio_to_optimal:.3f} x the optimum; {len(commands)} commands "
            f"({commands.rotation_deg:.0f}° of turning); executed {how}, the robot "
            f"{touch} and ends {1000 * trajectory.final_error_m:.1f} mm from the goal"
        )
    else:
        reason = (
            f"{floor.n_obstacles} obstacles; no run of {settings.runs} reached the "
            f"goal, so no commands were made: {best.reason}"
        )
    timings["track"] = time.perf_counter() - t2
    return PipelineResult(
        outcome=best.outcome,
        reason=reason,
        detection=detection,
        experiment=experiment,
        plan=best,
        commands=commands,
        trajectory=trajectory,
        settings=settings,
        floor=floor,
        score=found,
        truth_px=truth_px,
        seconds=time.perf_counter() - t0,
        timings_s=timings,
        robot=robot,
    )
