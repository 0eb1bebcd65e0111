"""Path tracking (paper §3.3, METHOD §8): a planned path becomes rotate-and-advance commands,
and a differential-drive robot executes them.

The path ``Q_G`` is an ordered list of points from start to goal. For each segment the robot
first rotates in place by the heading change, the shorter way, then advances by the segment's
length. Consecutive steps that are collinear within ``merge_tol_m`` are merged into one advance,
so the smooth 5 mm steps of a potential-field path do not become hundreds of tiny commands.

Conventions
-----------
Positions are in the image frame, metres (origin top-left, x right, y down). Headings are as
seen from the camera: 0 deg along +x, counter-clockwise positive (a left turn is positive, as
on any robot with z up). In image coordinates a heading ``h`` points along ``(cos h, -sin h)``.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from . import checks
from .errors import InputError, SettingsError


def heading_deg(p: Sequence[float], q: Sequence[float]) -> float:
    """Heading from point ``p`` to point ``q`` (image frame), degrees, CCW from +x.

    Examples
    --------
    >>> heading_deg((0, 0), (0, -1))   # up in the image is a left turn from +x
    90.0
    """
    return math.degrees(math.atan2(-(q[1] - p[1]), q[0] - p[0]))


def wrap_deg(angle: float) -> float:
    """Wrap an angle to (-180, 180] degrees: the shorter way round."""
    a = math.fmod(angle + 180.0, 360.0)
    if a <= 0:
        a += 360.0
    return a - 180.0


def _as_path(path_m: object) -> np.ndarray:
    try:
        p = np.asarray(path_m, dtype=float)
    except (TypeError, ValueError):
        raise InputError("path must be a list of (x, y) points in metres") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1:
        raise InputError(f"path must have shape (n, 2) with n >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("path contains NaN or infinite points")
    return p


def simplify_path(path_m: Sequence[Sequence[float]], tol_m: float) -> np.ndarray:
    """Drop vertices that lie within ``tol_m`` of the chord joining their neighbours' anchors.

    Greedy and sequential: from an anchor, the chord is extended vertex by vertex for as long as
    every vertex it skips stays within ``tol_m`` of it. Repeated points are always dropped. The
    first and last points are kept, so start and goal are exact.
    """
    p = _as_path(path_m)
    tol = checks.non_negative("merge_tol_m", tol_m)
    keep = [0]
    anchor = 0
    for j in range(2, len(p)):
        a, b = p[anchor], p[j]
        ab = b - a
        n = math.hypot(ab[0], ab[1])
        inner = p[anchor + 1:j]
        if n == 0.0:
            dev = np.hypot(inner[:, 0] - a[0], inner[:, 1] - a[1])
        else:
            # Distance of skipped vertices to the segment a-b (not the infinite line), so a
            # path that doubles back is never merged into one forward advance.
            t = np.clip(((inner - a) @ ab) / (n * n), 0.0, 1.0)
            proj = a + t[:, None] * ab
            dev = np.hypot(*(inner - proj).T)
        if dev.size and dev.max() > tol:
            anchor = j - 1
            keep.append(anchor)
    keep.append(len(p) - 1)
    out = p[sorted(set(keep))]
    # Remove zero-length segments (repeated points) so no advance of 0 m is ever issued.
    seg = np.hypot(*np.diff(out, axis=0).T)
    mask = np.concatenate([[True], seg > 0.0])
    return out[mask]


@dataclass(frozen=True)
class Command:
    """One motion command: ``op`` is ``"rotate"`` (``value`` in deg, CCW positive) or
    ``"advance"`` (``value`` in m, forward)."""

    op: str
    value: float

    @property
    def unit(self) -> str:
        """``"deg"`` for a rotation, ``"m"`` for an advance."""
        return "deg" if self.op == "rotate" else "m"

    def to_dict(self) -> dict:
        return {"op": self.op, "value": self.value, "unit": self.unit}


@dataclass(frozen=True)
class CommandSettings:
    """How a path becomes commands.

    Attributes
    ----------
    initial_heading_deg : float
        The robot's heading at the start, deg, CCW from +x as seen from the camera. Default 0.
    merge_tol_m : float
        Vertices closer than this to the straight run through them are merged into one advance,
        m. Default 0.5 mm: below what a small robot can execute, and well inside the 1 mm to
        which replayed commands must reproduce the path.
    min_rotation_deg : float
        Rotations smaller than this are not issued, deg. Default 1e-6 (numerical zero).
    """

    initial_heading_deg: float = 0.0
    merge_tol_m: float = 0.0005
    min_rotation_deg: float = 1e-6

    def __post_init__(self) -> None:
        checks.setting(self, "initial_heading_deg", checks.finite)
        checks.setting(self, "merge_tol_m", checks.non_negative)
        checks.setting(self, "min_rotation_deg", checks.non_negative)


@dataclass(frozen=True, eq=False)
class Commands:
    """Rotate-and-advance commands that drive the robot from ``start_m`` along a path.

    ``vertices_m`` are the path's points the commands pass through (after merging).
    """

    commands: tuple[Command, ...]
    start_m: tuple[float, float]
    settings: CommandSettings
    vertices_m: np.ndarray = field(repr=False)

    @property
    def initial_heading_deg(self) -> float:
        return self.settings.initial_heading_deg

    @property
    def distance_m(self) -> float:
        """Total distance advanced, m."""
        return float(sum(c.value for c in self.commands if c.op == "advance"))

    @property
    def rotation_deg(self) -> float:
        """Total absolute rotation, deg."""
        return float(sum(abs(c.value) for c in self.commands if c.op == "rotate"))

    def __len__(self) -> int:
        return len(self.commands)

    def to_dict(self) -> dict:
        """JSON-ready form: the frame convention, the start and the command list."""
        return {
            "frame": "image frame in metres (origin top-left, x right, y down); headings in "
                     "degrees as seen from the camera, 0 along +x, counter-clockwise positive",
            "start_m": list(self.start_m),
            "initial_heading_deg": self.initial_heading_deg,
            "distance_m": self.distance_m,
            "rotation_deg": self.rotation_deg,
            "commands": [c.to_dict() for c in self.commands],
        }

    def to_csv(self) -> str:
        """CSV with a header ``step,op,value,unit``, one command per row."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["step", "op", "value", "unit"])
        for i, c in enumerate(self.commands):
            w.writerow([i, c.op, repr(c.value), c.unit])
        return buf.getvalue()


