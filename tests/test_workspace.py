import json

import numpy as np
import pytest

from pbpf_lab.errors import MissionError, UnknownMapError, WorkspaceError
from pbpf_lab.maps import MAP_NAMES, paper_map, paper_maps
from pbpf_lab.workspace import METRES_PER_PX, Workspace, check_mission, parse_point


def test_default_bounds_are_the_papers_image_at_its_scale():
    ws = Workspace([])
    assert ws.width_m == pytest.approx(1.74)
    assert ws.height_m == pytest.approx(480 * 1.74 / 640)  # 1.305 m, not the paper's "1.29"
    assert ws.n_obstacles == 0 and ws.clearance_m((1, 1)) == np.inf


def test_from_px_converts_every_column_with_one_scale():
    ws = Workspace.from_px([(320, 240, 20)], metres_per_px=0.01, image_size_px=(640, 480))
    np.testing.assert_allclose(ws.obstacles_m, [[3.2, 2.4, 0.2]])
    assert (ws.width_m, ws.height_m) == pytest.approx((6.4, 4.8))


def test_clearance_is_distance_to_the_inflated_boundary():
    ws = Workspace([(0.5, 0.5, 0.1), (1.0, 0.5, 0.1)])
    assert ws.clearance_m((0.5, 0.8)) == pytest.approx(0.2)
    assert ws.clearance_m((0.5, 0.8), robot_radius_m=0.05) == pytest.approx(0.15)
    assert ws.clearance_m((0.5, 0.55)) == pytest.approx(-0.05)


def test_obstacles_are_read_only():
    ws = Workspace([(0.5, 0.5, 0.1)])
    with pytest.raises(ValueError):
        ws.obstacles_m[0, 0] = 3.0


@pytest.mark.parametrize("bad", [[(1, 2)], [(1, 2, np.nan)], [(1, 2, -0.1)], "abc", [[1, "x", 2]]])
def test_malformed_obstacles_raise_workspace_error(bad):
    with pytest.raises(WorkspaceError):
        Workspace(bad)


def test_json_round_trip_and_detect_shape(tmp_path):
    ws = Workspace([(0.5, 0.5, 0.1)], width_m=2.0, height_m=1.0)
    p = tmp_path / "ws.json"
    p.write_text(json.dumps(ws.to_dict()))
    back = Workspace.from_json(p)
    np.testing.assert_array_equal(back.obstacles_m, ws.obstacles_m)
    assert (back.width_m, back.height_m) == (2.0, 1.0)
    detect_like = {
        "image": {"path": "x.png", "width": 100, "height": 50},
        "metres_per_px": 0.01,
        "obstacles": [
            {"x_px": 10, "y_px": 20, "r_px": 5, "x_m": 0.1, "y_m": 0.2, "r_m": 0.05, "dc": 0.9}
        ],
        "dc": 0.9,
        "seconds": 0.0,
    }
    p.write_text(json.dumps(detect_like))
    back = Workspace.from_json(p)
    np.testing.assert_allclose(back.obstacles_m, [[0.1, 0.2, 0.05]])
    assert (back.width_m, back.height_m) == pytest.approx((1.0, 0.5))


@pytest.mark.parametrize("text", ["{", "[1, 2", '{"obstacles": [{"x_m": 1}]}', '{"foo": 1}', "3"])
def test_malformed_obstacle_files_raise_workspace_error(tmp_path, text):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(WorkspaceError):
        Workspace.from_json(p)
    with pytest.raises(WorkspaceError, match="not found"):
        Workspace.from_json(tmp_path / "missing.json")


def test_parse_point():
    assert parse_point("1.5,0.25") == (1.5, 0.25)
    for bad in ("1.5", "a,b", "1,2,3", "nan,1"):
        with pytest.raises(MissionError):
            parse_point(bad)


