import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbpf_lab.detection import Detection, DetectionSettings, Detector, detect
from pbpf_lab.errors import ImageError, SettingsError, TemplateError
from pbpf_lab.maps import data_path, paper_map
from pbpf_lab.metrics import score
from pbpf_lab.radius import cap_area, estimate_radii
from pbpf_lab.scene import SceneSettings, synthesize_scene
from pbpf_lab.workspace import Workspace


def test_cap_area():
    assert cap_area(2.0, 0.0) == pytest.approx(2 * np.pi)
    assert cap_area(2.0, 2.0) == pytest.approx(0.0)
    assert cap_area(2.0, -2.0) == pytest.approx(4 * np.pi)
    # A cap at a = r/2: r^2 (pi/3) - (r/2) (r sqrt(3)/2)
    assert cap_area(1.0, 0.5) == pytest.approx(np.pi / 3 - np.sqrt(3) / 4)


CLEAN = SceneSettings(noise_sigma=0.01, gradient=0.0)


@pytest.mark.parametrize("d", [40.0, 36.0, 32.0])
def test_overlapping_pair_radii_with_and_without_the_cap_given_back(d):
    r = 19.779
    s = synthesize_scene([(60, 60, r), (60 + d, 60, r)], shape=(120, 160), settings=CLEAN, rng=1)
    centres = np.array([[60, 60], [60 + d, 60]])
    full = estimate_radii(s.image, centres, r)
    np.testing.assert_allclose(full.radius_px, r, atol=0.3)
    half = estimate_radii(s.image, centres, r, give_back_overlap=False)
    a = d / 2
    lost = cap_area(r, a) if d < 2 * r else 0.0  # each disk loses its cap beyond the axis
    np.testing.assert_allclose(half.area_px, np.pi * r**2 - lost, rtol=0.015)
    assert half.area_px.sum() == pytest.approx(2 * (np.pi * r**2 - lost), rel=0.005)


@pytest.mark.parametrize("window_frac", [1.1, 1.2, 1.6, 3.0])
def test_radii_hold_for_every_window_the_settings_allow(window_frac):
    # The support box is 1.25 radii: a window narrower than that once let the compiled
    # kernel write past its mask (a heap corruption, or radii of truncated supports).
    r = 19.779
    s = synthesize_scene(
        [(60, 60, r), (96, 60, r), (60, 98, r)], shape=(150, 150), settings=CLEAN, rng=3
    )
    centres = np.array([[60, 60], [96, 60], [60, 98]])
    got = estimate_radii(s.image, centres, r, window_frac=window_frac)
    np.testing.assert_allclose(got.radius_px, r, atol=0.3)


@pytest.mark.parametrize(
    "kw", [{"window_frac": 0.0}, {"window_frac": float("nan")}, {"smooth_sigma_px": -1.0}]
)
def test_radii_refuse_bad_settings(kw):
    with pytest.raises(SettingsError):
        estimate_radii(np.zeros((20, 20)), np.array([[10, 10]]), 5.0, **kw)


def test_bundled_map_meets_the_targets():
    m = paper_map("map4")  # holds the smallest table radius, 17.8 px
    d = detect(m.image_path)
    s = score(d.obstacles_px, m.truth_px, d.plane)
    assert (s.missed, s.false) == (0, 0)
    assert s.le_px < 0.5 and s.re_px < 0.5 and d.dc > 0.9
    assert d.outcome == "detected"
    assert d.obstacles_m == pytest.approx(d.obstacles_px * d.metres_per_px)


def test_background_radius_and_template_variants_agree():
    m = paper_map("map0")
    base = detect(m.image_path)
    for d in (
        detect(m.image_path, background=data_path("floor.png")),
        detect(m.image_path, radius_px=19.8),
        detect(m.image_path, data_path("template.png")),
    ):
        s = score(d.obstacles_px, m.truth_px)
        assert (s.missed, s.false) == (0, 0) and s.le_px < 0.5 and s.re_px < 0.5
    again = base.detector.detect(base.image)  # a stream: the detector keeps its filter
    np.testing.assert_allclose(again.obstacles_px, base.obstacles_px)
    assert "design" in base.timings_s and "design" not in again.timings_s
    assert again.design is base.design


