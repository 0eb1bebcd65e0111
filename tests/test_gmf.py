import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import fft as sfft

from pbpf_lab.correlation import (
    TILE_PX,
    border_taper,
    correlate,
    correlate_bank,
    correlate_frame,
    find_peaks,
)
from pbpf_lab.errors import InputError, SettingsError, TemplateError
from pbpf_lab.gmf import (
    FloorStatistics,
    GMFSettings,
    _embed,
    _window_autocorrelation,
    design_gmf,
    floor_statistics,
    noise_sigma,
)
from pbpf_lab.maps import paper_map
from pbpf_lab.template import bundled_template, disk_template

SHAPE = (24, 30)


def textured_floor(shape, rng, sigma=0.05, length=1.5):
    """A circularly stationary floor: white noise filtered circularly by a Gaussian."""
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.fftfreq(shape[1])[None, :]
    g = np.exp(-2 * (np.pi * length) ** 2 * (fx**2 + fy**2))
    return g, sigma


def test_fft_correlation_equals_direct_spatial_correlation():
    rng = np.random.default_rng(0)
    t = disk_template(4.0)
    g = design_gmf(t, FloorStatistics.white(0.6, 0.05, 0.02, SHAPE), SHAPE)
    f = rng.uniform(0, 1, SHAPE).astype(np.float32)
    c = correlate(f, g, taper_px=0)
    h = g.kernel(SHAPE)  # h = IDFT{H}, lag 0 at [0, 0]
    direct = np.zeros(SHAPE)
    for y in range(SHAPE[0]):  # c(x) = sum_y f(y) h(x - y), circularly (eq. 7)
        for x in range(SHAPE[1]):
            direct += f[y, x] * np.roll(np.roll(h, y, axis=0), x, axis=1)
    direct /= g.expected_peak(SHAPE)  # the plane is normalised: a clean obstacle gives 1
    np.testing.assert_allclose(c, direct, atol=1e-5 * np.abs(direct).max())


def test_white_floor_gmf_is_the_matched_filter_on_the_contrast():
    rng = np.random.default_rng(1)
    t = disk_template(5.0, obstacle_level=0.2, floor_level=0.6)
    m_b = 0.55
    g = design_gmf(t, FloorStatistics.white(m_b, 0.05, 0.01, (40, 48)), (40, 48))
    f = rng.uniform(0, 1, (40, 48))
    contrast = _embed(t.image - m_b * t.support, (40, 48))  # (t - m_b) on the support
    # Correlation with the contrast: sum_tau (f(x + tau) - mean f) k(tau), circularly.
    mf = np.real(sfft.ifft2(sfft.fft2(f - f.mean()) * np.conj(sfft.fft2(contrast))))
    c = correlate(f.astype(np.float32), g, taper_px=0)
    ratio = c / mf
    assert np.corrcoef(c.ravel(), mf.ravel())[0, 1] > 0.99999
    assert ratio.std() / abs(ratio.mean()) < 1e-3


def test_clean_obstacle_answers_one_at_its_centre():
    t = disk_template(5.0)
    fs = FloorStatistics.white(0.62, 0.03, 0.01, (48, 64))
    g = design_gmf(t, fs, (48, 64))
    img = np.full((48, 64), 0.62)
    k = t.centre_px
    img[20 - k : 20 + k + 1, 30 - k : 30 + k + 1] += t.image - 0.62 * t.support  # t + m_b (1 - w)
    c = correlate(img.astype(np.float32), g, taper_px=0)
    assert c[20, 30] == pytest.approx(1.0, abs=1e-4)
    assert np.unravel_index(np.argmax(c), c.shape) == (20, 30)


def test_d_b_is_the_expected_periodogram_of_the_windowed_floor():
    shape = (32, 32)
    rng = np.random.default_rng(2)
    gauss, sigma = textured_floor(shape, rng)
    # Exact circular autocovariance of the filtered noise: IDFT(|G|^2) times the white variance.
    c_b = np.real(sfft.ifft2(gauss**2)) * sigma**2
    fs = FloorStatistics(0.5, c_b, 0.0)
    t = disk_template(4.0)
    g = design_gmf(t, fs, shape, GMFSettings(max_lag_px=0, regularisation=0, min_noise_sigma=0))
    d_b = g.spectrum(shape).denominator - 1e-30
    win = 1.0 - _embed(t.support, shape).astype(np.float64)
    n = 4000
    white = rng.standard_normal((n, *shape)) * sigma
    floors = np.real(sfft.ifft2(sfft.fft2(white, axes=(1, 2)) * gauss, axes=(1, 2)))
    mc = (np.abs(sfft.rfft2(floors * win, axes=(1, 2))) ** 2).mean(axis=0)
    assert np.median(np.abs(mc / d_b - 1)) < 0.03
    assert np.abs(mc / d_b - 1).max() < 0.2


