"""The detector through what a webcam does to a frame (issue 18): exposure, polarity, blur,
floor markings and shapes that are no obstacles, colour. Small scenes of the conditions
``benchmarks/bench_webcam.py`` measures at length (where a detector of the template's grey
levels, a fixed design blur and no shape tests missed or invented obstacles)."""

import cv2
import numpy as np
import pytest

from pbpf_lab.colour import LUMA, frame_projection, separating_projection
from pbpf_lab.detection import DetectionSettings, Detector, detect
from pbpf_lab.gmf import floor_statistics
from pbpf_lab.metrics import score
from pbpf_lab.probe import probe_frame
from pbpf_lab.scene import SceneSettings, synthesize_scene
from pbpf_lab.template import bundled_template, disk_template, make_template

R = 19.8
OBS = np.array([(60.3, 60.6, R), (150.1, 62.4, 0.95 * R), (105.7, 140.2, R), (210.4, 150.8, R)])
SHAPE = (200, 270)


def scene(rng=0, **kw):
    return synthesize_scene(OBS, SHAPE, rng=rng, settings=SceneSettings(**kw))


def found(d, truth=OBS):
    s = score(d.obstacles_px, truth)
    return s.missed, s.false, s.le_px


@pytest.mark.parametrize("exposure", [0.4, 0.6, 1.4])
def test_a_darker_or_brighter_room_gives_the_same_obstacles(exposure):
    """Every level times ``exposure`` (saturating at 1): the filter is the template's
    contrast against its own floor carried to this floor's level, so the same obstacles are
    found as well (a filter of the template's grey levels against the frame's floor put its
    peaks 0.4 px off at x0.5 and missed a third at x0.4 in the benchmark)."""
    base = scene()
    dim = np.clip(base.image * exposure, 0, 1)
    d = detect(dim)
    missed, false, le = found(d)
    assert (missed, false) == (0, 0) and le < 0.3
    assert d.design.gain == pytest.approx(exposure, rel=0.12)
    ref = detect(base.image)
    np.testing.assert_allclose(
        np.sort(d.obstacles_px[:, 0]), np.sort(ref.obstacles_px[:, 0]), atol=0.3
    )


def test_bright_obstacles_with_the_dark_template_give_none_and_say_what_to_pass():
    img = scene(obstacle_level=0.9, marking_level=0.1, floor_level=0.25).image
    d = detect(img)
    assert d.n_obstacles == 0 and d.outcome == "none"
    assert 'polarity="bright"' in d.reason and "--bright-obstacles" in d.reason
    b = detect(img, settings=DetectionSettings(polarity="bright"))
    missed, false, le = found(b)
    assert (missed, false) == (0, 0) and le < 0.3 and b.design.polarity == "bright"
    # A dark scene is not taken for a bright one by the bright filter either.
    dark = detect(scene().image, settings=DetectionSettings(polarity="bright"))
    assert dark.n_obstacles == 0 and 'polarity="dark"' in dark.reason


@pytest.mark.parametrize("blur", [2.0, 3.0])
def test_a_defocused_camera_is_measured_and_the_filter_designed_for_it(blur):
    """A filter designed for a fixed 1 px more blur than the template's missed every obstacle
    at a defocus of 3 px in the benchmark. The probe measures the edges' blur; the filter is
    designed for it beyond the template's own."""
    d = detect(scene(blur_sigma_px=blur, rng=2).image)
    missed, false, le = found(d)
    assert (missed, false) == (0, 0) and le < 0.6
    rel = np.sqrt(max(blur**2 - 0.7**2, 0))  # the template's camera had 0.7 px
    # Designed for twice the variance measured beyond the template's (BLUR_DESIGN_FACTOR).
    assert d.design.blur_px == pytest.approx(np.sqrt(2) * rel, abs=0.8)
    assert "measured on" in d.design.blur_source and "2x its variance" in d.design.blur_source


