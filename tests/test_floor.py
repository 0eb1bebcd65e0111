"""The floor's homography: from points, from a pose, one scale; circles on the floor, the view's
bounds, the radius range a tilted camera implies, rectified floors, obstacles placed."""

import json

import cv2
import numpy as np
import pytest

from pbpf_lab.camera import CameraModel
from pbpf_lab.detection import detect
from pbpf_lab.errors import CalibrationError
from pbpf_lab.floor import FloorMap, parse_bounds, read_floor_points
from pbpf_lab.floor_detection import FloorCalibration, detect_on_floor, locate
from pbpf_lab.scene import synthesize_scene
from pbpf_lab.workspace import Workspace

SIZE = (320, 240)


def camera(k1=0.0, f=280.0):
    return CameraModel([[f, 0, 159.5], [0, f, 119.5], [0, 0, 1]], [k1, 0, 0, 0, 0], SIZE)


def tilted(tilt_deg=15.0, k1=0.0, target=(0.4, 0.3), distance=1.0, f=280.0):
    """A camera pitched by ``tilt_deg``, ``distance`` m from ``target`` on the floor."""
    r, _ = cv2.Rodrigues(np.array([np.deg2rad(tilt_deg), 0.0, 0.0]))
    centre = np.array([*target, 0.0]) - distance * (r.T @ [0, 0, 1.0])
    return FloorMap.from_pose(camera(k1, f), cv2.Rodrigues(r)[0], -r @ centre)


def corner_points(fm, w=0.8, h=0.6):
    xy = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    return np.column_stack([fm.to_pixels(xy), xy])


def test_four_points_fix_the_floor_a_pose_sees():
    truth = tilted(15)
    fm = FloorMap.from_points(corner_points(truth), SIZE)
    rng = np.random.default_rng(0)
    px = rng.uniform((0, 0), SIZE, (500, 2))
    assert np.abs(fm.to_floor(px) - truth.to_floor(px)).max() < 1e-6  # a micron
    xy = rng.uniform(0, 0.6, (100, 2))
    assert np.abs(fm.to_floor(fm.to_pixels(xy)) - xy).max() < 1e-12
    assert fm.residuals_m().max() < 1e-6 and "four points: an exact fit" in fm.detail


def test_more_points_are_fitted_in_least_squares_and_the_fit_is_reported():
    truth = tilted(10)
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 0.7, (12, 2))
    pts = np.column_stack([truth.to_pixels(xy) + rng.normal(0, 0.3, (12, 2)), xy])
    fm = FloorMap.from_points(pts, SIZE)
    res = fm.residuals_m()
    assert len(res) == 12 and 0 < res.max() < 0.005
    assert f"RMS {1000 * np.sqrt(np.mean(res**2)):.1f} mm" in fm.detail
    assert fm.to_dict()["max_residual_m"] == pytest.approx(res.max())


def test_the_lens_is_undone_before_the_homography():
    truth = tilted(10, k1=-0.3)
    pts = corner_points(truth)
    with_lens = FloorMap.from_points(pts, SIZE, camera(-0.3))
    without = FloorMap.from_points(pts, SIZE)
    inside = truth.to_pixels(np.random.default_rng(2).uniform(0.05, 0.55, (200, 2)))
    err = lambda fm: np.abs(fm.to_floor(inside) - truth.to_floor(inside)).max()  # noqa: E731
    assert err(with_lens) < 1e-6 < 0.005 < err(without)
    assert "lens undone first" in with_lens.detail and "distortion not corrected" in without.detail


