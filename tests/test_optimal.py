import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from pbpf_lab.errors import MissionError
from pbpf_lab.field import FieldParams
from pbpf_lab.maps import MAP_NAMES, paper_map
from pbpf_lab.optimal import OptimalOutcome, optimal_path
from pbpf_lab.rollout import rollout
from pbpf_lab.workspace import Workspace


def test_nothing_in_the_way_is_the_straight_line():
    ws = Workspace([(0.5, 1.0, 0.05)])
    opt = optimal_path(ws, (0.1, 0.2), (1.5, 0.4), 0.03)
    assert opt.outcome is OptimalOutcome.REACHED
    assert opt.length_m == pytest.approx(math.hypot(1.4, 0.2), rel=1e-12)
    assert "straight line" in opt.reason
    empty = optimal_path(Workspace([]), (0.1, 0.2), (1.5, 0.4))
    assert empty.length_m == pytest.approx(math.hypot(1.4, 0.2), rel=1e-12)


def test_one_disk_in_the_way_by_hand():
    # Start and goal at distance a from the centre of one inflated disk of radius R.
    a, r_obs, r_robot = 0.3, 0.07, 0.03
    R = r_obs + r_robot
    ws = Workspace([(0.5, 0.5, r_obs)])
    opt = optimal_path(ws, (0.5 - a, 0.5), (0.5 + a, 0.5), r_robot)
    expected = 2 * math.sqrt(a * a - R * R) + R * (math.pi - 2 * math.acos(R / a))
    assert opt.length_m == pytest.approx(expected, rel=1e-12)
    sampled = np.hypot(*np.diff(opt.path_m, axis=0).T).sum()
    assert sampled == pytest.approx(expected, rel=1e-4)  # chords of the arc: slightly shorter
    assert sampled <= expected


def test_a_wall_of_touching_disks_is_gone_round_not_through():
    # Three overlapping inflated disks across the way; the hairline gaps must not be used.
    ws = Workspace([(0.8, y, 0.054) for y in (0.5, 0.614, 0.728)])
    opt = optimal_path(ws, (0.5, 0.614), (1.1, 0.614), 0.03)
    assert opt.reached
    d = (
        np.hypot(
            opt.path_m[:, None, 0] - ws.obstacles_m[:, 0],
            opt.path_m[:, None, 1] - ws.obstacles_m[:, 1],
        )
        - ws.obstacles_m[:, 2]
        - 0.03
    )
    assert d.min() >= -1e-9
    # Round either end: at least the distance to the end disk's far tangent.
    assert opt.length_m > 2 * math.hypot(0.3, 0.114 + 0.084) - 1e-9


def polygon_graph_length(ws, start, goal, robot_radius, n=48):
    """An independent upper bound: Dijkstra over points on polygons circumscribing the
    inflated disks (so their edges stay outside), visible pairs joined by segments."""
    obs = ws.obstacles_m
    R = obs[:, 2] + robot_radius
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rr = R / np.cos(np.pi / n) * (1 + 1e-9)
    pts = [np.array(start), np.array(goal)]
    for (x, y, _), r in zip(obs, rr, strict=True):
        ring = np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])
        d = np.hypot(ring[:, None, 0] - obs[:, 0], ring[:, None, 1] - obs[:, 1]) - R
        pts.extend(ring[d.min(axis=1) > 0])
    P = np.array(pts)
    i, j = np.triu_indices(len(P), 1)
    p, q = P[i], P[j]
    d = q - p
    dd = np.maximum((d * d).sum(1), 1e-300)
    c = obs[None, :, :2] - p[:, None, :]
    t = np.clip((c * d[:, None, :]).sum(-1) / dd[:, None], 0, 1)
    cl = c - t[..., None] * d[:, None, :]
    free = (np.hypot(cl[..., 0], cl[..., 1]) >= R).all(axis=1)
    w = np.sqrt(dd[free])
    g = csr_matrix((w, (i[free], j[free])), shape=(len(P), len(P)))
    return dijkstra(g, directed=False, indices=0)[1]


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_obs=st.integers(1, 10))
def test_matches_an_independent_polygon_visibility_graph(seed, n_obs):
    rng = np.random.default_rng(seed)
    obs = np.column_stack(
        [rng.uniform(0.3, 1.4, n_obs), rng.uniform(0.2, 1.1, n_obs), rng.uniform(0.03, 0.1, n_obs)]
    )
    ws = Workspace(obs)
    start, goal = (0.1, rng.uniform(0.1, 1.2)), (1.64, rng.uniform(0.1, 1.2))
    if ws.clearance_m(start, 0.03) <= 0 or ws.clearance_m(goal, 0.03) <= 0:
        return
    opt = optimal_path(ws, start, goal, 0.03)
    bound = polygon_graph_length(ws, start, goal, 0.03)
    if not np.isfinite(bound):
        return  # the polygons can close gaps the disks leave open
    assert opt.reached
    # Never longer than a feasible polygonal path; no more than the polygons' excess shorter.
    assert opt.length_m <= bound + 1e-9
    assert opt.length_m >= bound * (1 - 0.01)
    # The samples never enter an inflated disk.
    d = np.hypot(opt.path_m[:, None, 0] - obs[:, 0], opt.path_m[:, None, 1] - obs[:, 1])
    assert (d - obs[:, 2] - 0.03).min() >= -1e-9