def test_window_autocorrelation_shortcut_is_exact():
    t = disk_template(6.0)
    for shape in [(40, 50), (20, 22)]:
        win = 1.0 - _embed(t.support, shape).astype(np.float64)
        ref = sfft.irfft2(np.abs(sfft.rfft2(win)) ** 2, s=shape)
        np.testing.assert_allclose(_window_autocorrelation(t.support, shape), ref, atol=1e-8)


def test_white_floor_denominator_is_constant():
    t = disk_template(4.0)
    fs = FloorStatistics.white(0.6, 0.05, 0.02, SHAPE)
    g = design_gmf(t, fs, SHAPE, GMFSettings(regularisation=0.1))
    den = g.spectrum(SHAPE).denominator
    d_b = 0.05**2 * ((1.0 - _embed(t.support, SHAPE).astype(np.float64)) ** 2).sum()
    expected = d_b + SHAPE[0] * SHAPE[1] * 0.02**2 + 0.1 * d_b
    np.testing.assert_allclose(den, expected, rtol=1e-6)  # the spectra are float32


def test_floor_statistics_and_noise_estimate():
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[:200, :220]
    ramp = 0.5 + 0.001 * xx + 0.0005 * yy
    noisy = ramp + 0.03 * rng.standard_normal(ramp.shape)
    assert noise_sigma(noisy) == pytest.approx(0.03, rel=0.05)  # blind to the ramp
    fs = floor_statistics(noisy, empty=True)
    assert fs.mean == pytest.approx(noisy.mean())
    assert fs.noise_sigma == pytest.approx(0.03, rel=0.05)
    trend = floor_statistics(noisy, empty=True, settings=GMFSettings(detrend=True))
    assert abs(trend.autocov[0, 5]) < 0.1 * abs(fs.autocov[0, 5])  # the ramp's covariance is gone
    white = floor_statistics(0.5 + 0.03 * rng.standard_normal((200, 200)), empty=True)
    assert white.variance < 0.1 * 0.03**2  # all of it is noise: C_b(0) keeps only the floor


def test_scene_floor_estimate_masks_the_obstacles():
    t = disk_template(6.0)
    img = np.full((100, 120), 0.6) + 0.01 * np.random.default_rng(4).standard_normal((100, 120))
    img[40:55, 50:65] = 0.25
    fs = floor_statistics(img, t)
    assert fs.mean == pytest.approx(0.6, abs=2e-3) and 0.9 < fs.kept_fraction < 0.98
    with pytest.raises(TemplateError):
        floor_statistics(img)


def test_a_gmf_is_designed_for_one_grid_and_redesigned_for_another():
    t = disk_template(4.0)
    g = design_gmf(
        t, FloorStatistics.white(0.6, 0.05, 0.02, SHAPE), SHAPE, GMFSettings(scales=(0.9, 1.0))
    )
    assert g.spectrum(SHAPE, 0.9) is g.spectrum(scale=0.9) and len(g.bank()) == 2
    with pytest.raises(TemplateError, match="designed for 30 x 24 px"):
        g.spectrum((30, 40))
    other = g.for_shape((30, 40))
    assert other.shape == (30, 40) and other.spectrum().gain.shape == (30, 40)
    assert g.for_shape(SHAPE) is g
    plane, planes = correlate_bank(np.random.default_rng(0).uniform(size=SHAPE), g)
    np.testing.assert_allclose(plane, np.maximum(planes[0], planes[1]))
    # A frame of another size is correlated with the filter designed anew for it.
    f = np.random.default_rng(1).uniform(size=(30, 40)).astype(np.float32)
    np.testing.assert_allclose(correlate(f, g), correlate(f, other), atol=1e-6)


