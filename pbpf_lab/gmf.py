"""The generalized matched filter (GMF) for a target on a disjoint background (paper eq. 3).

For the scene model of eq. (2) the optimal filter in the sense of signal-to-noise ratio
(Javidi & Wang, JOSA A 1994; Kober & Campos, JOSA A 1996; docs/method.md §2) is::

    H(u, v) = conj( T + m_b · W̄ ) / ( D_b + N )

- ``T``: the DFT of the (rotation-averaged) template ``t̄``; ``W̄``: the DFT of ``1 - w̄``.
  Off the DC bin ``W̄ = -W``, so the numerator is the DFT of the obstacle's contrast against
  the mean floor, ``t̄ - m_b · w̄``.
- ``D_b = E|DFT((b - m_b) · (1 - w̄))|²``, the expected periodogram of the floor seen through
  the window ``1 - w̄``. For a stationary floor this is exact on the DFT grid and costs two FFTs:
  ``D_b = DFT(C_b · R)``, with ``C_b`` the floor's autocovariance (circular lags) and
  ``R = IDFT(|DFT(1 - w̄)|²)`` the window's autocorrelation.
- ``N = P · σ_n²`` (``P`` pixels): white sensor noise in the same (unnormalised DFT) units,
  ``σ_n`` no lower than :attr:`GMFSettings.min_noise_sigma`.

Choices this module makes (the paper publishes none):

- **Regulariser.** ``ε · mean(D_b)`` is added to the denominator (``ε`` =
  :attr:`GMFSettings.regularisation`, default 1e-3) so a noiseless, texture-free floor does not
  divide by zero; on a white floor it is a constant and the GMF stays a matched filter.
- **DC bin zeroed.** The DC bin carries only the image's mean; zeroing it makes the correlation
  independent of overall brightness (:attr:`GMFSettings.zero_dc`).
- **Floor statistics** (:func:`floor_statistics`): ``m_b`` and ``C_b`` from an image of the
  empty workspace when one is given, else from the scene itself: pixels farther than half the
  template's contrast from the scene's median are masked (dilated by
  :attr:`GMFSettings.mask_dilation_px`), filled with ``m_b``, and the periodogram is divided by
  the fraction kept. The sensor noise ``σ_n`` is estimated robustly from the same image (median
  absolute response of the 3x3 Laplacian-difference kernel of Immerkær, 1996) and removed from
  ``C_b(0)``, so the noise is counted once, in ``N``.

The filter's spectrum is cached per image size inside the :class:`GMF` object, in OpenCV's
packed (CCS) layout, so a stream of frames costs one forward and one inverse real DFT each
(:func:`pbpf_lab.correlation.correlate`).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from scipy import fft as sfft

from . import checks
from .errors import ImageError, SettingsError, TemplateError
from .template import Template

#: Default width of the border taper of :func:`~pbpf_lab.correlation.correlate`, px.
TAPER_PX = 8

#: Lag windows :class:`GMFSettings` offers (see :func:`_lag_window`).
LAG_WINDOWS = ("hann-autocorrelation", "hann")

# Immerkær's noise kernel: the difference of two Laplacians; blind to planes and ramps.
_NOISE_KERNEL = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)


#: The longest lag window accepted, px: longer lags are estimation noise (see
#: ``GMFSettings.max_lag_px``), and the window costs as the lag squared.
MAX_LAG_PX = 200.0


@dataclass(frozen=True)
class GMFSettings:
    """How the GMF is designed.

    Attributes
    ----------
    regularisation : float
        ``ε``: the denominator gets ``ε · mean(D_b)`` added (dimensionless). Default 1e-3.
    min_noise_sigma : float
        Floor under the estimated sensor noise ``σ_n`` in ``N`` (fraction of the intensity
        range). On a (synthetic) frame without noise, ``N`` would vanish and the filter would
        sharpen until an obstacle 1 % off the template's size answered at half strength; no
        camera is that clean. Default 0.01.
    zero_dc : bool
        Zero the filter's DC bin (the correlation ignores the image mean). Default True.
    mask_fraction : float
        Scene-estimated floor: a pixel is "not floor" when it lies farther than this fraction
        of the template's contrast from the scene's median. Default 0.5.
    mask_dilation_px : int
        Growth of that mask so the obstacles' blurred edges are excluded too, px, on top of
        the smoothing's sigma (below), which spreads an edge over about that much. Default 3.
    mask_smooth_frac : float
        The scene is smoothed by a Gaussian of this fraction of the template's radius (at
        least 2 px) before that test. Obstacles are large and survive it; a floor's own
        dark or bright grains (gravel, grass, wood grain) average out and stay in the
        estimate. Smoothed by only 2 px, a grass floor at its photo's contrast lost half its
        pixels to the mask, the estimate kept only its quiet parts, and the filter let the
        rest through (five false obstacles on six layouts). What the mask then misses of an
        obstacle's spread edge leaks into ``C_b`` and acts as a hidden regulariser (grown by
        3 px only, a one-angle template's LE on map0 fell from 0.53 to 0.12 px), hence the
        growth by the sigma as well. Default 0.4.
    max_lag_px : float
        Lag window of the floor's autocovariance: ``C_b`` is multiplied by a window that
        reaches 0 at this distance (a Blackman-Tukey spectral estimate) and whose transform
        is non-negative (the autocorrelation of a Hann window, see :func:`_lag_window`), so
        the smoothed spectrum stays a power spectrum on any floor. Long lags of a
        periodogram are mostly estimation noise and the image's border discontinuity; left
        in, they carve sharp notches into ``D_b`` and give ``h`` a long reach, so every
        obstacle rings across the whole plane. 0 keeps every lag. Default 50 px (this
        window falls off sooner than a plain Hann of the same reach, which had 30 px); at
        most :data:`MAX_LAG_PX`.
    lag_window : {"hann-autocorrelation", "hann"}
        The window's shape (see :func:`_lag_window`). ``"hann"`` is the plain Hann window of
        earlier versions, whose transform has negative side lobes; kept to show what it did
        on periodic floors. Default ``"hann-autocorrelation"``.
    detrend : bool
        Remove the floor's least-squares plane (the illumination's linear trend) before
        estimating ``C_b``. A point-symmetric template does not respond to a linear ramp, and
        counted as stationary clutter the ramp would make the filter suppress the obstacles'
        own low frequencies (it would see only their edges and miss a slightly smaller one).
        Measured on the bundled maps it costs more discrimination than it buys, so it is
        off by default (kept for teaching). Default False.
    scales : tuple of float
        Magnifications of the template: one filter per scale, a *bank*; the correlation plane
        is the maximum of the normalised planes. A single GMF is so sharp that an obstacle 5 %
        smaller than its template answers at half strength; a bank with 5 % steps keeps every
        size in its range above 0.6. Default (1.0,), a single filter (``detect`` uses a bank).
    design_blur_px : float
        Extra Gaussian blur given to the template before the filter is designed, px. A GMF
        puts its gain where the floor is quiet, at the high frequencies of the obstacle's edge;
        a scene a little blurrier than the template has lost them, and the filter misses it
        (measured: 1.0 px of scene blur against a 0.7 px template lost 7 of the 68 bundled
        obstacles, 1.5 px lost all). A filter matched to a blurrier edge still answers a
        sharp one, not the converse, so the filter is designed for a blurrier camera than
        the template's. Default 0 (``detect`` uses 1.0 px).
    """

    regularisation: float = 1e-3
    min_noise_sigma: float = 0.01
    zero_dc: bool = True
    mask_fraction: float = 0.5
    mask_dilation_px: int = 3
    mask_smooth_frac: float = 0.4
    max_lag_px: float = 50.0
    lag_window: str = "hann-autocorrelation"
    detrend: bool = False
    scales: tuple = (1.0,)
    design_blur_px: float = 0.0

    def __post_init__(self) -> None:
        """Check every setting (:class:`~pbpf_lab.errors.SettingsError`)."""
        checks.setting(self, "regularisation", checks.non_negative)
        checks.setting(self, "min_noise_sigma", checks.non_negative)
        checks.setting(self, "zero_dc", checks.boolean)
        checks.setting(self, "mask_fraction", checks.in_range, 0.05, 1.0)
        checks.setting(self, "mask_dilation_px", checks.integer, lo=0, hi=100)
        checks.setting(self, "mask_smooth_frac", checks.in_range, 0.0, 2.0)
        # Bounded: the window's block and its FFT grow as the lag squared (1000 px: 5 s).
        checks.setting(self, "max_lag_px", checks.in_range, 0.0, MAX_LAG_PX)
        checks.setting(self, "lag_window", checks.one_of, LAG_WINDOWS)
        checks.setting(self, "detrend", checks.boolean)
        try:
            scales = tuple(float(z) for z in self.scales)
        except (TypeError, ValueError, OverflowError):
            raise SettingsError(
                f"scales must be a sequence of numbers, got {checks.describe(self.scales)}"
            ) from None
        if not scales or len(scales) > 16:
            raise SettingsError("scales must hold between 1 and 16 magnifications")
        for z in scales:
            checks.in_range("scales", z, 0.25, 4.0)
        object.__setattr__(self, "scales", scales)
        checks.setting(self, "design_blur_px", checks.in_range, 0.0, 10.0)


def noise_sigma(image: np.ndarray) -> float:
    """Robust estimate of white-noise sigma: median absolute response of Immerkær's kernel
    (norm 6) scaled to a Gaussian's sigma (1.4826 · MAD). Edges are a minority and a median
    ignores them; smooth texture and illumination ramps hardly respond.
    """
    img = np.asarray(image, dtype=np.float32)
    if min(img.shape) < 3:
        return 0.0
    resp = cv2.filter2D(img, cv2.CV_32F, _NOISE_KERNEL)[1:-1, 1:-1]
    # Every other row and column: a quarter of the samples, the same median to 0.5 %.
    return float(1.4826 * np.median(np.abs(resp[::2, ::2])) / 6.0)


@dataclass(frozen=True, eq=False)
class FloorStatistics:
    """The floor's statistics the GMF needs: mean ``m_b``, autocovariance ``C_b``, noise.

    Attributes
    ----------
    mean : float
        ``m_b``, the floor's mean intensity.
    autocov : ndarray, shape (h, w)
        ``C_b`` at circular lags (lag 0 at ``[0, 0]``), sensor noise removed from lag 0.
    noise_sigma : float
        ``σ_n``, the white sensor noise's standard deviation.
    kept_fraction : float
        Fraction of the image's pixels used (1 for an empty-floor image).
    source : str
        ``"background"``, ``"scene"`` or ``"model"``.
    """

    mean: float
    autocov: np.ndarray
    noise_sigma: float
    kept_fraction: float = 1.0
    source: str = "model"

    def __post_init__(self) -> None:
        """Keep ``C_b`` as a read-only float64 array."""
        a = np.ascontiguousarray(self.autocov, dtype=np.float64)
        a.setflags(write=False)
        object.__setattr__(self, "autocov", a)

    @property
    def variance(self) -> float:
        """The floor's variance without sensor noise, ``C_b(0)``."""
        return float(self.autocov[0, 0])

    @classmethod
    def white(
        cls, mean: float, sigma: float, noise_sigma: float, shape: tuple[int, int]
    ) -> FloorStatistics:
        """A white (spatially uncorrelated) floor of standard deviation ``sigma``."""
        c = np.zeros(shape)
        c[0, 0] = sigma**2
        return cls(mean, c, noise_sigma, 1.0, "model")

    def on_grid(self, shape: tuple[int, int]) -> np.ndarray:
        """``C_b`` on another DFT grid: lags shorter than half of both grids are kept, the
        rest set to 0 (a floor's correlation is short next to the image).
        """
        if tuple(shape) == self.autocov.shape:
            return self.autocov
        out = np.zeros(shape)
        hy = min(shape[0], self.autocov.shape[0]) // 2
        hx = min(shape[1], self.autocov.shape[1]) // 2
        for sy in (slice(0, hy), slice(-hy, None) if hy else slice(0, 0)):
            for sx in (slice(0, hx), slice(-hx, None) if hx else slice(0, 0)):
                out[sy, sx] = self.autocov[sy, sx]
        return out


