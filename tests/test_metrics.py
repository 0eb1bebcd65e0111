import numpy as np
import pytest

from pbpf_lab.metrics import (discrimination_capability, location_error, match_obstacles,
                              radius_error, score)


def test_dc_by_hand():
    c = np.zeros((50, 50))
    c[10, 10], c[30, 30] = 2.0, 1.0          # two targets
    c[45, 5] = -0.5                          # background, negative: |c| counts
    c[10, 13] = 1.9                          # inside target 0's support: not background
    per, dc = discrimination_capability(c, [(10, 10, 4), (30, 30, 4)])
    np.testing.assert_allclose(per, [1 - 0.25 / 4, 1 - 0.25 / 1])
    assert dc == pytest.approx(0.75)         # the weakest target
    per, dc = discrimination_capability(c, [(10, 10, 2)])  # (10, 13) is now background
    assert dc == pytest.approx(1 - 1.9 ** 2 / 4)


def test_dc_false_alarm_and_no_target():
    c = np.zeros((20, 20))
    c[5, 5], c[15, 15] = 1.0, 1.5
    assert discrimination_capability(c, [(5, 5, 2)])[1] < 0    # background beats the target
    per, dc = discrimination_capability(c, np.zeros((0, 3)))
    assert per.size == 0 and np.isnan(dc)


def test_le_re_by_hand():
    truth = [(10, 10, 5), (40, 40, 6)]
    det = [(13, 14, 5.5), (40, 41, 5)]
    assert location_error(det, truth) == pytest.approx((5 + 1) / 2)   # eq. 13
    assert radius_error(det, truth) == pytest.approx((0.5 + 1) / 2)   # eq. 14


def test_matching_is_one_to_one_and_gated():
    truth = [(0, 0, 5), (10, 0, 5)]
    det = [(9, 0, 5), (1, 0, 5), (100, 100, 5)]
    m = match_obstacles(det, truth)
    assert sorted(m.pairs.tolist()) == [[0, 1], [1, 0]] and m.false.tolist() == [2]
    s = score(det, truth)
    assert (s.missed, s.false, s.le_px) == (0, 1, 1.0)
    far = score([(20, 0, 5)], truth)          # 10 px away from the nearest: beyond a radius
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
        t = np.column_stack([rng.uniform(-3, w + 3, 4), rng.uniform(-3, h + 3, 4),
                             rng.uniform(0.5, 12, 4)])
        yy, xx = np.mgrid[:h, :w]
        d2 = [(xx - x) ** 2 + (yy - y) ** 2 for x, y, _ in t]
        outside = np.all([d > r * r for d, r in zip(d2, t[:, 2])], axis=0)
        cb = float(np.abs(c[outside]).max()) if outside.any() else 0.0
        ct = np.array([c[d <= max(0.5 * r, 1.0) ** 2].max() if (d <= max(0.5 * r, 1.0) ** 2)
                       .any() else np.nan for d, r in zip(d2, t[:, 2])], dtype=float)
        per, _ = discrimination_capability(c, t)
        np.testing.assert_allclose(per, 1 - cb ** 2 / ct ** 2, rtol=1e-6)
