"""Path tracking (paper §3.3, docs/method.md §8): a planned path becomes rotate-and-advance
commands, and a differential-drive robot executes them.

The path ``Q_G`` is an ordered list of points from start to goal. For each segment the robot
first rotates in place by the heading change, the shorter way, then advances by the segment's
length. Consecutive steps that are collinear within ``merge_tol_m`` are merged into one advance,
so the smooth 5 mm steps of a potential-field path do not become hundreds of tiny commands.

**Commands a robot can drive.** Where a potential-field path runs along obstacles it chatters:
on the demo's mission 68 commands with 784° of turning, rotations of ±40-60° between 5 mm
advances. Given the workspace, :func:`shortcut_path` simplifies the path within its
clearance first: pulled tight round the obstacles it goes round, ``margin_m`` clear of them
(or, where that cannot be, shortcuts collision-checked against the inflated obstacles that
keep the margin or the path's own clearance). The demo's mission becomes 6 commands with
217° of turning, its optimum's 216° (``benchmarks/bench_tracking.py``: 2-12 commands and
1.00-1.28 times the optimum's turning on the six Table 2 missions). The planned path and its
length (eq. 11, as the paper measures it) are kept beside the commands (``Commands.path_m``).

**Executing them.** :func:`simulate` drives a differential-drive robot whose wheels err by a
few per cent per motion. Executed blind (open loop, as the paper issues commands), such
errors add up to decimetres over a metre: with 2 % the Table 2 missions end 15-45 cm off and
5 to 19 runs in 20 touch an obstacle, with the old many commands as with few. With camera
feedback (``RobotSettings.relocalize_every_m``) the overhead camera, which already sees the
workspace, locates the robot every few centimetres and the rest of each command is re-aimed
at its vertex: the robot strays 3.5-5 mm at most, and none of 120 runs touched anything.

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
from .errors import InputError, MissionError, SettingsError
from .optimal import optimal_path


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


#: Most path vertices the shortcut search considers (a long path is subsampled evenly).
_MAX_NODES = 300


def _shortest_shortcuts(workspace, p: np.ndarray, robot_radius_m: float,
                        margin_m: float) -> np.ndarray:
    # The shortest polyline through vertices of p (in order) whose every segment keeps the
    # margin, or no less than the part of p it replaces where p runs closer: dynamic
    # programming over the vertices, a "taut string" in the path's corridor. The next
    # vertex always qualifies, so a polyline exists.
    seg = workspace.segment_clearances_m(p[:-1], p[1:], robot_radius_m)
    idx = np.unique(np.linspace(0, len(p) - 1, min(len(p), _MAX_NODES)).round().astype(int))
    q = p[idx]
    best = np.full(len(q), np.inf)
    prev = np.zeros(len(q), dtype=int)
    best[0] = 0.0
    for i in range(len(q) - 1):
        js = np.arange(i + 1, len(q))
        need = np.minimum(margin_m, np.minimum.accumulate(seg[idx[i]:])[idx[js] - idx[i] - 1])
        if idx[i + 1] - idx[i] > 1:
            need[0] = -np.inf  # neighbours in the subsample are always joined
        ok = workspace.segment_clearances_m(np.repeat(q[i:i + 1], len(js), 0), q[js],
                                            robot_radius_m) >= need - 1e-12
        cost = best[i] + np.hypot(*(q[js] - q[i]).T)
        better = ok & (cost < best[js] - 1e-15)
        best[js[better]] = cost[better]
        prev[js[better]] = i
    keep = [len(q) - 1]
    while keep[-1] != 0:
        keep.append(prev[keep[-1]])
    return q[keep[::-1]]


def _insert_tight_points(workspace, p: np.ndarray, robot_radius_m: float,
                         margin_m: float) -> np.ndarray:
    # Where a segment passes closer than the margin to an obstacle between its ends, add the
    # segment's point nearest that obstacle as a vertex, so it can be pushed out.
    o = workspace.obstacles_m
    out = [p[0]]
    for a, b in zip(p[:-1], p[1:]):
        d = b - a
        dd = max(float(d @ d), 1e-300)
        t = np.clip(((o[:, :2] - a) @ d) / dd, 0.0, 1.0)
        gap = np.hypot(*(a + t[:, None] * d - o[:, :2]).T) - o[:, 2] - robot_radius_m
        j = int(np.argmin(gap))
        q = a + t[j] * d
        # Not beside an end: pushing that end out is enough there.
        if gap[j] < margin_m and min(np.hypot(*(q - a)), np.hypot(*(q - b))) > margin_m:
            out.append(q)
        out.append(b)
    return np.array(out)


#: A pushed vertex goes this many margins out, so that a shortcut between two pushed vertices
#: round an obstacle (a chord, which cuts in) still keeps the margin.
_PUSH = 1.5


def _push_out(workspace, p: np.ndarray, robot_radius_m: float, margin_m: float,
              rounds: int = 4) -> np.ndarray:
    # Move interior vertices closer than the margin away from the obstacles nearest them, to
    # _PUSH margins, when the move leaves the vertex and its two segments no closer to any
    # obstacle than before (capped at the margin). Start and goal stay.
    target = _PUSH * margin_m
    q = p.copy()
    o = workspace.obstacles_m
    for _ in range(rounds):
        moved = False
        clear = workspace.clearances_m(q, robot_radius_m)
        for k in range(1, len(q) - 1):
            if clear[k] >= margin_m:
                continue
            gap = np.hypot(q[k, 0] - o[:, 0], q[k, 1] - o[:, 1]) - o[:, 2] - robot_radius_m
            near = gap < target
            away = (q[k] - o[near, :2]) / np.maximum(
                np.hypot(*(q[k] - o[near, :2]).T), 1e-12)[:, None]
            lack = (target - gap[near])[:, None]
            # Away from all that crowd it, or from the nearest alone (between two obstacles
            # of a wall the sum points along the wall); the whole way or part of it.
            steps = [(away * lack).sum(0), (away * lack)[np.argmin(gap[near])]]
            cands = np.array([q[k] + f * s for s in steps for f in (1.0, 0.5, 0.25)])
            new_pt = workspace.clearances_m(cands, robot_radius_m)
            old_seg = np.minimum(workspace.segment_clearances_m(
                q[[k - 1, k]], q[[k, k + 1]], robot_radius_m), margin_m)
            best, best_clear = None, clear[k]
            for c, pc in zip(cands, new_pt):
                if pc <= best_clear:
                    continue
                new_seg = workspace.segment_clearances_m(
                    np.array([q[k - 1], c]), np.array([c, q[k + 1]]), robot_radius_m)
                if np.all(new_seg >= old_seg - 1e-12):
                    best, best_clear = c, pc
            if best is not None:
                q[k], clear[k], moved = best, best_clear, True
        if not moved:
            break
    return q


def _pull_taut(workspace, p: np.ndarray, robot_radius_m: float, margin_m: float,
               sweeps: int = 30) -> np.ndarray:
    # Straighten the polyline: move each interior vertex toward the chord of its neighbours
    # (the whole way or part of it) while neither it nor its two segments come closer to an
    # obstacle than the margin, or than they already were. Corners then rest on the margin
    # round the obstacles, as the optimum's arcs rest on the obstacles.
    q = p.copy()
    for _ in range(sweeps):
        moved = 0.0
        for k in range(1, len(q) - 1):
            a, v, b = q[k - 1], q[k], q[k + 1]
            d = b - a
            t = np.clip(((v - a) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
            to = a + t * d - v
            if np.hypot(*to) < 1e-5:
                continue
            floor_pt = min(margin_m, workspace.clearance_m(v, robot_radius_m))
            floor_seg = np.minimum(margin_m, workspace.segment_clearances_m(
                np.array([a, v]), np.array([v, b]), robot_radius_m))
            for f in (1.0, 0.5, 0.25, 0.125):
                c = v + f * to
                segs = workspace.segment_clearances_m(np.array([a, c]), np.array([c, b]),
                                                      robot_radius_m)
                if (workspace.clearance_m(c, robot_radius_m) >= floor_pt - 1e-12
                        and np.all(segs >= floor_seg - 1e-12)):
                    q[k] = c
                    moved = max(moved, f * float(np.hypot(*to)))
                    break
        if moved < 1e-4:  # nothing moved by a tenth of a millimetre
            break
    return q


def _winding_numbers(loop: np.ndarray, points: np.ndarray) -> np.ndarray:
    # How many times the closed polyline `loop` winds round each point.
    ang = np.arctan2(loop[None, :, 1] - points[:, None, 1], loop[None, :, 0] - points[:, None, 0])
    step = np.diff(np.concatenate([ang, ang[:, :1]], axis=1), axis=1)
    step = (step + np.pi) % (2 * np.pi) - np.pi
    return np.rint(step.sum(axis=1) / (2 * np.pi)).astype(int)


def _circumscribed(pieces: tuple, max_turn_rad: float) -> np.ndarray:
    # The optimum's pieces as a polyline that never enters its circles: each arc becomes
    # turns of at most max_turn_rad at vertices just outside it, whose edges touch the arc.
    pts = []
    for piece in pieces:
        if piece[0] == "line":
            pts += [piece[1], piece[2]]
            continue
        _, (cx, cy), r, a0, span = piece
        k = max(1, math.ceil(abs(span) / max_turn_rad))
        half = span / k / 2
        for i in range(k):
            a = a0 + (2 * i + 1) * half
            pts.append((cx + r / math.cos(half) * math.cos(a),
                        cy + r / math.cos(half) * math.sin(a)))
    return np.array(pts, dtype=float)


def _taut_in_the_paths_class(workspace, p: np.ndarray, robot_radius_m: float,
                             margin_m: float, max_turn_deg: float) -> np.ndarray | None:
    # The path pulled tight: the shortest path that keeps the margin from every inflated
    # obstacle and goes round each obstacle on the same side as the path (it winds round no
    # obstacle's centre together with the path). None where there is none: a gap the path
    # went through is narrower than the margins, the start or goal lies within the margin,
    # or the shortest way with the margin goes round some obstacle the other way.
    try:
        opt = optimal_path(workspace, p[0], p[-1], robot_radius_m + margin_m)
    except MissionError:
        return None
    if not opt.reached or not opt.in_bounds or workspace.n_obstacles == 0:
        return None
    loop = np.concatenate([p, opt.path_m[::-1]])
    if np.any(_winding_numbers(loop, workspace.obstacles_m[:, :2]) != 0):
        return None
    turn = math.radians(max_turn_deg)
    for _ in range(4):  # vertices outside an arc may reach a touching neighbour: finer
        q = simplify_path(_circumscribed(opt.pieces, turn), 1e-7)
        if workspace.path_clearance_m(q, robot_radius_m) >= margin_m - 1e-9:
            return q
        turn /= 2
    return None


def shortcut_path(path_m: Sequence[Sequence[float]], workspace, robot_radius_m: float = 0.03,
                  margin_m: float = 0.007, max_turn_deg: float = 45.0) -> np.ndarray:
    """The path simplified within its clearance: few straight shortcuts that a robot can drive.

    **Pulled tight.** The path is replaced by the shortest way from its start to its goal
    that keeps ``margin_m`` from every obstacle inflated by ``robot_radius_m`` and passes
    each obstacle on the same side as the path (the two together wind round no obstacle):
    the path pulled tight round the obstacles it goes round. That way is the optimum
    (:mod:`pbpf_lab.optimal`) for a robot ``margin_m`` larger; its arcs become turns of at
    most ``max_turn_deg`` at vertices just outside them, so no segment comes closer than the
    margin. It keeps the path's route; only how closely it follows it changes. Where the
    margin closes a gap the path goes through, two thirds, a half and a third of it are
    tried in turn.

    **Shortcuts**, where the path cannot be pulled tight even so (a gap narrower than two
    thirds of a margin, a start or goal within it, or the shortest way goes round some
    obstacle on the other side than the path):

    1. the shortest polyline through vertices of the path, in order, whose every segment
       keeps the margin, or no less than the part of the path it replaces where the path
       itself runs closer (dynamic programming over at most 300 of the path's vertices);
    2. where a segment still passes closer than the margin, its point nearest the obstacle
       becomes a vertex, and a vertex closer than the margin is moved away from the
       obstacles that crowd it if neither it nor its segments come closer to any (a vertex
       in a gap that is too narrow stays); then step 1 again over the result, three times;
    3. each vertex is pulled toward the chord of its neighbours as far as the same rule
       allows, and step 1 removes what became redundant.

    Either way start and goal are kept exactly, and no segment of the result comes closer to
    an inflated obstacle than ``min(margin_m, the clearance of the path)``.

    Parameters
    ----------
    path_m : array_like, shape (n, 2)
        The planned path, metres.
    workspace : Workspace
        The obstacles the shortcuts are checked against.
    robot_radius_m, margin_m : float
        The robot's radius (the obstacles' inflation) and the clearance asked for, m.
    max_turn_deg : float
        The largest turn at one vertex where the way bends round an obstacle, deg.

    Returns
    -------
    ndarray, shape (k, 2)
        The vertices of the shortcuts.

    Examples
    --------
    >>> from pbpf_lab.workspace import Workspace
    >>> ws = Workspace([(0.5, 0.45, 0.05)])
    >>> below = [(0.1, 0.5), (0.3, 0.6), (0.5, 0.6), (0.7, 0.6), (0.9, 0.5)]
    >>> shortcut_path(below, ws, robot_radius_m=0.03, margin_m=0.01).round(2).tolist()
    [[0.1, 0.5], [0.5, 0.54], [0.9, 0.5]]
    >>> above = [(0.1, 0.5), (0.3, 0.3), (0.5, 0.3), (0.7, 0.3), (0.9, 0.5)]
    >>> v = shortcut_path(above, ws, robot_radius_m=0.03, margin_m=0.01)  # still above
    >>> bool(v[1:-1, 1].max() < 0.45), bool(ws.path_clearance_m(v, 0.03) >= 0.01)
    (True, True)
    """
    p = simplify_path(path_m, 0.0)  # repeated points dropped
    r = checks.non_negative("robot_radius_m", robot_radius_m, InputError)
    m = checks.non_negative("margin_m", margin_m, InputError)
    turn = checks.in_range("max_turn_deg", max_turn_deg, 1.0, 180.0, InputError)
    if len(p) <= 2 or workspace.n_obstacles == 0:
        return p if len(p) <= 2 else p[[0, -1]]
    for f in (1.0, 2 / 3, 1 / 2, 1 / 3):  # the largest margin the path's route leaves room for
        taut = _taut_in_the_paths_class(workspace, p, r, f * m, turn)
        if taut is not None:
            return taut
    p = _shortest_shortcuts(workspace, p, r, m)
    for _ in range(3):  # a pushed vertex may open new shortcuts, which may graze again
        p = _push_out(workspace, _insert_tight_points(workspace, p, r, m), r, m)
        p = _shortest_shortcuts(workspace, p, r, m)
    p = _shortest_shortcuts(workspace, _pull_taut(workspace, p, r, m), r, m)
    return simplify_path(p, 0.0)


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


def path_to_commands(path_m: Sequence[Sequence[float]],
                     settings: CommandSettings = CommandSettings(), workspace=None,
                     robot_radius_m: float = 0.03) -> Commands:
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
    path = _as_path(path_m)
    if workspace is not None and settings.shortcut:
        vertices = shortcut_path(path, workspace, robot_radius_m, settings.margin_m,
                                 settings.max_turn_deg)
    else:
        vertices = simplify_path(path, settings.merge_tol_m)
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
        checks.setting(self, "wheel_base_m", checks.positive)
        checks.setting(self, "wheel_speed_m_s", checks.positive)
        checks.setting(self, "wheel_noise", checks.in_range, 0.0, 0.5)
        checks.setting(self, "sample_dt_s", checks.positive)
        checks.setting(self, "relocalize_every_m", checks.in_range, 0.0, 10.0)
        checks.setting(self, "camera_sigma_m", checks.in_range, 0.0, 0.1)
        checks.setting(self, "camera_heading_sigma_deg", checks.in_range, 0.0, 45.0)
        checks.setting(self, "arrive_tol_m", checks.in_range, 1e-4, 1.0)
        if self.relocalize_every_m and self.arrive_tol_m <= 3 * self.camera_sigma_m:
            raise SettingsError("arrive_tol_m must exceed three camera_sigma_m, or a vertex "
                                "may never seem reached")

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
        return float(self.t_s[-1])

    def clearance_m(self, workspace, robot_radius_m: float = 0.03) -> float:
        """Smallest distance between the robot's disk and any obstacle along the executed
        trajectory, m: negative where the robot touched one (``inf`` without obstacles).

        Examples
        --------
        >>> from pbpf_lab.workspace import Workspace
        >>> traj = simulate(path_to_commands([(0.1, 0.5), (0.9, 0.5)]))
        >>> round(traj.clearance_m(Workspace([(0.5, 0.65, 0.1)]), 0.03), 3)
        0.02
        """
        return workspace.path_clearance_m(self.poses[:, :2], robot_radius_m)

    def to_dict(self, samples: bool = True) -> dict:
        d = {"duration_s": self.duration_s, "final_error_m": self.final_error_m,
             "max_error_m": self.max_error_m, "rms_error_m": self.rms_error_m,
             "n_moves": self.n_moves, "feedback": self.settings.feedback,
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


def _move(state: list, op: str, value: float, s: RobotSettings, rng: np.random.Generator,
          ts: list, poses: list) -> None:
    # One rotation or advance with the wheels' error drawn for it: both wheels at constant
    # speeds, so the motion is an exact circular arc, sampled every sample_dt_s.
    x, y, h, t = state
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
    state[:] = [x, y, h, t + duration]


#: With feedback, the most motions spent on one vertex before moving on to the next.
_MAX_MOVES_PER_VERTEX = 1000


def _drive_with_feedback(commands: Commands, s: RobotSettings, rng: np.random.Generator,
                         state: list, ts: list, poses: list) -> int:
    # Camera in the loop: before each motion the robot is located (with the camera's error),
    # turned toward its current vertex and advanced toward it by at most relocalize_every_m.
    moves = 0
    min_turn = commands.settings.min_rotation_deg
    for target in commands.vertices_m[1:]:
        for _ in range(_MAX_MOVES_PER_VERTEX):
            mx, my = state[0] + rng.normal(0.0, s.camera_sigma_m), \
                state[1] + rng.normal(0.0, s.camera_sigma_m)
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


def simulate(commands: Commands, settings: RobotSettings = RobotSettings(),
             rng: np.random.Generator | int | None = None) -> Trajectory:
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
    state = [commands.start_m[0], commands.start_m[1],
             math.radians(commands.initial_heading_deg), 0.0]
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
        t_s=np.array(ts), poses=poses_a, path_m=path,
        final_error_m=float(math.hypot(x - path[-1, 0], y - path[-1, 1])),
        max_error_m=float(err.max()), rms_error_m=float(np.sqrt(np.mean(err ** 2))),
        settings=settings, n_moves=moves)
