"""Correlation with the GMF and location of its peaks (paper eq. 7-8).

``c = f ⊗ h`` with ``h = IDFT{H}`` (eq. 7), computed in the frequency domain with OpenCV's
real DFT on float32 and the filter's cached packed spectrum: one forward and one inverse DFT
per frame. Each obstacle gives a peak (eq. 8): the peaks are the 3x3 local maxima of ``c``
above a threshold, thinned by greedy non-maximum suppression (strongest first, a minimum
separation of about one radius), then refined to sub-pixel by a parabola through the peak and
its two neighbours along each axis.

With a bank of filters (one per template scale) the plane is the maximum of their planes,
each normalised by the peak a clean obstacle of its size gives.

As the plane is written, each :data:`TILE_PX` x :data:`TILE_PX` tile's largest ``|c|`` is kept
(:func:`correlate_frame`): the peaks are then searched only in the tiles over the threshold,
and DC's background (:func:`~pbpf_lab.metrics.discrimination_capability`) is read from the
tiles, so neither reads the whole plane again. Same results as the whole-plane searches.

Peaks are taken on ``c`` itself, not on ``|c|²``: the filter's numerator is the obstacle's
signed contrast, so a true obstacle gives a *positive* peak, and an object of opposite
polarity (a bright patch where obstacles are dark) a negative one, which is no obstacle. For
positive values the two orderings agree.

The DFT is circular: the image's opposite borders meet. The jump between them (an
illumination gradient makes one) would ring through a whitening filter, so the image is first
tapered to its mean over a band of :attr:`taper_px` pixels along its border (a raised cosine).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import cv2
import numpy as np

from . import checks
from ._jit import njit
from .gmf import GMF, TAPER_PX, border_taper  # noqa: F401  (border_taper: re-exported)


class Scratch:
    """Reusable float32 arrays for correlating frames, kept per frame size and per thread: one
    for the tapered frame and then its spectrum, one per extra plane of a bank, and the
    border taper. A fresh 1.2 MB array costs page faults on every frame: reusing them makes a
    frame about 1.5x faster. A :class:`~pbpf_lab.detection.Detector` keeps one; a frame
    correlated without one gets fresh arrays.
    """

    def __init__(self) -> None:
        self._local = threading.local()

    def _store(self) -> dict:
        store = getattr(self._local, "store", None)
        if store is None:
            store = self._local.store = {}
        return store

    def buffers(self, shape: tuple[int, int], n: int, role: str) -> tuple[np.ndarray, ...]:
        """``n`` float32 arrays of ``shape`` for ``role`` (this thread's)."""
        key = (role, tuple(shape), int(n))
        store = self._store()
        bufs = store.get(key)
        if bufs is None:
            bufs = store[key] = tuple(np.empty(shape, np.float32) for _ in range(n))
        return bufs

    def taper(self, shape: tuple[int, int], width_px: int) -> np.ndarray:
        """:func:`border_taper` of ``shape`` and ``width_px``, made once per size."""
        key = ("taper", tuple(shape), int(width_px))
        store = self._store()
        win = store.get(key)
        if win is None:
            win = store[key] = border_taper(shape, width_px)
        return win


def correlate(image: np.ndarray, gmf: GMF, *, taper_px: int = TAPER_PX) -> np.ndarray:
    """The correlation plane ``c = f ⊗ h`` (eq. 7), float32, the shape of ``image``.

    ``c`` is normalised so that a clean obstacle (the template itself on the mean floor)
    answers 1 at its centre. With a bank of scales (:attr:`GMFSettings.scales`) the plane is
    the maximum over the bank's normalised planes.

    Examples
    --------
    >>> from pbpf_lab.gmf import FloorStatistics, design_gmf
    >>> from pbpf_lab.template import disk_template
    >>> g = design_gmf(disk_template(4.0), FloorStatistics.white(0.6, 0.05, 0.01, (32, 32)))
    >>> img = np.full((32, 32), 0.6, np.float32); img[10:15, 20:25] = 0.25  # centred on (12, 22)
    >>> [int(i) for i in np.unravel_index(np.argmax(correlate(img, g, taper_px=0)), (32, 32))]
    [12, 22]
    """
    return correlate_bank(image, gmf, taper_px=taper_px)[0]


def correlate_bank(
    image: np.ndarray, gmf: GMF, *, taper_px: int = TAPER_PX, scratch: Scratch | None = None
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The correlation plane and the bank's plane for each scale (see :func:`correlate`).

    One forward DFT of the tapered frame, then per filter one spectrum product and one
    inverse DFT, each in place. The plane returned is a fresh array. With a bank of two or
    more filters and a ``scratch``, the per-scale planes are its arrays: read them before
    the next frame is correlated with the same scratch on the same thread. A frame's cost is
    mostly moving 1.2 MB arrays in and out of the cache, so it touches as few as it can: a
    product and inverse DFT in place take 0.6x the time of an inverse DFT into a second
    array.
    """
    c = correlate_frame(image, gmf, taper_px=taper_px, scratch=scratch)
    return c.plane, c.planes


@dataclass(frozen=True, eq=False)
class Correlation:
    """One frame's correlation (:func:`correlate_frame`).

    Attributes
    ----------
    plane : ndarray
        The correlation plane (the bank's maximum), float32, a fresh array.
    planes : list of ndarray
        Each scale's plane (with a bank and a :class:`Scratch`, its arrays: see
        :func:`correlate_bank`).
    tile_absmax : ndarray, shape (ceil(h / TILE_PX), ceil(w / TILE_PX))
        The largest ``|c|`` of each :data:`TILE_PX` x :data:`TILE_PX` tile of the plane: DC's
        background search (:func:`~pbpf_lab.metrics.discrimination_capability`) reads it
        instead of the whole plane.
    """

    plane: np.ndarray
    planes: list
    tile_absmax: np.ndarray


#: Side of the tiles of :attr:`Correlation.tile_absmax`, px.
TILE_PX = 8


def correlate_frame(
    image: np.ndarray, gmf: GMF, *, taper_px: int = TAPER_PX, scratch: Scratch | None = None
) -> Correlation:
    """The correlation plane, the bank's planes and the plane's tile maxima of ``|c|``.

    The tiles are taken as the plane is written (the bank's maximum and the tiles in one
    compiled pass), so that DC and the peaks need not read the 1.2 MB plane again, cold:
    0.5-0.6 ms less per 640 x 480 frame. A frame of another size than the filter's grid gets
    the filter designed anew for it (:meth:`GMF.for_shape`: a design per call).

    Examples
    --------
    >>> from pbpf_lab.gmf import FloorStatistics, design_gmf
    >>> from pbpf_lab.template import disk_template
    >>> g = design_gmf(disk_template(4.0), FloorStatistics.white(0.6, 0.05, 0.01, (32, 40)))
    >>> c = correlate_frame(np.full((32, 40), 0.6, np.float32), g)
    >>> c.tile_absmax.shape
    (4, 5)
    """
    f = np.ascontiguousarray(image, dtype=np.float32)
    bank = gmf.for_shape(f.shape).bank()
    scratch = scratch or Scratch()
    (spectrum,) = scratch.buffers(f.shape, 1, "spectrum")
    if taper_px > 0:
        _taper(f, scratch.taper(f.shape, taper_px), taper_px, out=spectrum)
        cv2.dft(spectrum, spectrum)  # in place, as the inverse DFTs below
    else:
        cv2.dft(f, dst=spectrum)
    h, w = f.shape
    tiles = np.empty((-(-h // TILE_PX), -(-w // TILE_PX)), np.float32)
    if len(bank) == 1:
        plane = _filtered(spectrum, bank[0], np.empty_like(f))
        _abs_tiles(plane, tiles, TILE_PX)
        return Correlation(plane, [plane], tiles)
    # The last filter's product and inverse DFT go into the spectrum's own array: one
    # array fewer through the cache.
    outs = scratch.buffers(f.shape, len(bank) - 1, "planes") + (spectrum,)
    planes = [_filtered(spectrum, sp, out) for sp, out in zip(bank, outs, strict=True)]
    plane = np.empty_like(f)
    first = planes[0]
    if len(planes) > 2:
        cv2.max(planes[0], planes[1], dst=plane)
        for p in planes[2:-1]:
            cv2.max(plane, p, dst=plane)
        first = plane
    _max_abs_tiles(first, planes[-1], plane, tiles, TILE_PX)
    return Correlation(plane, planes, tiles)


@njit(fastmath=True)
def _max_abs_tiles(a, b, out, tiles, t):
    """``out = max(a, b)``, and each ``t`` x ``t`` tile's largest ``|out|`` into ``tiles``
    (``out`` may be ``a``). Each column's running maximum over a band of ``t`` rows is kept
    (an elementwise loop, vectorised), and reduced to the band's tiles once per band; at
    the speed of ``cv2.max`` alone. fastmath: the planes are finite (the frame was checked).
    """
    h, w = a.shape
    col = np.zeros(w, np.float32)
    for r in range(h):
        for x in range(w):
            v = max(a[r, x], b[r, x])
            out[r, x] = v
            col[x] = max(col[x], abs(v))
        if r % t == t - 1 or r == h - 1:
            _band_to_tiles(col, tiles[r // t], t)


@njit(fastmath=True)
def _abs_tiles(c, tiles, t):
    """Each ``t`` x ``t`` tile's largest ``|c|`` into ``tiles`` (as :func:`_max_abs_tiles`)."""
    h, w = c.shape
    col = np.zeros(w, np.float32)
    for r in range(h):
        for x in range(w):
            col[x] = max(col[x], abs(c[r, x]))
        if r % t == t - 1 or r == h - 1:
            _band_to_tiles(col, tiles[r // t], t)


@njit(fastmath=True)
def _band_to_tiles(col, row, t):
    """A band's tiles from its columns' maxima; the columns are reset for the next band."""
    w = col.shape[0]
    for k in range(row.shape[0]):
        m = np.float32(0.0)
        for x in range(k * t, min(k * t + t, w)):
            m = max(m, col[x])
        row[k] = m
    col[:] = 0.0


def _filtered(spectrum: np.ndarray, sp, out: np.ndarray) -> np.ndarray:
    """One filter's plane into ``out``: the spectrum product, then an unscaled inverse DFT
    in place (the filter holds 1/P).
    """
    if sp.gain is not None:  # a zero-phase filter: a real gain per spectral slot
        cv2.multiply(spectrum, sp.gain, dst=out)
    else:
        cv2.mulSpectrums(spectrum, sp.packed, 0, out)
    cv2.idft(out, out, cv2.DFT_REAL_OUTPUT)
    return out


def _taper(f: np.ndarray, win: np.ndarray, taper_px: int, *, out: np.ndarray) -> None:
    """``out = (f - mean(f)) · win``, the window applied only on its border band (inside it
    the window is 1): one pass over the frame instead of two.
    """
    cv2.subtract(f, cv2.mean(f)[0], dst=out)  # type: ignore[call-overload]  # OpenCV takes a scalar
    h, w = f.shape
    kh, kw = min(int(taper_px), h // 2), min(int(taper_px), w // 2)  # as border_taper
    for rows, cols in (
        (slice(0, kh), slice(None)),
        (slice(h - kh, h), slice(None)),
        (slice(kh, h - kh), slice(0, kw)),
        (slice(kh, h - kh), slice(w - kw, w)),
    ):
        out[rows, cols] *= win[rows, cols]


@dataclass(frozen=True, eq=False)
class Peaks:
    """Correlation peaks, strongest first.

    Attributes
    ----------
    xy_px : ndarray, shape (n, 2)
        Sub-pixel positions ``(x, y)``.
    ij : ndarray, shape (n, 2)
        Integer pixel ``(row, col)`` of each peak.
    values : ndarray, shape (n,)
        ``c`` at each integer peak pixel.
    threshold : float
        The value a peak had to exceed.
    """

    xy_px: np.ndarray
    ij: np.ndarray
    values: np.ndarray
    threshold: float

    def __len__(self) -> int:
        """The number of peaks."""
        return len(self.values)


@njit
def _parabolic(m1, c0, p1):
    """Offset of a parabola's vertex through (-1, m1), (0, c0), (1, p1), clipped to ±0.5."""
    den = m1 - 2.0 * c0 + p1
    return min(max(0.5 * (m1 - p1) / den, -0.5), 0.5) if den < 0 else 0.0


@njit
def _suppress(c, cand, d2, subpixel, sign):
    """Greedy suppression of the candidates (flat indices, strongest first): a peak closer
    than ``sqrt(d2)`` to a kept one is dropped; then the parabolas (through ``sign · c``).
    Returns the kept rows, columns and sub-pixel x, y.
    """
    h, w = c.shape
    rows = np.empty(cand.shape[0], np.int64)
    cols = np.empty(cand.shape[0], np.int64)
    kept = 0
    for k in range(cand.shape[0]):
        r, q = cand[k] // w, cand[k] % w
        far = True
        for j in range(kept):
            if (r - rows[j]) ** 2 + (q - cols[j]) ** 2 < d2:
                far = False
                break
        if far:
            rows[kept], cols[kept] = r, q
            kept += 1
    rows, cols = rows[:kept], cols[:kept]
    x, y = cols.astype(np.float64), rows.astype(np.float64)
    if subpixel:
        for k in range(kept):
            r, q = rows[k], cols[k]
            if 0 < r < h - 1 and 0 < q < w - 1:
                x[k] += _parabolic(sign * c[r, q - 1], sign * c[r, q], sign * c[r, q + 1])
                y[k] += _parabolic(sign * c[r - 1, q], sign * c[r, q], sign * c[r + 1, q])
    return rows, cols, x, y


@njit
def _local_maxima(c, over, sign):
    """Of the pixels over the threshold (``over``, ``(x, y)`` rows in raster order), the flat
    indices of those where ``sign · c`` is no lower than at any of their (up to) eight
    neighbours.
    """
    h, w = c.shape
    cand = np.empty(over.shape[0], np.int64)
    n = 0
    for k in range(over.shape[0]):
        q, r = over[k, 0], over[k, 1]
        v = sign * c[r, q]
        is_max = True
        for rr in range(max(r - 1, 0), min(r + 2, h)):
            for qq in range(max(q - 1, 0), min(q + 2, w)):
                if not v >= sign * c[rr, qq]:
                    is_max = False
        if is_max:
            cand[n] = r * w + q
            n += 1
    return cand[:n]


@njit
def _local_maxima_in_tiles(c, threshold, tiles, t, sign):
    """:func:`_local_maxima` of the pixels where ``sign · c`` is over ``threshold``, found in
    the tiles whose largest ``|c|`` exceeds it (no other tile can hold one), in raster order.
    """
    h, w = c.shape
    hot = tiles > threshold
    n_over = 0
    for tr in range(tiles.shape[0]):
        for tc in range(tiles.shape[1]):
            if hot[tr, tc]:
                n_over += 1
    over = np.empty((n_over * t * t, 2), np.int64)
    n = 0
    for r in range(h):
        row = hot[r // t]
        for tc in range(row.shape[0]):
            if row[tc]:
                for q in range(tc * t, min(tc * t + t, w)):
                    if sign * c[r, q] > threshold:
                        over[n, 0], over[n, 1] = q, r
                        n += 1
    return _local_maxima(c, over[:n], sign)


def find_peaks(
    plane: np.ndarray,
    threshold: float,
    min_distance_px: float,
    *,
    subpixel: bool = True,
    max_peaks: int = 1000,
    tile_absmax: np.ndarray | None = None,
    tile_px: int = TILE_PX,
    negative: bool = False,
) -> Peaks:
    """Peaks of the correlation plane (eq. 8).

    Parameters
    ----------
    plane : ndarray
        The correlation plane ``c``.
    threshold : float
        A peak must have ``c > threshold``.
    min_distance_px : float
        Greedy non-maximum suppression: a peak closer than this to a stronger kept one is
        dropped.
    subpixel : bool
        Refine each position by separable parabolic interpolation.
    max_peaks : int
        At most this many candidates (the strongest) enter the suppression.
    tile_absmax : ndarray, optional
        The plane's tile maxima of ``|c|`` (:attr:`Correlation.tile_absmax`): only the tiles
        over the threshold are searched. The same peaks.
    tile_px : int
        The tiles' side, px.
    negative : bool
        Find the troughs below ``-threshold`` instead (where objects of the other polarity
        answer); their :attr:`Peaks.values` are ``c`` there, negative.

    Examples
    --------
    >>> c = np.zeros((20, 20), np.float32); c[5, 5] = 1; c[5, 7] = 0.9; c[15, 12] = 0.8
    >>> find_peaks(c, 0.5, 4.0, subpixel=False).ij.tolist()
    [[5, 5], [15, 12]]
    """
    threshold = checks.finite("threshold", threshold)
    min_distance_px = checks.in_range("min_distance_px", min_distance_px, 0.0, 1e8)
    max_peaks = checks.integer("max_peaks", max_peaks, lo=0)
    c = np.ascontiguousarray(plane, dtype=np.float32)
    sign = np.float32(-1.0 if negative else 1.0)
    if tile_absmax is not None:
        tiles = checks.plane_tiles(tile_absmax, c.shape, tile_px)
        # OpenCV's compare below takes the threshold as float32: so does this search.
        thr = float(np.float32(threshold))
        cand = _local_maxima_in_tiles(c, thr, tiles, int(tile_px), sign)
    else:
        # The pixels over the threshold (few) by OpenCV's vectorised compare and scan, then
        # which of them are 3x3 local maxima (compiled: a loop over them).
        if negative:
            over = cv2.findNonZero(cv2.compare(c, -float(threshold), cv2.CMP_LT))  # type: ignore[call-overload]
        else:
            over = cv2.findNonZero(cv2.compare(c, float(threshold), cv2.CMP_GT))  # type: ignore[call-overload]
        none = np.zeros(0, np.int64)
        cand = none if over is None else _local_maxima(c, over.reshape(-1, 2), sign)
    if len(cand) == 0:
        empty = np.zeros((0, 2))
        return Peaks(empty, empty.astype(int), np.zeros(0), float(threshold))
    order = np.argsort(-sign * c.ravel()[cand], kind="stable")[:max_peaks]  # ties: raster
    d2 = float(min_distance_px) ** 2
    rows, cols, x, y = _suppress(c, cand[order], d2, bool(subpixel), sign)
    vals = c[rows, cols].astype(np.float64)
    return Peaks(np.column_stack([x, y]), np.column_stack([rows, cols]), vals, float(threshold))
