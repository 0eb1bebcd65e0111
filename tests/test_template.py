import cv2
import numpy as np
import pytest

from pbpf_lab.errors import TemplateError
from pbpf_lab.scene import SceneSettings, synthesize_scene
from pbpf_lab.template import ROTATIONS_DEG, bundled_template, disk_template, make_template

CLEAN = SceneSettings(noise_sigma=0.005, gradient=0, texture_amplitude=0.01)


def rotate(a, deg):
    k = a.shape[0] // 2
    m = cv2.getRotationMatrix2D((k, k), deg, 1.0)
    return cv2.warpAffine(np.ascontiguousarray(a), m, a.shape[::-1], flags=cv2.INTER_LINEAR)


def test_paper_rotations_are_18_angles_without_360():
    assert ROTATIONS_DEG == tuple(range(0, 360, 20)) and len(ROTATIONS_DEG) == 18


def test_disk_template_area_and_radius():
    t = disk_template(10.0)
    assert t.area_px == pytest.approx(np.pi * 100, rel=2e-3)
    assert t.radius_px == pytest.approx(10.0, abs=0.02)
    assert t.size_px % 2 == 1 and t.rotations.shape == (18, t.size_px, t.size_px)
    assert t.contrast == pytest.approx(0.25 - 0.62)


def test_template_from_image_finds_support_levels_and_centre():
    s = synthesize_scene([(31.6, 30.3, 12)], shape=(64, 64), settings=CLEAN, rng=4)
    t = make_template(s.image)
    assert t.radius_px == pytest.approx(12, abs=0.3)
    assert t.floor_level == pytest.approx(0.62, abs=0.02)
    assert t.obstacle_level == pytest.approx(0.25, abs=0.02)
    k = t.centre_px
    yy, xx = np.mgrid[: t.size_px, : t.size_px]
    w = t.support.astype(float)
    assert (w * xx).sum() / w.sum() == pytest.approx(k, abs=0.05)  # re-centred on the centroid
    assert (w * yy).sum() / w.sum() == pytest.approx(k, abs=0.05)
    # The bright marking is a hole of the thresholded disk: filled, the support is solid.
    assert (t.support[(xx - k) ** 2 + (yy - k) ** 2 < 100] > 0.99).all()


def test_rotation_average_is_rotation_invariant_where_one_view_is_not():
    s = synthesize_scene([(32, 32, 14)], shape=(64, 64), settings=CLEAN, rng=5)
    t = make_template(s.image)
    one = t.rotations[0]
    assert np.abs(rotate(one, 90) - one).max() > 0.3  # the marking moved
    k = t.centre_px
    yy, xx = np.mgrid[: t.size_px, : t.size_px]
    inner = (xx - k) ** 2 + (yy - k) ** 2 < 12**2  # off the edge, where warping blurs
    assert np.abs(rotate(one, 90) - one)[inner].max() > 0.3
    assert np.abs(rotate(t.image, 10) - t.image)[inner].max() < 0.05  # the average barely changes
    np.testing.assert_allclose(t.image, t.rotations.mean(axis=0), atol=1e-6)


def test_bright_obstacles_on_a_dark_floor():
    st = SceneSettings(
        floor_level=0.2, obstacle_level=0.8, marking_level=0.5, noise_sigma=0.005, gradient=0
    )
    t = make_template(synthesize_scene([(32, 32, 12)], shape=(64, 64), settings=st, rng=0).image)
    assert t.contrast > 0.5 and t.radius_px == pytest.approx(12, abs=0.3)


def test_scaled_template():
    t = disk_template(10.0)
    assert t.scaled(0.9).radius_px == pytest.approx(9.0, abs=0.05)
    assert t.scaled(1.0) is t


def test_bundled_template_is_the_maps_obstacle():
    t = bundled_template()
    assert t.radius_px == pytest.approx(19.779, abs=0.2) and t.contrast < -0.3


@pytest.mark.parametrize(
    "image, match",
    [
        (np.full((40, 40), 0.5), "no contrast"),
        (np.random.default_rng(0).normal(0.5, 0.01, (40, 40)), "no contrast"),
        (np.pad(np.zeros((30, 30)), ((0, 10), (5, 5)), constant_values=0.6), "border"),
        (np.zeros((3, 3)), "too small"),
    ],
)
def test_unusable_templates_raise(image, match):
    with pytest.raises(TemplateError, match=match):
        make_template(image)


def test_template_file_errors_are_template_errors(tmp_path):
    with pytest.raises(TemplateError, match="not found"):
        make_template(tmp_path / "none.png")
    with pytest.raises(TemplateError):
        disk_template(-3)
    with pytest.raises(TemplateError, match="contrast"):
        disk_template(5, obstacle_level=0.5, floor_level=0.5)
