import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pbpf_lab.errors import SettingsError
from pbpf_lab.field import FieldParams, field_grid, force, force_terms, potential, potential_terms
from pbpf_lab.maps import paper_map
from pbpf_lab.workspace import Workspace


def test_potential_by_hand_one_obstacle():
    # Robot radius 0.02, obstacle radius 0.05 at the origin, robot at (0.1, 0): rho = 0.03.
    p = FieldParams(ka=2.0, kr=0.5, rho0_m=0.1)
    ua, ur = potential_terms([0.1, 0.0], [(0.0, 0.0, 0.05)], (0.4, 0.4), p, 0.02)
    assert ua == pytest.approx(0.5 * 2.0 * (0.3**2 + 0.4**2))
    assert ur == pytest.approx(0.5 * 0.5 * (1 / 0.03 - 1 / 0.1) ** 2)
    # Repulsive force: kr (1/rho - 1/rho0) / rho^2 along +x, away from the centre.
    fa, fr = force_terms([0.1, 0.0], [(0.0, 0.0, 0.05)], (0.4, 0.4), p, 0.02)
    np.testing.assert_allclose(fa, [2.0 * 0.3, 2.0 * 0.4])
    np.testing.assert_allclose(fr, [0.5 * (1 / 0.03 - 1 / 0.1) / 0.03**2, 0.0])


def test_no_repulsion_beyond_range_and_infinite_inside():
    p = FieldParams(ka=1.0, kr=1.0, rho0_m=0.1)
    obs = [(0.0, 0.0, 0.05)]
    assert potential_terms([0.2, 0.0], obs, (1, 1), p, 0.03)[1] == 0.0  # rho = 0.12
    np.testing.assert_array_equal(force_terms([0.2, 0.0], obs, (1, 1), p, 0.03)[1], [0, 0])
    assert potential([0.07, 0.0], obs, (1, 1), p, 0.03) == np.inf  # rho = -0.01
    assert np.all(np.isnan(force([0.07, 0.0], obs, (1, 1), p, 0.03)))


def _free_points(draw_obs, pts, r_robot, margin):
    obs = np.asarray(draw_obs)
    d = np.hypot(pts[:, None, 0] - obs[:, 0], pts[:, None, 1] - obs[:, 1]) - obs[:, 2] - r_robot
    return d.min(axis=1) > margin


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    ka=st.floats(0.05, 10),
    kr=st.floats(1e-6, 1e-1),
    rho0=st.floats(0.02, 0.4),
)
def test_analytic_force_matches_finite_differences(seed, ka, kr, rho0):
    rng = np.random.default_rng(seed)
    obs = np.column_stack(
        [rng.uniform(0, 1.7, 8), rng.uniform(0, 1.3, 8), rng.uniform(0.02, 0.08, 8)]
    )
    pts = np.column_stack([rng.uniform(0, 1.7, 200), rng.uniform(0, 1.3, 200)])
    # Stay 1 cm clear of the inflated boundaries, where U is steep and FD unreliable.
    pts = pts[_free_points(obs, pts, 0.03, 0.01)][:20]
    p = FieldParams(ka, kr, rho0)
    goal = (0.9, 0.6)
    h = 1e-6
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    fd = -np.stack(
        [
            potential(pts + ex, obs, goal, p) - potential(pts - ex, obs, goal, p),
            potential(pts + ey, obs, goal, p) - potential(pts - ey, obs, goal, p),
        ],
        axis=-1,
    ) / (2 * h)
    f = force(pts, obs, goal, p)
    scale = np.maximum(np.abs(f).max(axis=-1, keepdims=True), 1.0)
    np.testing.assert_allclose(f / scale, fd / scale, atol=1e-5)


def test_scaling_both_gains_scales_the_force_only():
    ws = paper_map("map2").workspace()
    pts = np.array([[0.5, 0.3], [0.8, 0.55], [1.2, 0.9]])
    f1 = force(pts, ws, (1.1, 0.5), FieldParams(1.0, 1e-3, 0.1))
    f7 = force(pts, ws, (1.1, 0.5), FieldParams(7.0, 7e-3, 0.1))
    np.testing.assert_allclose(f7, 7 * f1)


@pytest.mark.parametrize("rho0", [0.05, 0.4])
def test_grid_matches_pointwise_field(rho0):
    m = paper_map("map5")
    ws = m.workspace()
    p = FieldParams(1.3, 2e-4, rho0)
    g = field_grid(ws, m.goal_m, p, 0.03, shape=(60, 80))
    assert g.x_m.shape == (80,) and g.y_m.shape == (60,)
    assert g.x_m[0] == pytest.approx(ws.width_m / 160) and g.y_m[-1] < ws.height_m
    q = np.stack(np.meshgrid(g.x_m, g.y_m), axis=-1)
    u = potential(q, ws, m.goal_m, p, 0.03)
    np.testing.assert_array_equal(np.isinf(u), ~g.free)
    np.testing.assert_allclose(g.potential[g.free], u[g.free], rtol=1e-12)
    np.testing.assert_allclose(
        g.force[g.free], force(q, ws, m.goal_m, p, 0.03)[g.free], rtol=1e-10, atol=1e-12
    )
    assert np.all(np.isnan(g.force[~g.free]))
    # A cell is blocked exactly when its centre lies inside an inflated obstacle.
    assert (~g.free).sum() > 0
    c = g.clipped()
    assert np.all(np.isfinite(c)) and c.max() == pytest.approx(g.attractive.max())


@pytest.mark.parametrize(
    "bad",
    [
        dict(ka=0),
        dict(ka=-1),
        dict(kr=-1e-3),
        dict(kr=math.nan),
        dict(rho0_m=0),
        dict(rho0_m=math.inf),
    ],
)
def test_bad_params_raise_settings_error(bad):
    with pytest.raises(SettingsError):
        FieldParams(**bad)


def test_no_obstacles_is_a_pure_bowl():
    g = field_grid(Workspace([]), (0.5, 0.5), FieldParams(ka=2.0), shape=(10, 12))
    assert g.free.all() and not g.repulsive.any()
    q = np.stack(np.meshgrid(g.x_m, g.y_m), axis=-1)
    np.testing.assert_allclose(g.force, -2.0 * (q - [0.5, 0.5]))
