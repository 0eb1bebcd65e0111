"""Printed ArUco markers: found in a frame, they give the floor's homography."""

import json

import cv2
import numpy as np
import pytest

from pbpf_lab.camera import CameraModel
from pbpf_lab.errors import CalibrationError
from pbpf_lab.floor import FloorMap
from pbpf_lab.markers import (
    MarkerLayout,
    find_markers,
    floor_from_markers,
    marker_floor,
    marker_sheet,
    read_marker_layout,
)

SIZE = (480, 360)
LAYOUT = MarkerLayout.at_corners(0.8, 0.6, side_m=0.07)


def view(tilt_deg=12.0, k1=0.0, spin_deg=0.0):
    """A frame of the layout's markers on a white floor, seen by a pitched (and spun) camera."""
    cam = CameraModel([[420.0, 0, 239.5], [0, 420.0, 179.5], [0, 0, 1]], [k1, 0, 0, 0, 0], SIZE)
    r = cv2.Rodrigues(np.array([np.deg2rad(tilt_deg), 0.0, 0.0]))[0]
    r = cv2.Rodrigues(np.array([0.0, 0.0, np.deg2rad(spin_deg)]))[0] @ r
    centre = np.array([0.4, 0.3, 0.0]) - 1.0 * (r.T @ [0, 0, 1.0])
    truth = FloorMap.from_pose(cam, cv2.Rodrigues(r)[0], -r @ centre)
    drawing = np.pad(marker_floor(LAYOUT, 0.001), 100, constant_values=1.0)
    frame = truth.render_floor(drawing, 0.001, origin_m=(-0.1, -0.1), fill=1.0)
    noisy = frame + np.random.default_rng(0).normal(0, 0.01, frame.shape)
    return np.clip(noisy, 0, 1).astype(np.float32), truth, cam


def floor_error(fm, truth):
    xy = np.random.default_rng(1).uniform((0, 0), (0.8, 0.6), (200, 2))
    return np.hypot(*(fm.to_floor(truth.to_pixels(xy)) - xy).T).max()


@pytest.mark.parametrize("tilt, k1, spin", [(0, 0, 0), (15, 0, 0), (10, -0.25, 0), (5, 0, 10)])
def test_markers_give_the_floor_to_a_millimetre(tilt, k1, spin):
    frame, truth, cam = view(tilt, k1, spin)
    fm = floor_from_markers(frame, LAYOUT, cam)
    assert fm.source == "markers" and len(fm.marker_quads_px) == 4
    assert len(fm.points) == 20  # four centres and their sixteen corners
    assert floor_error(fm, truth) < 0.001
    assert "markers 0, 1, 2, 3 (20 points" in fm.detail


def test_corners_are_found_where_the_markers_edges_are():
    errors = []
    for args in ((0, 0, 0), (15, 0, 0), (5, 0, 10)):
        frame, truth, _ = view(*args)
        for i, quad in find_markers(frame).items():
            errors.append(quad - truth.to_pixels(LAYOUT.corners_m(i)))
    e = np.array(errors)
    assert len(e) == 12
    assert np.abs(e.mean(axis=(0, 1))).max() < 0.1  # no bias either way
    assert np.sqrt((e**2).mean()) < 0.25


def test_without_the_lens_a_barrel_is_not_undone():
    frame, truth, cam = view(0, -0.25)
    assert floor_error(floor_from_markers(frame, LAYOUT), truth) > 0.003


def test_three_markers_still_fix_the_floor_and_two_do_not():
    frame, truth, cam = view(10)
    three = MarkerLayout({i: LAYOUT.centres_m[i] for i in (0, 1, 2)}, LAYOUT.side_m)
    fm = floor_from_markers(frame, three, cam)
    assert len(fm.points) == 15 and floor_error(fm, truth) < 0.004
    # The fourth marker's corner is extrapolated: all four do better.
    assert floor_error(floor_from_markers(frame, LAYOUT, cam), truth) < floor_error(fm, truth)
    hidden = frame.copy()
    for i in (1, 3):  # two markers covered
        q = truth.to_pixels(LAYOUT.corners_m(i)).astype(np.int32)
        cv2.fillConvexPoly(hidden, q, 1.0)
    with pytest.raises(CalibrationError, match=r"2 of the layout's 4 markers .*not found: 1, 3"):
        floor_from_markers(hidden, LAYOUT, cam)


def test_a_frame_without_markers_names_them():
    with pytest.raises(CalibrationError, match="0 of the layout's 4 .*not found: 0, 1, 2, 3"):
        floor_from_markers(np.full((360, 480), 0.6, np.float32), LAYOUT)


def test_layout_file(tmp_path):
    p = tmp_path / "markers.json"
    p.write_text(json.dumps(LAYOUT.to_dict()))
    back = read_marker_layout(p)
    assert back == LAYOUT and back.centres_m[2] == (0.765, 0.565)
    for text, message in [
        ('{"markers": {"0": [0, 0], "1": [1, 0]}}', "at least 3"),
        ('{"markers": {"0": [0, 0], "1": [1, 0], "99": [1, 1]}}', "marker id"),
        ('{"markers": {"0": [0, 0], "1": [1, 0], "2": [1]}}', r"marker 2: its centre"),
        ('{"markers": {"0": [0, 0], "1": [1, 0], "2": [1, NaN]}}', "marker 2 y"),
        (
            '{"markers": {"0": [0, 0], "1": [1, 0], "2": [1, 1]}, "dictionary": "X"}',
            "unknown ArUco dictionary",
        ),
        ('{"markers": {"0": [0, 0], "1": [1, 0], "2": [1, 1]}, "side_m": 0}', "side_m"),
        ("[]", "expected"),
        ("{", "cannot read marker layout"),
    ]:
        p.write_text(text)
        with pytest.raises(CalibrationError, match=message):
            read_marker_layout(p)


def test_the_printed_sheet_holds_the_markers_at_their_size():
    sheet = marker_sheet(LAYOUT, dpi=150)
    found = find_markers(sheet)
    assert sorted(found) == [0, 1, 2, 3]
    side_px = np.hypot(*(found[0][1] - found[0][0]))
    assert side_px == pytest.approx(0.07 / 0.0254 * 150, abs=1.5)
