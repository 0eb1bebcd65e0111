"""The optimal reference: the shortest collision-free path of a disk robot among disks.

Not in the paper: it is the yardstick every PBPF path is compared with (its length against
eq. 11's ``S``). The robot becomes a point by inflating each obstacle by its radius. The
shortest path among disks is made of straight segments tangent to the disks and arcs along
their boundaries (the tangent or visibility graph, Latombe 1991, ch. 4; de Berg et al.,
*Computational Geometry*, ch. 15 for polygons):

- nodes: the start, the goal, and tangent points on the inflated circles;
- segments: from the start and the goal to each circle (two tangents), between each pair
  of circles (two outer and, if they are apart, two inner bitangents), and start-goal; a
  segment is kept if it crosses no inflated disk;
- arcs: between angularly consecutive tangent points on a circle, kept if no other disk
  covers any part of them. With overlapping disks (touching obstacles), the interval of
  circle ``i`` covered by circle ``j`` is centred on the direction to ``j`` with half-width
  ``acos((d^2 + ri^2 - rj^2) / (2 d ri))``; tangent points inside another disk are dropped;
- Dijkstra's algorithm on this graph gives the shortest path.

The plane is unbounded here: :attr:`OptimalPath.in_bounds` says whether the optimum stays
inside the workspace rectangle (it does on the paper's six maps).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from . import checks
from .workspace import Workspace, check_mission

_EPS = 1e-9  # metres: tolerance of "touches" versus "crosses" (tangent segments touch)


class OptimalOutcome(str, Enum):
    """Whether a collision-free path exists."""

    REACHED = "reached"
    UNREACHABLE = "unreachable"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True, eq=False)
class OptimalPath:
    """The shortest collision-free path, or the statement that none exists.

    Attributes
    ----------
    outcome : OptimalOutcome
    reason : str
    length_m : float
        Exact length (segments plus arcs), m; ``inf`` when unreachable.
    path_m : ndarray, shape (k, 2)
        The path sampled every ``sample_m`` or finer (arcs included); empty when unreachable.
    in_bounds : bool
        Whether every sampled point lies inside the workspace rectangle.
    robot_radius_m : float
    """

    outcome: OptimalOutcome
    reason: str
    length_m: float
    path_m: np.ndarray
    in_bounds: bool
    robot_radius_m: float

    @property
    def reached(self) -> bool:
        return self.outcome is OptimalOutcome.REACHED

    def plot(self, workspace: Workspace | None = None, ax=None, **kwargs):
        """Draw the optimum; see :func:`pbpf_lab.figures.planning.plot_optimal`."""
        from .figures import planning
        return planning.plot_optimal(self, workspace=workspace, ax=ax, **kwargs)


def _segments_free(p: np.ndarray, q: np.ndarray, circles: np.ndarray) -> np.ndarray:
    # p, q (m, 2) segment ends; True where no circle's interior is crossed.
    if len(circles) == 0 or len(p) == 0:
        return np.ones(len(p), dtype=bool)
    d = q - p
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    c = circles[None, :, :2] - p[:, None, :]
    t = np.clip(np.einsum("mnk,mk->mn", c, d) / dd[:, None], 0.0, 1.0)
    closest = c - t[..., None] * d[:, None, :]
    dist = np.sqrt(np.einsum("mnk,mnk->mn", closest, closest))
    return np.all(dist >= circles[None, :, 2] - _EPS, axis=1)


def _covered_intervals(circles: np.ndarray) -> list[list[tuple[float, float]]]:
    # For each circle i: (centre angle, half-width) of the arcs covered by another disk j.
    out: list[list[tuple[float, float]]] = [[] for _ in circles]
    for i, (xi, yi, ri) in enumerate(circles):
        for j, (xj, yj, rj) in enumerate(circles):
            if i == j:
                continue
            d = math.hypot(xj - xi, yj - yi)
            if d >= ri + rj:        # apart, or touching at one point: nothing covered
                continue
            if d + ri <= rj:        # circle i lies inside disk j: all of it is covered
                out[i].append((0.0, 2 * math.pi))
                continue
            if d + rj <= ri:        # disk j lies inside circle i: its boundary is untouched
                continue
            c = (d * d + ri * ri - rj * rj) / (2.0 * d * ri)
            out[i].append((math.atan2(yj - yi, xj - xi), math.acos(min(1.0, max(-1.0, c)))))
    return out


def _angle_in(theta: float, centre: float, half: float) -> bool:
    # Strictly inside the interval (a point on its end is on the free boundary).
    return abs((theta - centre + math.pi) % (2 * math.pi) - math.pi) < half - 1e-12


def _arc_free(a0: float, span: float, covered: list[tuple[float, float]]) -> bool:
    # The arc from angle a0 counter-clockwise by span overlaps no covered interval by more
    # than a hair (its ends may touch one: tangent points can sit where two circles cross).
    for centre, half in covered:
        if half >= math.pi:
            return False
        lo = (centre - half - a0) % (2 * math.pi)  # interval is [lo, lo + 2 half] after a0
        for shift in (0.0, -2 * math.pi):
            overlap = min(span, lo + shift + 2 * half) - max(0.0, lo + shift)
            if overlap > 1e-9:
                return False
    return True


def _tangent_pairs(circles: np.ndarray, start: np.ndarray, goal: np.ndarray):
    # Candidate segments as (node a, node b) with node = (circle or -1/-2, point).
    segs = []  # (circle_a, xa, ya, circle_b, xb, yb); circle -1 = start, -2 = goal
    for tag, p in ((-1, start), (-2, goal)):
        for i, (cx, cy, r) in enumerate(circles):
            d = math.hypot(p[0] - cx, p[1] - cy)
            if d <= r:
                continue
            base = math.atan2(p[1] - cy, p[0] - cx)
            alpha = math.acos(r / d)
            for s in (1.0, -1.0):
                a = base + s * alpha
                segs.append((tag, p[0], p[1], i, cx + r * math.cos(a), cy + r * math.sin(a)))
    n = len(circles)
    for i in range(n):
        xi, yi, ri = circles[i]
        for j in range(i + 1, n):
            xj, yj, rj = circles[j]
            d = math.hypot(xj - xi, yj - yi)
            base = math.atan2(yj - yi, xj - xi)
            if d > abs(ri - rj):    # outer bitangents: same normal on both circles
                beta = math.acos((ri - rj) / d)
                for s in (1.0, -1.0):
                    a = base + s * beta
                    ca, sa = math.cos(a), math.sin(a)
                    segs.append((i, xi + ri * ca, yi + ri * sa, j, xj + rj * ca, yj + rj * sa))
            if d > ri + rj:         # inner bitangents: opposite normals
                beta = math.acos((ri + rj) / d)
                for s in (1.0, -1.0):
                    a = base + s * beta
                    ca, sa = math.cos(a), math.sin(a)
                    segs.append((i, xi + ri * ca, yi + ri * sa, j, xj - rj * ca, yj - rj * sa))
    segs.append((-1, start[0], start[1], -2, goal[0], goal[1]))
    return segs


def optimal_path(workspace: Workspace, start_m, goal_m, robot_radius_m: float = 0.03,
                 sample_m: float = 0.005) -> OptimalPath:
    """The shortest path of a disk robot of radius ``robot_radius_m`` among the obstacles.

    Parameters
    ----------
    workspace : Workspace
        Obstacles and bounds.
    start_m, goal_m : (float, float)
        The mission, m (checked with :func:`pbpf_lab.workspace.check_mission`).
    robot_radius_m : float
        Robot radius, m; the obstacles are inflated by it. Default 0.03.
    sample_m : float
        Spacing of the returned samples, m (the length is exact regardless).

    Returns
    -------
    OptimalPath

    Examples
    --------
    >>> ws = Workspace([(0.5, 0.5, 0.07)])
    >>> opt = optimal_path(ws, (0.2, 0.5), (0.8, 0.5), robot_radius_m=0.03)
    >>> # two tangents of sqrt(0.3^2 - 0.1^2) and an arc of 0.1 (pi - 2 acos(1/3))
    >>> round(opt.length_m, 6) == round(2 * 0.08 ** 0.5 + 0.1 * (3.14159265 - 2 * 1.23095942), 6)
    True
    """
    robot_radius_m = checks.non_negative("robot_radius_m", robot_radius_m)
    sample_m = checks.positive("sample_m", sample_m)
    start, goal = check_mission(workspace, start_m, goal_m, robot_radius_m)
    s, g = np.array(start), np.array(goal)
    circles = workspace.obstacles_m.copy()
    circles[:, 2] += robot_radius_m

    segs = _tangent_pairs(circles, s, g)
    arr = np.array([(a[1], a[2], a[4], a[5]) for a in segs], dtype=float).reshape(-1, 4)
    free = _segments_free(arr[:, :2], arr[:, 2:], circles)
    covered = _covered_intervals(circles)

    # Nodes: 0 = start, 1 = goal, then tangent points (circle, angle, x, y).
    points: list[tuple[int, float, float, float]] = []
    index: dict[tuple[int, float, float], int] = {}

    def node(circle: int, x: float, y: float) -> int | None:
        if circle == -1:
            return 0
        if circle == -2:
            return 1
        # A tangent point covered by another disk is not on the free boundary.
        cx, cy, r = circles[circle]
        theta = math.atan2(y - cy, x - cx)
        if any(_angle_in(theta, c, h) for c, h in covered[circle]):
            return None
        key = (circle, round(x, 12), round(y, 12))
        if key not in index:
            index[key] = 2 + len(points)
            points.append((circle, theta, x, y))
        return index[key]

    adj: dict[int, list[tuple[float, int, tuple]]] = {}

    def edge(a: int, b: int, w: float, geom: tuple) -> None:
        adj.setdefault(a, []).append((w, b, geom))
        adj.setdefault(b, []).append((w, a, geom))

    for (ca, xa, ya, cb, xb, yb), ok in zip(segs, free):
        if not ok:
            continue
        a, b = node(ca, xa, ya), node(cb, xb, yb)
        if a is None or b is None:
            continue
        edge(a, b, math.hypot(xb - xa, yb - ya), ("line", a, (xa, ya), (xb, yb)))

    by_circle: dict[int, list[tuple[float, int]]] = {}
    for k, (c, theta, _, _) in enumerate(points):
        by_circle.setdefault(c, []).append((theta % (2 * math.pi), 2 + k))
    for c, lst in by_circle.items():
        lst.sort()
        r = circles[c, 2]
        for (t0, a), (t1, b) in zip(lst, lst[1:] + lst[:1]):
            if a == b:
                continue
            span = (t1 - t0) % (2 * math.pi)
            if _arc_free(t0, span, covered[c]):
                edge(a, b, r * span, ("arc", c, t0, span, a))

    # Dijkstra from the start (node 0) to the goal (node 1).
    dist = {0: 0.0}
    prev: dict[int, tuple[int, tuple]] = {}
    heap = [(0.0, 0)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == 1:
            break
        for w, v, geom in adj.get(u, ()):
            nd = d + w
            if nd < dist.get(v, math.inf) - 1e-15:
                dist[v] = nd
                prev[v] = (u, geom)
                heapq.heappush(heap, (nd, v))

    if 1 not in done:
        return OptimalPath(
            OptimalOutcome.UNREACHABLE,
            f"no collision-free path exists for a robot of radius {robot_radius_m:g} m: the "
            "goal (or the start) is enclosed by obstacles", math.inf, np.zeros((0, 2)),
            False, robot_radius_m)

    # Walk back and sample each piece in travel order.
    chain = []
    v = 1
    while v != 0:
        u, geom = prev[v]
        chain.append((u, v, geom))
        v = u
    chain.reverse()
    pts = [s]
    for u, v, geom in chain:
        if geom[0] == "line":
            _, a, pa, pb = geom
            p0, p1 = (np.array(pa), np.array(pb)) if a == u else (np.array(pb), np.array(pa))
            k = max(1, math.ceil(math.hypot(*(p1 - p0)) / sample_m))
            t = np.linspace(0, 1, k + 1)[1:, None]
            pts.extend(p0 + t * (p1 - p0))
        else:
            _, c, t0, span, a = geom
            cx, cy, r = circles[c]
            k = max(1, math.ceil(r * span / sample_m))
            ang = t0 + np.linspace(0, span, k + 1)
            if a != u:  # the arc was stored from its other end: walk it backwards
                ang = ang[::-1]
            pts.extend(np.column_stack([cx + r * np.cos(ang[1:]), cy + r * np.sin(ang[1:])]))
    path = np.array(pts)
    inside = bool(np.all((path >= 0) & (path <= [workspace.width_m, workspace.height_m])))
    length = dist[1]
    straight = len(chain) == 1 and chain[0][2][0] == "line"
    how = "the straight line" if straight else \
        f"{sum(g[0] == 'line' for *_, g in chain)} tangent segments and " \
        f"{sum(g[0] == 'arc' for *_, g in chain)} arcs"
    where = "inside" if inside else "partly outside"
    return OptimalPath(
        OptimalOutcome.REACHED,
        f"shortest path {length:.3f} m ({how}), {where} the workspace bounds",
        float(length), path, inside, robot_radius_m)