def floor_statistics(
    image: np.ndarray,
    template: Template | None = None,
    *,
    empty: bool = False,
    settings: GMFSettings = GMFSettings(),
) -> FloorStatistics:
    """Estimate ``m_b``, ``C_b`` and ``σ_n`` from an image.

    Parameters
    ----------
    image : ndarray
        An empty-floor image (``empty=True``: every pixel is floor, but for its fixed
        markings when ``template`` is given), or the scene itself (obstacles are masked
        out; ``template`` gives the contrast that tells them apart).
    template : Template, optional
        Required when ``empty`` is false. With ``empty``, an empty floor's markings (tape,
        print) standing out from it by more than half the obstacles' contrast and
        :data:`MARKING_SPREADS` of its robust spread are left out of its statistics.
    empty : bool
        Whether ``image`` shows the empty workspace.
    settings : GMFSettings
        The masking knobs.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> fs = floor_statistics(0.5 + 0.1 * rng.standard_normal((64, 64)), empty=True)
    >>> round(fs.mean, 2), round(fs.noise_sigma, 1)
    (0.5, 0.1)
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2 or img.size == 0 or not np.all(np.isfinite(img)):
        raise ImageError("floor image must be a finite 2-D gray array")
    sigma_n = noise_sigma(img)
    if empty:
        keep = np.ones(img.shape, bool) if template is None else _markings_kept(img, template)
    else:
        if template is None:
            raise TemplateError("estimating the floor from the scene needs the template's contrast")
        # Decide on a smoothed copy: obstacles are large, and neither sensor noise nor the
        # floor's own grain must push floor pixels past the mask's threshold.
        sigma = max(2.0, settings.mask_smooth_frac * template.radius_px)
        keep = ~_obstacle_mask(img, sigma, settings, template)
        if keep.mean() < 0.05:
            raise ImageError(
                "too little floor is visible to estimate its statistics "
                "(less than 5 % of the image); pass an empty-floor background"
            )
    frac = float(keep.mean())
    m_b = float(img[keep].mean())
    resid = img - m_b
    if settings.detrend:
        resid = resid - _plane_fit(resid, keep)
    x = np.where(keep, resid, 0.0).astype(np.float32)
    spec = cv2.dft(x)
    power = cv2.mulSpectrums(spec, spec, 0, conjB=True)  # |X|², in CCS
    c = cv2.idft(power, flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT).astype(np.float64)
    c /= img.size * frac
    c[0, 0] = max(c[0, 0] - sigma_n**2, 0.0)
    return FloorStatistics(m_b, c, sigma_n, frac, "background" if empty else "scene")


#: An empty floor's fixed markings (tape, print) are left out of its statistics: pixels, on
#: a copy smoothed by this much (px), farther from the floor's median than the obstacles'
#: half contrast and than this many of the floor's robust spreads, grown by 2 px.
MARKING_SMOOTH_PX = 1.5
MARKING_SPREADS = 5.0


def _markings_kept(img: np.ndarray, template: Template) -> np.ndarray:
    """Which pixels of an empty floor are its floor, not a fixed marking on it (see
    :data:`MARKING_SPREADS`); all of them where the markings would be most of the image.
    """
    smooth = cv2.GaussianBlur(img.astype(np.float32), (0, 0), MARKING_SMOOTH_PX)
    sample = smooth[::2, ::2]
    med = float(np.median(sample))
    spread = 1.4826 * float(np.median(np.abs(sample - med)))
    contrast = abs(template.contrast)
    if template.floor_level > 0 and med > 0:
        contrast *= med / template.floor_level
    far = np.abs(smooth - med) > max(0.5 * contrast, MARKING_SPREADS * spread)
    if not far.any():
        return ~far
    far = cv2.dilate(far.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    return ~far if far.mean() < 0.5 else np.ones(img.shape, bool)


#: Widest Gaussian (sigma, px) the obstacle mask is smoothed with at full resolution. A blur
#: and a dilation cost the image's pixels times their width: for a wider one (a template of
#: radius 990 px asked sigma 396 and four minutes on 6 MP) the mask is made on the image
#: scaled down so that the blur is this wide there, then scaled back.
MASK_FULL_SIGMA_PX = 16.0


def _obstacle_mask(img: np.ndarray, sigma: float, settings: GMFSettings, template: Template):
    # Where the image, smoothed, stands out from its median by a fraction of the obstacles'
    # contrast, grown by the dilation and the blur's reach.
    f = max(1, int(sigma // MASK_FULL_SIGMA_PX))
    small: np.ndarray = img.astype(np.float32)
    if f > 1:
        size = (max(1, img.shape[1] // f), max(1, img.shape[0] // f))
        small = cv2.resize(small, size, interpolation=cv2.INTER_AREA)
    smooth = cv2.GaussianBlur(small, (0, 0), sigma / f)
    step = 2 if f == 1 else 1  # a quarter of the pixels: the same median
    med = float(np.median(smooth[::step, ::step]))
    # The obstacles' contrast at this image's exposure: the template's times the ratio of
    # this floor's level to the template's (a room half as bright halves every contrast).
    contrast = abs(template.contrast)
    if template.floor_level > 0 and med > 0:
        contrast *= med / template.floor_level
    far = np.abs(smooth - med) > settings.mask_fraction * contrast
    grow = -(-(settings.mask_dilation_px + int(np.ceil(sigma))) // f)
    if grow:
        k = 2 * grow + 1
        far = cv2.dilate(far.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    if f > 1:
        far = cv2.resize(far.astype(np.uint8), img.shape[::-1], interpolation=cv2.INTER_NEAREST)
        far = far > 0
    return far


def _plane_fit(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Least-squares plane ``a + b x + c y`` through ``values[keep]``, evaluated everywhere."""
    h, w = values.shape
    yy, xx = np.mgrid[0:h, 0:w]
    xs = (xx - w / 2) / w
    ys = (yy - h / 2) / h
    a = np.column_stack([np.ones(keep.sum()), xs[keep], ys[keep]])
    coef, *_ = np.linalg.lstsq(a, values[keep], rcond=None)
    return coef[0] + coef[1] * xs + coef[2] * ys


