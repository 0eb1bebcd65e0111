"""A differential-drive robot executing rotate-and-advance commands, open-loop or corrected
by the overhead camera (docs/method.md §8, docs/pipeline.md).

:func:`simulate` drives a differential-drive robot whose wheels err by a few per cent per
motion. Executed blind (open loop, as the paper issues commands), such errors add up to
decimetres over a metre: with 2 % the Table 2 missions end 15-45 cm off and 5 to 19 runs in 20
touch an obstacle. With camera feedback (``RobotSettings.relocalize_every_m``) the overhead
camera, which already sees the workspace, locates the robot every few centimetres and the rest
of each command is re-aimed at its vertex: the robot strays 3.5-5 mm at most, and none of 120
runs touched anything (``benchmarks/bench_tracking.py``).

Positions are in the image frame, metres (origin top-left, x right, y down); headings as seen
from the camera, 0 deg along +x, counter-clockwise positive (:mod:`pbpf_lab.commands`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import checks
from .commands import Commands, heading_deg, wrap_deg
from .errors import InputError, SettingsError


@dataclass(frozen=True)
class RobotSettings:
    """A differential-drive robot executing commands open-loop.

    Attributes
    ----------
    wheel_base_m : float
        Distance between the wheels, m. Default 0.053 (an e-puck-sized robot).
    wheel_speed_m_s : float
        Commanded wheel speed for both rotations and advances, m/s. Default 0.1.
    wheel_noise : float
        Standard deviation of each wheel's relative speed error, drawn once per motion
        (slip, uneven motors), dimensionless. Default 0: an ideal robot.
    sample_dt_s : float
        Interval at which the trajectory is sampled for display and error, s. Default 0.05.
    relocalize_every_m : float
        Camera feedback: 0 executes the commands blind (open loop, the paper's way); above 0
        the overhead camera locates the robot before every motion and the robot drives to
        each commanded vertex in advances of at most this length, re-aimed at the vertex
        after each one, m. Default 0.
    camera_sigma_m : float
        Error of a camera fix of the robot's position (each coordinate), m. Default 0.001, a
        third of a pixel at the paper's 2.7 mm/px.
    camera_heading_sigma_deg : float
        Error of a camera fix of the robot's heading, deg. Default 1.
    arrive_tol_m : float
        With feedback, a vertex counts as reached within this distance, m. Default 0.004.
    """

    wheel_base_m: float = 0.053
    wheel_speed_m_s: float = 0.1
    wheel_noise: float = 0.0
    sample_dt_s: float = 0.05
    relocalize_every_m: float = 0.0
    camera_sigma_m: float = 0.001
    camera_heading_sigma_deg: float = 1.0
    arrive_tol_m: float = 0.004

    def __post_init__(self) -> None:
        """Check every setting's range."""
        checks.setting(self, "wheel_base_m", checks.positive)
        checks.setting(self, "wheel_speed_m_s", checks.positive)
        checks.setting(self, "wheel_noise", checks.in_range, 0.0, 0.5)
        checks.setting(self, "sample_dt_s", checks.positive)
        checks.setting(self, "relocalize_every_m", checks.in_range, 0.0, 10.0)
        checks.setting(self, "camera_sigma_m", checks.in_range, 0.0, 0.1)
        checks.setting(self, "camera_heading_sigma_deg", checks.in_range, 0.0, 45.0)
        checks.setting(self, "arrive_tol_m", checks.in_range, 1e-4, 1.0)
        if self.relocalize_every_m and self.arrive_tol_m <= 3 * self.camera_sigma_m:
            raise SettingsError(
                "arrive_tol_m must exceed three camera_sigma_m, or a vertex may never seem reached"
            )

    @property
    def feedback(self) -> bool:
        """Whether the camera closes the loop (``relocalize_every_m > 0``)."""
        return self.relocalize_every_m > 0


@dataclass(frozen=True, eq=False)
class Trajectory:
    """What the robot did: sampled poses and how far it strayed from the planned path.

    Attributes
    ----------
    t_s : ndarray, shape (k,)
        Sample times, s.
    poses : ndarray, shape (k, 3)
        ``(x_m, y_m, heading_deg)`` in the image frame.
    final_error_m : float
        Distance from the final position to the path's last point (the goal), m.
    max_error_m, rms_error_m : float
        Largest and root-mean-square distance of the sampled positions to the commanded
        polyline, m.
    n_moves : int
        Motions the robot made: the commands, or with feedback every rotation and advance
        it was given on the way.
    """

    t_s: np.ndarray
    poses: np.ndarray
    path_m: np.ndarray
    final_error_m: float
    max_error_m: float
    rms_error_m: float
    settings: RobotSettings
    n_moves: int = 0

    @property
    def duration_s(self) -> float:
        """How long the robot took, s."""
        return float(self.t_s[-1])

    def clearance_m(self, workspace, robot_radius_m: float = 0.03) -> float:
        """Smallest distance between the robot's disk and any obstacle along the executed
        trajectory, m: negative where the robot touched one (``inf`` without obstacles).

        Examples
        --------
        >>> from pbpf_lab.commands import path_to_commands
        >>> from pbpf_lab.workspace import Workspace
        >>> traj = simulate(path_to_commands([(0.1, 0.5), (0.9, 0.5)]))
        >>> round(traj.clearance_m(Workspace([(0.5, 0.65, 0.1)]), 0.03), 3)
        0.02
        """
        return workspace.path_clearance_m(self.poses[:, :2], robot_radius_m)

    def to_dict(self, samples: bool = True) -> dict:
        """JSON-ready form: the errors, the settings and (``samples``) the sampled poses."""
        d = {
            "duration_s": self.duration_s,
            "final_error_m": self.final_error_m,
            "max_error_m": self.max_error_m,
            "rms_error_m": self.rms_error_m,
            "n_moves": self.n_moves,
            "feedback": self.settings.feedback,
            "settings": self.settings.__dict__.copy(),
        }
        if samples:
            d["t_s"] = self.t_s.tolist()
            d["poses"] = self.poses.tolist()
        return d

    def plot(self, ax=None, workspace=None, robot_radius_m: float = 0.03):
        """Draw the executed trajectory over the planned path (and the obstacles of
        ``workspace``, inflated by ``robot_radius_m``, if given).
        """
        from .figures.tracking import plot_trajectory

        return plot_trajectory(self, ax=ax, workspace=workspace, robot_radius_m=robot_radius_m)


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest point of a polyline (both in the same units)."""
    pts = np.asarray(points, dtype=float)[:, None, :]
    a = polyline[:-1][None]
    ab = (polyline[1:] - polyline[:-1])[None]
    if len(polyline) == 1:
        return np.hypot(*(pts[:, 0] - polyline[0]).T)
    nn = np.einsum("ijk,ijk->ij", ab, ab)
    t = np.clip(np.einsum("ijk,ijk->ij", pts - a, ab) / np.where(nn > 0, nn, 1.0), 0.0, 1.0)
    d = np.hypot(*(pts - (a + t[..., None] * ab)).transpose(2, 0, 1))
    return d.min(axis=1)


def wheel_motion(
    op: str, value: float, s: RobotSettings, rng: np.random.Generator
) -> tuple[float, float, float]:
    """The forward speed (m/s), turn rate (rad/s, CCW) and duration (s) of one rotation
    (``value`` deg) or advance (``value`` m): both wheels at ``±wheel_speed_m_s`` for the
    time an ideal robot needs, each off by its own error drawn for this motion.
    """
    if op == "rotate":
        duration = abs(math.radians(value)) * (s.wheel_base_m / 2) / s.wheel_speed_m_s
        sign = 1.0 if value > 0 else -1.0
        vl, vr = -sign * s.wheel_speed_m_s, sign * s.wheel_speed_m_s
    else:
        duration = value / s.wheel_speed_m_s
        vl = vr = s.wheel_speed_m_s
    if s.wheel_noise > 0:
        el, er = rng.normal(0.0, s.wheel_noise, 2)
        vl, vr = vl * (1 + el), vr * (1 + er)
    return (vl + vr) / 2, (vr - vl) / s.wheel_base_m, duration


def arc_pose(
    x0: float, y0: float, h0: float, v: float, w: float, tau: float
) -> tuple[float, float, float]:
    """The pose ``(x_m, y_m, heading_rad)`` after ``tau`` s of constant speed ``v`` and turn
    rate ``w`` from ``(x0, y0, h0)``: an exact circular arc (y runs down the image).
    """
    if abs(w) < 1e-12:
        return x0 + v * tau * math.cos(h0), y0 - v * tau * math.sin(h0), h0
    return (
        x0 + v / w * (math.sin(h0 + w * tau) - math.sin(h0)),
        y0 + v / w * (math.cos(h0 + w * tau) - math.cos(h0)),
        h0 + w * tau,
    )


def _move(
    state: list,
    op: str,
    value: float,
    s: RobotSettings,
    rng: np.random.Generator,
    ts: list,
    poses: list,
) -> None:
    # One rotation or advance with the wheels' error drawn for it: both wheels at constant
    # speeds, so the motion is an exact circular arc, sampled every sample_dt_s.
    x0, y0, h0, t = state
    v, w, duration = wheel_motion(op, value, s, rng)
    n = max(1, math.ceil(duration / s.sample_dt_s))
    x, y, h = x0, y0, h0
    for k in range(1, n + 1):
        tau = duration * k / n
        x, y, h = arc_pose(x0, y0, h0, v, w, tau)
        ts.append(t + tau)
        poses.append((x, y, math.degrees(h)))
    state[:] = [x, y, h, t + duration]


#: With feedback, the most motions spent on one vertex before moving on to the next.
_MAX_MOVES_PER_VERTEX = 1000


def _drive_with_feedback(
    commands: Commands,
    s: RobotSettings,
    rng: np.random.Generator,
    state: list,
    ts: list,
    poses: list,
) -> int:
    # Camera in the loop: before each motion the robot is located (with the camera's error),
    # turned toward its current vertex and advanced toward it by at most relocalize_every_m.
    moves = 0
    min_turn = commands.settings.min_rotation_deg
    for target in commands.vertices_m[1:]:
        for _ in range(_MAX_MOVES_PER_VERTEX):
            mx, my = (
                state[0] + rng.normal(0.0, s.camera_sigma_m),
                state[1] + rng.normal(0.0, s.camera_sigma_m),
            )
            mh = math.degrees(state[2]) + rng.normal(0.0, s.camera_heading_sigma_deg)
            left = math.hypot(target[0] - mx, target[1] - my)
            if left <= s.arrive_tol_m:
                break
            turn = wrap_deg(heading_deg((mx, my), target) - mh)
            if abs(turn) >= min_turn and turn != 0.0:
                _move(state, "rotate", turn, s, rng, ts, poses)
                moves += 1
            _move(state, "advance", min(left, s.relocalize_every_m), s, rng, ts, poses)
            moves += 1
    return moves


def simulate(
    commands: Commands,
    settings: RobotSettings = RobotSettings(),
    rng: np.random.Generator | int | None = None,
) -> Trajectory:
    """Execute commands on a differential-drive robot and measure the tracking error.

    Each motion sets both wheels to ``±wheel_speed_m_s`` for the time an ideal robot needs.
    With ``wheel_noise > 0`` each wheel runs at ``(1 + e)`` times its commanded speed, ``e``
    drawn from ``N(0, wheel_noise²)`` per motion and wheel. Within a motion the wheel speeds
    are constant, so the motion is an exact circular arc (integrated in closed form).

    Open loop (``relocalize_every_m == 0``) the motions are the commands, executed blind.
    With camera feedback the robot drives to each commanded vertex in turn: located by the
    camera (with its error) before each motion, turned toward the vertex and advanced toward
    it by at most ``relocalize_every_m``, until within ``arrive_tol_m`` of it.

    Parameters
    ----------
    commands : Commands
        From :func:`path_to_commands`.
    settings : RobotSettings
        Wheel base, speed, noise, sampling, camera feedback.
    rng : numpy.random.Generator or int, optional
        Source of the wheel and camera noise; the same seed gives the same trajectory.

    Examples
    --------
    >>> from pbpf_lab.commands import path_to_commands
    >>> traj = simulate(path_to_commands([(0.1, 0.1), (0.5, 0.1)]))
    >>> round(traj.final_error_m, 9)
    0.0
    >>> noisy = RobotSettings(wheel_noise=0.02, relocalize_every_m=0.05)
    >>> bool(simulate(path_to_commands([(0.1, 0.1), (0.9, 0.1)]), noisy, rng=0).max_error_m < 0.01)
    True
    """
    rng = checks.generator(rng)
    if not isinstance(settings, RobotSettings):
        raise SettingsError("settings must be a RobotSettings")
    if not isinstance(commands, Commands):
        raise InputError("commands must be Commands (from path_to_commands)")
    s = settings
    state = [
        commands.start_m[0],
        commands.start_m[1],
        math.radians(commands.initial_heading_deg),
        0.0,
    ]
    ts, poses = [0.0], [(state[0], state[1], commands.initial_heading_deg)]
    if s.feedback:
        moves = _drive_with_feedback(commands, s, rng, state, ts, poses)
    else:
        for c in commands.commands:
            _move(state, c.op, c.value, s, rng, ts, poses)
        moves = len(commands.commands)
    x, y = state[0], state[1]
    poses_a = np.array(poses)
    path = commands.vertices_m
    err = distance_to_polyline(poses_a[:, :2], path)
    return Trajectory(
        t_s=np.array(ts),
        poses=poses_a,
        path_m=path,
        final_error_m=float(math.hypot(x - path[-1, 0], y - path[-1, 1])),
        max_error_m=float(err.max()),
        rms_error_m=float(np.sqrt(np.mean(err**2))),
        settings=settings,
        n_moves=moves,
    )
