"""The lens model, the camera file, and lens calibration from checkerboard photos."""

import json
import struct

import cv2
import numpy as np
import pytest

from pbpf_lab.camera import (
    MIN_PHOTOS,
    CameraModel,
    board_points_m,
    board_sheet,
    calibrate_lens,
    find_board,
    load_camera_model,
    parse_pattern,
    png_bytes,
)
from pbpf_lab.errors import CalibrationError
from pbpf_lab.floor import FloorMap

SIZE = (320, 240)
K = [[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]]


def lens(*dist):
    return CameraModel(K, [*dist, *[0.0] * (5 - len(dist))], SIZE)


def test_distortion_is_opencvs_formula():
    cam = lens(-0.3, 0.05, 0.001, -0.002, 0.01)
    k1, k2, p1, p2, k3 = cam.dist_coeffs
    x, y = 0.4, -0.3  # normalised coordinates of an ideal pixel
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    ideal = [[300 * x + 159.5, 300 * y + 119.5]]
    assert cam.distort_points(ideal)[0] == pytest.approx([300 * xd + 159.5, 300 * yd + 119.5])


@pytest.mark.parametrize("k1", [-0.3, -0.1, 0.0, 0.15])
def test_undistort_inverts_distort_over_the_frame(k1):
    cam = lens(k1, 0.02, 0.0005, -0.0005)
    rng = np.random.default_rng(int(100 * abs(k1)))
    ideal = rng.uniform((0, 0), SIZE, (200, 2))
    seen = cam.distort_points(ideal)
    assert np.abs(cam.undistort_points(seen) - ideal).max() < 1e-4
    if k1 < 0:  # barrel: the frame's edges are pulled towards the centre
        c = np.array([159.5, 119.5])
        far = np.linalg.norm(ideal - c, axis=1) > 100
        assert np.all(
            np.linalg.norm(seen - c, axis=1)[far] < np.linalg.norm(ideal - c, axis=1)[far]
        )


def test_a_lens_without_distortion_changes_nothing():
    cam = lens()
    p = np.array([[3.0, 4.0], [300.0, 200.0]])
    assert not cam.has_distortion
    assert np.array_equal(cam.undistort_points(p), p) and np.array_equal(cam.distort_points(p), p)
    assert cam.undistort_points([]).shape == (0, 2)


def test_another_resolution_of_the_same_view():
    cam = lens(-0.2)
    big = cam.for_image_size((640, 480))
    p = np.array([[10.0, 20.0], [300.0, 200.0]])
    # The same ray at twice the resolution: pixel centres at integers, edges at -0.5.
    got = big.undistort_points((p + 0.5) * 2 - 0.5)
    assert np.abs(got - ((cam.undistort_points(p) + 0.5) * 2 - 0.5)).max() < 1e-6
    assert big.calibration["scaled_from"] == [320, 240]
    with pytest.raises(CalibrationError, match="aspect ratio"):
        cam.for_image_size((640, 360))
    with pytest.raises(CalibrationError, match="320 x 240"):
        cam.check_frame((480, 640))


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(camera_matrix=[[1, 0], [0, 1]]), "3 x 3"),
        (dict(camera_matrix=[[float("nan"), 0, 1], [0, 1, 1], [0, 0, 1]]), "NaN"),
        (dict(camera_matrix=[[-300, 0, 1], [0, 300, 1], [0, 0, 1]]), "fx, fy > 0"),
        (dict(dist_coeffs=[0.1, 0.2, 0.3]), "4, 5, 8, 12, 14"),
        (dict(dist_coeffs=[0.1, 0, 0, float("inf")]), "NaN or infinite"),
        (dict(image_size=(320,)), "width, height"),
        (dict(image_size=(0, 240)), "image width"),
    ],
)
def test_a_model_that_is_none_is_refused(kw, message):
    args = dict(camera_matrix=K, dist_coeffs=[0] * 5, image_size=SIZE) | kw
    with pytest.raises(CalibrationError, match=message):
        CameraModel(**args)