def test_bank_planes_are_the_tapered_frame_through_each_filter():
    """Each plane is ``irfft2(rfft2((f - mean f) · taper) · H) / expected_peak``, written out
    with scipy on an odd, non-square frame whose taper is clipped to half its height; the
    plane is their maximum, a fresh array each frame."""
    from scipy import fft as sfft

    shape = (37, 50)
    g = design_gmf(
        disk_template(4.0),
        FloorStatistics.white(0.6, 0.05, 0.02, shape),
        shape,
        GMFSettings(scales=(0.9, 1.0)),
    )
    f = np.random.default_rng(3).uniform(size=shape).astype(np.float32)
    plane, planes = correlate_bank(f, g, taper_px=30)
    tapered = (f - f.mean()) * border_taper(shape, 30)
    for p, sp in zip(planes, g.bank(shape), strict=True):
        ref = sfft.irfft2(sfft.rfft2(tapered) * sp.half, s=shape) / sp.expected_peak
        np.testing.assert_allclose(p, ref, atol=2e-5 * np.abs(ref).max())
    np.testing.assert_array_equal(plane, np.maximum(*planes))
    again, _ = correlate_bank(f, g, taper_px=30)
    assert not np.shares_memory(plane, again)
    np.testing.assert_array_equal(plane, again)


@pytest.mark.parametrize("scales", [(1.0,), (0.9, 1.0), (0.85, 0.9, 0.95, 1.0)])
def test_frame_tiles_are_the_planes_largest_magnitude_per_tile(scales):
    """:func:`correlate_frame`'s tiles are ``max |c|`` over each TILE_PX-square tile of the
    plane (the last row and column of tiles cut short), the plane the bank's maximum."""
    shape = (45, 70)  # neither side a multiple of the tile
    g = design_gmf(
        disk_template(4.0),
        FloorStatistics.white(0.6, 0.05, 0.02, shape),
        shape,
        GMFSettings(scales=scales),
    )
    f = np.random.default_rng(5).uniform(size=shape).astype(np.float32)
    c = correlate_frame(f, g)
    np.testing.assert_array_equal(c.plane, np.max(c.planes, axis=0))
    want = [
        [
            np.abs(c.plane[i : i + TILE_PX, j : j + TILE_PX]).max()
            for j in range(0, shape[1], TILE_PX)
        ]
        for i in range(0, shape[0], TILE_PX)
    ]
    np.testing.assert_array_equal(c.tile_absmax, np.array(want, np.float32))


def test_template_larger_than_image_and_bad_settings():
    with pytest.raises(TemplateError, match="larger than the image"):
        design_gmf(disk_template(20.0), FloorStatistics.white(0.6, 0.05, 0.02, (30, 30)))
    for bad in (
        dict(regularisation=-1),
        dict(scales=()),
        dict(scales=(0.1,)),
        dict(zero_dc=1),
        dict(max_lag_px=np.nan),
        dict(max_lag_px=1e3),
    ):
        with pytest.raises(SettingsError):
            GMFSettings(**bad)


def test_border_taper():
    w = border_taper((20, 30), 5)
    assert w[10, 15] == 1 and w[0, 0] < 0.01 and w.min() > 0
    np.testing.assert_allclose(w, w[::-1, ::-1])


def test_find_peaks_nms_and_subpixel():
    yy, xx = np.mgrid[:40, :50]

    def bump(x, y):
        return np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / 8)

    c = bump(20.3, 10.6) + 0.8 * bump(23, 12) + 0.7 * bump(40, 30)
    p = find_peaks(c.astype(np.float32), 0.5, 6.0)
    assert len(p) == 2  # the 0.8 bump is within 6 px of a stronger one
    np.testing.assert_allclose(p.xy_px[1], (40, 30), atol=0.02)
    assert len(find_peaks(c.astype(np.float32), 2.0, 6.0)) == 0
    g = np.exp(-((xx - 20.3) ** 2 + (yy - 10.6) ** 2) / 8).astype(np.float32)
    np.testing.assert_allclose(find_peaks(g, 0.5, 6).xy_px[0], (20.3, 10.6), atol=0.06)


def test_find_peaks_in_the_planes_tiles_finds_the_same_peaks():
    """Searched only in the tiles whose largest |c| is over the threshold, the peaks are
    those of the whole plane, in the same order: random smooth planes with flat tops (ties)
    and negative dips, thresholds of either sign, tiles that do not divide the plane."""
    rng = np.random.default_rng(8)
    for _ in range(60):
        h, w = rng.integers(6, 80, size=2)
        c = cv2.GaussianBlur(rng.normal(size=(h, w)).astype(np.float32), (0, 0), 2.0)
        c = np.round(c * 40) / 40  # plateaus: ties broken in raster order
        thr = float(rng.choice([-0.05, 0.0, 0.02, 0.1]))
        for tile in (1, 5, 8):
            tiles = np.array(
                [
                    [np.abs(c[i : i + tile, j : j + tile]).max() for j in range(0, w, tile)]
                    for i in range(0, h, tile)
                ]
            )
            a = find_peaks(c, thr, 3.0)
            b = find_peaks(c, thr, 3.0, tile_absmax=tiles, tile_px=tile)
            np.testing.assert_array_equal(b.ij, a.ij)
            np.testing.assert_array_equal(b.xy_px, a.xy_px)
    with pytest.raises(InputError, match="does not tile"):
        find_peaks(np.zeros((20, 30), np.float32), 0.5, 3.0, tile_absmax=np.zeros((2, 4)))