def _block(gap_px, r=19.8):
    """A 3 x 3 block of obstacles ``gap_px`` apart (its middle one walled in on every side,
    four pockets of floor between them) and a straight wall of five."""
    d = 2 * r + gap_px
    block = [(70 + d * i, 70 + d * j, r) for i in range(3) for j in range(3)]
    return np.array(block + [(60 + d * i, 200, r) for i in range(5)])


@pytest.mark.parametrize("gap_px, noise", [(0.0, 0.02), (0.25, 0.02), (0.5, 0.05), (1.0, 0.1)])
def test_a_block_of_touching_obstacles_is_found_without_false_ones(gap_px, noise):
    # The middle of the block has no floor in its window (it borrows its neighbours' floor
    # level), and a pocket amid four obstacles answers 1.4 radii from each, beyond the
    # suppression distance (only the overlap test removes it).
    obs = _block(gap_px)
    s = synthesize_scene(
        obs, (250, 260), rng=3, settings=SceneSettings(noise_sigma=noise, gradient=0.0)
    )
    d = detect(s)
    sc = score(d.obstacles_px, obs)
    assert (sc.missed, sc.false) == (0, 0), d.obstacles_px.round(1).tolist()
    assert sc.le_px < 0.5 and sc.re_px < 0.5


def test_the_overlap_test_drops_peaks_that_sink_into_stronger_ones():
    from pbpf_lab.detection import _apart

    xy = np.array([[0.0, 0.0], [30.0, 0.0], [28.0, 28.0], [0.0, 40.0]])
    r = np.array([20.0, 20.0, 20.0, np.nan])
    # 30 px < 0.8 * 40: dropped; 28 * sqrt(2) = 39.6 >= 32: kept; a NaN radius counts as 0.
    assert _apart(xy, r, 0.2).tolist() == [True, False, True, True]
    assert _apart(xy, r, 0.3).tolist() == [True, True, True, True]
    rng = np.random.default_rng(5)  # against the rule written out, on random crowds
    for _ in range(30):
        xy, r = rng.uniform(0, 60, (15, 2)), rng.uniform(2, 8, 15)
        r[rng.random(15) < 0.2] = np.nan
        rr, keep = np.nan_to_num(r), []
        for j in range(15):
            if all(np.hypot(*(xy[i] - xy[j])) >= 0.8 * (rr[i] + rr[j]) for i in keep):
                keep.append(j)
        assert np.flatnonzero(_apart(xy, r, 0.2)).tolist() == keep


def test_empty_scene_gives_an_empty_detection():
    d = detect(data_path("floor.png"))
    assert d.n_obstacles == 0 and d.outcome == "none" and "no correlation peak" in d.reason
    assert np.isnan(d.dc) and d.to_dict()["dc"] is None and d.to_dict()["obstacles"] == []
    assert d.workspace().n_obstacles == 0


def test_to_dict_reads_back_as_a_workspace():
    # A template that does not say its scale: metres_per_px sets the metre columns only.
    from pbpf_lab.template import make_template

    d = detect(
        paper_map("map1").image_path, make_template(data_path("template.png")), metres_per_px=0.002
    )
    out = d.to_dict()
    assert out["design"]["radius_px"] == pytest.approx(d.template.radius_px)
    assert set(out) >= {"image", "metres_per_px", "obstacles", "dc", "seconds"}
    assert set(out["obstacles"][0]) >= {"x_px", "y_px", "r_px", "x_m", "y_m", "r_m", "dc"}
    ws = Workspace.from_mapping(out)
    np.testing.assert_allclose(ws.obstacles_m, d.obstacles_px * 0.002)
    assert (ws.width_m, ws.height_m) == pytest.approx((1.28, 0.96))