def test_camera_file_round_trip(tmp_path):
    cam = CameraModel(K, [-0.21, 0.03, 0.001, 0.0, -0.004], SIZE, 0.12, {"pattern": [9, 6]})
    path = cam.save(tmp_path / "camera.json")
    data = json.loads(path.read_text())
    assert {"camera_matrix", "dist_coeffs", "image_size", "reprojection_error_px"} <= set(data)
    back = load_camera_model(path)
    assert np.array_equal(back.camera_matrix, cam.camera_matrix)
    assert np.array_equal(back.dist_coeffs, cam.dist_coeffs)
    assert back.image_size == SIZE and back.reprojection_error_px == 0.12
    assert back.calibration == {"pattern": [9, 6]}


@pytest.mark.parametrize(
    "text, message",
    [
        ("{not json", "cannot read camera file"),
        ("[1, 2]", "expected a JSON object"),
        ('{"camera_matrix": [[1,0,0],[0,1,0],[0,0,1]]}', "no dist_coeffs, image_size"),
        ('{"kind": "map", "camera_matrix": 1, "dist_coeffs": 1, "image_size": 1}', "not a camera"),
        (
            '{"camera_matrix": [[NaN,0,0],[0,1,0],[0,0,1]], "dist_coeffs": [0,0,0,0], '
            '"image_size": [4, 4]}',
            "NaN",
        ),
        (
            '{"camera_matrix": [[1,0,0],[0,1,0],[0,0,1]], "dist_coeffs": [0,0,0,0], '
            '"image_size": 4}',
            "width, height",
        ),
    ],
)
def test_an_unusable_camera_file_is_one_clear_error(tmp_path, text, message):
    p = tmp_path / "camera.json"
    p.write_text(text)
    with pytest.raises(CalibrationError, match=message):
        load_camera_model(p)


def test_a_missing_or_odd_camera_file(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        load_camera_model(tmp_path / "nope.json")
    with pytest.raises(CalibrationError, match="regular file"):
        load_camera_model(tmp_path)


def board_drawing(pattern=(9, 6), px=12):
    cols, rows = pattern
    squares = (np.indices((rows + 1, cols + 1)).sum(0) % 2 == 1).astype(np.float32)
    board = np.kron(1.0 - squares, np.ones((px, px), np.float32)) * 0.85 + 0.05
    return np.pad(board, px, constant_values=0.9)


def board_photos(cam, n, rng, square_m=0.02, pattern=(9, 6)):
    """Photos of a board (9 x 6 inner corners, 2 cm squares) through ``cam``, blurred and
    noisy, each with the board wholly in view."""
    cols, rows = pattern
    board = board_drawing(pattern)
    inner = board_points_m(pattern, square_m)[:, :2] + 2 * square_m
    centre = np.array([(cols + 3) * square_m / 2, (rows + 3) * square_m / 2, 0.0])
    photos = []
    while len(photos) < n:
        axis = rng.normal(size=3) * (1, 1, 0.3)
        rvec = axis / np.linalg.norm(axis) * np.deg2rad(rng.uniform(10, 35))
        ray = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.2, 0.2), 1.0])
        tvec = rng.uniform(0.35, 0.5) * ray / np.linalg.norm(ray) - cv2.Rodrigues(rvec)[0] @ centre
        fm = FloorMap.from_pose(cam, rvec, tvec)
        seen = fm.to_pixels(inner)
        if np.all(seen > 8) and np.all(seen < np.array(cam.image_size) - 8):
            img = fm.render_floor(board, square_m / 12, fill=0.55)
            img = cv2.GaussianBlur(img, (0, 0), 0.6) + rng.normal(0, 0.01, img.shape)
            photos.append(np.clip(img, 0, 1).astype(np.float32))
    return photos


