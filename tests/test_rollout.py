import math

import numpy as np
import pytest
from _planning_helpers import random_mission, ring, segment_clearance
from hypothesis import given, settings
from hypothesis import strategies as st

from pbpf_lab.errors import MissionError, SettingsError
from pbpf_lab.field import FieldParams, force
from pbpf_lab.maps import MAP_NAMES, paper_map
from pbpf_lab.rollout import (
    CODE_ABOVE_BOUND,
    CODE_REACHED,
    Outcome,
    RolloutSettings,
    _rollout_core,
    outcome_of,
    rollout,
    rollout_batch,
)
from pbpf_lab.workspace import Workspace


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_obs=st.integers(0, 14),
    log_ratio=st.floats(-9, 0),
    rho0=st.floats(0.01, 0.4),
    virtual=st.integers(0, 5),
)
def test_paths_never_enter_an_inflated_obstacle(seed, n_obs, log_ratio, rho0, virtual):
    rng = np.random.default_rng(seed)
    ws, start, goal = random_mission(rng, n_obs)
    s = RolloutSettings(max_virtual=virtual, max_steps=1500)
    r = rollout(ws, start, goal, FieldParams(1.0, 10**log_ratio, rho0), s)
    assert segment_clearance(r.path_m, ws.obstacles_m, 0.03) >= -1e-12
    assert isinstance(r.outcome, Outcome) and r.reason
    assert r.n_steps == len(r.path_m) - 1 <= s.max_steps
    # Eq. 11 on the returned points, and every step is one step long except the last.
    seg = np.hypot(*np.diff(r.path_m, axis=0).T)
    assert r.length_m == pytest.approx(seg.sum(), abs=1e-9)
    if len(seg) > 1:
        np.testing.assert_allclose(seg[:-1], s.step_m, rtol=1e-9)
    assert np.all(r.path_m >= 0) and np.all(r.path_m <= [ws.width_m, ws.height_m])
    if r.reached:
        np.testing.assert_array_equal(r.path_m[-1], goal)
    else:
        assert r.remaining_m > 0


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    log_ratio=st.floats(-7, -2),
    rho0=st.floats(0.02, 0.4),
    k=st.integers(-6, 6),
)
def test_scaling_both_gains_by_a_power_of_two_leaves_the_path_identical(seed, log_ratio, rho0, k):
    rng = np.random.default_rng(seed)
    ws, start, goal = random_mission(rng, 10)
    a = rollout(ws, start, goal, FieldParams(1.0, 10**log_ratio, rho0))
    b = rollout(ws, start, goal, FieldParams(2.0**k, 2.0**k * 10**log_ratio, rho0))
    np.testing.assert_array_equal(a.path_m, b.path_m)
    assert a.outcome is b.outcome


@pytest.mark.parametrize("name", MAP_NAMES)
def test_scaling_both_gains_by_any_factor_leaves_the_path_unchanged(name):
    m = paper_map(name)
    ws = m.workspace()
    a = rollout(ws, m.start_m, m.goal_m, FieldParams(1.0, 3e-5, 0.2))
    b = rollout(ws, m.start_m, m.goal_m, FieldParams(3.7, 3.7 * 3e-5, 0.2))
    assert a.outcome is b.outcome and a.n_steps == b.n_steps
    np.testing.assert_allclose(a.path_m, b.path_m, atol=1e-9)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), virtual=st.integers(0, 3))