def _rfft_weights(width: int) -> np.ndarray:
    """Multiplicity of each rfft column in the full spectrum (Parseval on half-spectra)."""
    wts = np.full(width // 2 + 1, 2.0)
    wts[0] = 1.0
    if width % 2 == 0:
        wts[-1] = 1.0
    return wts


def _window_autocorrelation(support: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``R(k) = Σ_m (1 - w̄)(m + k) (1 - w̄)(m)`` on the circular grid of ``shape``.

    Expanded, ``R = P - 2 A + R_w`` (``P`` pixels, ``A = Σ w̄``), and the support's own
    autocorrelation ``R_w`` reaches only as far as the template's size: it is computed on a
    small grid instead of by two full-size DFTs.
    """
    w = np.asarray(support, dtype=np.float64)
    s = w.shape[0]
    n = 2 * s
    small = np.zeros((n, n))
    small[:s, :s] = w
    r_small = sfft.irfft2(np.abs(sfft.rfft2(small)) ** 2, s=(n, n))  # lags -s+1 .. s-1
    out = np.full(shape, shape[0] * shape[1] - 2 * w.sum())
    lags = np.arange(-(s - 1), s)
    iy = np.mod(lags, shape[0])
    ix = np.mod(lags, shape[1])
    block = r_small[np.mod(lags, n)][:, np.mod(lags, n)]
    # np.add.at: on a grid smaller than twice the template, two lags can wrap onto one bin.
    np.add.at(out, (iy[:, None], ix[None, :]), block)
    return out


def _lag_window(
    shape: tuple[int, int], max_lag: float, kind: str = "hann-autocorrelation"
) -> np.ndarray:
    """See :func:`_lag_window_of` (made once per grid, lag and kind: a read-only array)."""
    return _lag_window_of(tuple(int(v) for v in shape), float(max_lag), str(kind))


@functools.lru_cache(maxsize=16)
def _lag_window_of(shape: tuple[int, int], max_lag: float, kind: str) -> np.ndarray:
    """Lag window on the circular lags of ``shape``: 1 at lag 0, 0 from ``max_lag`` on.

    ``"hann-autocorrelation"`` (the default) is the autocorrelation of a radial Hann window
    of radius ``max_lag / 2``, normalised to 1 at lag 0. Its transform is ``|DFT(Hann)|²``,
    never negative (Bochner), so the smoothed spectrum ``DFT(C_b · window) = S_b ⊛
    |DFT(Hann)|²`` is a power spectrum whatever the floor. ``"hann"``, a radial Hann window
    over the lags themselves (the earlier choice, kept to show the difference), has a
    transform with negative side lobes: around the sharp lines of a periodic floor (bricks,
    parquet) the smoothed ``D_b`` went negative, was clipped to 0, and the filter passed the
    floor's period at full gain.

    Only lags shorter than ``max_lag`` are non-zero, so only the blocks holding them are
    computed; on an image smaller than the window the lags wrap (the periodised window, whose
    transform is the sampled one: still non-negative), and it is scaled back to 1 at lag 0.
    """
    k = int(np.ceil(max_lag))
    lags = np.arange(-k, k + 1)
    dist = np.hypot(lags[:, None], lags[None, :])
    if kind == "hann":
        block = 0.5 + 0.5 * np.cos(np.pi * dist / max_lag)
    else:
        n = 4 * k + 4  # room for the linear (not circular) autocorrelation
        f = np.fft.fftfreq(n, 1.0 / n)
        half = max_lag / 2
        r = np.hypot(f[:, None], f[None, :])
        hann = np.where(r < half, 0.5 + 0.5 * np.cos(np.pi * r / half), 0.0)
        auto = sfft.irfft2(np.abs(sfft.rfft2(hann)) ** 2, s=(n, n))
        block = auto[np.ix_(lags % n, lags % n)] / auto[0, 0]
    block[dist >= max_lag] = 0.0
    out = np.zeros(shape)
    np.add.at(out, (lags[:, None] % shape[0], lags[None, :] % shape[1]), block)
    out /= out[0, 0]  # 1 at lag 0 also when lags wrapped onto it
    out.setflags(write=False)
    return out


def border_taper(shape: tuple[int, int], width_px: int = TAPER_PX) -> np.ndarray:
    """A window that is 1 inside and falls to 0 at the border as a raised cosine over
    ``width_px`` pixels (float32).
    """
    h, w = shape
    width_px = checks.integer("width_px", width_px, lo=0)

    def ramp(n: int) -> np.ndarray:
        r = np.ones(n, np.float32)
        k = min(int(width_px), n // 2)
        if k > 0:
            edge = 0.5 - 0.5 * np.cos(np.pi * (np.arange(k) + 0.5) / k)
            r[:k] = edge
            r[n - k :] = edge[::-1]
        return r

    return np.outer(ramp(h), ramp(w)).astype(np.float32)


def ccs_real_gain(half: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A real spectrum ``half`` (rfft half-grid, ``(M, N//2 + 1)``) laid out as a gain per slot
    of OpenCV's packed CCS format, so ``cv2.multiply(cv2.dft(f), gain)`` equals
    ``cv2.mulSpectrums(cv2.dft(f), cv2.dft(h), 0)`` for the real-spectrum filter ``h``.

    In CCS, columns ``2k-1, 2k`` hold the real and imaginary parts of frequency column ``k``;
    the first column (and the last, for even ``N``) packs the purely real DFT of a column:
    rows ``2j-1, 2j`` hold frequency row ``j``, row 0 the DC and, for even ``M``, the last row
    the Nyquist row. A real gain multiplies a real and an imaginary slot alike.
    """
    m, n = shape
    g = np.empty((m, n), np.float32)
    k = np.arange(1, (n + 1) // 2)
    g[:, 2 * k - 1] = half[:, k]
    g[:, 2 * k] = half[:, k]
    j = np.arange(1, (m + 1) // 2)
    edges = [(0, 0)] + ([(n - 1, n // 2)] if n % 2 == 0 else [])
    for col, freq in edges:
        g[0, col] = half[0, freq]
        g[2 * j - 1, col] = half[j, freq]
        g[2 * j, col] = half[j, freq]
        if m % 2 == 0:
            g[m - 1, col] = half[m // 2, freq]
    return g


def _embed(small: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Place a centred odd-sized array on a DFT grid with its centre at index [0, 0]
    (float32): its four quarters at the grid's corners.
    """
    out = np.zeros(shape, np.float32)
    s = small.shape[0]
    k = s // 2
    rows = np.arange(-k, s - k) % shape[0]
    cols = np.arange(-k, s - k) % shape[1]
    out[np.ix_(rows, cols)] += small  # (+=: on a grid smaller than it, lags wrap onto one)
    return out


# --------------------------------------------------------------------------------------------
# Spectra in OpenCV's packed (CCS) layout
# --------------------------------------------------------------------------------------------


def _ccs_im_slots(shape: tuple[int, int]) -> tuple[tuple, tuple]:
    """Index expressions of the imaginary slots of a CCS spectrum, each with the real slot
    before it: the interior columns' pairs ``(2k-1, 2k)`` and, in the first column (and the
    last, for even width), the row pairs ``(2j-1, 2j)``.
    """
    m, n = shape
    kmax, jmax = (n - 1) // 2, (m - 1) // 2
    cols = [0] + ([n - 1] if n % 2 == 0 else [])
    interior = ((slice(None), slice(2, 2 * kmax + 1, 2)), (slice(None), slice(1, 2 * kmax, 2)))
    edges = tuple(
        ((slice(2, 2 * jmax + 1, 2), c), (slice(1, 2 * jmax, 2), c)) for c in cols if jmax > 0
    )
    return (interior,) if kmax > 0 else (), edges


def _as_gain(spectrum: np.ndarray) -> np.ndarray:
    """A real spectrum in CCS (its imaginary slots 0) laid out as a gain per slot: each
    imaginary slot takes its real slot's value (:func:`ccs_real_gain` from a CCS array).
    """
    g = spectrum.copy()
    interior, edges = _ccs_im_slots(spectrum.shape)
    for im, re in interior + edges:
        g[im] = g[re]
    return g


def _im_part(spectrum: np.ndarray) -> np.ndarray:
    """The values of a CCS spectrum's imaginary slots, flattened."""
    interior, edges = _ccs_im_slots(spectrum.shape)
    parts = [spectrum[im].ravel() for im, _ in interior + edges]
    return np.concatenate(parts) if parts else np.zeros(0)


def _conj(spectrum: np.ndarray) -> np.ndarray:
    """The complex conjugate of a CCS spectrum (its imaginary slots negated)."""
    out = spectrum.copy()
    interior, edges = _ccs_im_slots(spectrum.shape)
    for im, _ in interior + edges:
        out[im] = -out[im]
    return out


def _ccs_weights(shape: tuple[int, int]) -> np.ndarray:
    """Each CCS slot's multiplicity in the full spectrum: a sum of ``w · |slot|²`` over the
    slots is ``Σ |X|²`` over every frequency (Parseval on a packed spectrum).
    """
    m, n = shape
    w = np.full(shape, 2.0)
    for c in [0] + ([n - 1] if n % 2 == 0 else []):
        w[0, c] = 1.0  # DC (or the Nyquist column's first row)
        if m % 2 == 0:
            w[m - 1, c] = 1.0  # the Nyquist row
    return w


def _ccs_to_half(spectrum: np.ndarray) -> np.ndarray:
    """A CCS spectrum as the rfft half-grid, complex128 (for teaching and tests)."""
    m, n = spectrum.shape
    s = spectrum.astype(np.float64)
    half = np.zeros((m, n // 2 + 1), complex)
    k = np.arange(1, (n + 1) // 2)
    half[:, k] = s[:, 2 * k - 1] + 1j * s[:, 2 * k]
    j = np.arange(1, (m + 1) // 2)
    for col, freq in [(0, 0)] + ([(n - 1, n // 2)] if n % 2 == 0 else []):
        half[0, freq] = s[0, col]
        half[j, freq] = s[2 * j - 1, col] + 1j * s[2 * j, col]
        half[m - j, freq] = np.conj(half[j, freq])
        if m % 2 == 0:
            half[m // 2, freq] = s[m - 1, col]
    return half


@dataclass(frozen=True, eq=False)
class Filter:
    """One filter of a bank: the template at ``scale``, designed for one DFT grid.

    Attributes
    ----------
    scale : float
        The template's magnification.
    packed : ndarray or None
        ``H / (P · expected_peak)`` in OpenCV's packed (CCS) layout, float32 (a template
        without point symmetry) ...
    gain : ndarray or None
        ... or, when ``H`` is real (zero-phase), the same as a gain per CCS slot.
    expected_peak : float
        The raw correlation at a clean obstacle's centre (the template on the mean floor).
    template : Template
        The template as the filter was designed for it (scaled and blurred; its
        ``rotations`` hold the average alone).
    """

    scale: float
    packed: np.ndarray | None
    gain: np.ndarray | None
    expected_peak: float
    template: Template
    _numerator: np.ndarray = field(repr=False)
    _denominator: np.ndarray = field(repr=False)

    @property
    def half(self) -> np.ndarray:
        """``H = conj(T + m_b W̄) / (D_b + N)`` on the rfft half-grid, complex128 (unscaled)."""
        return np.conj(_ccs_to_half(self._numerator)) / self.denominator

    @property
    def denominator(self) -> np.ndarray:
        """``D_b + N`` plus the regulariser, on the rfft half-grid, float64."""
        return _ccs_to_half(self._denominator).real


@dataclass(frozen=True, eq=False)
class GMF:
    """A designed GMF (or a bank of them, one per template scale) for one DFT grid: its
    template, floor statistics and settings, and one :class:`Filter` per scale. Immutable;
    :func:`design_gmf` builds it, :meth:`for_shape` designs the same filter for another grid.
    """

    template: Template
    floor: FloorStatistics
    settings: GMFSettings
    shape: tuple
    filters: tuple
    seconds: float = 0.0
    blur_cov_px2: tuple | None = None

    @property
    def scales(self) -> tuple[float, ...]:
        """The template magnifications of the bank (``settings.scales``)."""
        return self.settings.scales

    def _check(self, shape) -> None:
        if shape is not None and tuple(int(v) for v in shape) != self.shape:
            raise TemplateError(
                f"this filter is designed for {self.shape[1]} x {self.shape[0]} px frames, "
                f"not {shape[1]} x {shape[0]} px: design one for that size (GMF.for_shape)"
            )

    def spectrum(self, shape: tuple[int, int] | None = None, scale: float = 1.0) -> Filter:
        """The filter of the template at ``scale`` (``shape``, if given, must be the grid's)."""
        self._check(shape)
        for f in self.filters:
            if abs(f.scale - float(scale)) < 1e-9:
                return f
        raise TemplateError(f"no filter at scale {scale:g} in the bank {self.scales}")

    def bank(self, shape: tuple[int, int] | None = None) -> tuple[Filter, ...]:
        """One :class:`Filter` per scale of :attr:`scales`."""
        self._check(shape)
        return self.filters

    def expected_peak(self, shape: tuple[int, int] | None = None, scale: float = 1.0) -> float:
        """The raw correlation value at the centre of a clean obstacle (the template itself on
        the mean floor, no noise): ``(1/P) Σ |T_c|² / (D_b + N)``. The plane that
        :func:`~pbpf_lab.correlation.correlate` returns is divided by it, so there a clean
        obstacle answers 1.
        """
        return self.spectrum(shape, scale).expected_peak

    def kernel(self, shape: tuple[int, int] | None = None, scale: float = 1.0) -> np.ndarray:
        """The filter's impulse response ``h = IDFT(H)`` on the grid (lag 0 at ``[0, 0]``)."""
        return sfft.irfft2(self.spectrum(shape, scale).half, s=self.shape)

    def for_shape(self, shape: tuple[int, int]) -> GMF:
        """The same design (template, floor, settings, blur) on the DFT grid of ``shape``."""
        if tuple(int(v) for v in shape) == self.shape:
            return self
        cov = None if self.blur_cov_px2 is None else np.array(self.blur_cov_px2).reshape(2, 2)
        return design_gmf(self.template, self.floor, shape, self.settings, blur_cov_px2=cov)


def _design_filter(
    template: Template,
    floor: FloorStatistics,
    shape: tuple[int, int],
    settings: GMFSettings,
    c_b: np.ndarray,
    scale: float,
    blur_cov: np.ndarray | None,
) -> Filter:
    """One filter of eq. (3), in CCS: ``H = conj(T_c) / (D_b + N + ε mean(D_b))``. Its
    spectra are float32 (a filter needs no more), each full-size array made once and then
    worked on in place.
    """
    # The design reads the average and its support only: the rotations (for display) are
    # not scaled and blurred with them (18 warps and blurs, a third of a design's time).
    t = replace(template, rotations=template.image[None]).scaled(scale)
    cov = np.eye(2) * settings.design_blur_px**2
    if blur_cov is not None:
        cov = cov + blur_cov
    t = t.blurred(float(np.sqrt(cov[0, 0])) if _isotropic(cov) else cov)
    if t.size_px > shape[0] or t.size_px > shape[1]:
        raise TemplateError(
            f"template ({t.size_px} x {t.size_px} px) is larger than the "
            f"image ({shape[1]} x {shape[0]} px)"
        )
    npix = shape[0] * shape[1]
    m_b = floor.mean
    tc = cv2.dft(_embed(t.image - m_b * t.support, shape))  # t̄ - m_b w̄: T + m_b W̄ off DC
    r_win = _window_autocorrelation(t.support, shape)
    denom = cv2.dft((c_b * r_win).astype(np.float32))
    np.maximum(denom, 0.0, out=denom)  # an expected power is >= 0 (real slots)
    _to_gain(denom)
    sigma_n = max(floor.noise_sigma, settings.min_noise_sigma)
    # ε · mean(D_b): the mean of a spectrum over the whole grid is its lag-0 value.
    denom += npix * sigma_n**2 + settings.regularisation * float(c_b[0, 0] * r_win[0, 0]) + 1e-30
    if settings.zero_dc:
        tc[0, 0] = 0.0
    expected = _parseval(tc * tc / denom) / npix
    if not expected > 0:
        raise TemplateError("the template has no contrast against this floor")
    h = tc / denom
    _negate_im(h)  # H = conj(T_c) / D, in CCS
    h *= np.float32(1.0 / (npix * expected))  # the inverse DFT's 1/P and the normalisation
    # A template averaged over rotations that include 180° is point-symmetric, so T and H
    # are real (a zero-phase filter): the product with a frame's spectrum is then one
    # elementwise multiply by a gain instead of a complex product.
    im = _im_part(h)
    packed = gain = None
    if not im.size or np.abs(im).max() <= 1e-5 * np.abs(h).max():
        gain = _to_gain(h)
    else:
        packed = h
    return Filter(float(scale), packed, gain, expected, t, tc, denom)


def _parseval(spectrum: np.ndarray) -> float:
    """``Σ_ccs w · spectrum``, ``w`` :func:`_ccs_weights` (the few slots of weight 1 taken
    off twice the sum), accumulated in float64.
    """
    m, n = spectrum.shape
    total = 2.0 * float(spectrum.sum(dtype=np.float64))
    for c in [0] + ([n - 1] if n % 2 == 0 else []):
        total -= float(spectrum[0, c])
        if m % 2 == 0:
            total -= float(spectrum[m - 1, c])
    return total


def _to_gain(spectrum: np.ndarray) -> np.ndarray:
    """:func:`_as_gain` in place (returns ``spectrum``)."""
    interior, edges = _ccs_im_slots(spectrum.shape)
    for im, re in interior + edges:
        spectrum[im] = spectrum[re]
    return spectrum


def _negate_im(spectrum: np.ndarray) -> None:
    """:func:`_conj` in place."""
    interior, edges = _ccs_im_slots(spectrum.shape)
    for im, _ in interior + edges:
        spectrum[im] *= -1


def _isotropic(cov: np.ndarray) -> bool:
    return abs(cov[0, 1]) < 1e-12 and abs(cov[0, 0] - cov[1, 1]) < 1e-12


def lagged_autocov(floor: FloorStatistics, shape: tuple[int, int], settings: GMFSettings):
    """``C_b`` on the grid of ``shape`` times the lag window (:attr:`GMFSettings.max_lag_px`)."""
    c_b = floor.on_grid(shape)
    if settings.max_lag_px > 0:
        c_b = c_b * _lag_window(shape, settings.max_lag_px, settings.lag_window)
    return np.ascontiguousarray(c_b, dtype=np.float64)


def design_gmf(
    template: Template,
    floor: FloorStatistics,
    shape: tuple[int, int] | None = None,
    settings: GMFSettings = GMFSettings(),
    *,
    blur_cov_px2: np.ndarray | None = None,
) -> GMF:
    """Design the GMF of eq. (3) for ``template`` on a floor with statistics ``floor``.

    Parameters
    ----------
    template : Template
        The obstacle's template.
    floor : FloorStatistics
        The floor's mean, autocovariance and noise.
    shape : (int, int), optional
        ``(height, width)`` of the frames (the DFT grid); default the floor statistics' grid.
    settings : GMFSettings
        The bank's scales, the design blur, the regulariser and the lag window.
    blur_cov_px2 : ndarray, shape (2, 2), optional
        Blur to give the template before the design, on top of
        :attr:`GMFSettings.design_blur_px`: the covariance of a Gaussian, px² (a camera's
        defocus, or the motion during its exposure, relative to the template's own).

    Examples
    --------
    >>> from pbpf_lab.template import disk_template
    >>> g = design_gmf(disk_template(5.0), FloorStatistics.white(0.6, 0.05, 0.01, (64, 64)))
    >>> g.spectrum().gain.shape  # a real (zero-phase) filter: a gain per CCS slot
    (64, 64)
    """
    if not isinstance(template, Template):
        raise TemplateError(f"template must be a Template, got {type(template).__name__}")
    if not isinstance(floor, FloorStatistics):
        raise SettingsError(f"floor must be FloorStatistics, got {type(floor).__name__}")
    if not isinstance(settings, GMFSettings):
        raise SettingsError(f"settings must be a GMFSettings, got {type(settings).__name__}")
    grid = tuple(int(v) for v in (shape or floor.autocov.shape))
    if len(grid) != 2:
        raise SettingsError(f"shape must be (rows, cols), got {grid}")
    shape = (grid[0], grid[1])
    cov = None
    if blur_cov_px2 is not None:
        cov = np.asarray(blur_cov_px2, dtype=float).reshape(2, 2)
        if not np.all(np.isfinite(cov)) or np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() < -1e-9:
            raise SettingsError("blur_cov_px2 must be a finite positive semi-definite 2 x 2 matrix")
    t0 = time.perf_counter()
    c_b = lagged_autocov(floor, shape, settings)
    filters = tuple(
        _design_filter(template, floor, shape, settings, c_b, z, cov) for z in settings.scales
    )
    return GMF(
        template,
        floor,
        settings,
        shape,
        filters,
        time.perf_counter() - t0,
        None if cov is None else tuple(cov.ravel()),
    )
