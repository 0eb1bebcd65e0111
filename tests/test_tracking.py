import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pbpf_lab.commands import CommandSettings, heading_deg, path_to_commands, replay, wrap_deg
from pbpf_lab.errors import InputError, SettingsError
from pbpf_lab.robot import RobotSettings, distance_to_polyline, simulate
from pbpf_lab.shortcut import simplify_path


def test_heading_convention_is_ccw_as_seen_from_the_camera():
    assert heading_deg((0, 0), (1, 0)) == 0.0
    assert heading_deg((0, 0), (0, -1)) == 90.0  # up in the image
    assert heading_deg((0, 0), (0, 1)) == -90.0  # down in the image
    assert abs(heading_deg((0, 0), (-1, 0))) == 180.0


@pytest.mark.parametrize(
    "a, w", [(190, -170), (-190, 170), (180, 180), (-180, 180), (360, 0), (45, 45), (725, 5)]
)
def test_wrap_takes_the_shorter_way(a, w):
    assert wrap_deg(a) == pytest.approx(w)


def test_square_path_gives_four_advances_and_quarter_turns():
    path = [(0, 0), (0.5, 0), (0.5, -0.5), (0, -0.5), (0, 0)]
    cmds = path_to_commands(path)
    ops = [(c.op, round(c.value, 9)) for c in cmds.commands]
    assert ops == [
        ("advance", 0.5),
        ("rotate", 90.0),
        ("advance", 0.5),
        ("rotate", 90.0),
        ("advance", 0.5),
        ("rotate", 90.0),
        ("advance", 0.5),
    ]
    assert cmds.distance_m == pytest.approx(2.0) and cmds.rotation_deg == pytest.approx(270)


def test_collinear_steps_merge_and_no_zero_length_commands():
    path = [(0, 0), (0.1, 0), (0.1, 0), (0.2, 0), (0.3, 0), (0.3, 0.1)]
    cmds = path_to_commands(path, CommandSettings(initial_heading_deg=90))
    ops = [(c.op, round(c.value, 9)) for c in cmds.commands]
    assert ops == [("rotate", -90.0), ("advance", 0.3), ("rotate", -90.0), ("advance", 0.1)]
    assert all(c.value != 0 for c in cmds.commands)


def test_doubling_back_is_not_merged():
    cmds = path_to_commands([(0, 0), (1, 0), (0.5, 0)])
    assert [c.op for c in cmds.commands] == ["advance", "rotate", "advance"]
    assert abs(cmds.commands[1].value) == pytest.approx(180)


def curvy_paths():
    # Random smooth-ish paths of small steps, like a potential-field rollout.
    return st.builds(
        lambda seed, n, step: (
            np.cumsum(
                np.column_stack(
                    [
                        np.cos(a := np.cumsum(np.random.default_rng(seed).normal(0, 0.15, n))),
                        np.sin(a),
                    ]
                )
                * step,
                axis=0,
            )
            + 0.5
        ),
        st.integers(0, 10_000),
        st.integers(2, 300),
        st.floats(0.001, 0.02),
    )


@settings(max_examples=60, deadline=None)
@given(curvy_paths())
def test_replayed_commands_reproduce_every_vertex_within_1mm(path):
    cmds = path_to_commands(path)
    pts = replay(cmds)
    # every vertex of the original path lies within 1 mm of the replayed polyline,
    # and the replayed stops are vertices of the path (start and goal exact)
    assert distance_to_polyline(path, pts).max() <= 1e-3
    assert distance_to_polyline(pts, path).max() <= 1e-9
    np.testing.assert_allclose(pts[0], path[0], atol=1e-12)
    np.testing.assert_allclose(pts[-1], path[-1], atol=1e-9)
    assert all(abs(c.value) > 0 for c in cmds.commands)
    assert all(-180 < c.value <= 180 for c in cmds.commands if c.op == "rotate")


@settings(max_examples=30, deadline=None)
@given(curvy_paths(), st.floats(-180, 180))
def test_ideal_robot_ends_at_the_goal_and_stays_on_the_path(path, h0):
    cmds = path_to_commands(path, CommandSettings(initial_heading_deg=h0))
    traj = simulate(cmds)
    assert traj.final_error_m < 1e-9
    assert traj.max_error_m < 1e-9  # rotations in place and straight advances only


def test_noisy_robot_drifts_reproducibly():
    path = [(0.2, 0.2), (1.0, 0.2), (1.0, 0.8)]
    cmds = path_to_commands(path)
    a = simulate(cmds, RobotSettings(wheel_noise=0.05), rng=7)
    b = simulate(cmds, RobotSettings(wheel_noise=0.05), rng=7)
    c = simulate(cmds, RobotSettings(wheel_noise=0.05), rng=8)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert a.final_error_m > 1e-4 and not np.array_equal(a.poses, c.poses)