def path_to_commands(path_m: Sequence[Sequence[float]],
                     settings: CommandSettings = CommandSettings()) -> Commands:
    """Turn a path into rotate-then-advance commands (METHOD §8).

    Parameters
    ----------
    path_m : array_like, shape (n, 2)
        Ordered points from start to goal, metres, image frame.
    settings : CommandSettings
        Initial heading, merge tolerance, smallest rotation issued.

    Returns
    -------
    Commands
        Alternating rotations (the shorter way, only where the heading changes) and advances
        (never of zero length).

    Examples
    --------
    >>> cmds = path_to_commands([(0, 0), (1, 0), (1, 1)])
    >>> [(c.op, round(c.value, 3)) for c in cmds.commands]
    [('advance', 1.0), ('rotate', -90.0), ('advance', 1.0)]
    """
    vertices = simplify_path(path_m, settings.merge_tol_m)
    out: list[Command] = []
    heading = settings.initial_heading_deg
    for p, q in zip(vertices[:-1], vertices[1:]):
        h = heading_deg(p, q)
        turn = wrap_deg(h - heading)
        if abs(turn) >= settings.min_rotation_deg and abs(turn) > 0.0:
            out.append(Command("rotate", turn))
        heading = heading + turn
        out.append(Command("advance", float(math.hypot(*(q - p)))))
    start = (float(vertices[0, 0]), float(vertices[0, 1]))
    return Commands(tuple(out), start, settings, vertices)