def test_motion_blur_is_measured_with_its_direction():
    from pbpf_lab.scene import Scene

    img = scene(blur_sigma_px=0.7, noise_sigma=0.0, rng=1).image
    k = np.zeros((19, 19), np.float32)
    cv2.line(k, (2, 9), (16, 9), 1.0, 1)  # 15 px along x
    blurred = cv2.filter2D(img, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)
    blurred += np.random.default_rng(3).normal(0, 0.02, blurred.shape).astype(np.float32)
    d = detect(Scene(np.clip(blurred, 0, 1)))
    missed, false, le = found(d)
    assert (missed, false) == (0, 0) and le < 1.0
    cov = d.design.blur_cov_px2
    assert cov[0, 0] > 3 * cov[1, 1] > 0 or cov[1, 1] < 1.0  # along x, little across
    assert cov[0, 0] > 8  # 15 px of motion: a variance of 15² / 12 = 19 px²


def test_square_boxes_robots_and_tape_are_no_obstacles():
    img = scene(rng=4).image.copy()
    floor = float(np.median(img))
    body = float(np.median(img[55:66, 55:66]))
    box = cv2.boxPoints(((240, 60), (2 * R, 2 * R), 20)).astype(np.int32)
    cv2.fillConvexPoly(img, box, body, cv2.LINE_AA)  # a box of an obstacle's size
    cv2.rectangle(img, (15, 160), (55, 190), body, -1)  # a robot-sized rectangle
    cv2.line(img, (0, 105), (40, 105), body * 0.3, 7, cv2.LINE_AA)  # dark tape
    cv2.line(img, (20, 90), (20, 125), body * 0.3, 7, cv2.LINE_AA)  # ... a cross
    d = detect(cv2.GaussianBlur(img, (0, 0), 0.5))
    missed, false, _ = found(d)
    assert (missed, false) == (0, 0), (d.obstacles_px.round(1).tolist(), d.reason)
    assert "dropped" in d.reason and floor > body


def test_an_obstacle_against_black_tape_is_centred_by_the_edge_that_rises_to_the_floor():
    """A black tape lane along an obstacle's top: the tape, darker than the obstacle, pulls
    the correlation peak towards it (0.9 px here, 1.5-6 px in the benchmark's busiest row);
    the rays into the tape find no rise to the floor, and the circle through the others is
    the obstacle's edge."""
    from pbpf_lab.detection import MIN_DARKER_RAYS

    img = scene(rng=6).image.copy()
    yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
    x0, y0, r0 = OBS[2]
    img[(np.abs(yy - (y0 - r0 - 1)) < 8) & (np.hypot(xx - x0, yy - y0) > r0 + 0.5)] = 0.05
    d = detect(cv2.GaussianBlur(img, (0, 0), 0.7))
    missed, false, _ = found(d)
    assert (missed, false) == (0, 0)
    j = int(np.argmin(np.hypot(*(d.obstacles_px[:, :2] - (x0, y0)).T)))
    peak = d.peaks.xy_px[j]
    assert np.hypot(*(peak - (x0, y0))) > 0.6  # pulled by the tape
    assert np.hypot(*(d.obstacles_px[j, :2] - (x0, y0))) < 0.2
    assert d.radii.edge_darker[j] >= MIN_DARKER_RAYS
    others = np.arange(len(OBS)) != j
    assert (d.radii.edge_darker[others] < MIN_DARKER_RAYS).all()  # a clean floor's none


def test_an_empty_floors_markings_are_left_out_of_its_statistics():
    """Tape on the empty floor, given as the background: its pixels are not floor grain, and
    the floor's variance is the carpet's, not the tape's."""
    empty = synthesize_scene([], SHAPE, rng=5).image.copy()
    cv2.line(empty, (0, 100), (269, 100), 0.05, 9)
    t = bundled_template()
    raw = floor_statistics(empty, empty=True)
    masked = floor_statistics(empty, t, empty=True)
    assert 0.85 < masked.kept_fraction < 0.97 and raw.kept_fraction == 1
    assert masked.variance < 0.5 * raw.variance
    clean = floor_statistics(synthesize_scene([], SHAPE, rng=5).image, t, empty=True)
    assert clean.kept_fraction == 1  # a carpet alone keeps every pixel


