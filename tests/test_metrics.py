import numpy as np
import pytest

from pbpf_lab.errors import InputError
from pbpf_lab.metrics import (
    discrimination_capability,
    location_error,
    match_obstacles,
    radius_error,
    score,
)


def test_dc_by_hand():
    c = np.zeros((50, 50))
    c[10, 10], c[30, 30] = 2.0, 1.0  # two targets
    c[45, 5] = -0.5  # background, negative: |c| counts
    c[10, 13] = 1.9  # inside target 0's support: not background
    per, dc = discrimination_capability(c, [(10, 10, 4), (30, 30, 4)])
    np.testing.assert_allclose(per, [1 - 0.25 / 4, 1 - 0.25 / 1])
    assert dc == pytest.approx(0.75)  # the weakest target
    per, dc = discrimination_capability(c, [(10, 10, 2)])  # (10, 13) is now background
    assert dc == pytest.approx(1 - 1.9**2 / 4)


def test_dc_false_alarm_and_no_target():
    c = np.zeros((20, 20))
    c[5, 5], c[15, 15] = 1.0, 1.5
    assert discrimination_capability(c, [(5, 5, 2)])[1] < 0  # background beats the target
    per, dc = discrimination_capability(c, np.zeros((0, 3)))
    assert per.size == 0 and np.isnan(dc)


def test_le_re_by_hand():
    truth = [(10, 10, 5), (40, 40, 6)]
    det = [(13, 14, 5.5), (40, 41, 5)]
    assert location_error(det, truth) == pytest.approx((5 + 1) / 2)  # eq. 13
    assert radius_error(det, truth) == pytest.approx((0.5 + 1) / 2)  # eq. 14


def test_matching_is_one_to_one_and_gated():
    truth = [(0, 0, 5), (10, 0, 5)]
    det = [(9, 0, 5), (1, 0, 5), (100, 100, 5)]
    m = match_obstacles(det, truth)
    assert sorted(m.pairs.tolist()) == [[0, 1], [1, 0]] and m.false.tolist() == [2]
    s = score(det, truth)
    assert (s.missed, s.false, s.le_px) == (0, 1, 1.0)
    far = score([(20, 0, 5)], truth)  # 10 px away from the nearest: beyond a radius
    assert (far.missed, far.false) == (2, 1) and np.isnan(far.le_px)
    assert score([(20, 0, 5)], truth, gate_px=11).missed == 1


def test_score_without_detections():
    s = score(np.zeros((0, 3)), [(5, 5, 2)])
    assert (s.missed, s.false, s.n_detected) == (1, 0, 0) and np.isnan(s.re_px)
    assert set(s.to_dict()) == {"n_true", "n_detected", "missed", "false", "le_px", "re_px", "dc"}


def test_dc_against_its_definition_on_random_planes():
    """c_t: the largest c within half a radius of each centre; c_b: the largest |c| at the
    pixels whose centre is outside every disk. Written out with masks over random planes
    and random, overlapping and partly outside targets."""
    rng = np.random.default_rng(12)
    for _ in range(40):
        h, w = rng.integers(8, 60, size=2)
        c = rng.normal(size=(h, w)).astype(np.float32)  # the planes are float32
        t = np.column_stack(
            [rng.uniform(-3, w + 3, 4), rng.uniform(-3, h + 3, 4), rng.uniform(0.5, 12, 4)]
        )
        yy, xx = np.mgrid[:h, :w]
        d2 = [(xx - x) ** 2 + (yy - y) ** 2 for x, y, _ in t]
        outside = np.all([d > r * r for d, r in zip(d2, t[:, 2], strict=True)], axis=0)
        cb = float(np.abs(c[outside]).max()) if outside.any() else 0.0
        ct = np.array(
            [
                c[d <= max(0.5 * r, 1.0) ** 2].max()
                if (d <= max(0.5 * r, 1.0) ** 2).any()
                else np.nan
                for d, r in zip(d2, t[:, 2], strict=True)
            ],
            dtype=float,
        )
        per, _ = discrimination_capability(c, t)
        np.testing.assert_allclose(per, 1 - cb**2 / ct**2, rtol=1e-6)


def _tile_absmax(c, tile):
    h, w = c.shape
    return np.array(
        [
            [np.abs(c[i : i + tile, j : j + tile]).max() for j in range(0, w, tile)]
            for i in range(0, h, tile)
        ],
        dtype=np.float32,
    )


def test_dc_from_the_planes_tiles_equals_the_whole_plane_scan():
    """With the tiles' largest |c| given, DC is the same number, to the bit, as the scan of
    the whole plane: random planes and tile sides that do not divide them, targets on pixel
    centres (the disks' edges through pixel centres), partly outside, overlapping, of radius
    0 or without one (NaN), and a background whose maximum sits in a tile a disk touches."""
    rng = np.random.default_rng(21)
    for trial in range(200):
        h, w = rng.integers(5, 70, size=2)
        c = rng.normal(size=(h, w)).astype(np.float32)
        n = int(rng.integers(1, 6))
        t = np.column_stack(
            [rng.uniform(-5, w + 5, n), rng.uniform(-5, h + 5, n), rng.uniform(0, 20, n)]
        )
        if trial % 3 == 0:
            t = np.round(t)
        if trial % 7 == 0:
            t[0, 2] = np.nan
        if trial % 11 == 0:  # the background's maximum right beside a disk
            x, y, r = int(np.clip(t[-1, 0], 0, w - 1)), int(np.clip(t[-1, 1], 0, h - 1)), 3.0
            t[-1, 2] = r
            c[y, min(x + 4, w - 1)] = 50.0
        for tile in (1, 3, 8):
            plain = discrimination_capability(c, t)
            tiled = discrimination_capability(c, t, tile_absmax=_tile_absmax(c, tile), tile_px=tile)
            np.testing.assert_array_equal(tiled[0], plain[0])
            np.testing.assert_array_equal(tiled[1], plain[1])


def test_dc_tiles_default_to_the_correlations_side():
    import inspect

    from pbpf_lab.correlation import TILE_PX

    default = inspect.signature(discrimination_capability).parameters["tile_px"].default
    assert default == TILE_PX


def test_dc_refuses_tiles_of_another_plane():
    c = np.zeros((20, 30), np.float32)
    with pytest.raises(InputError, match="does not tile"):
        discrimination_capability(c, [(5, 5, 2)], tile_absmax=np.zeros((2, 3)), tile_px=8)
    with pytest.raises(InputError, match="does not tile"):
        discrimination_capability(c, [(5, 5, 2)], tile_absmax=np.zeros((3, 4)), tile_px=0)
