"""The frame probe: how large the obstacles look and how blurred, before the filter is designed.

A filter designed for the template's size misses obstacles a camera sees larger or smaller,
and one designed for the template's sharp edge misses a defocused or shaken camera's. So
before the filter is designed, the first frame is looked at twice:

1. **Blobs** (Lindeberg's scale-normalised Laplacian of Gaussian): ``σ² ∇²(G_σ * f)`` at the
   centre of a disk of radius ``r`` and contrast ``C`` peaks at ``σ = r / √2``, where it is
   about ``0.74 |C|``, whatever ``r``. The frame is searched over radii from ``r_lo`` to
   ``r_hi`` (a factor :data:`RADIUS_STEP` apart, each on a copy reduced so the blob is
   :data:`BLOB_PX` px across), for blobs of the obstacles' polarity, strongest first.
2. **Edges along rays**: each blob is looked at along :data:`RAYS` rays from its centre,
   on the frame smoothed by :data:`SMOOTH_PX`. Across an edge a profile rises by the step;
   its derivative is the camera's blur (the point spread function, projected on the ray)
   times the step. So the derivative's mean is the edge's distance from the centre and its
   variance the blur across the edge in the ray's direction ``n``: ``nᵀ Σ n`` for a blur of
   covariance ``Σ``, for any point-symmetric blur (a defocus, the motion of a shaken
   camera). ``nᵀ Σ n = a + b cos 2θ + c sin 2θ`` is linear in ``(a, b, c)``: a least-squares
   fit over every ray of every disk gives ``Σ = [[a + b, c], [c, a - b]]``, less the
   smoothing's ``SMOOTH_PX²``.

A blob is a disk when most of its rays find one edge, at radii that agree (their
interquartile range at most :data:`MAX_DISK_SPREAD` of the radius): a box's corners, a letter,
a tape crossing are not. The disks' median radius is the obstacles' size; their rays' fit the
blur. Measured on the template the same way, the template's own blur is taken off, so the
filter is designed for the blur the frame has beyond the template's.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from ._jit import njit
from .radius import CIRCLE_KEEP, _bilinear, _circles_from_rays

#: Radii of the blob search, a factor apart.
RADIUS_STEP = 1.25
#: A blob is searched on the frame reduced so that its radius is at most this many px.
BLOB_PX = 4.5
#: Rays per disk, and the frame's smoothing before they are sampled (px).
RAYS = 48
SMOOTH_PX = 1.0
#: A disk's rays' radii agree within this fraction of its radius (interquartile range).
MAX_DISK_SPREAD = 0.08
#: ... and at least this fraction of its rays find the edge (touching neighbours take some).
MIN_DISK_RAYS = 0.4
#: A frame wider than this is probed reduced to it, px.
PROBE_WIDTH_PX = 640
#: The strongest this many blobs of each radius searched are looked at along rays: each
#: radius on its own, so that many small strong marks (print, tape) do not crowd out the
#: obstacles at their own size.
PER_RADIUS = 8


@dataclass(frozen=True, eq=False)
class Probe:
    """What the probe saw.

    Attributes
    ----------
    disks : ndarray, shape (n, 4)
        The blobs that are disks: centre and edge radius ``(x, y, r)``, frame px, and the
        step across their edge (the contrast with the floor, in the image's units).
    radius_px : float
        Their median radius (NaN without a disk).
    blur_cov_px2 : ndarray, shape (2, 2) or None
        The blur across their edges (covariance, x then y, px²), None with too few rays.
    n_rays : int
        The rays the blur was fitted to.
    n_blobs : int
        The blobs looked at.
    """

    disks: np.ndarray
    radius_px: float
    blur_cov_px2: np.ndarray | None
    n_rays: int
    n_blobs: int

    @property
    def n_disks(self) -> int:
        """How many disks were found."""
        return len(self.disks)


def blobs(
    image: np.ndarray,
    radius_range_px: tuple[float, float],
    dark: bool,
    min_strength: float,
    max_strength: float = np.inf,
) -> np.ndarray:
    """Blobs of ``image`` (dark or bright) with radii in ``radius_range_px``: rows
    ``(x, y, r, strength)``, strongest first, each radius's own: at most :data:`PER_RADIUS`
    of each, none within 1.2 radii of a stronger one of its radius; ``strength`` is the
    scale-normalised Laplacian, at least ``min_strength`` and at most ``max_strength``
    (print, black on white, answers far stronger than an obstacle can).

    Examples
    --------
    >>> img = np.full((80, 80), 0.6, np.float32)
    >>> _ = cv2.circle(img, (40, 30), 12, 0.2, -1)
    >>> b = blobs(img, (6, 30), dark=True, min_strength=0.05)
    >>> bool(np.hypot(b[0, 0] - 40, b[0, 1] - 30) < 1.5), bool(9 < b[0, 2] < 16)  # strongest
    (True, True)
    """
    f = np.asarray(image, np.float32)
    h, w = f.shape
    r_lo, r_hi = radius_range_px
    n = max(1, int(math.ceil(math.log(r_hi / r_lo) / math.log(RADIUS_STEP))) + 1)
    rows = []
    small: np.ndarray = f
    for r in r_lo * RADIUS_STEP ** np.arange(n):
        q = min(1.0, BLOB_PX / r)
        size = (max(int(round(w * q)), 3), max(int(round(h * q)), 3))
        if size != (small.shape[1], small.shape[0]):  # each copy from the last, smaller one
            small = cv2.resize(small, size, interpolation=cv2.INTER_AREA)
        qx, qy = small.shape[1] / w, small.shape[0] / h
        sigma = r * qx / math.sqrt(2)
        g = cv2.GaussianBlur(small, (0, 0), sigma)
        lap = cv2.Laplacian(g, cv2.CV_32F)
        lap *= sigma * sigma if dark else -sigma * sigma
        peak = (lap >= cv2.dilate(lap, np.ones((3, 3), np.uint8))) & (lap > min_strength)
        ys, xs = np.nonzero(peak)
        ys, xs = _not_ridges(g, ys, xs)
        v = lap[ys, xs]
        top = np.argsort(-v)[: 2 * PER_RADIUS]
        rows.append(
            np.column_stack(
                [
                    (xs[top] + 0.5) / qx - 0.5,
                    (ys[top] + 0.5) / qy - 0.5,
                    np.full(len(top), r),
                    v[top],
                    np.arange(len(top)),
                ]
            )
        )
    found = np.concatenate(rows) if rows else np.zeros((0, 5))
    found = found[found[:, 3] <= max_strength]
    found = found[np.argsort(-found[:, 3], kind="stable")]
    found = found[_apart(found, 1.2)]
    per = np.zeros(len(found), int)
    for r in np.unique(found[:, 2]):
        at = found[:, 2] == r
        per[at] = np.arange(at.sum())
    return found[per < PER_RADIUS, :4]


#: A blob whose Hessian's larger curvature is more than this many times its smaller one is a
#: ridge (a tape line, a stroke), not a blob (Lowe's edge test, SIFT).
MAX_CURVATURE_RATIO = 3.0


def _not_ridges(g: np.ndarray, ys: np.ndarray, xs: np.ndarray):
    """The points of ``(ys, xs)`` where the smoothed image ``g`` curves alike both ways:
    ``tr(H)² / det(H) < (k + 1)² / k``, ``k`` = :data:`MAX_CURVATURE_RATIO`.
    """
    h, w = g.shape
    ok = (ys > 0) & (ys < h - 1) & (xs > 0) & (xs < w - 1)
    ys, xs = ys[ok], xs[ok]
    dxx = g[ys, xs + 1] + g[ys, xs - 1] - 2 * g[ys, xs]
    dyy = g[ys + 1, xs] + g[ys - 1, xs] - 2 * g[ys, xs]
    dxy = 0.25 * (g[ys + 1, xs + 1] + g[ys - 1, xs - 1] - g[ys + 1, xs - 1] - g[ys - 1, xs + 1])
    tr, det = dxx + dyy, dxx * dyy - dxy * dxy
    k = MAX_CURVATURE_RATIO
    blob = (det > 0) & (tr * tr < (k + 1) ** 2 / k * det)
    return ys[blob], xs[blob]


@njit
def _apart(found, factor):
    """Which of the blobs (strongest first) are no closer than ``factor`` times their radius
    to a stronger one of the same radius kept (each radius searched on its own: a cluster's
    blob at a larger radius does not hide its members, nor print at a smaller one).
    """
    keep = np.zeros(found.shape[0], np.bool_)
    for j in range(found.shape[0]):
        ok = True
        for i in range(j):
            if keep[i] and found[i, 2] == found[j, 2]:
                d = math.hypot(found[i, 0] - found[j, 0], found[i, 1] - found[j, 1])
                if d < factor * found[j, 2]:
                    ok = False
                    break
        keep[j] = ok
    return keep


@njit
def _ray_profile(s, cx, cy, dx, dy, t0, step, prof, sign):
    """``sign ·`` the image along a ray, from ``t0`` every ``step`` px, into ``prof``."""
    for m in range(prof.shape[0]):
        t = t0 + step * m
        prof[m] = sign * _bilinear(s, cx + t * dx, cy + t * dy)


@njit
def _rise_peak(prof, g):
    """The profile's derivative (central differences) into ``g``, and its peak: (value,
    index); index -1 where it never rises.
    """
    n = prof.shape[0]
    for m in range(1, n - 1):
        g[m] = 0.5 * (prof[m + 1] - prof[m - 1])
    g[0] = 0.0
    g[n - 1] = 0.0
    best, bi = 0.0, -1
    for m in range(2, n - 2):
        if g[m] > best:
            best, bi = g[m], m
    return best, bi


@njit
def _top_middle(g, best, bi):
    """The middle of the derivative's top, the stretch around its peak above half of it
    (the peak of a Gaussian blur's, the middle of a motion's plateau, where the argmax
    would wander), and the first index past that stretch.
    """
    n = g.shape[0]
    lo = hi = bi
    while lo > 1 and g[lo - 1] > 0.5 * best:
        lo -= 1
    while hi < n - 2 and g[hi + 1] > 0.5 * best:
        hi += 1
    w = mu = 0.0
    for m in range(lo, hi + 1):
        w += g[m]
        mu += g[m] * m
    return mu / w, hi + 1


@njit
def _edge_moments(prof, g):
    """The rise of a profile: the middle of its derivative's top, then the derivative's
    second moment about it on the outer side (the floor's: an obstacle's marking lies
    inside), in a window of 3 widths (the width from the half-maximum, then from the
    moment, three times). Returns (step, edge index, variance in index², ok).
    """
    n = prof.shape[0]
    best, bi = _rise_peak(prof, g)
    if bi < 0:
        return 0.0, 0.0, 0.0, False
    mu, hi = _top_middle(g, best, bi)
    sd = max((hi - 0.5 - mu) / 1.1774, 1.0)
    var = tot = 0.0
    for _ in range(3):
        b = int(mu + 3.0 * sd) + 1
        if b >= n - 1:
            return 0.0, 0.0, 0.0, False  # the edge runs past the ray's end
        tot = s2 = 0.0
        for m in range(int(mu) + 1, b):
            tot += g[m]
            s2 += g[m] * (m - mu) ** 2
        if tot <= 0:
            return 0.0, 0.0, 0.0, False
        var = max(s2 / tot, 0.0)
        sd = max(math.sqrt(var), 1.0)
    return 2.0 * tot, mu, var, True


@njit
def _ray_edges(s, cx, cy, r_guess, sign, n_rays, step, radius, var, contrast, angle):
    """Per blob and ray: the edge's distance (``radius``), its variance across (``var``),
    the step (``contrast``) and the ray's angle; NaN where no edge was found.
    """
    n = cx.shape[0]
    for j in range(n):
        t0 = 0.35 * r_guess[j]
        m = int((2.3 * r_guess[j] - t0) / step) + 1
        prof = np.empty(m)
        g = np.empty(m)
        for k in range(n_rays):
            a = 2.0 * math.pi * (k + 0.5) / n_rays
            dx, dy = math.cos(a), math.sin(a)
            _ray_profile(s, cx[j], cy[j], dx, dy, t0, step, prof, sign)
            tot, mean, v, ok = _edge_moments(prof, g)
            angle[j, k] = a
            if ok:
                radius[j, k] = t0 + step * mean
                var[j, k] = v * step * step
                contrast[j, k] = tot
            else:
                radius[j, k] = np.nan
                var[j, k] = np.nan
                contrast[j, k] = np.nan


def smoothed(image: np.ndarray) -> np.ndarray:
    """The image as the rays sample it: smoothed by :data:`SMOOTH_PX`."""
    return cv2.GaussianBlur(np.asarray(image, np.float32), (0, 0), SMOOTH_PX)


def ray_edges(
    image: np.ndarray,
    blobs_xyr: np.ndarray,
    dark: bool,
    *,
    rays: int = RAYS,
    smooth=None,
    step: float = 0.5,
):
    """The edges of ``blobs_xyr`` (rows ``(x, y, r_guess)``) along ``rays`` rays sampled
    every ``step`` px: arrays ``(n, rays)`` of the edge's distance, its variance across
    (px², the smoothing's taken off), the step and the ray's angle (NaN where a ray found
    no edge). ``smooth``: the image smoothed already (:func:`smoothed`).
    """
    s = smoothed(image) if smooth is None else smooth
    b = np.asarray(blobs_xyr, float).reshape(-1, 3)
    shape = (len(b), rays)
    radius, var, rise, angle = (np.empty(shape) for _ in range(4))
    _ray_edges(
        s,
        np.ascontiguousarray(b[:, 0]),
        np.ascontiguousarray(b[:, 1]),
        np.ascontiguousarray(b[:, 2]),
        1.0 if dark else -1.0,  # the profile rises from the obstacle to the floor
        rays,
        float(step),
        radius,
        var,
        rise,
        angle,
    )
    return radius, var - SMOOTH_PX**2, rise, angle


def fit_circles(blobs_xyr: np.ndarray, radius: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Circles through each blob's edge points (:func:`pbpf_lab.radius.robust_circle`):
    rows ``(x, y, r)``, the blob's own where fewer than 6 rays found an edge.
    """
    out = np.array(blobs_xyr, float).reshape(-1, 3).copy()
    fit = np.full((len(out), 4), np.nan)
    _circles_from_rays(
        out[:, 0].copy(),
        out[:, 1].copy(),
        np.ascontiguousarray(radius, dtype=float),
        np.ascontiguousarray(angle, dtype=float),
        6,
        CIRCLE_KEEP,
        fit,
    )
    ok = np.isfinite(fit[:, 2])
    out[ok] = fit[ok, :3]
    return out


def _first_of_each(circles: np.ndarray) -> np.ndarray:
    """Which circles stand for an obstacle of their own: blobs of several radii at one
    obstacle converge on one circle, or on one inside it (around its marking): of two
    circles whose centres lie within half the larger radius, or one inside the other, the
    larger is kept.
    """
    n = len(circles)
    keep = np.ones(n, bool)
    order = np.argsort(-circles[:, 2], kind="stable") if n else np.zeros(0, int)
    c = circles[order]
    kept = np.zeros(n, bool)  # in the order of decreasing radius
    for a in range(n):
        # Against every larger circle kept so far (a circle dropped covers none).
        x, y, r = c[:a, 0][kept[:a]], c[:a, 1][kept[:a]], c[:a, 2][kept[:a]]
        d = np.hypot(x - c[a, 0], y - c[a, 1])
        kept[a] = not np.any((d < 0.5 * r) | (d + c[a, 2] < 1.1 * r))
    keep[order] = kept
    return keep


def _row_percentiles(a: np.ndarray, qs) -> list[np.ndarray]:
    """``np.nanpercentile(a, q, axis=1)`` (linear) for each ``q`` in ``qs``, NaN for rows
    without a finite value, in a few array passes (numpy's loops over the rows).
    """
    s = np.sort(a, axis=1)  # NaN last
    n = np.isfinite(a).sum(axis=1)
    rows = np.arange(len(a))
    out = []
    for q in qs:
        pos = q / 100.0 * np.maximum(n - 1, 0)
        lo = np.floor(pos).astype(int)
        hi = np.minimum(lo + 1, np.maximum(n - 1, 0))
        frac = pos - lo
        v = s[rows, lo] + frac * (s[rows, hi] - s[rows, lo]) if a.shape[1] else np.zeros(len(a))
        out.append(np.where(n > 0, v, np.nan))
    return out


def disks_among(
    radius: np.ndarray, step: np.ndarray, spread: float = MAX_DISK_SPREAD
) -> np.ndarray:
    """Which blobs are disks: most rays found an edge, at radii that agree (interquartile
    range at most ``spread`` of their median), with a step like the other disks'.
    """
    if not radius.size:
        return np.zeros(len(radius), bool)
    ok = np.isfinite(radius)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # rows without an edge: NaN
        q1, med, q3 = _row_percentiles(radius, (25, 50, 75))
        disk = (ok.mean(axis=1) >= MIN_DISK_RAYS) & (ok.sum(axis=1) >= 6)
        disk &= (q3 - q1) <= spread * med
        if disk.sum() >= 3:  # a blob far fainter than the other disks is not one of them
            (steps,) = _row_percentiles(step, (50,))
            disk &= steps >= 0.4 * np.median(steps[disk])
    return disk


#: The rays' directions are binned (modulo 180°) for the blur's fit.
ANGLE_BINS = 12


def fit_blur(var: np.ndarray, angle: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The covariance ``Σ`` with ``nᵀ Σ n = var`` along each ray's direction ``n``: the
    median of the rays' variances in each of :data:`ANGLE_BINS` directions (modulo 180°;
    a ray's variance is noisy and skewed by the floor's grain beside the edge, their median
    is not), then least squares through the bins. Returns it and the number of rays it
    rests on; None with fewer than 24 rays or 6 directions.
    """
    v, a = var.ravel(), angle.ravel()
    ok = np.isfinite(v)
    v, a = v[ok], np.mod(a[ok], np.pi)
    if len(v) < 24:
        return None, len(v)
    k = np.minimum((a / np.pi * ANGLE_BINS).astype(int), ANGLE_BINS - 1)
    centre, med = [], []
    for b in range(ANGLE_BINS):
        vb = v[k == b]
        if len(vb) >= 2:
            centre.append(np.pi * (b + 0.5) / ANGLE_BINS)
            med.append(np.median(vb))
    if len(med) < 6:
        return None, len(v)
    th = np.array(centre)
    m = np.column_stack([np.ones_like(th), np.cos(2 * th), np.sin(2 * th)])
    (a0, b0, c0), *_ = np.linalg.lstsq(m, np.array(med), rcond=None)
    cov = np.array([[a0 + b0, c0], [c0, a0 - b0]])
    w, u = np.linalg.eigh(cov)
    return (u * np.maximum(w, 0.0)) @ u.T, len(v)


def probe_frame(
    image: np.ndarray,
    radius_range_px: tuple[float, float],
    dark: bool,
    min_strength: float,
    max_strength: float = np.inf,
) -> Probe:
    """Blobs of the obstacles' polarity with radii in ``radius_range_px`` and strengths from
    ``min_strength`` to ``max_strength`` (:func:`blobs`), which of them are disks, their
    median radius and the blur across their edges (see the module docstring).

    Examples
    --------
    >>> from pbpf_lab.scene import SceneSettings, synthesize_scene
    >>> obs = [(40 + 60 * i, 50 + 70 * j, 15) for i in range(4) for j in range(2)]
    >>> s = synthesize_scene(obs, (200, 280), settings=SceneSettings(blur_sigma_px=2.0), rng=0)
    >>> p = probe_frame(s.image, (8, 40), dark=True, min_strength=0.05)
    >>> p.n_disks, round(p.radius_px), round(float(np.sqrt(np.trace(p.blur_cov_px2) / 2)), 1)
    (8, 15, 2.0)
    """
    frame = image
    q = min(1.0, PROBE_WIDTH_PX / image.shape[1])
    if q < 1:  # a large frame is looked for blobs reduced (its obstacles are large too)
        size = (PROBE_WIDTH_PX, max(int(round(image.shape[0] * q)), 8))
        image = cv2.resize(np.asarray(image, np.float32), size, interpolation=cv2.INTER_AREA)
        radius_range_px = (radius_range_px[0] * q, radius_range_px[1] * q)
    b = blobs(image, radius_range_px, dark, min_strength, max_strength)
    if not len(b):
        return Probe(np.zeros((0, 4)), float("nan"), None, 0, 0)
    # A blob's centre is only roughly the obstacle's (a marking pulls it): a few rays, a
    # circle through their edges, again from it; then the blobs that look like disks and
    # are not the same one twice get the full rays, on the frame itself.
    s = smoothed(image)
    c = b[:, :3]
    for _ in range(2):
        radius, _, step, angle = ray_edges(image, c, dark, smooth=s, rays=16, step=1.0)
        c = fit_circles(c, radius, angle)
    near = disks_among(radius, step, spread=3 * MAX_DISK_SPREAD) & _first_of_each(c)
    c = c[near] / q
    radius, var, step, angle = ray_edges(frame, c, dark, smooth=s if q == 1 else None)
    # The disk test on the edge points' distances from the circle through them: the rays'
    # own centre is a few tenths of a px off, which a radius's spread would count too.
    fit = fit_circles(c, radius, angle)
    px = c[:, :1] + radius * np.cos(angle) - fit[:, :1]
    py = c[:, 1:2] + radius * np.sin(angle) - fit[:, 1:2]
    dist = np.hypot(px, py)
    disk = disks_among(dist, step)
    disk[disk] = _first_of_each(fit[disk])  # two blobs of one obstacle: one disk
    # A blob of a searched radius can be a smaller disk's (a marking inside an obstacle):
    # the disks are those of the radii searched.
    r_lo, r_hi = radius_range_px[0] / q, radius_range_px[1] / q
    med = np.array([np.nanmedian(d) if np.isfinite(d).any() else np.nan for d in dist])
    disk &= (med >= 0.8 * r_lo) & (med <= 1.25 * r_hi)
    r = np.array([np.median(dist[j][np.isfinite(dist[j])]) for j in np.flatnonzero(disk)])
    rise = np.array([np.median(step[j][np.isfinite(step[j])]) for j in np.flatnonzero(disk)])
    disks = np.column_stack([fit[disk, :2], r, rise]) if disk.any() else np.zeros((0, 4))
    cov, n_rays = fit_blur(var[disk], angle[disk]) if disk.sum() >= 2 else (None, 0)
    return Probe(disks, float(np.median(r)) if len(r) else float("nan"), cov, n_rays, len(b))


def edge_blur(image: np.ndarray, circle_xyr, dark: bool) -> np.ndarray | None:
    """The blur across the edge of one obstacle ``circle_xyr = (x, y, r)`` of ``image``, as
    :func:`probe_frame` measures a frame's (:data:`RAYS` x 4 rays, their median variance,
    isotropic): what a template's photo is measured by, so that a frame's blur and the
    template's compare.
    """
    c = np.array([circle_xyr], dtype=float)
    _, var, _, _ = ray_edges(image, c, dark, rays=4 * RAYS)
    v = var[np.isfinite(var)]
    # One obstacle's rays share its floor's grain: too few for a direction, so isotropic.
    return np.eye(2) * max(float(np.median(v)), 0.0) if len(v) >= 24 else None