@pytest.mark.parametrize(
    "points, message",
    [
        ([[10, 10, 0, 0], [100, 10, 1, 0], [200, 10, 2, 0], [50, 200, 0, 1]], "three of four"),
        ([[10, 10, 0, 0], [100, 10, 1, 0], [10, 10, 0, 0], [50, 200, 0, 1]], "do not fix"),
        ([[10, 10, 0, 0], [100, 10, 1, 0], [100, 100, 1, 0], [10, 100, 0, 1]], "do not fix"),
        (
            [[10, 10, 0, 0], [100, 10, 1, 0], [100, 100, float("nan"), 1], [10, 100, 0, 1]],
            "point 3 holds NaN",
        ),
        ([[10, 10, 0, 0], [100, 10, 1, 0], [100, 100, 1, 1]], "3 points, and .* at least 4"),
        (
            [[10, 10, 0, 0], [100, 10, 1, 0], [100, 100, 1, 1], [10, 400, 0, 1]],
            r"point 4 at \(10, 400\) px lies outside the 320 x 240",
        ),
        ([[10, 10, 0], [100, 10, 1]], "shape"),
        ("not points", "must be"),
    ],
)
def test_points_that_do_not_fix_a_floor_are_refused(points, message):
    with pytest.raises(CalibrationError, match=message):
        FloorMap.from_points(points, SIZE)


def test_points_that_put_the_horizon_in_view_are_refused():
    # A crossed quadrilateral: two of the floor's corners swapped.
    with pytest.raises(CalibrationError, match="horizon"):
        FloorMap.from_points(
            [[10, 10, 0, 0], [300, 10, 1, 0], [300, 230, 0, 1], [10, 230, 1, 1]], SIZE
        )


def test_floor_points_file(tmp_path):
    p = tmp_path / "points.json"
    p.write_text(json.dumps([[10, 10, 0, 0], [300, 12, 1, 0], [310, 230, 1, 1], [5, 220, 0, 1]]))
    assert read_floor_points(p).shape == (4, 4)
    p.write_text(json.dumps({"points": [[10, 10, 0, 0]] * 2}))
    with pytest.raises(CalibrationError, match="2 points"):
        read_floor_points(p)
    p.write_text("[[1, 2, 3, NaN]]")
    with pytest.raises(CalibrationError, match="NaN"):
        read_floor_points(p)
    p.write_text("{")
    with pytest.raises(CalibrationError, match="cannot read floor points"):
        read_floor_points(p)


def test_circles_on_the_floor_keep_a_tilted_disks_area():
    truth = tilted(15)
    a = 2 * np.pi * np.arange(256) / 256
    for x, y, r in [(0.1, 0.1, 0.05), (0.4, 0.3, 0.03), (0.7, 0.5, 0.06)]:
        edge = truth.to_pixels(np.column_stack([x + r * np.cos(a), y + r * np.sin(a)]))
        ex, ey = edge.T
        r_px = np.sqrt(0.5 * abs(np.sum(ex * np.roll(ey, -1) - np.roll(ex, -1) * ey)) / np.pi)
        c = truth.to_pixels([[x, y]])[0]
        got = truth.circles_to_floor([[*c, r_px]])[0]
        assert got[:2] == pytest.approx([x, y], abs=1e-9)
        assert got[2] == pytest.approx(r, rel=0.002)


def test_one_scale_is_what_the_library_always_did():
    fm = FloorMap.from_scale(0.004, SIZE)
    circles = np.array([[10.0, 20.0, 5.0], [100.5, 30.25, 12.0]])
    assert fm.circles_to_floor(circles) == pytest.approx(circles * 0.004)
    assert fm.bounds_m() == (320 * 0.004, 240 * 0.004)
    assert fm.radius_range_px(0.02) == (4.8, 5.2)  # 5 px, widened by 4 % each way
    assert "one scale" in fm.detail and fm.source == "scale"
    with pytest.raises(CalibrationError, match="metres_per_px"):
        FloorMap.from_scale(float("nan"), SIZE)