def replay(commands: Commands) -> np.ndarray:
    """Apply the commands to an ideal robot; return the points it stops at after each advance.

    The first row is the start. Replaying the commands of a path reproduces its vertices.
    """
    x, y = commands.start_m
    h = math.radians(commands.initial_heading_deg)
    pts = [(x, y)]
    for c in commands.commands:
        if c.op == "rotate":
            h += math.radians(c.value)
        else:
            x += c.value * math.cos(h)
            y -= c.value * math.sin(h)
            pts.append((x, y))
    return np.array(pts)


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
        Standard deviation of each wheel's relative speed error, drawn once per command
        (slip, uneven motors), dimensionless. Default 0: an ideal robot.
    sample_dt_s : float
        Interval at which the trajectory is sampled for display and error, s. Default 0.05.
    """

    wheel_base_m: float = 0.053
    wheel_speed_m_s: float = 0.1
    wheel_noise: float = 0.0
    sample_dt_s: float = 0.05

    def __post_init__(self) -> None:
        checks.setting(self, "wheel_base_m", checks.positive)
        checks.setting(self, "wheel_speed_m_s", checks.positive)
        checks.setting(self, "wheel_noise", checks.in_range, 0.0, 0.5)
        checks.setting(self, "sample_dt_s", checks.positive)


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
        Largest and root-mean-square distance of the sampled positions to the planned path, m.
    """

    t_s: np.ndarray
    poses: np.ndarray
    path_m: np.ndarray
    final_error_m: float
    max_error_m: float
    rms_error_m: float
    settings: RobotSettings

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def to_dict(self, samples: bool = True) -> dict:
        d = {"duration_s": self.duration_s, "final_error_m": self.final_error_m,
             "max_error_m": self.max_error_m, "rms_error_m": self.rms_error_m,
             "settings": self.settings.__dict__.copy()}
        if samples:
            d["t_s"] = self.t_s.tolist()
            d["poses"] = self.poses.tolist()
        return d

    def plot(self, ax=None, workspace=None, robot_radius_m: float = 0.03):
        """Draw the executed trajectory over the planned path (and the obstacles of
        ``workspace``, inflated by ``robot_radius_m``, if given)."""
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


def simulate(commands: Commands, settings: RobotSettings = RobotSettings(),
             rng: np.random.Generator | int | None = None) -> Trajectory:
    """Execute commands on a differential-drive robot and measure the tracking error.

    Each command sets both wheels to ``±wheel_speed_m_s`` for the time an ideal robot needs.
    With ``wheel_noise > 0`` each wheel runs at ``(1 + e)`` times its commanded speed, ``e``
    drawn from ``N(0, wheel_noise²)`` per command and wheel. Within a command the wheel speeds
    are constant, so the motion is an exact circular arc (integrated in closed form).

    Parameters
    ----------
    commands : Commands
        From :func:`path_to_commands`.
    settings : RobotSettings
        Wheel base, speed, noise, sampling.
    rng : numpy.random.Generator or int, optional
        Source of the wheel noise; the same seed gives the same trajectory.

    Examples
    --------
    >>> traj = simulate(path_to_commands([(0.1, 0.1), (0.5, 0.1)]))
    >>> round(traj.final_error_m, 9)
    0.0
    """
    rng = checks.generator(rng)
    if not isinstance(settings, RobotSettings):
        raise SettingsError("settings must be a RobotSettings")
    s = settings
    x, y = commands.start_m
    h = math.radians(commands.initial_heading_deg)
    t = 0.0
    ts, poses = [0.0], [(x, y, math.degrees(h))]
    for c in commands.commands:
        if c.op == "rotate":
            duration = abs(math.radians(c.value)) * (s.wheel_base_m / 2) / s.wheel_speed_m_s
            sign = 1.0 if c.value > 0 else -1.0
            vl, vr = -sign * s.wheel_speed_m_s, sign * s.wheel_speed_m_s
        else:
            duration = c.value / s.wheel_speed_m_s
            vl = vr = s.wheel_speed_m_s
        if s.wheel_noise > 0:
            el, er = rng.normal(0.0, s.wheel_noise, 2)
            vl, vr = vl * (1 + el), vr * (1 + er)
        v, w = (vl + vr) / 2, (vr - vl) / s.wheel_base_m
        n = max(1, math.ceil(duration / s.sample_dt_s))
        x0, y0, h0 = x, y, h
        for k in range(1, n + 1):
            tau = duration * k / n
            if abs(w) < 1e-12:
                x = x0 + v * tau * math.cos(h0)
                y = y0 - v * tau * math.sin(h0)
            else:  # exact arc of constant (v, w); y is flipped in the image frame
                x = x0 + v / w * (math.sin(h0 + w * tau) - math.sin(h0))
                y = y0 + v / w * (math.cos(h0 + w * tau) - math.cos(h0))
            h = h0 + w * tau
            ts.append(t + tau)
            poses.append((x, y, math.degrees(h)))
        t += duration
    poses_a = np.array(poses)
    path = commands.vertices_m
    err = distance_to_polyline(poses_a[:, :2], path)
    return Trajectory(
        t_s=np.array(ts), poses=poses_a, path_m=path,
        final_error_m=float(math.hypot(x - path[-1, 0], y - path[-1, 1])),
        max_error_m=float(err.max()), rms_error_m=float(np.sqrt(np.mean(err ** 2))),
        settings=settings)
