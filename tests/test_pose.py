"""The robot's pose from the frame (pbpf_lab.pose) on frames rendered by pbpf_lab.robot_scene."""

import math

import cv2
import numpy as np
import pytest

from pbpf_lab.detection import detect
from pbpf_lab.errors import InputError, SettingsError
from pbpf_lab.maps import paper_map
from pbpf_lab.pose import (
    PoseSettings,
    SightingOutcome,
    find_robot,
    marker_corners_m,
    pose_from_corners,
    predict_corners,
    without_robot,
)
from pbpf_lab.robot_scene import FrameRenderer, RobotLook, marker_cells
from pbpf_lab.scene import SceneSettings
from pbpf_lab.workspace import METRES_PER_PX

S = METRES_PER_PX


def corners_px(pose, side_m=0.036):
    return marker_corners_m(pose, side_m) / S


def angle_err(a, b):
    return abs((a - b + 180) % 360 - 180)


@pytest.fixture(scope="module")
def map0_camera():
    m = paper_map("map0")
    return m, FrameRenderer(m.truth_px, seed=100)


def free_poses(ws, rng, n, radius=0.03):
    out = []
    while len(out) < n:
        x, y = rng.uniform(0.06, ws.width_m - 0.06), rng.uniform(0.06, ws.height_m - 0.06)
        if ws.clearance_m((x, y), radius) > 0.005:
            out.append((x, y, rng.uniform(-180, 180)))
    return out


def test_heading_convention_from_hand_made_corners():
    # Printed upright (top edge up in the image) is a heading of 90 deg; turned so that the
    # top edge faces +x, 0 deg; facing down, -90.
    up = [(10, 10), (20, 10), (20, 20), (10, 20)]
    assert pose_from_corners(up, 0, 0.01).heading_deg == pytest.approx(90)
    right = [(20, 10), (20, 20), (10, 20), (10, 10)]
    assert pose_from_corners(right, 0, 0.01).heading_deg == pytest.approx(0)
    down = [(20, 20), (10, 20), (10, 10), (20, 10)]
    assert pose_from_corners(down, 0, 0.01).heading_deg == pytest.approx(-90)
    p = pose_from_corners(up, 3, 0.01)
    assert (p.x_m, p.y_m, p.marker_id) == (pytest.approx(0.15), pytest.approx(0.15), 3)


def test_centre_is_the_diagonals_intersection_under_perspective():
    # A square seen in perspective: the corners' mean is off the true centre, the
    # diagonals' intersection is not.
    import cv2

    sq = np.float32([[0, 0], [1, 0], [1, 1], [0, 1]])
    H = cv2.getPerspectiveTransform(sq, np.float32([[2, 1], [8, 1], [10, 9], [0, 9]]))
    q = cv2.perspectiveTransform(sq[None].astype(np.float64), H)[0]
    c = cv2.perspectiveTransform(np.array([[[0.5, 0.5]]]), H)[0, 0]
    p = pose_from_corners(q, 0, 1.0)
    assert (p.x_m, p.y_m) == (pytest.approx(c[0]), pytest.approx(c[1]))
    assert np.hypot(*(q.mean(axis=0) - c)) > 0.3


def test_pose_within_target_on_rendered_frames(map0_camera):
    m, cam = map0_camera
    rng = np.random.default_rng(5)
    errs = []
    for pose in free_poses(m.workspace(), rng, 12):
        s = find_robot(cam.render(pose, rng), 0, to_floor=S)
        assert s.found, s.reason
        errs.append(
            (
                math.hypot(s.pose.x_m - pose[0], s.pose.y_m - pose[1]),
                angle_err(s.pose.heading_deg, pose[2]),
            )
        )
    e = np.array(errs)
    assert e[:, 0].max() < 0.003 and e[:, 1].max() < 2.0


def test_tracked_through_blur_the_decoder_cannot_read(map0_camera):
    m = map0_camera[0]
    cam = FrameRenderer(m.truth_px, seed=100, settings=SceneSettings(blur_sigma_px=1.3))
    rng = np.random.default_rng(2)
    for pose in free_poses(m.workspace(), rng, 4):
        frame = cam.render(pose, rng)
        decoder = PoseSettings(upsample=1, match_undecoded=False)
        assert not find_robot(frame, 0, settings=decoder).found
        off = (pose[0] + 0.003, pose[1] - 0.003, pose[2] + 3)
        prior = pose_from_corners(corners_px(off), 0, S)
        s = find_robot(frame, 0, prior=prior)
        assert s.found and s.pose.source == "tracked"
        assert math.hypot(s.pose.x_m - pose[0], s.pose.y_m - pose[1]) < 0.003
        assert angle_err(s.pose.heading_deg, pose[2]) < 2


def test_tracking_refuses_another_marker(map0_camera):
    m = map0_camera[0]
    cam = FrameRenderer(m.truth_px, seed=100, look=RobotLook(marker_id=5))
    pose = (0.3, 0.3, 20.0)
    frame = cam.render(pose, rng=0)
    prior = pose_from_corners(corners_px(pose), 0, S)
    s = find_robot(frame, 0, prior=prior)
    assert s.outcome is SightingOutcome.NOT_FOUND
    assert "no robot" in s.reason and "5" in s.reason and s.others == (5,)
    assert find_robot(frame, 5).found


def test_predicted_corners_are_exact_for_the_image_scale():
    a, b = (0.5, 0.4, 10.0), (0.53, 0.38, 55.0)
    prior = pose_from_corners(corners_px(a), 0, S)
    np.testing.assert_allclose(predict_corners(prior, b, S), corners_px(b), atol=1e-9)