def test_the_filter_follows_the_frames_scale():
    """The bundled template knows its scale (template.json): given a frame's metres per
    pixel, obstacles are looked for at the template's size times the ratio of the scales.
    The same floor at twice the resolution finds the same obstacles; at a wrong scale none,
    and the reason says what was looked for and what to pass."""
    import cv2

    m = paper_map("map3")
    img = m.scene().image
    big = cv2.resize(img, (1280, 960), interpolation=cv2.INTER_CUBIC)
    truth = m.truth_px * [2, 2, 2] + [0.5, 0.5, 0]  # pixel centres at integers
    d = detect(big, metres_per_px=1.74 / 1280)
    s = score(d.obstacles_px, truth)
    assert (s.missed, s.false) == (0, 0) and s.le_px < 0.3
    assert d.design.factor == 0.5 and d.design.working_shape == (480, 640)
    assert d.design.radius_range_px[1] == pytest.approx(2 * 1.02 * d.template.radius_px)
    assert d.metres_per_px == pytest.approx(1.74 / 1280)
    wrong = detect(img, metres_per_px=0.001)  # the template's obstacles would be 54 px
    assert wrong.n_obstacles == 0 and "looked for dark obstacles of" in wrong.reason
    assert "--metres-per-px" in wrong.reason and "--radius-range" in wrong.reason
    # Given nothing, the size comes from the frame itself: its disks are twice the template's.
    free = detect(big)
    assert score(free.obstacles_px, truth).missed == 0 and free.design.factor < 0.55
    assert free.scale.source == "obstacle diameter"
    assert free.metres_per_px == pytest.approx(1.74 / 1280, rel=0.03)


def test_centroid_refinement_is_available():
    m = paper_map("map2")
    d = detect(m.image_path, settings=DetectionSettings(refine="centroid"))
    assert score(d.obstacles_px, m.truth_px).le_px < 0.5


@pytest.mark.parametrize(
    "kwargs, error",
    [
        (dict(template=np.full((30, 30), 0.5)), TemplateError),  # no contrast
        (dict(template=np.zeros((700, 700)) + np.pad(np.ones((600, 600)), 50)), TemplateError),
        (dict(radius_px=-2), SettingsError),
        (dict(radius_px=5, template=data_path("template.png")), SettingsError),
        (dict(metres_per_px=0), SettingsError),
    ],
)
def test_bad_detect_inputs(kwargs, error):
    with pytest.raises(error):
        detect(paper_map("map0").image_path, **kwargs)


def test_bad_images_and_settings():
    with pytest.raises(ImageError):
        detect(np.full((40, 40), np.nan))
    with pytest.raises(ImageError):
        detect(np.zeros(5))
    with pytest.raises(SettingsError):
        DetectionSettings(threshold=-1)
    with pytest.raises(SettingsError):
        DetectionSettings(refine="magic")
    with pytest.raises(SettingsError):
        DetectionSettings(polarity="grey")
    with pytest.raises(SettingsError, match="not both"):
        Detector(data_path("template.png"), radius_px=10)
    with pytest.raises(SettingsError):
        Detector().detect(paper_map("map0").image_path, settings="fast")


def test_a_detector_keeps_one_filter_per_frame_size_and_design():
    """A threshold, a radius method or the scale's sentence leave the filter as it is; a
    new polarity, bank or frame size designs another, kept beside the first."""
    det = Detector()
    img = paper_map("map0").scene().image
    first = det.detect(img)
    lower = det.detect(img, settings=DetectionSettings(threshold=0.4, radius_method="area"))
    assert lower.design is first.design and "design" not in lower.timings_s
    assert lower.n_obstacles == first.n_obstacles == 9
    bright = det.detect(img, settings=DetectionSettings(polarity="bright"))
    assert bright.design is not first.design and bright.design.polarity == "bright"
    crop = det.detect(img[:240, :320])
    assert crop.design.frame_shape == (240, 320) and crop.design is not first.design
    assert det.detect(img).design is first.design  # all three kept
    np.testing.assert_array_equal(det.detect(img).obstacles_px, first.obstacles_px)


def _layouts():
    """2-5 disks of 17.8-20.2 px (90-102 % of the bundled template's 19.8 px, the range the
    default bank is designed for), touching or apart, inside a 200 x 260 image."""

    @st.composite
    def layout(draw):
        n = draw(st.integers(2, 5))
        disks = []
        for _ in range(60):
            if len(disks) == n:
                break
            r = draw(st.floats(17.8, 20.2))
            if disks and draw(st.booleans()):  # touch a previous disk
                x0, y0, r0 = disks[draw(st.integers(0, len(disks) - 1))]
                a = draw(st.floats(0, 2 * np.pi))
                x, y = x0 + (r0 + r) * np.cos(a), y0 + (r0 + r) * np.sin(a)
            else:
                x, y = draw(st.floats(35, 225)), draw(st.floats(35, 165))
            if not (30 < x < 230 and 30 < y < 170):
                continue
            if all(np.hypot(x - u, y - v) >= r + s - 0.5 for u, v, s in disks):
                disks.append((x, y, r))
        return np.array(disks), draw(st.integers(0, 2**16)), draw(st.floats(0.0, 0.04))

    return layout()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_layouts())