@pytest.mark.parametrize("shape", [(48, 64), (47, 64), (48, 63), (31, 33)])
def test_real_gain_in_ccs_layout_equals_the_complex_product(shape):
    from pbpf_lab.gmf import ccs_real_gain

    rng = np.random.default_rng(0)
    f = rng.random(shape).astype(np.float32)
    # a real half-spectrum must be Hermitian-consistent: take the spectrum of a symmetric kernel
    k = rng.random(shape)
    k = 0.5 * (k + np.roll(k[::-1, ::-1], (1, 1), axis=(0, 1)))  # k(-x) = k(x) on the grid
    half = np.fft.rfft2(k)
    assert np.abs(half.imag).max() < 1e-9 * np.abs(half).max()
    complex_product = cv2.mulSpectrums(cv2.dft(f), cv2.dft(k.astype(np.float32)), 0)
    real_product = cv2.multiply(cv2.dft(f), ccs_real_gain(half.real, shape))
    np.testing.assert_allclose(
        real_product, complex_product, rtol=1e-4, atol=1e-4 * np.abs(complex_product).max()
    )


def test_rotation_averaged_filters_are_zero_phase_and_a_one_angle_template_is_not():
    from pbpf_lab.template import make_template

    fl = FloorStatistics.white(0.6, 0.05, 0.01, (64, 64))
    sym = design_gmf(bundled_template(), fl)
    assert sym.spectrum((64, 64)).gain is not None
    one = make_template(paper_map("map0").scene().image[150:200, 240:290], angles_deg=(0,))
    lone = design_gmf(one, fl)
    assert lone.spectrum((64, 64)).gain is None  # the marking breaks symmetry
    # Its packed spectrum is the product's: H = conj(T_c) / D, checked against the half-grid.
    f = np.random.default_rng(2).uniform(size=(64, 64)).astype(np.float32)
    ref = sfft.irfft2(sfft.rfft2(f - f.mean()) * lone.spectrum().half, s=(64, 64))
    ref /= lone.expected_peak()
    got = correlate(f, lone, taper_px=0)
    np.testing.assert_allclose(got, ref, atol=2e-5 * np.abs(ref).max())


@pytest.mark.parametrize("shape, lag", [((480, 640), 30.0), ((100, 70), 12.5)])
def test_sparse_hann_lag_window_equals_the_full_one(shape, lag):
    from pbpf_lab.gmf import _lag_window

    ly = np.fft.fftfreq(shape[0], 1.0 / shape[0])
    lx = np.fft.fftfreq(shape[1], 1.0 / shape[1])
    d = np.hypot(ly[:, None], lx[None, :])
    full = np.where(d < lag, 0.5 + 0.5 * np.cos(np.pi * d / lag), 0.0)
    np.testing.assert_allclose(_lag_window(shape, lag, "hann"), full, atol=1e-15)


def test_a_lag_window_wider_than_the_image_wraps_onto_the_circular_lags():
    # (40, 50) with lags up to 30: lags +-25..30 land on the same circular lags as others.
    # Periodised by hand, lag by lag, then scaled back to 1 at lag 0.
    from pbpf_lab.gmf import _lag_window

    shape, lag = (40, 50), 30.0
    want = np.zeros(shape)
    for dy in range(-30, 31):
        for dx in range(-30, 31):
            d = np.hypot(dy, dx)
            if d < lag:
                want[dy % 40, dx % 50] += 0.5 + 0.5 * np.cos(np.pi * d / lag)
    np.testing.assert_allclose(_lag_window(shape, lag, "hann"), want / want[0, 0], atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(8, 90), st.integers(8, 90), st.floats(2.0, 60.0))
def test_default_lag_window_has_a_non_negative_transform(h, w, lag):
    # Bochner: a lag window with a non-negative transform keeps a smoothed power spectrum a
    # power spectrum. The plain Hann window does not (its side lobes are negative).
    from pbpf_lab.gmf import _lag_window

    win = _lag_window((h, w), lag)
    assert win[0, 0] == pytest.approx(1.0)
    assert np.fft.fft2(win).real.min() >= -1e-9 * win.sum()
    ly = np.abs(np.fft.fftfreq(h, 1.0 / h))
    lx = np.abs(np.fft.fftfreq(w, 1.0 / w))
    if 2 * lag < min(h, w):  # no lag wraps: nothing at or beyond max_lag
        assert np.all(win[np.hypot(ly[:, None], lx[None, :]) >= lag] == 0)