def test_rotation_arc_closed_form_against_fine_euler():
    # One noisy rotate command gives a small arc; the closed form must match Euler steps.
    cmds = path_to_commands([(0.5, 0.5), (0.5, 0.2)])  # rotate +90, advance 0.3
    s = RobotSettings(wheel_noise=0.1, sample_dt_s=0.01)
    traj = simulate(cmds, s, rng=3)
    el, er = np.random.default_rng(3).normal(0, 0.1, 2)
    v0 = s.wheel_speed_m_s
    vl, vr = -v0 * (1 + el), v0 * (1 + er)
    v, w = (vl + vr) / 2, (vr - vl) / s.wheel_base_m
    T = math.radians(90) * s.wheel_base_m / 2 / v0
    x, y, h, n = 0.5, 0.5, 0.0, 200_000
    for _ in range(n):
        x += v * math.cos(h) * T / n
        y -= v * math.sin(h) * T / n
        h += w * T / n
    k = int(np.searchsorted(traj.t_s, T - 1e-12))
    np.testing.assert_allclose(traj.poses[k, :2], (x, y), atol=1e-8)
    assert traj.poses[k, 2] == pytest.approx(math.degrees(h), abs=1e-6)


def test_exports_parse_back():
    cmds = path_to_commands([(0, 0), (0.3, 0.4), (0.3, 0.9)])
    d = json.loads(json.dumps(cmds.to_dict()))
    assert [c["op"] for c in d["commands"]] == ["rotate", "advance", "rotate", "advance"]
    assert d["commands"][1] == {"op": "advance", "value": pytest.approx(0.5), "unit": "m"}
    rows = cmds.to_csv().splitlines()
    assert rows[0] == "step,op,value,unit" and len(rows) == 5
    step, op, value, unit = rows[2].split(",")
    assert (step, op, unit) == ("1", "advance", "m") and float(value) == pytest.approx(0.5)


def test_simplify_keeps_endpoints_and_bad_input_is_typed():
    p = simplify_path([(0, 0), (1, 1e-5), (2, 0)], tol_m=1e-4)
    np.testing.assert_array_equal(p, [(0, 0), (2, 0)])
    with pytest.raises(InputError):
        path_to_commands([(0, 0), (np.nan, 1)])
    with pytest.raises(InputError):
        path_to_commands([1, 2, 3])
    with pytest.raises(SettingsError):
        CommandSettings(merge_tol_m=-1)
    with pytest.raises(SettingsError):
        RobotSettings(wheel_base_m=0)


def test_trajectory_figure_draws_path_and_execution():
    from pbpf_lab.workspace import Workspace

    cmds = path_to_commands([(0.2, 0.2), (1.0, 0.2), (1.0, 0.8)])
    traj = simulate(cmds, RobotSettings(wheel_noise=0.05), rng=1)
    fig = traj.plot(workspace=Workspace([(0.6, 0.5, 0.05)]))
    ax = fig.axes[0]
    executed = [ln for ln in ax.get_lines() if ln.get_label() == "executed"]
    np.testing.assert_allclose(executed[0].get_xdata(), traj.poses[:, 0])
    assert ax.get_ylim()[0] > ax.get_ylim()[1]  # image frame: y grows downward
    bodies = [c for c in ax.collections if c.get_label() == "obstacles"]
    assert len(bodies) == 1 and len(bodies[0].get_paths()) == 1  # the one obstacle


# --- commands a robot can drive: shortcuts within the path's clearance ----------------------


def _rolled_out_path(seed):
    # A potential-field path among random obstacles, when one reaches its goal.
    from _planning_helpers import random_mission

    from pbpf_lab.field import FieldParams
    from pbpf_lab.rollout import rollout

    rng = np.random.default_rng(seed)
    ws, start, goal = random_mission(rng, int(rng.integers(1, 12)))
    r = rollout(
        ws, start, goal, FieldParams(1.0, 10 ** rng.uniform(-6, -3), rng.uniform(0.05, 0.3))
    )
    return ws, r


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), margin=st.sampled_from([0.0, 0.004, 0.007, 0.02]))
def test_shortcuts_keep_the_margin_or_the_paths_clearance(seed, margin):
    from pbpf_lab.shortcut import shortcut_path

    ws, r = _rolled_out_path(seed)
    path = r.path_m
    v = shortcut_path(path, ws, 0.03, margin)
    np.testing.assert_array_equal(v[0], path[0])
    np.testing.assert_array_equal(v[-1], path[-1])
    if not r.reached:
        return
    floor = min(margin, ws.path_clearance_m(path, 0.03))
    assert ws.path_clearance_m(v, 0.03) >= floor - 1e-9
    assert len(v) <= len(path)
    # pulled tight or shortcut, never longer than the path by more than the margin's detours
    length = np.hypot(*np.diff(v, axis=0).T).sum()
    assert length <= r.length_m + 2 * np.pi * margin * max(1, ws.n_obstacles) + 1e-9