def test_random_layouts_are_found_with_small_errors(case):
    disks, seed, noise = case
    s = synthesize_scene(
        disks, shape=(200, 260), settings=SceneSettings(noise_sigma=noise), rng=seed
    )
    d = detect(s)
    sc = score(d.obstacles_px, disks, d.plane)
    assert (sc.missed, sc.false) == (0, 0), (disks.tolist(), d.obstacles_px.tolist())
    assert sc.le_px < 0.5 and sc.re_px < 0.5
    assert isinstance(d, Detection)


@settings(max_examples=40, deadline=None)
@given(st.floats(5.0, 60.0), st.floats(1.01, 3.0), st.floats(8.0, 40.0))
def test_the_bank_for_a_range_covers_every_radius_in_it(r_min, ratio, r0):
    from pbpf_lab.detection import BANK_COVER, BANK_STEP, bank_for_range

    r_max = r_min * ratio
    try:
        scales = bank_for_range((r_min, r_max), r0)
    except SettingsError:  # beyond 0.25x-4x the template: refused, not approximated
        # the smallest filter covers r_min from at most BANK_STEP below where it must
        assert (
            r_min / r0 < 0.25 * BANK_COVER[0] / BANK_STEP * 1.001
            or r_max / r0 > 4.0 * BANK_COVER[1]
        )
        return
    assert list(scales) == sorted(scales) and len(scales) <= 16
    for r in np.linspace(r_min, r_max, 50):
        assert any(
            BANK_COVER[0] * z * r0 * (1 - 1e-3) <= r <= BANK_COVER[1] * z * r0 * (1 + 1e-3)
            for z in scales
        ), (r, scales)


def test_a_radius_range_finds_obstacles_from_0_8_to_1_6_template_radii():
    r0 = 19.8
    obs = np.array(
        [
            (60, 60, 0.8 * r0),
            (60 + 2.4 * r0, 60, 1.6 * r0),
            (200, 150, 1.6 * r0),
            (200 + 2.4 * r0, 150, 0.8 * r0),
            (70, 160, 1.2 * r0),
            (118, 160, 1.2 * r0),
        ]
    )
    s = synthesize_scene(obs, (240, 320), rng=5)
    wide = detect(s, settings=DetectionSettings(radius_range_px=(0.8 * r0, 1.6 * r0)))
    sc = score(wide.obstacles_px, obs)
    assert (sc.missed, sc.false) == (0, 0) and sc.le_px < 1 and sc.re_px < 1
    assert len(wide.gmf.scales) == 9 and wide.scales.max() > 1.4 and wide.scales.min() < 0.9
    narrow = score(detect(s).obstacles_px, obs)  # the default bank: 90-102 % only
    assert narrow.missed + narrow.false > 0 or narrow.le_px > 1


@pytest.mark.parametrize(
    "text, message",
    [
        ("5", "RMIN:RMAX"),
        ("a:30", "number"),
        ("30:10", "RMIN < RMAX"),
        ("10:10", "RMIN < RMAX"),
        (":", "number"),
        ("nan:5", "finite"),
        ("0:5", "RMIN < RMAX"),
    ],
)
def test_bad_radius_ranges_are_refused(text, message):
    from pbpf_lab.detection import parse_radius_range

    with pytest.raises(SettingsError, match=message):
        parse_radius_range(text)


def test_radius_range_settings_are_checked_and_larger_than_the_image_is_refused():
    with pytest.raises(SettingsError):
        DetectionSettings(radius_range_px=(20, 10))
    with pytest.raises(SettingsError):
        DetectionSettings(radius_range_px="15:30")
    with pytest.raises(SettingsError, match="finite"):  # said as it is, not as a shape
        DetectionSettings(radius_range_px=(np.nan, 30))
    assert DetectionSettings(radius_range_px=[15, 30]).radius_range_px == (15.0, 30.0)
    with pytest.raises(SettingsError, match="larger than"):
        detect(np.full((60, 80), 0.6), settings=DetectionSettings(radius_range_px=(10, 35)))
    with pytest.raises(SettingsError, match="0.25x-4x"):
        detect(paper_map("map0").image_path, settings=DetectionSettings(radius_range_px=(2, 6)))