def test_the_radius_range_a_tilted_camera_implies():
    truth = tilted(20)
    lo, hi = truth.radius_range_px(0.04)
    # The frame's nearest and farthest rows see the floor at these scales (σ of the map).
    px = np.array([[159.5, 0.0], [159.5, 239.0]])
    seen = 0.04 / truth.metres_per_px_at(px)
    assert lo < seen.min() < seen.max() < hi and hi / lo > 1.2
    # Only the workspace's part of the frame: a narrower range.
    lo2, hi2 = truth.radius_range_px(0.04, (0.3, 0.2))
    assert lo <= lo2 < hi2 <= hi and (hi2 - lo2) < (hi - lo)
    with pytest.raises(CalibrationError, match="obstacle radius"):
        truth.radius_range_px(-1)


def test_bounds_are_the_largest_rectangle_the_camera_sees_from_the_origin():
    truth = tilted(15, k1=-0.2, target=(0.5, 0.4))
    w, h = truth.bounds_m()
    edge = np.array([[0, 0], [w, 0], [w, h], [0, h], [w / 2, 0], [w, h / 2], [w / 2, h]])
    px = truth.to_pixels(edge)
    assert np.all(px >= -0.5) and np.all(px <= np.array(SIZE) - 0.5)
    # A rectangle a few per cent larger either way would reach out of view.
    assert (
        truth.bounds_outside_view_m((w * 1.05, h)) > 0
        or truth.bounds_outside_view_m((w, h * 1.05)) > 0
    )
    assert truth.bounds_outside_view_m((w, h)) < 0.005
    away = tilted(15, target=(-1.0, -1.0))
    with pytest.raises(CalibrationError, match=r"origin \(0, 0\) is not in the camera's view"):
        away.bounds_m()


def test_rectify_undoes_render_floor():
    truth = tilted(15, k1=-0.2)
    s = 0.002
    drawing = synthesize_scene([(100, 80, 30), (250, 220, 25)], (400, 500), rng=0).image
    frame = truth.render_floor(drawing, s, origin_m=(-0.1, -0.1), fill=0.5)
    floor, extent = truth.rectify(frame, s, (0.0, 0.6, 0.0, 0.5))
    assert extent == (0.0, 0.6, 0.5, 0.0) and floor.shape == (250, 300)
    back = drawing[50:300, 50:350]  # the same floor rectangle in the drawing
    ok = np.isfinite(floor)
    assert ok.mean() > 0.95
    assert np.corrcoef(floor[ok], back[ok])[0, 1] > 0.9


def test_locate_places_a_tilted_frames_obstacles_on_the_floor():
    truth = tilted(15)
    s = 0.001
    obstacles_m = np.array([[0.25, 0.2, 0.04], [0.55, 0.25, 0.04], [0.4, 0.45, 0.04]])
    drawing = synthesize_scene(
        obstacles_m / s + [100, 100, 0], (800, 900), rng=1, settings=_flat()
    ).image
    frame = truth.render_floor(drawing, s, origin_m=(-0.1, -0.1), fill=0.62)
    cal = FloorCalibration(points=corner_points(truth), bounds_m=(0.8, 0.6), obstacle_radius_m=0.04)
    found = detect_on_floor(frame, cal)
    assert found.n_obstacles == 3 and found.bounds_source == "given"
    order = np.argsort(found.obstacles_m[:, 0])
    assert (
        np.abs(found.obstacles_m[order] - obstacles_m[np.argsort(obstacles_m[:, 0])]).max() < 0.003
    )
    ws = found.workspace()
    assert isinstance(ws, Workspace) and (ws.width_m, ws.height_m) == (0.8, 0.6)
    d = found.to_dict()
    assert d["calibration"]["source"] == "floor points" and d["workspace_m"]["width_m"] == 0.8
    assert Workspace.from_mapping(json.loads(json.dumps(d))).width_m == 0.8
    # The radius range searched is the one the floor implies.
    assert found.detection.gmf.scales != (1.0,)
    with pytest.raises(CalibrationError, match="gives the scale"):
        detect_on_floor(frame, cal, metres_per_px=0.002)