def test_a_colour_template_sees_the_frame_through_fishers_projection():
    """Orange pucks on a beige floor differ in luma by a tenth of the range, in blue by a
    third. A template photographed in colour carries the projection that separates them
    best; a gray template with a colour frame takes the frame's own."""
    orange, beige = np.array([0.95, 0.55, 0.2]), np.array([0.8, 0.72, 0.56])
    rng = np.random.default_rng(6)
    gray = scene(obstacle_level=1.0, marking_level=1.0, floor_level=0.0, gradient=0.0, rng=6)
    cover = np.clip(gray.image, 0, 1)[..., None]  # 1 on the obstacles, 0 on the floor
    rgb = beige + cover * (orange - beige) + rng.normal(0, 0.02, (*SHAPE, 3))
    rgb = np.clip(rgb, 0, 1).astype(np.float32)
    crop = rgb[60 - 32 : 60 + 33, 60 - 32 : 60 + 33]
    t = make_template(crop)
    assert t.projection is not None and t.projection.gain > 2
    assert abs((orange - beige) @ LUMA) < 0.12  # little luma contrast indeed
    d = detect(rgb, t)
    missed, false, le = found(d)
    assert (missed, false) == (0, 0) and le < 0.3 and d.design.projection is t.projection
    auto = detect(rgb)  # the bundled gray template: the frame's own projection
    assert found(auto)[:2] == (0, 0) and auto.design.projection is not None
    assert detect(rgb, settings=DetectionSettings(colour="luma")).n_obstacles < len(OBS)
    with pytest.raises(Exception, match="colour frame"):
        Detector(t).detect(gray.image)
    assert separating_projection(np.full((20, 20, 3), 0.5)) is None  # nothing to separate
    assert frame_projection(np.repeat(scene().image[..., None], 3, 2), dark=True) is None


def test_the_probe_finds_the_obstacles_size_and_small_dark_spots_do_not_set_it():
    p = probe_frame(scene(rng=7).image, (10, 60), dark=True, min_strength=0.08)
    assert p.n_disks >= 3 and p.radius_px == pytest.approx(R, abs=1.0)
    spots = synthesize_scene(
        [(40 + 30 * i, 40 + 30 * j, 5) for i in range(7) for j in range(5)], SHAPE, rng=8
    )
    # Dark spots a quarter of the obstacles' size, everywhere (as a grainy floor's): outside
    # the sizes searched (half to three times the template's), they do not set the size.
    d = detect(spots.image)
    assert d.design.radius_px == pytest.approx(bundled_template().radius_px, rel=0.02)


def test_a_template_with_its_scale_and_a_disk_without_one():
    t = bundled_template()
    assert t.metres_per_px == pytest.approx(1.74 / 640)
    assert t.blur_cov_px2 is not None and 0.3 < t.blur_cov_px2[0, 0] < 2.0
    disk = disk_template(10.0)
    assert disk.metres_per_px is None and disk.scaled(2.0).metres_per_px is None
    assert t.scaled(2.0).metres_per_px == pytest.approx(t.metres_per_px / 2)
    carried = t.on_floor(0.31, gain=0.5, flip=True)
    assert carried.contrast == pytest.approx(-0.5 * t.contrast)
    cov = np.array([[9.0, 0.0], [0.0, 1.0]])
    wide = disk_template(10.0).blurred(cov)
    sx = np.abs(np.diff(wide.image, axis=1)).max()
    sy = np.abs(np.diff(wide.image, axis=0)).max()
    assert sy > 1.5 * sx  # blurred three times as much along x as along y