def test_opening_cuts_dark_grains_off_an_obstacles_edge_but_keeps_touching_ones_whole():
    r = 19.8
    s = synthesize_scene(
        [(60, 60, r), (60 + 2 * r, 60, r)], shape=(120, 160), settings=CLEAN, rng=2
    )
    img = s.image.copy()
    img[56:60, 22:42] = 0.25  # dark grains 4 px wide reaching 18 px out
    img[20:42, 58:62] = 0.25  # of the left obstacle's edge, left and up
    centres = np.array([[60, 60], [60 + 2 * r, 60]])
    opened = estimate_radii(img, centres, r, method="area")
    np.testing.assert_allclose(opened.radius_px, r, atol=0.3)
    raw = estimate_radii(img, centres, r, opening_frac=0.0, method="area")
    assert raw.radius_px[0] > r + 0.4  # without the opening the grains count
    np.testing.assert_allclose(raw.radius_px[1], r, atol=0.3)  # the split moves a little
    # At the edges the grains spoil only the rays they cross: right with or without opening.
    for opening in (0.5, 0.0):
        edges = estimate_radii(img, centres, r, opening_frac=opening)
        np.testing.assert_allclose(edges.radius_px, r, atol=0.15)
        assert np.all(edges.edge_rays >= 16)
    with pytest.raises(SettingsError):
        estimate_radii(img, centres, r, opening_frac=2.0)


@pytest.mark.parametrize("seed", range(6))
def test_edge_radii_of_lone_and_touching_disks_at_random_sizes_and_positions(seed):
    """Random radii 12-30 px at random sub-pixel centres, a lone disk and a touching pair,
    on the clean carpet: every radius from its edges within 0.15 px, with most rays on an
    edge; the pair's rays towards each other find the radical line, not an edge, and are
    not counted."""
    g = np.random.default_rng(seed)
    r1, r2 = g.uniform(12, 30, 2)
    x1, y1 = 45 + g.uniform(0, 1, 2)
    obs = [(x1, y1, r1), (x1 + r1 + r2 + 0.2, y1 + g.uniform(-3, 3), r2)]
    lone = (150 + g.uniform(0, 1), 50 + g.uniform(0, 1), g.uniform(12, 30))
    s = synthesize_scene(obs + [lone], shape=(100, 200), settings=CLEAN, rng=seed)
    got = estimate_radii(s.image, np.array(obs + [lone])[:, :2], np.array(obs + [lone])[:, 2])
    np.testing.assert_allclose(got.radius_px, np.array(obs + [lone])[:, 2], atol=0.15)
    assert got.edge_rays[2] >= 60 and np.all(got.edge_rays[:2] < got.edge_rays[2])
    assert np.all(got.edge_rays[:2] >= 48)


def test_an_obstacle_walled_in_by_its_neighbours_keeps_its_area_radius():
    r = 19.8  # six neighbours 1.5 radii away hide every bit of the middle one's edge
    obs = [(100, 100, r)] + [
        (100 + 1.5 * r * np.cos(a), 100 + 1.5 * r * np.sin(a), r)
        for a in np.radians(np.arange(0, 360, 60))
    ]
    s = synthesize_scene(obs, shape=(200, 200), settings=CLEAN, rng=4)
    got = estimate_radii(s.image, np.array(obs)[:, :2], r)
    assert got.edge_rays[0] < 16  # too few rays on an edge
    assert got.radius_px[0] == got.area_radius_px[0]
    assert np.all(got.edge_rays[1:] >= 16)  # the ring's outer edges are seen
    np.testing.assert_allclose(got.radius_px[1:], r, atol=0.3)
    area = estimate_radii(s.image, np.array(obs)[:, :2], r, method="area")
    np.testing.assert_array_equal(area.radius_px, area.area_radius_px)
    assert not area.edge_rays.any()
    with pytest.raises(SettingsError, match="method"):
        estimate_radii(s.image, np.array(obs)[:, :2], r, method="rays")
    with pytest.raises(SettingsError, match="radius_method"):
        DetectionSettings(radius_method="rays")