def test_no_marker_no_robot():
    frame = FrameRenderer([(100, 100, 18)], shape=(240, 320)).render(None, rng=0)
    s = find_robot(frame, 7)
    assert not s.found and s.pose is None and s.to_dict() is None
    assert s.reason.startswith("no robot: marker 7")


def test_chassis_is_never_an_obstacle(map0_camera):
    m, cam = map0_camera
    pose = (0.25, 1.0, 30.0)  # free floor on map0
    assert m.workspace().clearance_m(pose[:2], 0.03) > 0.02
    # A dark chassis of an obstacle's size, a marker on it: no obstacle to the detector,
    # which takes no robot for one (docs/vision.md) ...
    dark = FrameRenderer(
        m.truth_px,
        seed=100,
        look=RobotLook(chassis_radius_m=0.05, chassis_level=0.25, marker_side_m=0.05),
    )
    frame = dark.render(pose, rng=1)
    assert detect(frame).n_obstacles == len(m.truth_px)
    # ... and the robot's pose takes it out of the frame all the same: its disk filled from
    # the floor round it, the obstacles found where the empty floor's are.
    settings = PoseSettings(chassis_radius_m=0.05, marker_side_m=0.05)
    s = find_robot(frame, 0, settings=settings)
    assert s.found
    masked = detect(without_robot(frame, s.pose, settings))
    empty = detect(dark.render(None, rng=1))
    assert masked.n_obstacles == empty.n_obstacles == len(m.truth_px)
    d = np.hypot(*(masked.obstacles_px[:, None, :2] - empty.obstacles_px[None, :, :2]).T)
    assert d.min(axis=0).max() < 0.5
    # Without a pose the frame comes back as it was.
    np.testing.assert_array_equal(without_robot(frame, None), frame)


def test_marker_cells_and_look_checks():
    c = marker_cells(3)
    assert c.shape == (6, 6) and not c.flags.writeable
    assert c[0].max() == c[-1].max() == c[:, 0].max() == c[:, -1].max() == 0
    assert c[1:-1, 1:-1].min() == 0 and c[1:-1, 1:-1].max() == 1
    with pytest.raises(SettingsError):
        RobotLook(marker_side_m=0.1, chassis_radius_m=0.03)
    with pytest.raises(InputError):
        find_robot(np.zeros((50, 50)), 50)
    with pytest.raises(SettingsError):
        PoseSettings(upsample=0)


def test_same_seed_same_frame():
    cam = FrameRenderer([(100, 100, 18)], shape=(240, 320))
    a, b = cam.render((0.3, 0.2, 5.0), rng=3), cam.render((0.3, 0.2, 5.0), rng=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, cam.render((0.3, 0.2, 5.0), rng=4))


def tilt_view(far_width=0.85, shape=(480, 640)):
    """Floor px (the overhead frame) -> a tilted camera's px: the far (top) side narrower."""
    h, w = shape
    m = (1 - far_width) / 2 * w
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[m, 24], [w - m, 24], [w, h], [0, h]])
    return cv2.getPerspectiveTransform(src, dst)


def tilted_frame(cam, pose, view, rng):
    """The frame a tilted camera takes: the floor resampled in perspective, then the lens's
    blur and the noise.
    """
    refl = cv2.warpPerspective(cam.reflectance(pose), view, (640, 480), flags=cv2.INTER_LINEAR)
    return cam.finish(refl, rng)


def test_tilted_marker_found_by_its_pattern_where_its_bits_are_unreadable(map0_camera):
    m, cam = map0_camera
    view = tilt_view()
    inverse = np.linalg.inv(view)

    def to_floor(p):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, inverse).reshape(-1, 2) * S

    rng = np.random.default_rng(5)
    unread = 0
    for pose in free_poses(m.workspace(), rng, 6):
        frame = tilted_frame(cam, pose, view, rng)
        old = find_robot(frame, 0, to_floor=to_floor, settings=PoseSettings(match_undecoded=False))
        unread += not old.found
        s = find_robot(frame, 0, to_floor=to_floor)
        assert s.found and s.pose.source == "detected" and s.pose.refined
        assert math.hypot(s.pose.x_m - pose[0], s.pose.y_m - pose[1]) < 0.005
        assert angle_err(s.pose.heading_deg, pose[2]) < 2
    assert unread >= 3  # the decoder alone reads few of these markers


def test_pattern_match_refuses_another_marker_on_a_tilted_frame(map0_camera):
    m = map0_camera[0]
    view = tilt_view()
    rng = np.random.default_rng(6)
    for marker in (1, 7, 23):
        cam = FrameRenderer(m.truth_px, seed=100, look=RobotLook(marker_id=marker))
        for pose in free_poses(m.workspace(), rng, 2):
            frame = tilted_frame(cam, pose, view, rng)
            assert not find_robot(frame, 0, settings=PoseSettings(upsample=1)).found
            assert find_robot(frame, marker, settings=PoseSettings(upsample=1)).found


@pytest.mark.parametrize("name", ["map1", "map3", "map5"])
def test_no_robot_no_pattern_match_among_the_obstacles(name):
    # Every square the decoder leaves unread among a map's textured obstacles, overhead and
    # tilted, is refused by the pattern: no robot where there is none.
    m = paper_map(name)
    cam = FrameRenderer(m.truth_px, seed=100)
    rng = np.random.default_rng(7)
    for view in (np.eye(3), tilt_view()):
        frame = tilted_frame(cam, None, view, rng)
        for marker in (0, 1, 2):
            assert not find_robot(frame, marker, settings=PoseSettings(upsample=1)).found