def test_the_shortcuts_go_round_each_obstacle_on_the_paths_side():
    # The optimum goes below this obstacle; a path above it stays above when pulled tight.
    from pbpf_lab.shortcut import _winding_numbers, shortcut_path
    from pbpf_lab.workspace import Workspace

    ws = Workspace([(0.5, 0.45, 0.05), (0.8, 0.2, 0.04)])
    above = [(0.1, 0.5), (0.3, 0.3), (0.5, 0.31), (0.62, 0.33), (0.7, 0.4), (0.9, 0.5)]
    for margin in (0.0, 0.007, 0.02):
        v = shortcut_path(above, ws, 0.03, margin)
        loop = np.concatenate([above, v[::-1]])
        assert np.all(_winding_numbers(loop, ws.obstacles_m[:, :2]) == 0)


def test_the_demo_mission_becomes_few_commands_with_little_turning():
    from pbpf_lab.experiment import run_experiment
    from pbpf_lab.maps import paper_map

    m = paper_map("map0")
    ws = m.workspace()
    ex = run_experiment(ws, m.start_m, m.goal_m, runs=4, workers=1)
    path = ex.best_run.path_m
    old = path_to_commands(path, CommandSettings(shortcut=False))
    new = path_to_commands(path, CommandSettings(), ws, 0.03)
    opt = path_to_commands(ex.optimal.path_m)
    assert len(old) > 40 and old.rotation_deg > 2.5 * opt.rotation_deg  # the chatter
    assert len(new) <= 20 and new.rotation_deg <= 1.3 * opt.rotation_deg
    assert ws.path_clearance_m(new.vertices_m, 0.03) >= new.settings.margin_m - 1e-9
    np.testing.assert_array_equal(new.path_m, path)
    assert new.path_length_m == pytest.approx(ex.best_run.length_m)
    d = new.to_dict()
    assert d["planned_path_length_m"] == pytest.approx(ex.best_run.length_m)
    assert len(d["vertices_m"]) == len(new.vertices_m)


def test_camera_feedback_keeps_a_noisy_robot_on_its_polyline():
    cmds = path_to_commands([(0.1, 0.6), (0.9, 0.6), (0.9, 0.2), (1.5, 0.3)])
    blind = RobotSettings(wheel_noise=0.02)
    seen = RobotSettings(wheel_noise=0.02, relocalize_every_m=0.03)
    open_loop = [simulate(cmds, blind, rng=k).max_error_m for k in range(10)]
    closed = [simulate(cmds, seen, rng=k) for k in range(10)]
    assert np.median(open_loop) > 0.03  # blind: centimetres, and more
    assert max(t.max_error_m for t in closed) < 0.008  # seen: millimetres
    assert all(t.final_error_m <= seen.arrive_tol_m + 3 * seen.camera_sigma_m for t in closed)
    assert all(t.n_moves > len(cmds) for t in closed)
    # the same seed, the same trajectory
    np.testing.assert_array_equal(closed[3].poses, simulate(cmds, seen, rng=3).poses)


def test_the_trajectory_says_whether_the_robot_touched_an_obstacle():
    from pbpf_lab.workspace import Workspace

    cmds = path_to_commands([(0.1, 0.5), (0.9, 0.5)])
    traj = simulate(cmds)
    assert traj.clearance_m(Workspace([(0.5, 0.6, 0.05)]), 0.03) == pytest.approx(0.02)
    assert traj.clearance_m(Workspace([(0.5, 0.55, 0.05)]), 0.03) == pytest.approx(-0.03)
    assert traj.clearance_m(Workspace([]), 0.03) == math.inf


def test_feedback_settings_are_checked():
    with pytest.raises(SettingsError, match="arrive_tol_m"):
        RobotSettings(relocalize_every_m=0.03, camera_sigma_m=0.01, arrive_tol_m=0.004)
    with pytest.raises(SettingsError, match="relocalize_every_m"):
        RobotSettings(relocalize_every_m=-1)
    with pytest.raises(SettingsError, match="settings must be a RobotSettings"):
        simulate(path_to_commands([(0, 0), (1, 0)]), settings="fast")