def test_a_float32_frame_is_searched_without_a_copy_and_left_as_it_was():
    from pbpf_lab.image_input import as_gray, load_image

    img = paper_map("map0").scene().image
    assert img.dtype == np.float32 and img.flags.c_contiguous
    before = img.copy()
    d = detect(img)
    assert np.shares_memory(d.image, img)  # a stream's frame is not copied
    np.testing.assert_array_equal(img, before)  # ... nor written to
    assert not np.shares_memory(load_image(img), img)  # the readers copy unless asked
    assert not np.shares_memory(as_gray(img), img) and as_gray(img, copy=False) is img
    u8 = (img * 255).astype(np.uint8)
    assert detect(u8).image.dtype == np.float32


def test_a_peak_whose_edge_is_no_circle_is_dropped():
    """A dark ellipse (26 x 14 px half-axes) answers the filter above the threshold, but its
    rays find its edge from 14 to 26 px out: dropped, said in the reason; the disk beside it
    stays. Without the test (a spread allowed up to 100 radii) or by area (no rays) both
    are kept."""
    import cv2

    s = synthesize_scene([(80, 80, 19.8)], shape=(160, 260), settings=CLEAN, rng=1)
    img = s.image.copy()
    cv2.ellipse(img, (180, 80), (26, 14), 30, 0, 360, float(np.median(img[70:90, 70:90])), -1)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    d = detect(img)
    assert d.n_obstacles == 1 and abs(d.obstacles_px[0, 0] - 80) < 0.3
    assert "1 peak(s) dropped: their edge is no circle" in d.reason
    loose = detect(img, settings=DetectionSettings(max_edge_spread=100, max_edge_residual=100))
    assert loose.n_obstacles == 2 and loose.peak_values[1] > 0.5
    spread = loose.radii.edge_spread_px / loose.radii.radius_px
    assert spread[0] < 0.02 and spread[1] > 0.35
    off = loose.radii.edge_fit[:, 3] / loose.radii.edge_fit[:, 2]
    assert off[0] < 0.01 and off[1] > 0.04  # the disk's edge is its circle, the ellipse's not
    assert detect(img, settings=DetectionSettings(radius_method="area")).n_obstacles == 2
    with pytest.raises(SettingsError):
        DetectionSettings(max_edge_spread=-1)


def test_flood_fills_the_4_connected_component_it_starts_in():
    """radius._flood (a scanline fill) labels exactly the 4-connected component of the seed,
    as scipy.ndimage.label finds it, and counts it and its row and column sums: random masks
    of every density, thin shapes, one row or column."""
    from scipy import ndimage

    from pbpf_lab.radius import _flood

    rng = np.random.default_rng(4)
    for _ in range(300):
        h, w = rng.integers(1, 40, size=2)
        mask = rng.random((h, w)) < rng.uniform(0.2, 0.9)
        seeds = np.argwhere(mask)
        if not len(seeds):
            continue
        r0, c0 = seeds[rng.integers(len(seeds))]
        label = np.zeros((h, w), np.int32)
        n, sr, sc = _flood(mask, label, r0, c0, 7, np.zeros(2 * h * w + 2, np.int64))
        comp, _ = ndimage.label(mask)  # 4-connected by default
        want = comp == comp[r0, c0]
        np.testing.assert_array_equal(label == 7, want)
        assert not label[~want].any()
        rows, cols = np.nonzero(want)
        assert (n, sr, sc) == (len(rows), rows.sum(), cols.sum())


def _owned(j, xx, yy, c, r):
    """The power diagram's rule of radius._owns, written out with numpy (ties to the lower
    index)."""
    pj = (xx - c[j, 0]) ** 2 + (yy - c[j, 1]) ** 2 - r[j] ** 2
    ok = np.ones(xx.shape, bool)
    for k in range(len(c)):
        if k != j:
            pk = (xx - c[k, 0]) ** 2 + (yy - c[k, 1]) ** 2 - r[k] ** 2
            ok &= (pj < pk) if k < j else (pj <= pk)
    return ok


