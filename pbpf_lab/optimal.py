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
- Dijkstra's algorithm on this graph (:func:`scipy.sparse.csgraph.dijkstra`) gives the
  shortest path.

The plane is unbounded here: :attr:`OptimalPath.in_bounds` says whether the optimum stays
inside the workspace rectangle (it does on the paper's six maps).

Scale: ``n`` obstacles give about ``2 n²`` candidate segments, each tested against every
disk. The candidates are made with whole-array numpy (six floats each: 100 MB for 1000
obstacles), and the test is a compiled loop (:mod:`pbpf_lab._jit`): each segment walks the
cells of a uniform grid over the disks in order and tests only their disks, stopping at the
first that blocks it, without the (segments x disks) arrays a vectorised test needs. The
graph's shortest path is scipy's compiled Dijkstra. For 1000 obstacles this takes about a
second, where whole-array tests took 3.7 s for 200 and asked 30 GB for 1000
(``benchmarks/bench_limits.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from . import _jit, checks
from .workspace import Workspace, check_mission

_EPS = 1e-9  # metres: tolerance of "touches" versus "crosses" (tangent segments touch)
#: Most samples of the returned path: the spacing grows beyond ``sample_m`` on a path longer
#: than this many samples (a 50 km workspace asked 14 million samples and 2.7 GB at 5 mm).
MAX_SAMPLES = 20_000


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
    pieces : tuple
        The path exactly, in travel order: ``("line", (x0, y0), (x1, y1))`` for a tangent
        segment, ``("arc", (cx, cy), r, a0, span)`` for an arc of the inflated circle of
        radius ``r`` from angle ``a0`` (radians, image frame) by ``span`` (signed).
    """

    outcome: OptimalOutcome
    reason: str
    length_m: float
    path_m: np.ndarray
    in_bounds: bool
    robot_radius_m: float
    pieces: tuple = ()

    @property
    def reached(self) -> bool:
        """Whether a path to the goal was found."""
        return self.outcome is OptimalOutcome.REACHED

    def plot(self, workspace: Workspace | None = None, ax=None, **kwargs):
        """Draw the optimum; see :func:`pbpf_lab.figures.planning.plot_optimal`."""
        from .figures import planning

        return planning.plot_optimal(self, workspace=workspace, ax=ax, **kwargs)


@_jit.njit
def _grid(circles, x0, y0, h, nx, ny):
    # A uniform grid over the disks: cell (ix, iy) lists, in items[start[c]:start[c + 1]],
    # every disk whose bounding box (padded by a hair) meets it.
    n = circles.shape[0]
    count = np.zeros(nx * ny + 1, np.int64)
    for rep in range(2):  # count, then fill
        if rep == 1:
            for c in range(nx * ny):
                count[c + 1] += count[c]
            start = count.copy()
            fill = count.copy()
            items = np.empty(count[nx * ny], np.int64)
        for i in range(n):
            r = circles[i, 2] + 1e-9
            ix0 = max(0, int((circles[i, 0] - r - x0) / h))
            ix1 = min(nx - 1, int((circles[i, 0] + r - x0) / h))
            iy0 = max(0, int((circles[i, 1] - r - y0) / h))
            iy1 = min(ny - 1, int((circles[i, 1] + r - y0) / h))
            for iy in range(iy0, iy1 + 1):
                for ix in range(ix0, ix1 + 1):
                    c = iy * nx + ix
                    if rep == 0:
                        count[c + 1] += 1
                    else:
                        items[fill[c]] = i
                        fill[c] += 1
    return start, items


@_jit.njit
def _segments_free_kernel(seg, circles, eps, x0, y0, h, nx, ny, start, items, out):  # noqa: C901 - one grid walk; a call per cell would cost more than the test
    # seg (m, 4) rows (ax, ay, bx, by); out[k] = no disk's interior (shrunk by eps) is
    # crossed by segment k. Each segment walks the grid cells it passes through, in order
    # (Amanatides and Woo, 1987), testing only their disks, and stops at the first that
    # blocks it.
    seen = np.full(circles.shape[0], -1, np.int64)  # last segment each disk was tested on
    x1, y1 = x0 + nx * h, y0 + ny * h
    for k in range(seg.shape[0]):
        ax, ay = seg[k, 0], seg[k, 1]
        dx, dy = seg[k, 2] - ax, seg[k, 3] - ay
        dd = max(dx * dx + dy * dy, 1e-300)
        # Clip the segment's parameter range [t0, t1] to the grid's box (Liang-Barsky).
        t0, t1 = 0.0, 1.0
        for p_, q_ in ((-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)):
            if p_ == 0.0:
                if q_ < 0.0:
                    t0, t1 = 1.0, 0.0
            elif p_ < 0.0:
                t0 = max(t0, q_ / p_)
            else:
                t1 = min(t1, q_ / p_)
        out[k] = True
        if t0 > t1:
            continue  # outside every disk's cell
        px, py = ax + t0 * dx, ay + t0 * dy
        ix = min(nx - 1, max(0, int((px - x0) / h)))
        iy = min(ny - 1, max(0, int((py - y0) / h)))
        sx = 1 if dx > 0 else -1
        sy = 1 if dy > 0 else -1
        big = 1e300
        tx = ((x0 + (ix + (sx > 0)) * h) - ax) / dx if dx != 0.0 else big
        ty = ((y0 + (iy + (sy > 0)) * h) - ay) / dy if dy != 0.0 else big
        ddx = h / abs(dx) if dx != 0.0 else big
        ddy = h / abs(dy) if dy != 0.0 else big
        while True:
            c = iy * nx + ix
            for j in range(start[c], start[c + 1]):
                i = items[j]
                if seen[i] == k:
                    continue
                seen[i] = k
                r = circles[i, 2] - eps
                if r <= 0.0:
                    continue
                cx, cy = circles[i, 0] - ax, circles[i, 1] - ay
                t = min(1.0, max(0.0, (cx * dx + cy * dy) / dd))
                ex, ey = cx - t * dx, cy - t * dy
                if ex * ex + ey * ey < r * r:
                    out[k] = False
                    break
            if not out[k]:
                break
            if tx < ty:
                if tx > t1:
                    break
                ix += sx
                tx += ddx
            else:
                if ty > t1:
                    break
                iy += sy
                ty += ddy
            if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
                break


def _segments_free(p: np.ndarray, q: np.ndarray, circles: np.ndarray) -> np.ndarray:
    # p, q (m, 2) segment ends; True where no circle's interior is crossed.
    out = np.ones(len(p), dtype=bool)
    if len(circles) == 0 or len(p) == 0:
        return out
    circles = np.ascontiguousarray(circles, dtype=float)
    lo = (circles[:, :2] - circles[:, 2:3]).min(axis=0) - 1e-6
    hi = (circles[:, :2] + circles[:, 2:3]).max(axis=0) + 1e-6
    # Cells about the size of a disk, no more than about four per disk.
    side = max(
        float(np.median(circles[:, 2])) * 2,
        float(np.sqrt(np.prod(hi - lo) / (4 * len(circles)))),
        1e-9,
    )
    nx, ny = (int(v) for v in np.clip(np.ceil((hi - lo) / side), 1, 4096))
    side = float(max((hi - lo)[0] / nx, (hi - lo)[1] / ny))
    start, items = _grid(circles, lo[0], lo[1], side, nx, ny)
    seg = np.ascontiguousarray(np.column_stack([p, q]), dtype=float)
    _segments_free_kernel(seg, circles, _EPS, lo[0], lo[1], side, nx, ny, start, items, out)
    return out


def _covered_intervals(circles: np.ndarray) -> list[list[tuple[float, float]]]:
    # For each circle i: (centre angle, half-width) of the arcs covered by another disk j.
    out: list[list[tuple[float, float]]] = [[] for _ in circles]
    if len(circles) < 2:
        return out
    x, y, r = circles[:, 0], circles[:, 1], circles[:, 2]
    d = np.hypot(x[None, :] - x[:, None], y[None, :] - y[:, None])
    # Only overlapping pairs cover anything (apart, or touching at one point: nothing).
    overlap = (d < r[:, None] + r[None, :]) & ~np.eye(len(circles), dtype=bool)
    for i, j in zip(*np.nonzero(overlap), strict=True):
        dij, ri, rj = float(d[i, j]), float(r[i]), float(r[j])
        if dij + ri <= rj:  # circle i lies inside disk j: all of it is covered
            out[i].append((0.0, 2 * math.pi))
        elif dij + rj <= ri:  # disk j lies inside circle i: its boundary is untouched
            continue
        else:
            c = (dij * dij + ri * ri - rj * rj) / (2.0 * dij * ri)
            out[i].append((math.atan2(y[j] - y[i], x[j] - x[i]), math.acos(min(1.0, max(-1.0, c)))))
    return out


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


def _tangent_pairs(circles: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    # Candidate segments as rows (circle_a, xa, ya, circle_b, xb, yb); circle -1 = start,
    # -2 = goal. Whole arrays: for n circles there are about 2 n^2 of them.
    x, y, r = circles[:, 0], circles[:, 1], circles[:, 2]
    idx = np.arange(len(circles), dtype=float)
    parts = []
    for tag, p in ((-1.0, start), (-2.0, goal)):  # two tangents from a point to a circle
        d = np.hypot(p[0] - x, p[1] - y)
        ok = d > r
        base = np.arctan2(p[1] - y[ok], p[0] - x[ok])
        alpha = np.arccos(r[ok] / d[ok])
        for sgn in (1.0, -1.0):
            a = base + sgn * alpha
            parts.append(
                np.column_stack(
                    [
                        np.full(ok.sum(), tag),
                        np.full(ok.sum(), p[0]),
                        np.full(ok.sum(), p[1]),
                        idx[ok],
                        x[ok] + r[ok] * np.cos(a),
                        y[ok] + r[ok] * np.sin(a),
                    ]
                )
            )
    i, j = np.triu_indices(len(circles), 1)
    dx, dy = x[j] - x[i], y[j] - y[i]
    d = np.hypot(dx, dy)
    base = np.arctan2(dy, dx)
    for inner in (False, True):
        # Outer bitangents (same normal on both circles) exist unless one circle holds the
        # other; inner ones (opposite normals) only between circles that are apart.
        ok = d > (r[i] + r[j] if inner else np.abs(r[i] - r[j]))
        ii, jj = i[ok], j[ok]
        beta = np.arccos(((r[ii] + r[jj]) if inner else (r[ii] - r[jj])) / d[ok])
        for sgn in (1.0, -1.0):
            a = base[ok] + sgn * beta
            ca, sa = np.cos(a), np.sin(a)
            k = -1.0 if inner else 1.0
            parts.append(
                np.column_stack(
                    [
                        ii.astype(float),
                        x[ii] + r[ii] * ca,
                        y[ii] + r[ii] * sa,
                        jj.astype(float),
                        x[jj] + k * r[jj] * ca,
                        y[jj] + k * r[jj] * sa,
                    ]
                )
            )
    parts.append(np.array([[-1.0, start[0], start[1], -2.0, goal[0], goal[1]]]))
    return np.concatenate(parts)


@dataclass(frozen=True, eq=False)
class _Graph:
    """The tangent graph: node 0 the start, 1 the goal, then the free tangent points; each
    pair of nodes joined by its shortest free piece (a tangent segment or an arc).
    """

    matrix: csr_matrix
    pairs: np.ndarray  # (e,) sorted keys lo * n_nodes + hi of the kept pieces
    kind: np.ndarray  # (e,) 0 segment, 1 arc
    a: np.ndarray  # (e,) the node the piece is stored from
    geom: np.ndarray  # (e, 4): segment (xa, ya, xb, yb) or arc (circle, t0, span, 0)
    n_nodes: int

    def piece(self, u: int, v: int) -> tuple:
        lo, hi = min(u, v), max(u, v)
        e = int(np.searchsorted(self.pairs, lo * self.n_nodes + hi))
        g = self.geom[e]
        if self.kind[e] == 0:
            return ("line", int(self.a[e]), (g[0], g[1]), (g[2], g[3]))
        return ("arc", int(g[0]), float(g[1]), float(g[2]), int(self.a[e]))


def _covered_points(
    circle: np.ndarray, theta: np.ndarray, covered: list[list[tuple[float, float]]]
) -> np.ndarray:
    # Whether each point (on circle[k] at angle theta[k]; -1/-2 for start/goal) lies strictly
    # inside an arc of its circle that another disk covers.
    out = np.zeros(len(circle), dtype=bool)
    order = np.argsort(circle, kind="stable")
    cs = circle[order]
    for c, intervals in enumerate(covered):
        if not intervals:
            continue
        lo, hi = np.searchsorted(cs, [c, c + 1])
        if lo == hi:
            continue
        idx = order[lo:hi]
        t = theta[idx]
        hit = np.zeros(len(idx), dtype=bool)
        for centre, half in intervals:
            hit |= np.abs((t - centre + math.pi) % (2 * math.pi) - math.pi) < half - 1e-12
        out[idx] = hit
    return out


def _tangent_graph(
    segs: np.ndarray, circles: np.ndarray, covered: list[list[tuple[float, float]]]
) -> _Graph:
    m = len(segs)
    ends = np.concatenate([segs[:, :3], segs[:, 3:]])  # (2m, 3): circle, x, y
    circle = ends[:, 0].astype(np.int64)
    on = circle >= 0
    theta = np.zeros(2 * m)
    theta[on] = np.arctan2(
        ends[on, 2] - circles[circle[on], 1], ends[on, 1] - circles[circle[on], 0]
    )
    # A segment whose tangent point another disk covers does not touch the free boundary.
    bad = _covered_points(circle, theta, covered)
    keep = ~(bad[:m] | bad[m:])
    keep2 = np.concatenate([keep, keep])
    segs, ends, circle, on, theta = segs[keep], ends[keep2], circle[keep2], on[keep2], theta[keep2]
    m = len(segs)
    # Nodes: tangent points that coincide (to 1e-12 m) on the same circle are one.
    node = np.where(circle == -1, 0, 1)
    keys = np.column_stack([circle[on], np.round(ends[on, 1], 12), np.round(ends[on, 2], 12)])
    uniq, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    node[on] = 2 + inverse.reshape(-1)
    n_nodes = 2 + len(uniq)
    u, v = node[:m], node[m:]
    kind = [np.zeros(m, np.int8)]
    us, vs, ws, froms = [u], [v], [np.hypot(segs[:, 4] - segs[:, 1], segs[:, 5] - segs[:, 2])], [u]
    geoms = [np.column_stack([segs[:, 1], segs[:, 2], segs[:, 4], segs[:, 5]])]
    # Arcs between angularly consecutive nodes of each circle.
    nc = uniq[:, 0].astype(np.int64)
    nt = theta[on][first] % (2 * math.pi)
    order = np.lexsort((nt, nc))
    cs, ts, ids = nc[order], nt[order], 2 + order
    if len(cs):
        start = np.r_[True, cs[1:] != cs[:-1]]
        group = np.cumsum(start) - 1
        heads = np.flatnonzero(start)
        nxt = np.arange(1, len(cs) + 1)
        last = np.r_[start[1:], True]
        nxt[last] = heads[group[last]]  # the last wraps to the first
        a, b = ids, ids[nxt]
        span = (ts[nxt] - ts) % (2 * math.pi)
        ok = a != b
        for k in np.flatnonzero(ok):
            c = int(cs[k])
            if covered[c] and not _arc_free(float(ts[k]), float(span[k]), covered[c]):
                ok[k] = False
        us.append(a[ok])
        vs.append(b[ok])
        ws.append(circles[cs[ok], 2] * span[ok])
        froms.append(a[ok])
        kind.append(np.ones(ok.sum(), np.int8))
        geoms.append(np.column_stack([cs[ok], ts[ok], span[ok], np.zeros(ok.sum())]))
    u, v, w = np.concatenate(us), np.concatenate(vs), np.concatenate(ws)
    kinds, from_, geom = np.concatenate(kind), np.concatenate(froms), np.concatenate(geoms)
    # One piece per pair of nodes, the shortest (two arcs join a circle's only two nodes).
    lo, hi = np.minimum(u, v), np.maximum(u, v)
    pair = lo * n_nodes + hi
    order = np.lexsort((w, pair))
    pair, w, lo, hi = pair[order], w[order], lo[order], hi[order]
    first = np.r_[True, pair[1:] != pair[:-1]][: len(pair)]  # none when no piece is free
    sel = order[first]
    matrix = csr_matrix(
        (np.maximum(w[first], 1e-15), (lo[first], hi[first])), shape=(n_nodes, n_nodes)
    )
    return _Graph(matrix, pair[first], kinds[sel], from_[sel], geom[sel], n_nodes)


def optimal_path(
    workspace: Workspace, start_m, goal_m, robot_radius_m: float = 0.03, sample_m: float = 0.005
) -> OptimalPath:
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
        Spacing of the returned samples, m (the length is exact regardless); wider on a
        path longer than :data:`MAX_SAMPLES` of them.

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
    # One disk per distinct obstacle: two identical ones would each lie inside the other,
    # and each cover all of the other's boundary.
    circles = np.unique(workspace.obstacles_m, axis=0)
    circles[:, 2] += robot_radius_m

    segs = _tangent_pairs(circles, s, g)
    free = _segments_free(segs[:, 1:3], segs[:, 4:6], circles)
    covered = _covered_intervals(circles)

    graph = _tangent_graph(segs[free], circles, covered)
    dist, pred = dijkstra(graph.matrix, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return OptimalPath(
            OptimalOutcome.UNREACHABLE,
            f"no collision-free path exists for a robot of radius {robot_radius_m:g} m: the "
            "goal (or the start) is enclosed by obstacles",
            math.inf,
            np.zeros((0, 2)),
            False,
            robot_radius_m,
        )

    # Walk back from the goal (node 1) and sample each piece in travel order.
    sample_m = max(sample_m, float(dist[1]) / MAX_SAMPLES)
    chain = []
    v = 1
    while v != 0:
        u = int(pred[v])
        chain.append((u, v, graph.piece(u, v)))
        v = u
    chain.reverse()
    pts = [s]
    pieces: list[tuple] = []
    for u, _v, geom in chain:
        if geom[0] == "line":
            _, a, pa, pb = geom
            p0, p1 = (np.array(pa), np.array(pb)) if a == u else (np.array(pb), np.array(pa))
            k = max(1, math.ceil(math.hypot(*(p1 - p0)) / sample_m))
            t = np.linspace(0, 1, k + 1)[1:, None]
            pts.extend(p0 + t * (p1 - p0))
            pieces.append(("line", tuple(map(float, p0)), tuple(map(float, p1))))
        else:
            _, c, t0, span, a = geom
            cx, cy, r = circles[c]
            k = max(1, math.ceil(r * span / sample_m))
            ang = t0 + np.linspace(0, span, k + 1)
            if a != u:  # the arc was stored from its other end: walk it backwards
                ang = ang[::-1]
            pts.extend(np.column_stack([cx + r * np.cos(ang[1:]), cy + r * np.sin(ang[1:])]))
            pieces.append(
                ("arc", (float(cx), float(cy)), float(r), float(ang[0]), float(ang[-1] - ang[0]))
            )
    path = np.array(pts)
    inside = bool(np.all((path >= 0) & (path <= [workspace.width_m, workspace.height_m])))
    length = float(dist[1])
    straight = len(chain) == 1 and chain[0][2][0] == "line"
    how = (
        "the straight line"
        if straight
        else f"{sum(g[0] == 'line' for *_, g in chain)} tangent segments and "
        f"{sum(g[0] == 'arc' for *_, g in chain)} arcs"
    )
    where = "inside" if inside else "partly outside"
    return OptimalPath(
        OptimalOutcome.REACHED,
        f"shortest path {length:.3f} m ({how}), {where} the workspace bounds",
        float(length),
        path,
        inside,
        robot_radius_m,
        tuple(pieces),
    )