def test_interpreted_loop_is_the_same_algorithm(seed, virtual):
    rng = np.random.default_rng(seed)
    ws, start, goal = random_mission(rng, 8)
    p, s = FieldParams(1.0, 1e-4, 0.15), RolloutSettings(max_virtual=virtual, max_steps=600)
    a = rollout(ws, start, goal, p, s, via_points_m=[(0.9, 0.6)])
    b = rollout(ws, start, goal, p, s, via_points_m=[(0.9, 0.6)], compiled=False)
    assert a.outcome is b.outcome
    np.testing.assert_allclose(a.path_m, b.path_m, atol=1e-12)
    # It needs nothing but indexing: the same kernel runs on plain Python lists.
    obs = ws.obstacles_m
    n = s.max_steps + 4
    out = _rollout_core(
        list(obs[:, 0]),
        list(obs[:, 1]),
        list(obs[:, 2] + 0.03),
        len(obs),
        [0.9, goal[0]],
        [0.6, goal[1]],
        2,
        start[0],
        start[1],
        1.0,
        1e-4,
        0.15,
        0.005,
        s.max_steps,
        ws.width_m,
        ws.height_m,
        20,
        0.25,
        0.05,
        virtual,
        0.3,
        math.inf,
        [0.0] * n,
        [0.0] * n,
        [0.0] * 4,
        [0.0] * 4,
        [0] * len(obs),
        [0.0] * len(obs),
        [0.0] * len(obs),
    )
    assert out[0] == len(a.path_m) and out[4] == pytest.approx(a.length_m)


def test_first_step_follows_the_analytic_force():
    m = paper_map("map3")
    ws = m.workspace()
    p = FieldParams(2.0, 5e-4, 0.3)
    r = rollout(ws, m.start_m, m.goal_m, p)
    for i in (0, 10, 50):
        f = force(r.path_m[i], ws, m.goal_m, p, 0.03)
        np.testing.assert_allclose(
            r.path_m[i + 1] - r.path_m[i], 0.005 * f / np.hypot(*f), atol=1e-12
        )


def test_no_obstacles_gives_the_straight_line():
    r = rollout(Workspace([]), (0.1, 0.2), (1.3, 1.1), FieldParams(0.5, 1.0, 0.1))
    assert r.outcome is Outcome.REACHED
    assert r.length_m == pytest.approx(math.hypot(1.2, 0.9))
    assert r.n_steps == math.ceil(math.hypot(1.2, 0.9) / 0.005)
    d = r.path_m - [0.1, 0.2]
    np.testing.assert_allclose(d[:, 0] * 0.9 - d[:, 1] * 1.2, 0, atol=1e-12)  # on the line


def u_trap():
    # Touching disks forming a U open toward the start (like map0), goal behind its base.
    wall = [(0.80, y, 0.05) for y in np.arange(0.40, 0.81, 0.08)]
    arms = [(x, y, 0.05) for x in (0.88, 0.96) for y in (0.40, 0.80)]
    return Workspace(wall + arms)


def test_a_u_shaped_trap_ends_stuck_not_reached():
    ws = u_trap()
    for kr in (1e-6, 1e-5, 1e-4, 1e-3):
        r = rollout(ws, (1.4, 0.6), (0.3, 0.6), FieldParams(1.0, kr, 0.1))
        assert r.outcome is Outcome.STUCK, r.reason
        assert "local minimum" in r.reason
        assert 0.8 < r.path_m[-1, 0] < 1.0  # inside the U, nowhere near the goal
        assert r.remaining_m > 0.4


def test_virtual_obstacles_let_the_robot_out_of_the_u():
    ws = u_trap()
    p = FieldParams(1.0, 1e-4, 0.1)
    r = rollout(ws, (1.4, 0.6), (0.3, 0.6), p, RolloutSettings(max_virtual=40))
    assert r.outcome is Outcome.REACHED, r.reason
    assert len(r.virtual_obstacles_m) >= 1 and "virtual" in r.reason
    # Each virtual obstacle sits where the robot was trapped: inside or at the U.
    assert np.all(r.virtual_obstacles_m[:, 0] > 0.8)
    # Too few virtual obstacles: still a trap, and said so.
    short = rollout(ws, (1.4, 0.6), (0.3, 0.6), p, RolloutSettings(max_virtual=1))
    assert short.outcome is Outcome.STUCK and len(short.virtual_obstacles_m) == 1


@pytest.mark.parametrize("virtual", [0, 30])
def test_an_enclosed_goal_fails_within_the_budget(virtual):
    ws = Workspace(ring((1.0, 0.6), 0.25))
    s = RolloutSettings(max_virtual=virtual, max_steps=3000)
    for kr in (1e-6, 1e-4, 1e-2):
        r = rollout(ws, (0.3, 0.3), (1.0, 0.6), FieldParams(1.0, kr, 0.1), s)
        assert r.outcome is not Outcome.REACHED
        assert r.n_steps <= s.max_steps
        assert np.hypot(*(r.path_m - [1.0, 0.6]).T).min() > 0.25 - 0.05


