"""A planned path made drivable: simplified, then pulled tight within its clearance
(docs/method.md §8; the paper, §3.3, issues a rotation and an advance per point of ``Q_G``).

Where a potential-field path runs along obstacles it chatters: on the demo's mission 68
commands with 784° of turning, rotations of ±40-60° between 5 mm advances. Given the
workspace, :func:`shortcut_path` simplifies the path within its clearance: pulled tight round
the obstacles it goes round, ``margin_m`` clear of them (or, where that cannot be, shortcuts
collision-checked against the inflated obstacles that keep the margin or the path's own
clearance). The demo's mission becomes 6 commands with 217° of turning, its optimum's 216°
(``benchmarks/bench_tracking.py``: 2-12 commands and 1.00-1.28 times the optimum's turning on
the six Table 2 missions). :mod:`pbpf_lab.commands` turns the result into commands.

Positions are in the image frame, metres (origin top-left, x right, y down).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from . import checks
from .errors import InputError, MissionError
from .optimal import optimal_path


def simplify_path(path_m: ArrayLike, tol_m: float) -> np.ndarray:
    """Drop vertices that lie within ``tol_m`` of the chord joining their neighbours' anchors.

    Greedy and sequential: from an anchor, the chord is extended vertex by vertex for as long as
    every vertex it skips stays within ``tol_m`` of it. Repeated points are always dropped. The
    first and last points are kept, so start and goal are exact.
    """
    p = checks.path_points(path_m)
    tol = checks.non_negative("merge_tol_m", tol_m)
    keep = [0]
    anchor = 0
    for j in range(2, len(p)):
        a, b = p[anchor], p[j]
        ab = b - a
        n = math.hypot(ab[0], ab[1])
        inner = p[anchor + 1 : j]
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


def _shortest_shortcuts(
    workspace, p: np.ndarray, robot_radius_m: float, margin_m: float
) -> np.ndarray:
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
        need = np.minimum(margin_m, np.minimum.accumulate(seg[idx[i] :])[idx[js] - idx[i] - 1])
        if idx[i + 1] - idx[i] > 1:
            need[0] = -np.inf  # neighbours in the subsample are always joined
        ok = (
            workspace.segment_clearances_m(
                np.repeat(q[i : i + 1], len(js), 0), q[js], robot_radius_m
            )
            >= need - 1e-12
        )
        cost = best[i] + np.hypot(*(q[js] - q[i]).T)
        better = ok & (cost < best[js] - 1e-15)
        best[js[better]] = cost[better]
        prev[js[better]] = i
    keep = [len(q) - 1]
    while keep[-1] != 0:
        keep.append(prev[keep[-1]])
    return q[keep[::-1]]


def _insert_tight_points(
    workspace, p: np.ndarray, robot_radius_m: float, margin_m: float
) -> np.ndarray:
    # Where a segment passes closer than the margin to an obstacle between its ends, add the
    # segment's point nearest that obstacle as a vertex, so it can be pushed out.
    o = workspace.obstacles_m
    out = [p[0]]
    for a, b in zip(p[:-1], p[1:], strict=True):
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


def _push_out(
    workspace, p: np.ndarray, robot_radius_m: float, margin_m: float, rounds: int = 4
) -> np.ndarray:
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
            away = (q[k] - o[near, :2]) / np.maximum(np.hypot(*(q[k] - o[near, :2]).T), 1e-12)[
                :, None
            ]
            lack = (target - gap[near])[:, None]
            # Away from all that crowd it, or from the nearest alone (between two obstacles
            # of a wall the sum points along the wall); the whole way or part of it.
            steps = [(away * lack).sum(0), (away * lack)[np.argmin(gap[near])]]
            cands = np.array([q[k] + f * s for s in steps for f in (1.0, 0.5, 0.25)])
            new_pt = workspace.clearances_m(cands, robot_radius_m)
            old_seg = np.minimum(
                workspace.segment_clearances_m(q[[k - 1, k]], q[[k, k + 1]], robot_radius_m),
                margin_m,
            )
            best, best_clear = None, clear[k]
            for c, pc in zip(cands, new_pt, strict=True):
                if pc <= best_clear:
                    continue
                new_seg = workspace.segment_clearances_m(
                    np.array([q[k - 1], c]), np.array([c, q[k + 1]]), robot_radius_m
                )
                if np.all(new_seg >= old_seg - 1e-12):
                    best, best_clear = c, pc
            if best is not None:
                q[k], clear[k], moved = best, best_clear, True
        if not moved:
            break
    return q


def _pull_taut(
    workspace, p: np.ndarray, robot_radius_m: float, margin_m: float, sweeps: int = 30
) -> np.ndarray:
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
            floor_seg = np.minimum(
                margin_m,
                workspace.segment_clearances_m(np.array([a, v]), np.array([v, b]), robot_radius_m),
            )
            for f in (1.0, 0.5, 0.25, 0.125):
                c = v + f * to
                segs = workspace.segment_clearances_m(
                    np.array([a, c]), np.array([c, b]), robot_radius_m
                )
                if workspace.clearance_m(c, robot_radius_m) >= floor_pt - 1e-12 and np.all(
                    segs >= floor_seg - 1e-12
                ):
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
            pts.append(
                (cx + r / math.cos(half) * math.cos(a), cy + r / math.cos(half) * math.sin(a))
            )
    return np.array(pts, dtype=float)


def _taut_in_the_paths_class(
    workspace, p: np.ndarray, robot_radius_m: float, margin_m: float, max_turn_deg: float
) -> np.ndarray | None:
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


def shortcut_path(
    path_m: ArrayLike,
    workspace,
    robot_radius_m: float = 0.03,
    margin_m: float = 0.007,
    max_turn_deg: float = 45.0,
) -> np.ndarray:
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
    m = checks.in_range("margin_m", margin_m, 0.0, 1e8, InputError)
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