@pytest.mark.parametrize("name", MAP_NAMES)
def test_never_longer_than_a_collision_free_pbpf_path(name):
    m = paper_map(name)
    ws = m.workspace()
    opt = optimal_path(ws, m.start_m, m.goal_m, 0.03)
    assert opt.reached and opt.in_bounds
    np.testing.assert_allclose(opt.path_m[0], m.start_m)
    np.testing.assert_allclose(opt.path_m[-1], m.goal_m)
    reached = 0
    for kr in np.logspace(-8, -2, 13):
        for rho0 in (0.05, 0.2, 0.4):
            r = rollout(
                ws,
                m.start_m,
                m.goal_m,
                FieldParams(1.0, kr, rho0),
                via_points_m=[(0.9, 0.3)] if name in ("map0", "map5") else None,
            )
            if r.reached:
                reached += 1
                assert opt.length_m <= r.length_m
    assert reached > 0


def test_an_enclosed_goal_is_unreachable():
    # 12 disks of 5 cm on a ring of 25 cm: centres 13.1 cm apart, gaps of 3.1 cm.
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ws = Workspace([(1.0 + 0.25 * np.cos(t), 0.6 + 0.25 * np.sin(t), 0.05) for t in a])
    opt = optimal_path(ws, (0.3, 0.3), (1.0, 0.6), 0.03)
    assert opt.outcome is OptimalOutcome.UNREACHABLE and opt.length_m == math.inf
    assert "enclosed" in opt.reason and len(opt.path_m) == 0
    # A 1 cm robot fits through the gaps of the same ring (inflated disks 12 cm across).
    small = optimal_path(ws, (0.3, 0.3), (1.0, 0.6), 0.01)
    assert small.reached
    assert small.length_m == pytest.approx(math.hypot(0.7, 0.3), rel=0.05)


def test_reports_leaving_the_bounds():
    # A wall across the whole height but for a gap above the top edge.
    ws = Workspace([(0.8, y, 0.06) for y in np.arange(0.05, 1.31, 0.1)], 1.74, 1.305)
    opt = optimal_path(ws, (0.3, 0.6), (1.3, 0.6), 0.03)
    assert opt.reached and not opt.in_bounds and "outside" in opt.reason


def test_bad_mission():
    with pytest.raises(MissionError):
        optimal_path(Workspace([(0.5, 0.5, 0.05)]), (0.5, 0.5), (1.0, 1.0))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_compiled_segment_test_matches_the_whole_array_formula(seed):
    from pbpf_lab.optimal import _EPS, _segments_free

    rng = np.random.default_rng(seed)
    circles = np.column_stack([rng.uniform(0, 1, (40, 2)), rng.uniform(0.001, 0.1, 40)])
    p, q = rng.uniform(-0.1, 1.1, (500, 2)), rng.uniform(-0.1, 1.1, (500, 2))
    q[:20] = p[:20]  # some segments of zero length
    # The formula the compiled loop replaced: every segment against every disk at once.
    d = q - p
    dd = np.maximum((d * d).sum(1), 1e-300)
    c = circles[None, :, :2] - p[:, None, :]
    t = np.clip((c * d[:, None, :]).sum(-1) / dd[:, None], 0.0, 1.0)
    dist = np.hypot(*(c - t[..., None] * d[:, None, :]).transpose(2, 0, 1))
    expected = np.all(dist >= circles[None, :, 2] - _EPS, axis=1)
    np.testing.assert_array_equal(_segments_free(p, q, circles), expected)


def test_a_cluttered_floor_of_the_most_obstacles_accepted():
    # MAX_OBSTACLES disks: the whole-array test asked for 30 GB here.
    from pbpf_lab.workspace import MAX_OBSTACLES

    rng = np.random.default_rng(5)
    xy = rng.uniform([0.1, 0.1], [1.64, 1.2], (MAX_OBSTACLES, 2))
    xy = xy[np.hypot(*(xy - [0.03, 0.03]).T) > 0.05]
    ws = Workspace(np.column_stack([xy, np.full(len(xy), 0.004)]))
    opt = optimal_path(ws, (0.03, 0.03), (1.71, 1.27), robot_radius_m=0.003)
    sagitta = 0.005**2 / (8 * 0.007)  # an arc sampled every 5 mm, as chords
    assert opt.reached and ws.path_clearance_m(opt.path_m, 0.003) >= -sagitta
    straight = np.hypot(1.68, 1.24)
    assert straight <= opt.length_m < 1.5 * straight
