"""Correlation with the GMF and location of its peaks (paper eq. 7-8).

``c = f ⊗ h`` with ``h = IDFT{H}`` (eq. 7), computed in the frequency domain with OpenCV's
real DFT on float32 and the filter's cached packed spectrum: one forward and one inverse DFT
per frame. Each obstacle gives a peak (eq. 8): the peaks are the 3x3 local maxima of ``c``
above a threshold, thinned by greedy non-maximum suppression (strongest first, a minimum
separation of about one radius), then refined to sub-pixel by a parabola through the peak and
its two neighbours along each axis.

With a bank of filters (one per template scale) the plane is the maximum of their planes,
each normalised by the peak a clean obstacle of its size gives.

Peaks are taken on ``c`` itself, not on ``|c|²``: the filter's numerator is the obstacle's
signed contrast, so a true obstacle gives a *positive* peak, and an object of opposite
polarity (a bright patch where obstacles are dark) a negative one, which is no obstacle. For
positive values the two orderings agree.

The DFT is circular: the image's opposite borders meet. The jump between them (an
illumination gradient makes one) would ring through a whitening filter, so the image is first
tapered to its mean over a band of :attr:`taper_px` pixels along its border (a raised cosine).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .gmf import GMF, TAPER_PX, border_taper  # noqa: F401  (border_taper: re-exported)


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


def correlate_bank(image: np.ndarray, gmf: GMF, *, taper_px: int = TAPER_PX
                   ) -> tuple[np.ndarray, list[np.ndarray]]:
    """The correlation plane and the bank's plane for each scale (see :func:`correlate`).

    One forward DFT of the tapered frame, then per filter one spectrum product and one
    inverse DFT, each in place. The plane returned is a fresh array. With a bank of two or
    more filters the per-scale planes are the filter's scratch arrays
    (:meth:`GMF.work_buffers`): read them before the next frame is correlated with the same
    filter on the same thread. A frame's
    cost is mostly moving 1.2 MB arrays in and out of the cache, so it touches as few as it
    can: a product and inverse DFT in place take 0.6x the time of an inverse DFT into a
    second array.
    """
    f = np.ascontiguousarray(image, dtype=np.float32)
    bank = gmf.bank(f.shape)
    (spectrum,) = gmf.work_buffers(f.shape)
    if taper_px > 0:
        _taper(f, gmf.border_window(f.shape, taper_px), taper_px, out=spectrum)
        cv2.dft(spectrum, spectrum)  # in place, as the inverse DFTs below
    else:
        cv2.dft(f, dst=spectrum)
    if len(bank) == 1:
        plane = _filtered(spectrum, bank[0], np.empty_like(f))
        return plane, [plane]
    planes = [_filtered(spectrum, sp, out)
              for sp, out in zip(bank, gmf.work_buffers(f.shape, planes=len(bank)))]
    plane = cv2.max(planes[0], planes[1])
    for p in planes[2:]:
        cv2.max(plane, p, dst=plane)
    return plane, planes


def _filtered(spectrum: np.ndarray, sp, out: np.ndarray) -> np.ndarray:
    """One filter's plane into ``out``: the spectrum product, then an unscaled inverse DFT
    in place (the filter holds 1/P)."""
    if sp.gain is not None:  # a zero-phase filter: a real gain per spectral slot
        cv2.multiply(spectrum, sp.gain, dst=out)
    else:
        cv2.mulSpectrums(spectrum, sp.packed, 0, out)
    cv2.idft(out, out, cv2.DFT_REAL_OUTPUT)
    return out


def _taper(f: np.ndarray, win: np.ndarray, taper_px: int, *, out: np.ndarray) -> None:
    """``out = (f - mean(f)) · win``, the window applied only on its border band (inside it
    the window is 1): one pass over the frame instead of two."""
    cv2.subtract(f, cv2.mean(f)[0], dst=out)
    h, w = f.shape
    kh, kw = min(int(taper_px), h // 2), min(int(taper_px), w // 2)  # as border_taper
    for rows, cols in ((slice(0, kh), slice(None)), (slice(h - kh, h), slice(None)),
                       (slice(kh, h - kh), slice(0, kw)), (slice(kh, h - kh), slice(w - kw, w))):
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
        return len(self.values)


def _parabolic(m1: np.ndarray, c0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Offset of a parabola's vertex through (-1, m1), (0, c0), (1, p1), clipped to ±0.5."""
    den = m1 - 2 * c0 + p1
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den < 0, 0.5 * (m1 - p1) / den, 0.0)
    return np.clip(off, -0.5, 0.5)


def find_peaks(plane: np.ndarray, threshold: float, min_distance_px: float, *,
               subpixel: bool = True, max_peaks: int = 1000) -> Peaks:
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

    Examples
    --------
    >>> c = np.zeros((20, 20), np.float32); c[5, 5] = 1; c[5, 7] = 0.9; c[15, 12] = 0.8
    >>> find_peaks(c, 0.5, 4.0, subpixel=False).ij.tolist()
    [[5, 5], [15, 12]]
    """
    c = np.ascontiguousarray(plane, dtype=np.float32)
    h, w = c.shape
    # Pixels over the threshold first (few), then which of them are 3x3 local maxima.
    cand = np.flatnonzero(c.ravel() > threshold)
    if len(cand):
        r0, c0 = np.divmod(cand, w)
        v0 = c.ravel()[cand]
        is_max = np.ones(len(cand), bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr or dc:
                    rr = np.clip(r0 + dr, 0, h - 1)
                    cc = np.clip(c0 + dc, 0, w - 1)
                    is_max &= v0 >= c[rr, cc]
        cand = cand[is_max]
    if len(cand) == 0:
        empty = np.zeros((0, 2))
        return Peaks(empty, empty.astype(int), np.zeros(0), float(threshold))
    vals = c.ravel()[cand]
    order = np.argsort(-vals, kind="stable")[:max_peaks]
    cand, vals = cand[order], vals[order]
    rows, cols = np.divmod(cand, w)
    keep: list[int] = []
    d2 = float(min_distance_px) ** 2
    rl, cl = rows.tolist(), cols.tolist()  # Python ints: the loop is over a few dozen peaks
    for k in range(len(cand)):
        if all((rl[k] - rl[j]) ** 2 + (cl[k] - cl[j]) ** 2 >= d2 for j in keep):
            keep.append(k)
    rows, cols, vals = rows[keep], cols[keep], vals[keep].astype(np.float64)
    x, y = cols.astype(np.float64), rows.astype(np.float64)
    if subpixel:
        inner = (rows > 0) & (rows < h - 1) & (cols > 0) & (cols < w - 1)
        r, q = rows[inner], cols[inner]
        x[inner] += _parabolic(c[r, q - 1], c[r, q], c[r, q + 1])
        y[inner] += _parabolic(c[r - 1, q], c[r, q], c[r + 1, q])
    return Peaks(np.column_stack([x, y]), np.column_stack([rows, cols]), vals, float(threshold))