def test_plain_hann_lag_window_goes_negative_on_a_periodic_floor():
    from pbpf_lab.gmf import _lag_window

    shape = (128, 128)
    lines = np.cos(2 * np.pi * np.arange(128) / 16.0)  # a floor striped every 16 px
    floor = np.broadcast_to(lines, shape)
    c = np.real(np.fft.ifft2(np.abs(np.fft.fft2(floor)) ** 2)) / floor.size
    hann = np.fft.fft2(c * _lag_window(shape, 30.0, "hann")).real
    auto = np.fft.fft2(c * _lag_window(shape, 50.0)).real
    assert hann.min() < -1e-3 * hann.max()  # negative "power" beside the stripes' line
    assert auto.min() > -1e-9 * auto.max()


def brick_floor(shape, brick=(90, 28), mortar_px=2, rng=0):
    """A running-bond brick floor (rows offset by half a brick, bright mortar, each brick its
    own shade), scaled to the bundled floor's mean 0.62 and a standard deviation of 0.06."""
    g = np.random.default_rng(rng)
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]]
    row = y // brick[0]
    xs = x + (row % 2) * (brick[1] // 2)
    shade = g.normal(0, 0.03, (row.max() + 1, xs.max() // brick[1] + 1))[row, xs // brick[1]]
    f = np.where(((y % brick[0]) < mortar_px) | ((xs % brick[1]) < mortar_px), 0.72, 0.6 + shade)
    return 0.62 + 0.06 * (f - f.mean()) / f.std()


@pytest.mark.parametrize(
    "lag_window, max_lag, rings", [("hann", 30.0, True), ("hann-autocorrelation", 50.0, False)]
)
def test_a_filter_from_an_empty_periodic_floor_does_not_ring(lag_window, max_lag, rings):
    # The plain Hann lag window's negative side lobes clipped D_b to 0 beside the bricks'
    # spectral lines: there the filter saw a quiet floor, put its gain there, and a clean
    # obstacle rang far beyond its own disk (false obstacles around each true one).
    from pbpf_lab.scene import SceneSettings, synthesize_scene

    shape = (240, 320)
    cfg = GMFSettings(
        lag_window=lag_window, max_lag_px=max_lag, scales=(0.92, 1.0), design_blur_px=1.0
    )
    empty = synthesize_scene([], shape, rng=10, floor=brick_floor(shape))
    g = design_gmf(
        bundled_template(), floor_statistics(empty.image, empty=True, settings=cfg), shape, cfg
    )
    one = synthesize_scene(
        [(160, 120, 19.8)],
        shape,
        rng=1,
        settings=SceneSettings(texture_amplitude=0, noise_sigma=0, gradient=0),
    )
    plane = correlate(one.image, g)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    far = np.hypot(xx - 160, yy - 120) > 1.5 * 19.8
    assert plane[120, 160] > 0.9  # the obstacle itself answers in full
    assert (np.abs(plane[far]).max() > 0.35) == rings


def test_scratch_is_kept_per_thread_and_frames_do_not_share_planes():
    import threading

    from pbpf_lab.correlation import Scratch

    g = design_gmf(disk_template(4.0), FloorStatistics.white(0.6, 0.05, 0.02, SHAPE), SHAPE)
    scratch = Scratch()
    rng = np.random.default_rng(0)
    a, b = (rng.uniform(size=SHAPE).astype(np.float32) for _ in range(2))
    pa = correlate_bank(a, g, scratch=scratch)[0]
    pb = correlate_bank(b, g, scratch=scratch)[0]
    assert not np.shares_memory(pa, pb) and not np.array_equal(pa, pb)
    np.testing.assert_array_equal(pa, correlate(a, g))  # the reused scratch leaves no trace
    mine = scratch.buffers(SHAPE, 1, "spectrum")
    assert scratch.buffers(SHAPE, 1, "spectrum") is mine
    assert not np.shares_memory(scratch.buffers(SHAPE, 1, "planes")[0], mine[0])
    other = []
    t = threading.Thread(target=lambda: other.append(scratch.buffers(SHAPE, 1, "spectrum")))
    t.start()
    t.join()
    assert other[0] is not mine and not np.shares_memory(other[0][0], mine[0])
    assert scratch.taper(SHAPE, 5) is scratch.taper(SHAPE, 5)
    np.testing.assert_array_equal(scratch.taper(SHAPE, 5), border_taper(SHAPE, 5))