@pytest.mark.parametrize("seed", range(6))
def test_split_counts_the_piece_of_each_share_that_holds_its_centre(seed):
    """radius._split_supports (one pass, no caps given back) counts, of each support's share
    of its power cell, the 4-connected piece holding the centre pixel (the largest piece if
    the centre is off the support), as scipy.ndimage.label finds it: touching disks alone
    (one piece, no flood), with specks and cuts that break the share into pieces, and with
    the centre pixel cleared."""
    from scipy import ndimage

    from pbpf_lab.radius import _split_supports

    rng = np.random.default_rng(seed)
    n, side, r0 = 3, 41, 12.0
    c = np.array([[25.0, 25.0], [48.0, 26.0], [36.0, 45.0]]) + rng.uniform(-1, 1, (n, 2))
    prior = r0 * rng.uniform(0.9, 1.1, n)
    masks = np.zeros((n, side, side), bool)
    origin = np.zeros((n, 4), np.int64)
    yy, xx = np.mgrid[:side, :side]
    for j in range(n):
        y0, x0 = int(round(c[j, 1])) - side // 2, int(round(c[j, 0])) - side // 2
        origin[j] = y0, x0, side, side
        gx, gy = xx + x0, yy + y0
        m = np.zeros((side, side), bool)
        for k in range(n):
            m |= (gx - c[k, 0]) ** 2 + (gy - c[k, 1]) ** 2 <= prior[k] ** 2
        if seed % 3 >= 1:  # specks of floor grain, and a cut through the disk
            m |= rng.random((side, side)) < 0.04
            m[:, side // 2 + int(rng.integers(3, 8))] = False
        if seed % 3 == 2:
            m[side // 2, side // 2] = False
        masks[j] = m
    neigh = np.array([[k for k in range(n) if k != j] for j in range(n)], np.int64)
    n_neigh = np.full(n, n - 1, np.int64)
    radius, area, cen_x, cen_y = (np.full(n, np.nan) for _ in range(4))
    _split_supports(
        masks,
        origin,
        neigh,
        n_neigh,
        c[:, 0].copy(),
        c[:, 1].copy(),
        prior,
        False,
        1,
        radius,
        area,
        cen_x,
        cen_y,
    )
    for j in range(n):
        y0, x0 = origin[j, :2]
        share = masks[j] & _owned(j, xx + x0, yy + y0, c, prior)
        lab, count = ndimage.label(share)
        ir, ic = int(round(c[j, 1])) - y0, int(round(c[j, 0])) - x0
        if share[ir, ic]:
            piece = lab == lab[ir, ic]
        else:
            sizes = ndimage.sum(share, lab, range(1, count + 1))
            piece = lab == 1 + int(np.argmax(sizes))
        rows, cols = np.nonzero(piece)
        assert area[j] == piece.sum()
        assert cen_x[j] == pytest.approx(x0 + cols.mean()) and cen_y[j] == pytest.approx(
            y0 + rows.mean()
        )


@pytest.mark.parametrize("seed", range(6))
def test_supports_have_their_holes_filled_and_nothing_else(seed):
    """radius._binarise_supports fills exactly the support's holes (floor pieces, 4-connected,
    that do not reach its box's side), as scipy.ndimage.binary_fill_holes does: a lone disk
    (one run per row: no flood is run), a disk with a marking and pits of floor inside it,
    each with and without specks of dark floor grain around."""
    from scipy import ndimage

    from pbpf_lab.radius import _binarise_supports

    rng = np.random.default_rng(seed)
    h = w = 80
    cx, cy, r = np.array([40.3]), np.array([39.6]), np.array([12.0])
    yy, xx = np.mgrid[:h, :w]
    d2 = (xx - cx[0]) ** 2 + (yy - cy[0]) ** 2
    dark = d2 <= r[0] ** 2
    if seed % 3:  # specks of dark grain on the floor
        dark |= rng.random((h, w)) < 0.03
    if seed % 2:  # a marking (a ring of floor) and pits of floor inside the disk
        dark &= ~((d2 > 5**2) & (d2 <= 6.5**2) & (xx < 44))
        dark &= ~((rng.random((h, w)) < 0.05) & (d2 < 10**2))
    s = np.where(dark, 0.2, 0.8).astype(np.float32)
    near = (d2 <= (1.4 * r[0]) ** 2).astype(np.uint8)
    floor_lv, body_lv = np.full(1, np.nan), np.full(1, np.nan)
    masks, origin, *_ = _binarise_supports(s, near, cx, cy, r, 1.6, floor_lv, body_lv)
    y0, x0, rows, cols = origin[0]
    raw = s[y0 : y0 + rows, x0 : x0 + cols] < 0.5
    np.testing.assert_array_equal(masks[0, :rows, :cols], ndimage.binary_fill_holes(raw))
    assert (floor_lv[0], body_lv[0]) == (np.float32(0.8), np.float32(0.2))