def test_calibration_recovers_a_known_lens():
    rng = np.random.default_rng(3)
    truth = lens(-0.25)
    photos = board_photos(truth, 8, rng)
    blank = np.full((SIZE[1], SIZE[0]), 0.5, np.float32)
    cal = calibrate_lens([*photos, blank], (9, 6), 0.02)
    assert len(cal.used) == 8 and cal.rejected == (("photo 9", "no 9x6 board found"),)
    assert "photo 9 (no 9x6 board found)" in cal.reason
    k, d = cal.camera.camera_matrix, cal.camera.dist_coeffs
    assert k[0, 0] == pytest.approx(300, rel=0.01) and k[1, 1] == pytest.approx(300, rel=0.01)
    assert k[0, 2] == pytest.approx(159.5, abs=2) and k[1, 2] == pytest.approx(119.5, abs=2)
    assert d[0] == pytest.approx(-0.25, abs=0.03)
    assert cal.reprojection_error_px < 0.2 and len(cal.per_photo_error_px) == 8
    # What matters: the fitted lens undoes the true one across the frame.
    ideal = rng.uniform((20, 20), (300, 220), (100, 2))
    assert np.abs(cal.camera.undistort_points(truth.distort_points(ideal)) - ideal).max() < 0.5
    meta = cal.camera.calibration
    assert meta["pattern"] == [9, 6] and meta["photos_rejected"][0]["photo"] == "photo 9"


def test_too_few_usable_photos_is_an_error_naming_them(tmp_path):
    rng = np.random.default_rng(5)
    photos = board_photos(lens(), MIN_PHOTOS - 1, rng)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((240, 320), 128, np.uint8))
    with pytest.raises(CalibrationError, match=r"2 of 3 photos .* at least 3 .*blank\.png: no 9x6"):
        calibrate_lens([*photos, str(blank)], (9, 6), 0.02)


def test_photos_of_another_size_are_left_out():
    rng = np.random.default_rng(6)
    photos = board_photos(lens(), 3, rng)
    other = cv2.resize(photos[0], (400, 300))
    cal = calibrate_lens([*photos, other], (9, 6), 0.02, names=["a", "b", "c", "d"])
    assert cal.used == ("a", "b", "c")
    assert cal.rejected == (("d", "400 x 300 px, the others 320 x 240 px"),)


def test_find_board_and_patterns():
    photo = np.pad(board_drawing((7, 5), 16), 10, constant_values=0.9)
    corners = find_board(photo, (7, 5))
    assert corners.shape == (35, 2)
    # The corners lie on the drawing's grid (sub-pixel refined: within 0.1 px).
    j, i = np.mgrid[0:5, 0:7]
    grid = np.column_stack([i.ravel(), j.ravel()]) * 16 + 10 + 16 + 16 - 0.5
    got = corners[np.lexsort((corners[:, 0], corners[:, 1]))]
    assert np.abs(got - grid[np.lexsort((grid[:, 0], grid[:, 1]))]).max() < 0.1
    assert find_board(np.full((100, 100), 0.5), (7, 5)) is None
    assert parse_pattern("9x6") == (9, 6) and parse_pattern("9X6") == (9, 6)
    for bad, message in (
        ("9", "COLSxROWS"),
        ("9x", "COLSxROWS"),
        ("1x6", "columns"),
        ("6x6", "square"),
        ("9x600", "rows"),
    ):
        with pytest.raises(CalibrationError, match=message):
            parse_pattern(bad)


def test_board_sheet_prints_to_scale():
    sheet = board_sheet((9, 6), 0.025, dpi=200)
    side = round(0.025 / 0.0254 * 200)
    assert sheet.shape == (9 * side, 12 * side) and sheet.dtype == np.uint8
    assert find_board(sheet, (9, 6)) is not None
    data = png_bytes(sheet, 200)
    k = data.index(b"pHYs")
    ppm_x, ppm_y, unit = struct.unpack(">IIB", data[k + 4 : k + 13])
    assert ppm_x == ppm_y == round(200 / 0.0254) and unit == 1
    assert np.array_equal(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED), sheet)