def test_check_mission_refuses_outside_and_inside_inflated_obstacles():
    ws = Workspace([(0.5, 0.5, 0.1)])
    assert check_mission(ws, (0.1, 0.1), (1.0, 1.0), 0.03) == ((0.1, 0.1), (1.0, 1.0))
    with pytest.raises(MissionError, match="outside"):
        check_mission(ws, (-0.1, 0.1), (1.0, 1.0), 0.03)
    with pytest.raises(MissionError, match="inside"):
        check_mission(ws, (0.1, 0.1), (0.5, 0.62), 0.03)  # 0.12 from the centre < 0.13
    with pytest.raises(MissionError):
        check_mission(ws, (0.1, np.inf), (1.0, 1.0), 0.03)


def test_bundled_maps_match_the_papers_metre_column():
    maps = paper_maps()
    assert [m.name for m in maps] == list(MAP_NAMES)
    m0 = paper_map("map0")
    # Table 1, map0, first obstacle: (262, 215, 19.779) px is (0.712, 0.585, 0.054) m.
    np.testing.assert_allclose(m0.workspace().obstacles_m[0], (0.712, 0.585, 0.054), atol=6e-4)
    assert m0.metres_per_px == pytest.approx(METRES_PER_PX)
    assert m0.paper.best_m == 1.465 and m0.paper.runs == 30
    for m in maps:  # every Table 2 mission is a valid mission for a 3 cm robot
        check_mission(m.workspace(), m.start_m, m.goal_m, 0.03)
    with pytest.raises(UnknownMapError, match="map0"):
        paper_map("map9")


def test_path_clearance_measures_segments_not_only_vertices():
    ws = Workspace([(0.5, 0.5, 0.1)])
    # both vertices are far from the obstacle, the segment between them passes 0.02 from it
    assert ws.path_clearance_m([(0.0, 0.62), (1.0, 0.62)]) == pytest.approx(0.02)
    assert min(ws.clearance_m(p) for p in [(0.0, 0.62), (1.0, 0.62)]) > 0.3
    assert ws.path_clearance_m([(0.0, 0.62), (1.0, 0.62)], robot_radius_m=0.05) < 0
    assert Workspace([]).path_clearance_m([(0, 0), (1, 1)]) == np.inf


@pytest.mark.parametrize(
    "text, message",
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deep"),
        ("[[" + "1" * 400 + ", 1, 1]]", r"list of \[x, y, r\] numbers"),
        (
            '{"obstacles": [], "image": {"width": 640, "height": 480}, "metres_per_px": "abc"}',
            "metres_per_px must be a number",
        ),
        (
            '{"obstacles": [], "image": {"width": "wide", "height": 480}, "metres_per_px": 0.01}',
            "image width must be an integer",
        ),
        (
            '{"obstacles": [], "image": {"width": 640, "height": 480}, "metres_per_px": 1e308}',
            "metres_per_px must be in",
        ),
        ('{"obstacles_m": [[1e300, 0.5, 0.1]]}', "within 1e\\+08 m"),
        ('{"obstacles_m": [], "width_m": 1e308}', "width_m must be in"),
        (
            json.dumps({"obstacles_m": [[0.5, 0.5, 0.01]] * 1001}),
            "1001 obstacles are over the limit",
        ),
    ],
)
def test_hostile_obstacle_files_are_refused_in_one_line(tmp_path, text, message):
    p = tmp_path / "o.json"
    p.write_text(text)
    with pytest.raises(WorkspaceError, match=message) as exc:
        Workspace.from_json(p)
    assert "\n" not in str(exc.value)


def test_obstacle_files_that_are_not_regular_or_too_large_are_refused_unread(tmp_path):
    import os

    from pbpf_lab.workspace import MAX_OBSTACLES_FILE_BYTES

    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for p in (fifo, "/dev/zero", tmp_path):  # a FIFO blocked for ever; /dev/zero never ended
        with pytest.raises(WorkspaceError, match="not a file"):
            Workspace.from_json(p)
    huge = tmp_path / "huge.json"
    with open(huge, "wb") as fh:
        fh.truncate(MAX_OBSTACLES_FILE_BYTES + 1)
    with pytest.raises(WorkspaceError, match="too large"):
        Workspace.from_json(huge)
