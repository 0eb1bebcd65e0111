"""Driving a mission with the camera in the loop: each leg's pose measured on the frame,
the robot stopped when anything is wrong (docs/robot.md).

:func:`drive` takes the commands' vertices (:mod:`pbpf_lab.commands`), a camera (anything
with ``grab()``: :class:`SimulatedCamera`, which renders the simulated robot at its true pose,
or :class:`VideoCamera`) and a robot (:mod:`pbpf_lab.driver`). Before each motion the
robot's pose is measured on a fresh frame (:func:`pbpf_lab.pose.find_robot`, tracked from
the last pose and the motion since); the robot is turned toward its current vertex and
advanced toward it by at most ``step_m``, until within ``arrive_tol_m``: the camera
corrects every leg, as ``RobotSettings.relocalize_every_m`` does with a simulated fix. While
a motion goes on, a frame every ``monitor_every_s`` keeps watch.

The robot is stopped (``S``, the last thing sent), and the run ends with the reason
(:class:`StopReason`) in its log, when

- its marker is not seen for more than ``marker_lost_s``;
- it leaves the workspace, or its disk comes within ``stop_clearance_m`` of an obstacle
  (it touches one at 0, the default), or the next advance would do either (checked before
  it is sent);
- the port goes away, the robot refuses a command, or a motion is not acknowledged within
  ``ack_factor`` times its expected time plus ``ack_slack_s``;
- a caller asks (``should_stop``: the app's stop button), or Ctrl-C or SIGTERM arrives;
- a vertex is not reached in ``max_moves_per_vertex`` motions.

Positions in metres, image frame (origin top-left, x right, y down); headings as seen from
the camera, 0 deg along +x, counter-clockwise (:mod:`pbpf_lab.commands`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from . import checks
from .commands import Commands, heading_deg, wrap_deg
from .errors import CameraError, InputError, RobotError, SettingsError
from .pose import PoseSettings, RobotPose, find_robot

if TYPE_CHECKING:
    from .driver import Driver
    from .workspace import Workspace


class DriveOutcome(str, Enum):
    """How a drive ended."""

    REACHED = "reached"
    STOPPED = "stopped"


class StopReason(str, Enum):
    """Why the robot was stopped before the goal."""

    MARKER_LOST = "marker lost"
    LEFT_WORKSPACE = "left the workspace"
    TOO_CLOSE = "too close to an obstacle"
    PORT_LOST = "port lost"
    NOT_ACKNOWLEDGED = "not acknowledged"
    REFUSED = "refused"
    STOP_PRESSED = "stop pressed"
    INTERRUPTED = "interrupted"
    NO_PROGRESS = "no progress"
    CAMERA_FAILED = "camera failed"


@dataclass(frozen=True)
class DriveSettings:
    """How the camera corrects the robot, and when it is stopped.

    Attributes
    ----------
    step_m : float
        Longest advance between two fixes, m. Default 0.03 (``pbpf-lab run``'s camera
        feedback every 3 cm).
    arrive_tol_m : float
        A vertex counts as reached within this distance, m. Default 0.004.
    min_turn_deg : float
        Turns smaller than this are not sent, deg. Default 0.5 (the pose's heading is good
        to 0.2 deg; a 0.5 deg error over one step is 0.3 mm).
    marker_lost_s : float
        Stop once the marker has not been seen for longer than this, s. Default 1.0.
    monitor_every_s : float
        While a motion goes on, look at a frame this often, s. Default 0.1.
    ack_factor, ack_slack_s : float
        A motion not acknowledged within ``ack_factor`` times its expected time plus
        ``ack_slack_s`` stops the robot. Defaults 1.5 and 1.0 s.
    robot_radius_m : float
        The robot's radius for the safety checks, m. Default 0.03.
    stop_clearance_m : float
        Stop when the robot's disk comes closer than this to an obstacle, m. Default 0: when
        it would touch one (it comes within the robot radius of the obstacle's edge).
    max_moves_per_vertex : int
        Motions spent on one vertex before the robot is stopped. Default 200.
    """

    step_m: float = 0.03
    arrive_tol_m: float = 0.004
    min_turn_deg: float = 0.5
    marker_lost_s: float = 1.0
    monitor_every_s: float = 0.1
    ack_factor: float = 1.5
    ack_slack_s: float = 1.0
    robot_radius_m: float = 0.03
    stop_clearance_m: float = 0.0
    max_moves_per_vertex: int = 200

    def __post_init__(self) -> None:
        """Check every setting's range."""
        checks.setting(self, "step_m", checks.in_range, 1e-3, 10.0)
        checks.setting(self, "arrive_tol_m", checks.in_range, 1e-4, 1.0)
        checks.setting(self, "min_turn_deg", checks.in_range, 0.0, 45.0)
        checks.setting(self, "marker_lost_s", checks.in_range, 0.0, 600.0)
        checks.setting(self, "monitor_every_s", checks.in_range, 0.01, 60.0)
        checks.setting(self, "ack_factor", checks.in_range, 1.0, 100.0)
        checks.setting(self, "ack_slack_s", checks.in_range, 0.0, 600.0)
        checks.setting(self, "robot_radius_m", checks.in_range, 0.0, 1.0)
        checks.setting(self, "stop_clearance_m", checks.in_range, -1.0, 1.0)
        checks.setting(self, "max_moves_per_vertex", checks.integer, lo=1, hi=100_000)


# --------------------------------------------------------------------------------------------
# Cameras
# --------------------------------------------------------------------------------------------


class SimulatedCamera:
    """The overhead camera over a simulated world: each :meth:`grab` renders the simulated
    robot at its true pose (:class:`~pbpf_lab.robot_scene.FrameRenderer`) and lets a frame's
    time pass (the robot moves on meanwhile).

    Attributes
    ----------
    truth : list of (float, float, float)
        The robot's true pose at each frame grabbed.
    hide_after : int or None
        Frames after which the robot is no longer drawn (a marker lost, for tests).
    """

    def __init__(self, renderer, robot, rng=None, *, frame_dt_s: float = 1 / 30):
        self.renderer, self.robot = renderer, robot
        self.rng = checks.generator(rng)
        self.frame_dt_s = checks.in_range("frame_dt_s", frame_dt_s, 0.0, 10.0)
        self.truth: list[tuple[float, float, float]] = []
        self.hide_after: int | None = None

    def grab(self) -> np.ndarray:
        """One frame, float32 gray."""
        self.robot.tick(self.frame_dt_s)
        pose = self.robot.pose_m
        self.truth.append(pose)
        hidden = self.hide_after is not None and len(self.truth) > self.hide_after
        return self.renderer.render(None if hidden else pose, self.rng)


class VideoCamera:
    """A camera kept open (OpenCV ``VideoCapture``): device index, file or URL.

    Raises
    ------
    CameraError
        It cannot be opened, or gives no frame.
    """

    def __init__(self, device: int | str = 0):
        import cv2

        from .image_input import open_video

        # Checked as capture_frame checks a source: no FIFO, no bomb, a stream's timeouts.
        self._cap = open_video(device)
        if not self._cap.isOpened():
            raise CameraError(f"cannot open camera {device!r}")
        # A driver that queues frames would hand the loop a pose from before the last
        # motion: keep one frame queued where the backend allows it (V4L2, DirectShow).
        self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self.device = device

    def grab(self) -> np.ndarray:
        """The next frame, float32 gray."""
        from .scene import as_gray

        ok, frame = self._cap.read()
        if not ok or frame is None:
            raise CameraError(f"camera {self.device!r} gave no frame")
        return as_gray(frame)

    def close(self) -> None:
        """Release the camera."""
        self._cap.release()


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LogEntry:
    """One line of a drive's log: when (the driver's clock, s), what, and a sentence."""

    t_s: float
    event: str
    message: str

    def line(self) -> str:
        """The entry as a line of ``drive.log``."""
        return f"{self.t_s:9.3f} s  {self.event:<8} {self.message}"


@dataclass(frozen=True, eq=False)
class DriveResult:
    """What happened on a drive.

    Attributes
    ----------
    outcome : DriveOutcome
    stop : StopReason or None
        Why the robot was stopped (None when it reached the goal).
    reason : str
        A sentence.
    t_s, poses_m : ndarray
        The measured poses ``(x_m, y_m, heading_deg)`` and when they were measured.
    frames : ndarray of int
        Which frame each measured pose came from.
    true_t_s, true_poses_m : ndarray or None
        The true trajectory (a simulated robot only).
    true_at_frames : ndarray or None
        The true pose at each frame grabbed (a simulated camera only).
    log : tuple of LogEntry
    sent : tuple of str
        Every command sent, in the serial protocol's words.
    goal_m : (float, float)
    n_moves : int
    """

    outcome: DriveOutcome
    stop: StopReason | None
    reason: str
    t_s: np.ndarray
    poses_m: np.ndarray
    frames: np.ndarray
    log: tuple[LogEntry, ...]
    sent: tuple[str, ...]
    goal_m: tuple[float, float]
    vertices_m: np.ndarray = field(repr=False)
    n_moves: int = 0
    true_t_s: np.ndarray | None = field(default=None, repr=False)
    true_poses_m: np.ndarray | None = field(default=None, repr=False)
    true_at_frames: np.ndarray | None = field(default=None, repr=False)

    @property
    def reached(self) -> bool:
        """Whether the robot reached the goal."""
        return self.outcome is DriveOutcome.REACHED

    @property
    def final_error_m(self) -> float:
        """Measured distance from the last pose to the goal, m (nan without a pose)."""
        if not len(self.poses_m):
            return float("nan")
        return float(np.hypot(*(self.poses_m[-1, :2] - np.asarray(self.goal_m))))

    @property
    def true_final_error_m(self) -> float:
        """True distance from where the robot ended to the goal, m (nan if unknown)."""
        if self.true_poses_m is None or not len(self.true_poses_m):
            return float("nan")
        return float(np.hypot(*(self.true_poses_m[-1, :2] - np.asarray(self.goal_m))))

    def measurement_errors(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Measured against true pose at the same frames: position error (m) and heading
        error (deg) of each measured pose; None without the truth.
        """
        if self.true_at_frames is None or not len(self.poses_m):
            return None
        truth = self.true_at_frames[self.frames]
        d = np.hypot(*(self.poses_m[:, :2] - truth[:, :2]).T)
        a = np.abs((self.poses_m[:, 2] - truth[:, 2] + 180.0) % 360.0 - 180.0)
        return d, a

    def clearance_m(self, workspace, robot_radius_m: float = 0.03, true: bool = True) -> float:
        """Smallest distance between the robot's disk and any obstacle along the true (or
        measured) trajectory, m: negative where it touched one.
        """
        p = self.true_poses_m if true and self.true_poses_m is not None else self.poses_m
        if p is None or not len(p):
            return float("nan")
        return workspace.path_clearance_m(p[:, :2], robot_radius_m)

    def to_dict(self) -> dict:
        """JSON-ready form: outcome, the measured (and true) trajectories, the log."""
        err = self.measurement_errors()
        return {
            "outcome": self.outcome.value,
            "stop": None if self.stop is None else self.stop.value,
            "reason": self.reason,
            "goal_m": list(self.goal_m),
            "n_moves": self.n_moves,
            "final_error_m": self.final_error_m,
            "true_final_error_m": self.true_final_error_m,
            "measured": {"t_s": self.t_s.tolist(), "poses": self.poses_m.tolist()},
            "true": None
            if self.true_poses_m is None
            else {"t_s": np.asarray(self.true_t_s).tolist(), "poses": self.true_poses_m.tolist()},
            "measured_vs_true": None
            if err is None
            else {
                "rms_position_m": float(np.sqrt(np.mean(err[0] ** 2))),
                "max_position_m": float(err[0].max()),
                "rms_heading_deg": float(np.sqrt(np.mean(err[1] ** 2))),
                "max_heading_deg": float(err[1].max()),
            },
            "sent": list(self.sent),
            "log": [{"t_s": e.t_s, "event": e.event, "message": e.message} for e in self.log],
        }

    def log_text(self) -> str:
        """The log as ``drive.log``'s lines."""
        return "".join(e.line() + "\n" for e in self.log)

    def plot(self, ax=None, workspace=None, image=None, metres_per_px: float | None = None):
        """The measured (and true) trajectory over the frame or the obstacles."""
        from .figures.drive import plot_drive

        return plot_drive(
            self, ax=ax, workspace=workspace, image=image, metres_per_px=metres_per_px
        )


class _Stop(Exception):
    def __init__(self, why: StopReason, message: str):
        super().__init__(message)
        self.why, self.message = why, message


@dataclass
class _Run:
    # The state of one drive: the last pose, what was measured and logged.
    camera: Any
    robot: Driver
    workspace: Workspace
    marker_id: int
    to_floor: object
    settings: DriveSettings
    pose_settings: PoseSettings
    should_stop: Callable[[], bool] | None
    on_pose: Callable[[RobotPose], None] | None
    pose: RobotPose | None = None
    expect: tuple | None = None  # where the robot should be now: the last pose, moved on
    lost_since: float | None = None
    frames: int = 0
    moves: int = 0
    t_s: list = field(default_factory=list)
    poses: list = field(default_factory=list)
    frame_of: list = field(default_factory=list)
    log: list = field(default_factory=list)

    def note(self, event: str, message: str) -> None:
        self.log.append(LogEntry(float(self.robot.now()), event, message))

    def _grab(self):
        try:
            frame = self.camera.grab()
        except CameraError as exc:
            raise _Stop(StopReason.CAMERA_FAILED, f"the camera failed: {exc}") from None
        self.frames += 1
        return frame

    def look(self) -> RobotPose | None:
        """One frame: the pose (checked for safety) or None, the lost timer running."""
        if self.should_stop is not None and self.should_stop():
            raise _Stop(StopReason.STOP_PRESSED, "the stop button was pressed")
        frame = self._grab()
        s = find_robot(
            frame,
            self.marker_id,
            to_floor=self.to_floor,
            settings=self.pose_settings,
            prior=self.pose,
            expected_m=self.expect,
        )
        now = float(self.robot.now())
        if not s.found:
            if self.lost_since is None:
                self.lost_since = now
                self.note("lost", s.reason)
            gone = now - self.lost_since
            if gone > self.settings.marker_lost_s:
                raise _Stop(
                    StopReason.MARKER_LOST,
                    f"marker {self.marker_id} not seen for {gone:.2f} s (more than "
                    f"{self.settings.marker_lost_s:g} s)",
                )
            return None
        if self.lost_since is not None:
            self.note("found", f"marker seen again after {now - self.lost_since:.2f} s")
        self.lost_since = None
        pose = s.pose
        assert pose is not None  # found
        self.pose, self.expect = pose, pose.pose_m
        self.t_s.append(now)
        self.poses.append(pose.pose_m)
        self.frame_of.append(self.frames - 1)
        self._check(pose)
        if self.on_pose is not None:
            self.on_pose(pose)
        return pose

    def _check(self, pose: RobotPose) -> None:
        ws, st = self.workspace, self.settings
        at = f"({pose.x_m:.3f}, {pose.y_m:.3f}) m"
        if not ws.contains((pose.x_m, pose.y_m)):
            raise _Stop(
                StopReason.LEFT_WORKSPACE,
                f"the robot left the workspace (0-{ws.width_m:.3f} x 0-{ws.height_m:.3f} m) "
                f"at {at}",
            )
        gap = ws.clearance_m((pose.x_m, pose.y_m), st.robot_radius_m)
        if gap < st.stop_clearance_m:
            raise _Stop(
                StopReason.TOO_CLOSE,
                f"the robot came within {1000 * (st.robot_radius_m + gap):.1f} mm of an "
                f"obstacle's edge at {at} (its radius is {1000 * st.robot_radius_m:.0f} mm)",
            )

    def _check_ahead(self, p: RobotPose, turn: float, step: float) -> None:
        # The next advance must keep clear too: stopped before it is sent, not after.
        a = math.radians(p.heading_deg + turn)
        end = (p.x_m + step * math.cos(a), p.y_m - step * math.sin(a))
        st = self.settings
        gap = float(
            self.workspace.segment_clearances_m([(p.x_m, p.y_m)], [end], st.robot_radius_m)[0]
        )
        if gap < st.stop_clearance_m:
            raise _Stop(
                StopReason.TOO_CLOSE,
                f"the next advance ({1000 * step:.0f} mm from ({p.x_m:.3f}, {p.y_m:.3f}) m) "
                f"would bring the robot within {1000 * (st.robot_radius_m + gap):.1f} mm of an "
                f"obstacle's edge (its radius is {1000 * st.robot_radius_m:.0f} mm)",
            )
        if not self.workspace.contains(end):
            raise _Stop(
                StopReason.LEFT_WORKSPACE,
                f"the next advance would take the robot out of the workspace, to "
                f"({end[0]:.3f}, {end[1]:.3f}) m",
            )

    def fix(self) -> RobotPose:
        """A pose, waiting (frame after frame) up to ``marker_lost_s`` for one."""
        # (look() raises _Stop once the marker has been lost for too long.)
        while True:
            pose = self.look()
            if pose is not None:
                return pose

    def execute(self, op: str, value: float) -> None:
        """One motion, watched on frames until acknowledged."""
        base = self.expect
        send = self.robot.rotate if op == "rotate" else self.robot.advance
        send(value)
        self.moves += 1
        expected_s = float(self.robot.expected_s(op, value))
        t0 = float(self.robot.now())
        deadline = t0 + self.settings.ack_factor * expected_s + self.settings.ack_slack_s
        while True:
            left = deadline - float(self.robot.now())
            if self.robot.wait_done(max(0.0, min(self.settings.monitor_every_s, left))):
                self.expect = _partial(base, op, value, 1.0)
                return
            now = float(self.robot.now())
            if now >= deadline:
                raise _Stop(
                    StopReason.NOT_ACKNOWLEDGED,
                    f"{op} {value:.4g} not acknowledged within {deadline - t0:.2f} s "
                    f"(expected {expected_s:.2f} s)",
                )
            frac = min(1.0, (now - t0) / expected_s) if expected_s > 0 else 1.0
            self.expect = _partial(base, op, value, frac)
            self.look()

    def reach(self, target: Any, min_turn: float) -> None:
        """Drive to one vertex, a fix before every motion."""
        st = self.settings
        for _ in range(st.max_moves_per_vertex):
            p = self.fix()
            left = math.hypot(target[0] - p.x_m, target[1] - p.y_m)
            if left <= st.arrive_tol_m:
                return
            turn = wrap_deg(heading_deg((p.x_m, p.y_m), target) - p.heading_deg)
            step = min(left, st.step_m)
            self._check_ahead(p, turn if abs(turn) >= min_turn else 0.0, step)
            if abs(turn) >= min_turn:
                self.execute("rotate", turn)
            self.execute("advance", step)
        raise _Stop(
            StopReason.NO_PROGRESS,
            f"vertex ({target[0]:.3f}, {target[1]:.3f}) m not reached in "
            f"{st.max_moves_per_vertex} motions",
        )


def _partial(start: tuple | None, op: str, value: float, frac: float):
    # Where the robot should be once ``frac`` of a motion from ``start`` is done.
    if start is None:
        return None
    x, y, h = start
    if op == "rotate":
        return (x, y, h + frac * value)
    a = math.radians(h)
    return (x + frac * value * math.cos(a), y - frac * value * math.sin(a), h)


def _robot_error_reason(exc: RobotError) -> StopReason:
    from .driver import NoAnswer, PortLost, Refused

    if isinstance(exc, PortLost):
        return StopReason.PORT_LOST
    if isinstance(exc, Refused):
        return StopReason.REFUSED
    if isinstance(exc, NoAnswer):
        return StopReason.NOT_ACKNOWLEDGED
    return StopReason.REFUSED


def drive(
    commands: Commands,
    camera,
    robot,
    workspace,
    *,
    marker_id: int = 0,
    to_floor=None,
    settings: DriveSettings = DriveSettings(),
    pose_settings: PoseSettings | None = None,
    should_stop: Callable[[], bool] | None = None,
    on_pose: Callable[[RobotPose], None] | None = None,
    start_pose: RobotPose | None = None,
) -> DriveResult:
    """Drive the commands' vertices with the camera correcting every leg; stop when unsafe.

    Parameters
    ----------
    commands : Commands
        From :func:`pbpf_lab.commands.path_to_commands`: its vertices are driven to in turn.
    camera
        Anything with ``grab() -> frame`` (:class:`SimulatedCamera`, :class:`VideoCamera`).
    robot : Driver
        :class:`~pbpf_lab.driver.SimulatedRobot` or :class:`~pbpf_lab.driver.SerialRobot`.
    workspace : Workspace
        The obstacles and bounds the safety checks use.
    marker_id : int
        The robot's marker (``DICT_4X4_50``).
    to_floor
        Pixel-to-floor mapping (:func:`pbpf_lab.pose.floor_mapping`).
    settings : DriveSettings
    pose_settings : PoseSettings, optional
        How the marker is found (default :class:`~pbpf_lab.pose.PoseSettings`).
    should_stop : callable, optional
        Asked before every frame; True stops the robot (the app's stop button).
    on_pose : callable, optional
        Called with every pose measured (the app draws it).
    start_pose : RobotPose, optional
        The robot's pose measured before the drive (on the frame the plan was made on, with
        the same ``to_floor``): the first frames track the marker from it instead of
        finding it afresh, which works through more blur (docs/robot.md).

    Returns
    -------
    DriveResult
        ``reached``, or ``stopped`` with the reason; the robot was sent ``S`` last when
        stopped. Ctrl-C (KeyboardInterrupt) stops the robot too and is returned as
        ``stopped`` / ``interrupted``; the caller re-raises it once the log is written.

    Examples
    --------
    >>> from pbpf_lab.commands import path_to_commands
    >>> from pbpf_lab.driver import SimulatedRobot
    >>> from pbpf_lab.robot_scene import FrameRenderer
    >>> from pbpf_lab.workspace import Workspace
    >>> ws = Workspace([(0.5, 0.4, 0.05)], width_m=0.87, height_m=0.65)
    >>> cmds = path_to_commands([(0.2, 0.2), (0.6, 0.2)])
    >>> bot = SimulatedRobot((0.2, 0.2, 0.0), rng=0)
    >>> cam = SimulatedCamera(FrameRenderer([(184, 147, 18)], shape=(240, 320)), bot, rng=0)
    >>> r = drive(cmds, cam, bot, ws)
    >>> r.outcome.value, bool(r.true_final_error_m < 0.006)
    ('reached', True)
    """
    if not isinstance(commands, Commands):
        raise InputError("commands must be Commands (from path_to_commands)")
    if not isinstance(settings, DriveSettings):
        raise SettingsError("settings must be a DriveSettings")
    pose_settings = PoseSettings() if pose_settings is None else pose_settings
    run = _Run(
        camera, robot, workspace, marker_id, to_floor, settings, pose_settings, should_stop, on_pose
    )
    if start_pose is not None:
        if not isinstance(start_pose, RobotPose):
            raise InputError("start_pose must be a RobotPose (from find_robot)")
        run.pose, run.expect = start_pose, start_pose.pose_m
    # Frames the camera gave before (the one the plan was made on) keep their numbers.
    run.frames = len(getattr(camera, "truth", ()))
    goal = commands.vertices_m[-1]
    min_turn = max(settings.min_turn_deg, commands.settings.min_rotation_deg)
    run.note("start", f"{len(commands.vertices_m) - 1} legs to ({goal[0]:.3f}, {goal[1]:.3f}) m")
    stop = None
    try:
        for target in commands.vertices_m[1:]:
            run.reach(target, min_turn)
            run.note("vertex", f"reached ({target[0]:.3f}, {target[1]:.3f}) m")
        reason = f"reached the goal in {run.moves} motions"
    except _Stop as s:
        stop, reason = s.why, s.message
    except RobotError as exc:
        stop, reason = _robot_error_reason(exc), str(exc)
    except KeyboardInterrupt:
        stop, reason = StopReason.INTERRUPTED, "interrupted (Ctrl-C or SIGTERM)"
    if stop is not None:
        robot.stop()
        run.note("stop", f"{stop.value}: {reason}")
    else:
        run.note("reached", reason)
    return _result(run, stop, reason, goal, commands)


def _result(run: _Run, stop, reason: str, goal, commands: Commands) -> DriveResult:
    true_t = true_p = truth = None
    if hasattr(run.robot, "trajectory"):
        true_t, true_p = run.robot.trajectory()
    if hasattr(run.camera, "truth") and run.camera.truth:
        truth = np.array(run.camera.truth, dtype=float)
    return DriveResult(
        outcome=DriveOutcome.REACHED if stop is None else DriveOutcome.STOPPED,
        stop=stop,
        reason=reason,
        t_s=np.array(run.t_s, dtype=float),
        poses_m=np.array(run.poses, dtype=float).reshape(-1, 3),
        frames=np.array(run.frame_of, dtype=int),
        log=tuple(run.log),
        sent=tuple(run.robot.sent),
        goal_m=(float(goal[0]), float(goal[1])),
        vertices_m=commands.vertices_m,
        n_moves=run.moves,
        true_t_s=true_t,
        true_poses_m=true_p,
        true_at_frames=truth,
    )