def test_head_on_with_no_repulsion_is_a_collision_detected_on_the_segment():
    ws = Workspace([(0.5, 0.5, 0.05)])
    r = rollout(ws, (0.2, 0.5), (0.8, 0.5), FieldParams(1.0, 1e-12, 0.01))
    assert r.outcome is Outcome.COLLIDED and r.hit_obstacle == 0
    assert "obstacle 0" in r.reason
    assert r.path_m[-1, 0] <= 0.5 - 0.08  # stopped before the inflated boundary
    assert r.path_m[-1, 0] > 0.5 - 0.08 - 0.005


def test_pushed_out_of_the_workspace():
    ws = Workspace([(0.15, 0.5, 0.05)])
    r = rollout(ws, (0.04, 0.5), (0.6, 0.5), FieldParams(1.0, 1.0, 0.3))
    assert r.outcome is Outcome.LEFT_WORKSPACE, r.reason
    assert "leave the workspace" in r.reason


def test_out_of_steps():
    r = rollout(Workspace([]), (0.1, 0.1), (1.5, 1.1), settings=RolloutSettings(max_steps=50))
    assert r.outcome is Outcome.OUT_OF_STEPS and r.n_steps == 50
    assert r.length_m == pytest.approx(0.25)


def test_via_points_are_visited_in_order():
    m = paper_map("map0")
    ws = m.workspace()
    via = [(0.9, 0.3), (0.5, 0.35)]
    r = rollout(ws, m.start_m, m.goal_m, FieldParams(1.0, 1e-5, 0.05), via_points_m=via)
    assert r.outcome is Outcome.REACHED, r.reason
    d0 = np.hypot(*(r.path_m - via[0]).T)
    d1 = np.hypot(*(r.path_m - via[1]).T)
    i0 = np.flatnonzero(d0 <= 0.05 + 0.005)[0]
    i1 = np.flatnonzero(d1 <= 0.05 + 0.005)[0]
    assert i0 < i1
    # Without the via-points the same field is trapped in the U.
    assert rollout(ws, m.start_m, m.goal_m, FieldParams(1.0, 1e-5, 0.05)).outcome is Outcome.STUCK


def test_batch_matches_single_rollouts():
    m = paper_map("map1")
    ws = m.workspace()
    ka = np.array([1.0, 2.0, 0.5, 1.0])
    kr = np.array([1e-5, 1e-3, 1e-7, 1e-2])
    rho0 = np.array([0.2, 0.1, 0.05, 0.3])
    via = np.array([[[0.6, 1.0]], [[0.9, 0.3]], [[1.5, 0.5]], [[0.1, 0.1]]])
    length, code, remaining = rollout_batch(ws, m.start_m, m.goal_m, ka, kr, rho0, via)
    for i in range(4):
        r = rollout(
            ws, m.start_m, m.goal_m, FieldParams(ka[i], kr[i], rho0[i]), via_points_m=via[i]
        )
        assert outcome_of(code[i]) is r.outcome
        assert length[i] == pytest.approx(r.length_m)
        assert remaining[i] == pytest.approx(r.remaining_m)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_via=st.integers(0, 2),
    factor=st.sampled_from([0.2, 0.9, 0.999, 0.99999999, 1.0, 1.0001, 2.0]),
)
def test_a_bound_cuts_off_only_the_paths_sure_to_end_longer(seed, n_via, factor):
    # A path is cut off (CODE_ABOVE_BOUND) only when its length would exceed its bound; any
    # other path ends exactly as it does without a bound. The bound is a fraction of the
    # path's own length (a reached one) or of the straight line (a failed one).
    rng = np.random.default_rng(seed)
    ws, start, goal = random_mission(rng, 8)
    m = 12
    ka = 10 ** rng.uniform(-1, 1, m)
    kr = ka * 10 ** rng.uniform(-7, -2, m)
    rho0 = rng.uniform(0.02, 0.4, m)
    via = rng.uniform(0, 1, (m, n_via, 2)) * [ws.width_m, ws.height_m]
    s = RolloutSettings(max_steps=800)
    free = rollout_batch(ws, start, goal, ka, kr, rho0, via, s)
    scale = np.where(free[1] == CODE_REACHED, free[0], math.dist(start, goal))
    bounded = rollout_batch(ws, start, goal, ka, kr, rho0, via, s, bound_m=factor * scale)
    cut = bounded[1] == CODE_ABOVE_BOUND
    # Cut off: the path would have ended longer (or failed); kept: exactly the same path.
    assert np.all(~cut | (free[1] != CODE_REACHED) | (free[0] > factor * scale))
    for a, b in zip(free, bounded, strict=True):
        np.testing.assert_array_equal(a[~cut], b[~cut])
    # A reached path is never cut off at its own length or above it; far below, always.
    reached = free[1] == CODE_REACHED
    if factor >= 1.0:
        assert not np.any(cut & reached)
    if factor <= 0.9:
        assert np.all(cut[reached])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), per=st.integers(2, 4))
