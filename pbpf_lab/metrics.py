"""Quality of a detection: discrimination capability, location and radius errors (eq. 12-14).

- **DC** (eq. 12): ``DC = 1 - |c_b|² / |c_t|²``, ``c_t`` the correlation peak at a target,
  ``c_b`` the largest ``|c|`` outside every target's support. 1 is ideal; ``<= 0`` means some
  background point answers as strongly as the target (a false alarm). Here ``c_t`` of a target
  is the largest ``c`` within half its radius of its centre and its support is the disk of its
  radius; the **image DC** is the DC of its *weakest* target (the smallest ``c_t``), so an
  image scores as well as its hardest obstacle. An image without targets has no DC (NaN).
- **LE** (eq. 13): mean distance between matched true and detected centres, px.
- **RE** (eq. 14): mean absolute difference of matched radii, px.

Detections are matched to the truth one to one by the Hungarian method
(:func:`scipy.optimize.linear_sum_assignment` on centre distances) with a gate: pairs farther
apart than ``gate_px`` (default: the mean true radius) are not matched. Unmatched true
obstacles are *missed*, unmatched detections *false*; LE and RE average the matched pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from . import checks
from ._jit import njit
from .errors import InputError


def _circles(a, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise InputError(f"{what} must be rows (x, y[, r]), got shape {arr.shape}")
    if arr.shape[1] == 2:
        arr = np.column_stack([arr, np.full(len(arr), np.nan)])
    return arr[:, :3]


@njit
def _dc_peaks(c, t, peak_radius_frac):
    """``c_t`` of each target: the largest ``c`` within ``peak_radius_frac`` of its radius
    from its centre (NaN if no pixel is).
    """
    h, w = c.shape
    n = t.shape[0]
    ct = np.full(n, np.nan)
    for k in range(n):
        x, y = t[k, 0], t[k, 1]
        rc = max(peak_radius_frac * t[k, 2], 1.0)
        for yy in range(max(int(math.floor(y - rc)), 0), min(int(math.ceil(y + rc)) + 1, h)):
            for xx in range(max(int(math.floor(x - rc)), 0), min(int(math.ceil(x + rc)) + 1, w)):
                if (xx - x) ** 2 + (yy - y) ** 2 <= rc * rc:
                    if math.isnan(ct[k]) or c[yy, xx] > ct[k]:
                        ct[k] = c[yy, xx]
    return ct


@njit
def _background_max(c, t, y0, y1, x0, x1, cb, covered):
    """The largest of ``cb`` and ``|c|`` over the pixels of rows ``y0:y1``, columns ``x0:x1``
    whose centre lies outside every target's disk (each row's disks marked as spans).
    """
    w = c.shape[1]
    for yy in range(y0, y1):
        covered[x0:x1] = False
        for k in range(t.shape[0]):
            dy, r = yy - t[k, 1], t[k, 2]
            if dy * dy <= r * r:
                half = math.sqrt(r * r - dy * dy)
                for xx in range(
                    max(int(math.ceil(t[k, 0] - half)), x0),
                    min(int(math.floor(t[k, 0] + half)), w - 1, x1 - 1) + 1,
                ):
                    covered[xx] = True
        for xx in range(x0, x1):
            a = abs(c[yy, xx])
            if a > cb and not covered[xx]:
                cb = a
    return cb


@njit
def _tiles_touched(t, h, w, tiles_shape, tile):
    """Which tiles a disk of ``t`` reaches (its bounding box, a pixel wider each way than
    the spans can reach; a NaN radius, no support, reaches none, as in the plain scan).
    """
    touched = np.zeros(tiles_shape, np.bool_)
    for k in range(t.shape[0]):
        x, y, r = t[k, 0], t[k, 1], t[k, 2]
        if not r >= 0:
            continue
        r0, r1 = max(int(math.floor(y - r)) - 1, 0), min(int(math.ceil(y + r)) + 1, h - 1)
        c0, c1 = max(int(math.floor(x - r)) - 1, 0), min(int(math.ceil(x + r)) + 1, w - 1)
        for tr in range(r0 // tile, r1 // tile + 1):
            for tc in range(c0 // tile, c1 // tile + 1):
                touched[tr, tc] = True
    return touched


@njit
def _background_max_tiled(c, t, tiles, tile):
    """:func:`_background_max` of the whole plane from its tiles' largest ``|c|``: a tile
    that no disk reaches gives its maximum as it is; the others are scanned pixel by pixel,
    and only if their maximum could raise ``c_b``.
    """
    h, w = c.shape
    th, tw = tiles.shape
    touched = _tiles_touched(t, h, w, tiles.shape, tile)
    cb = 0.0
    for tr in range(th):
        for tc in range(tw):
            if not touched[tr, tc] and tiles[tr, tc] > cb:
                cb = tiles[tr, tc]
    covered = np.zeros(w, np.bool_)
    for tr in range(th):
        for tc in range(tw):
            if touched[tr, tc] and tiles[tr, tc] > cb:
                cb = _background_max(
                    c,
                    t,
                    tr * tile,
                    min(tr * tile + tile, h),
                    tc * tile,
                    min(tc * tile + tile, w),
                    cb,
                    covered,
                )
    return cb


def discrimination_capability(
    plane: np.ndarray,
    targets_px,
    *,
    peak_radius_frac: float = 0.5,
    tile_absmax: np.ndarray | None = None,
    tile_px: int = 8,
) -> tuple[np.ndarray, float]:
    """DC of each target and of the image (eq. 12), as defined in the module docstring.

    Parameters
    ----------
    plane : ndarray
        The correlation plane ``c``.
    targets_px : array_like, shape (n, 3)
        Targets ``(x, y, r)`` in px: their centres and supports.
    peak_radius_frac : float
        ``c_t`` is searched within this fraction of each radius from the centre.
    tile_absmax : ndarray, optional
        The largest ``|c|`` of each ``tile_px`` x ``tile_px`` tile of the plane, shape
        ``(ceil(h / tile_px), ceil(w / tile_px))``
        (:attr:`~pbpf_lab.correlation.Correlation.tile_absmax`). Given, ``c_b`` is found
        from the tiles and the few pixels near the targets instead of the whole plane: the
        same value, a fraction of the time.
    tile_px : int
        The tiles' side, px (:data:`pbpf_lab.correlation.TILE_PX`, which this module does not
        import: it would load the filter's design with it).

    Returns
    -------
    per_target : ndarray, shape (n,)
    image_dc : float
        DC of the weakest target; NaN without targets.

    References
    ----------
    .. [1] The paper, eq. 12; docs/method.md §5.

    Examples
    --------
    >>> c = np.zeros((40, 40)); c[10, 10] = 1.0; c[30, 30] = 0.5; c[10, 30] = 0.25
    >>> per, dc = discrimination_capability(c, [(10, 10, 4), (30, 30, 4)])
    >>> per.tolist(), dc
    ([0.9375, 0.75], 0.75)
    """
    c = np.ascontiguousarray(plane, dtype=np.float32)
    t = _circles(targets_px, "targets")
    if len(t) == 0:
        return np.zeros(0), float("nan")
    t = np.ascontiguousarray(t, dtype=np.float64)
    ct = _dc_peaks(c, t, float(peak_radius_frac))
    if tile_absmax is None:
        cb = _background_max(
            c, t, 0, c.shape[0], 0, c.shape[1], 0.0, np.zeros(c.shape[1], np.bool_)
        )
    else:
        tiles = checks.plane_tiles(tile_absmax, c.shape, tile_px)
        cb = _background_max_tiled(c, t, tiles, int(tile_px))
    with np.errstate(divide="ignore", invalid="ignore"):
        per = 1.0 - cb**2 / ct**2
    image = float(per[np.nanargmin(ct)]) if np.isfinite(ct).any() else float("nan")
    return per, image


@dataclass(frozen=True, eq=False)
class Matching:
    """A one-to-one matching of detections to the truth.

    Attributes
    ----------
    pairs : ndarray, shape (m, 2)
        ``(truth index, detection index)`` of each matched pair.
    missed : ndarray
        Indices of true obstacles left unmatched.
    false : ndarray
        Indices of detections left unmatched.
    distance_px : ndarray, shape (m,)
        Centre distance of each pair.
    radius_error_px : ndarray, shape (m,)
        ``|r_true - r_detected|`` of each pair (NaN where a radius is unknown).
    """

    pairs: np.ndarray
    missed: np.ndarray
    false: np.ndarray
    distance_px: np.ndarray
    radius_error_px: np.ndarray


def match_obstacles(detected_px, truth_px, gate_px: float | None = None) -> Matching:
    """Match detections to true obstacles (Hungarian on centre distance, gated).

    Examples
    --------
    >>> m = match_obstacles([(11, 10, 5), (50, 50, 5)], [(10, 10, 6), (30, 30, 6)])
    >>> m.pairs.tolist(), m.missed.tolist(), m.false.tolist()
    ([[0, 0]], [1], [1])
    """
    d = _circles(detected_px, "detections")
    t = _circles(truth_px, "true obstacles")
    if gate_px is None:
        gate_px = float(np.nanmean(t[:, 2])) if len(t) and np.isfinite(t[:, 2]).any() else np.inf
    else:
        gate_px = checks.positive("gate_px", gate_px, InputError)
    if len(d) == 0 or len(t) == 0:
        e = np.zeros(0)
        return Matching(np.zeros((0, 2), int), np.arange(len(t)), np.arange(len(d)), e, e)
    dist = np.hypot(t[:, None, 0] - d[None, :, 0], t[:, None, 1] - d[None, :, 1])
    cost = np.where(dist <= gate_px, dist, 1e12)  # gated-out pairs cost more than any set
    ti, di = linear_sum_assignment(cost)
    ok = dist[ti, di] <= gate_px
    ti, di = ti[ok], di[ok]
    return Matching(
        np.column_stack([ti, di]).astype(int),
        np.setdiff1d(np.arange(len(t)), ti),
        np.setdiff1d(np.arange(len(d)), di),
        dist[ti, di],
        np.abs(t[ti, 2] - d[di, 2]),
    )


def location_error(detected_px, truth_px, gate_px: float | None = None) -> float:
    """LE (eq. 13): mean centre distance over matched pairs, px (NaN if none match).

    References
    ----------
    .. [1] The paper, eq. 13; docs/method.md §5.

    Examples
    --------
    >>> location_error([(13, 14, 5)], [(10, 10, 5)])
    5.0
    """
    m = match_obstacles(detected_px, truth_px, gate_px)
    return float(m.distance_px.mean()) if len(m.pairs) else float("nan")


def radius_error(detected_px, truth_px, gate_px: float | None = None) -> float:
    """RE (eq. 14): mean ``|r - r̂|`` over matched pairs, px (NaN if none match).

    References
    ----------
    .. [1] The paper, eq. 14; docs/method.md §5.

    Examples
    --------
    >>> radius_error([(10, 10, 4.5), (40, 40, 7)], [(10, 10, 5), (40, 40, 6)])
    0.75
    """
    m = match_obstacles(detected_px, truth_px, gate_px)
    return float(m.radius_error_px.mean()) if len(m.pairs) else float("nan")


@dataclass(frozen=True, eq=False)
class Score:
    """A detection scored against the truth: counts, LE, RE and (with a plane) DC.

    ``dc`` is the image DC computed on the *true* supports and centres.
    """

    n_true: int
    n_detected: int
    missed: int
    false: int
    le_px: float
    re_px: float
    dc: float
    matching: Matching

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays)."""
        return {
            k: getattr(self, k)
            for k in ("n_true", "n_detected", "missed", "false", "le_px", "re_px", "dc")
        }


def score(
    detected_px, truth_px, plane: np.ndarray | None = None, gate_px: float | None = None
) -> Score:
    """Score detections against the truth (eq. 12-14).

    Examples
    --------
    >>> s = score([(10.5, 10, 5.2)], [(10, 10, 5), (30, 30, 5)])
    >>> (s.missed, s.false, s.le_px, round(s.re_px, 3))
    (1, 0, 0.5, 0.2)
    """
    d = _circles(detected_px, "detections")
    t = _circles(truth_px, "true obstacles")
    m = match_obstacles(d, t, gate_px)
    dc = discrimination_capability(plane, t)[1] if plane is not None else float("nan")
    le = float(m.distance_px.mean()) if len(m.pairs) else float("nan")
    re = float(m.radius_error_px.mean()) if len(m.pairs) else float("nan")
    return Score(len(t), len(d), len(m.missed), len(m.false), le, re, dc, m)
