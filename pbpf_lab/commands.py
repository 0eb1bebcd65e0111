"""Rotate-and-advance commands from a planned path (paper §3.3, docs/method.md §8).

The path ``Q_G`` is an ordered list of points from start to goal. For each segment the robot
first rotates in place by the heading change, the shorter way, then advances by the segment's
length. Consecutive steps that are collinear within ``merge_tol_m`` are merged into one
advance, so the smooth 5 mm steps of a potential-field path do not become hundreds of tiny
commands; given the workspace, the path is first pulled tight within its clearance
(:func:`pbpf_lab.shortcut.shortcut_path`). The planned path and its length (eq. 11, as the
paper measures it) are kept beside the commands (``Commands.path_m``). :mod:`pbpf_lab.robot`
executes them.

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
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from . import checks
from .errors import SettingsError
from .shortcut import shortcut_path, simplify_path

#: What a command does: turn in place (deg) or drive straight ahead (m).
Op = Literal["rotate", "advance"]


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
    a = math.fmod(checks.finite("angle", angle, SettingsError) + 180.0, 360.0)
    if a <= 0:
        a += 360.0
    return a - 180.0


@dataclass(frozen=True)
class Command:
    """One motion command: ``op`` is ``"rotate"`` (``value`` in deg, CCW positive) or
    ``"advance"`` (``value`` in m, forward).
    """

    op: Op
    value: float

    @property
    def unit(self) -> str:
        """``"deg"`` for a rotation, ``"m"`` for an advance."""
        return "deg" if self.op == "rotate" else "m"

    def to_dict(self) -> dict:
        """JSON-ready form: ``op``, ``value`` and its ``unit``."""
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
    margin_m : float
        Clearance shortcuts keep from the obstacles inflated by the robot's radius, where the
        path leaves room for it (:func:`shortcut_path`), m. Default 0.007: twice the worst
        that a robot tracked with camera feedback every 3 cm strays from its polyline with
        2 % wheel noise (3.5-5 mm, measured on the paper's maps); a larger margin makes the
        way round map5's L-shaped corner turn more than 1.3 times its optimum's (1.33 at 8
        mm, 1.50 at 10 mm).
    max_turn_deg : float
        Where the shortcuts bend round an obstacle, the largest turn at one vertex, deg.
        Default 45 (an obstacle gone half round takes four turns).
    shortcut : bool
        Make the commands from shortcuts when the workspace is known (:func:`path_to_commands`).
        Default True; False keeps every merged vertex of the path, as before.
    """

    initial_heading_deg: float = 0.0
    merge_tol_m: float = 0.0005
    min_rotation_deg: float = 1e-6
    margin_m: float = 0.007
    max_turn_deg: float = 45.0
    shortcut: bool = True

    def __post_init__(self) -> None:
        """Check every setting's range."""
        checks.setting(self, "initial_heading_deg", checks.finite)
        checks.setting(self, "merge_tol_m", checks.non_negative)
        checks.setting(self, "min_rotation_deg", checks.non_negative)
        checks.setting(self, "margin_m", checks.in_range, 0.0, 1.0)
        checks.setting(self, "max_turn_deg", checks.in_range, 1.0, 180.0)
        checks.setting(self, "shortcut", checks.boolean)


@dataclass(frozen=True, eq=False)
class Commands:
    """Rotate-and-advance commands that drive the robot from ``start_m`` along a path.

    ``vertices_m`` are the points the commands pass through (the shortcuts' vertices, or the
    path's after merging); ``path_m`` is the planned path they were made from, whose length
    ``path_length_m`` is eq. 11's, as the paper measures a plan.
    """

    commands: tuple[Command, ...]
    start_m: tuple[float, float]
    settings: CommandSettings
    vertices_m: np.ndarray = field(repr=False)
    path_m: np.ndarray | None = field(default=None, repr=False)

    @property
    def path_length_m(self) -> float:
        """Length of the planned path the commands were made from, m (eq. 11)."""
        p = self.vertices_m if self.path_m is None else self.path_m
        return float(np.hypot(*np.diff(p, axis=0).T).sum())

    @property
    def initial_heading_deg(self) -> float:
        """The robot's heading at the start, deg (the settings')."""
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
        """The number of commands."""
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
            "planned_path_length_m": self.path_length_m,
            "vertices_m": self.vertices_m.tolist(),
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


def path_to_commands(
    path_m: ArrayLike,
    settings: CommandSettings = CommandSettings(),
    workspace=None,
    robot_radius_m: float = 0.03,
) -> Commands:
    """Turn a path into rotate-then-advance commands (docs/method.md §8).

    Parameters
    ----------
    path_m : array_like, shape (n, 2)
        Ordered points from start to goal, metres, image frame.
    settings : CommandSettings
        Initial heading, merge tolerance, smallest rotation issued, margin of the shortcuts.
    workspace : Workspace, optional
        The obstacles. Given (and ``settings.shortcut``), the commands follow
        :func:`shortcut_path`; without it the path's vertices are only merged, since no
        shortcut can be checked.
    robot_radius_m : float
        The robot's radius, by which the obstacles are inflated, m. Default 0.03.

    Returns
    -------
    Commands
        Alternating rotations (the shorter way, only where the heading changes) and advances
        (never of zero length).

    References
    ----------
    .. [1] The paper, §3.3 (rotate and advance from each point of ``Q_G`` to the next);
       docs/method.md §8.

    Examples
    --------
    >>> cmds = path_to_commands([(0, 0), (1, 0), (1, 1)])
    >>> [(c.op, round(c.value, 3)) for c in cmds.commands]
    [('advance', 1.0), ('rotate', -90.0), ('advance', 1.0)]
    """
    if not isinstance(settings, CommandSettings):
        raise SettingsError("settings must be a CommandSettings")
    path = checks.path_points(path_m)
    if workspace is not None and settings.shortcut:
        vertices = shortcut_path(
            path, workspace, robot_radius_m, settings.margin_m, settings.max_turn_deg
        )
    else:
        vertices = simplify_path(path, settings.merge_tol_m)
    out: list[Command] = []
    heading = settings.initial_heading_deg
    for p, q in zip(vertices[:-1], vertices[1:], strict=True):
        h = heading_deg(p, q)
        turn = wrap_deg(h - heading)
        if abs(turn) >= settings.min_rotation_deg and abs(turn) > 0.0:
            out.append(Command("rotate", turn))
        heading = heading + turn
        out.append(Command("advance", float(math.hypot(*(q - p)))))
    start = (float(vertices[0, 0]), float(vertices[0, 1]))
    return Commands(tuple(out), start, settings, vertices, path)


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