def test_a_group_cuts_off_only_rows_no_shorter_than_an_earlier_row(seed, per):
    # Rows in groups (a bacterium's clones, bound_m of shape (groups, per)): a row is also
    # bounded by the shortest reached length before it in its group. The first shortest of
    # each group comes out the same, and every row not cut off is the same path.
    rng = np.random.default_rng(seed)
    ws, start, goal = random_mission(rng, 6)
    g = 4
    m = g * per
    ka = 10 ** rng.uniform(-1, 1, m)
    kr = ka * 10 ** rng.uniform(-6, -3, m)
    rho0 = rng.uniform(0.05, 0.3, m)
    s = RolloutSettings(max_steps=800)
    free = rollout_batch(ws, start, goal, ka, kr, rho0, None, s)
    bound = np.where(rng.random((g, per)) < 0.5, np.inf, 3.0)
    grouped = rollout_batch(ws, start, goal, ka, kr, rho0, None, s, bound_m=bound)
    cut = grouped[1] == CODE_ABOVE_BOUND
    for a, b in zip(free, grouped, strict=True):
        np.testing.assert_array_equal(a[~cut], b[~cut])
    value = lambda out: np.where(out[1] == CODE_REACHED, out[0], np.inf)  # noqa: E731
    for i in range(g):
        rows = slice(i * per, (i + 1) * per)
        before = np.minimum.accumulate(np.r_[np.inf, value(free)[rows][:-1]])
        # Cut off: would have ended no shorter than its bound or an earlier row of its group.
        lim = np.minimum(bound[i], before)
        assert np.all(~cut[rows] | (free[1][rows] != CODE_REACHED) | (free[0][rows] >= lim))
        # The group's first shortest path, when under its bound, is kept and still first.
        best = int(np.argmin(value(free)[rows]))
        if value(free)[rows][best] < bound[i, best]:
            assert int(np.argmin(value(grouped)[rows])) == best


def test_a_cut_off_path_names_no_outcome():
    with pytest.raises(ValueError, match="cut off at its bound"):
        outcome_of(CODE_ABOVE_BOUND)


@pytest.mark.parametrize(
    "bad",
    [
        dict(step_m=0),
        dict(step_m=math.nan),
        dict(robot_radius_m=-0.01),
        dict(max_steps=0),
        dict(trap_window=1),
        dict(trap_progress=1.5),
        dict(max_virtual=-1),
        dict(capture_m=math.inf),
        dict(max_steps=2.5),
    ],
)
def test_bad_rollout_settings(bad):
    with pytest.raises(SettingsError):
        RolloutSettings(**bad)


def test_bad_missions():
    ws = Workspace([(0.5, 0.5, 0.05)])
    with pytest.raises(MissionError, match="inside"):
        rollout(ws, (0.5, 0.57), (1.0, 1.0))
    with pytest.raises(MissionError, match="outside"):
        rollout(ws, (0.1, 0.1), (2.0, 1.0))
    with pytest.raises(MissionError):
        rollout(ws, (0.1, 0.1), (1.0, 1.0), via_points_m=[(np.nan, 0.2)])