def _flat():
    from pbpf_lab.scene import SceneSettings

    return SceneSettings(gradient=0.0, noise_sigma=0.0, blur_sigma_px=0.0)


def test_locate_leaves_out_detections_on_printed_markers():
    d = detect(synthesize_scene([(60, 60, 20), (200, 150, 20)], (240, 320), rng=2).image)
    quad = np.array([[[180, 130], [220, 130], [220, 170], [180, 170]]], float)
    fm = FloorMap(np.diag([0.01, 0.01, 1.0]), SIZE, source="markers", marker_quads_px=quad)
    found = locate(d, fm, (3.0, 2.0))
    assert d.n_obstacles == 2 and found.n_obstacles == 1
    assert found.obstacles_px[0, 0] == pytest.approx(60, abs=1)
    assert found.to_dict()["calibration"]["dropped_on_markers"] == 1
    with pytest.raises(CalibrationError, match="320 x 240"):
        locate(d, FloorMap.from_scale(0.01, (640, 480)))


def test_bounds_and_calibration_inputs():
    assert parse_bounds("1.5,1.2") == (1.5, 1.2) and parse_bounds((2, 1)) == (2.0, 1.0)
    for bad in ("1.5", "a,b", "0,1", "nan,1"):
        with pytest.raises(CalibrationError):
            parse_bounds(bad)
    with pytest.raises(CalibrationError, match="not both"):
        FloorCalibration(points=[[0, 0, 0, 0]] * 4, markers=object())
    with pytest.raises(CalibrationError, match="needs floor points, markers or a scale"):
        FloorCalibration(camera=camera()).floor_map(np.zeros((240, 320)))


def test_the_robot_is_found_on_the_calibrated_floor():
    # A robot on bundled map4, seen by a camera pitched 10°: its pose on the floor the four
    # points calibrate (one scale for the frame puts it 6 cm off), its chassis no obstacle.
    from pbpf_lab.maps import paper_map
    from pbpf_lab.pose import find_robot
    from pbpf_lab.robot_scene import FrameRenderer

    m = paper_map("map4")
    top = FrameRenderer(
        m.truth_px * 2, shape=(960, 1280), metres_per_px=1.74 / 1280, seed=1
    ).render((0.3, 0.7, 30.0), rng=0)
    cam = CameraModel([[640.0, 0, 319.5], [0, 640.0, 239.5], [0, 0, 1]], [0] * 5, (640, 480))
    r = cv2.Rodrigues(np.array([np.deg2rad(10.0), 0.0, 0.0]))[0]
    centre = np.array([0.87, 0.6525, 0.0]) - 1.95 * (r.T @ [0, 0, 1.0])
    truth = FloorMap.from_pose(cam, cv2.Rodrigues(r)[0], -r @ centre)
    frame = truth.render_floor(top, 1.74 / 1280, fill=0.62)
    xy = [[0, 0], [1.74, 0], [1.74, 1.305], [0, 1.305]]
    found = detect_on_floor(
        frame, FloorCalibration(points=np.column_stack([truth.to_pixels(xy), xy])), robot_marker=0
    )
    pose = found.robot.pose
    assert found.n_obstacles == 12 and pose.floor == "calibrated floor"
    assert np.hypot(pose.x_m - 0.3, pose.y_m - 0.7) < 0.005 and abs(pose.heading_deg - 30) < 2
    assert "on the calibrated floor" in found.robot.reason
    assert found.to_dict()["robot"]["x_m"] == pose.x_m
    one_scale = find_robot(frame, 0).pose
    assert np.hypot(one_scale.x_m - 0.3, one_scale.y_m - 0.7) > 0.03
    floor = FloorMap.from_points(np.column_stack([truth.to_pixels(xy), xy]), (640, 480))
    direct = find_robot(frame, 0, to_floor=floor).pose  # a floor map is a to_floor as it is
    assert direct.floor == "calibrated floor" and abs(direct.x_m - pose.x_m) < 0.002
