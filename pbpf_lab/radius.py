"""Obstacle radii from the binarised support (paper eq. 9-10, erratum in docs/method.md §4).

``r = sqrt(A / π)`` with ``A`` the pixel count of the obstacle's support (the paper prints
``sqrt(A·π)``, which for r = 20 px gives 62.8 px).

**Touching obstacles.** In every map obstacles touch or overlap, and binarised they merge into
walls. Per correlation peak, in a window around it:

1. the *local* floor level (median of the window's pixels away from every peak) and the
   obstacle's level (median near its centre) give a mid-contrast threshold, which follows an
   illumination gradient (the image is lightly smoothed first);
2. enclosed holes (the marking) are filled;
3. the support is split between peaks by the **power diagram**
   ``argmin_j |p - c_j|² - r_j²`` (for equal radii the radical axis: each disk gets half of the
   lens they share), and the piece holding the peak is counted;
4. the part of each disk beyond that line, a circular cap, is given back analytically, and the
   split is redone with the new radii.

**Edges on textured floors.** A floor's dark grains (grass, gravel, a parquet's dark band)
that touch an obstacle's edge join its support and inflate its area (up to 0.6 px of radius at
the photos' own contrast). So by default (``method="edges"``) the radius is the edge itself,
seen along :data:`EDGE_RAYS` rays from the centre: each ray walks out through the obstacle's
share of the support, and where it leaves the support its edge is the steepest point of the
smoothed image along the ray (sub-pixel, by a parabola through the derivative). A ray that
leaves into a neighbour's share (the radical line, not an edge) or its window counts for
nothing. The radius is the mean of the middle fifth of the rays' radii: a grain spoils the
rays it touches, not the rest. With fewer than a quarter of the rays on an edge (an obstacle
walled in by its neighbours) the area's radius stands. ``method="area"`` is the paper's.

Steps 1-3 and the rays are plain loops over each window's pixels compiled with numba: the
per-pixel work (medians, two flood fills, the ownership test, the rays' profiles) is the same
a reader would write by hand, and compiled it costs a fraction of a millisecond for a dozen
obstacles. Each flood is skipped where it cannot change anything: a support with at most one
run per row has no hole, and a share whose runs, one per row, overlap row to row is one piece.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from . import checks
from ._jit import njit
from .errors import SettingsError


def cap_area(r: np.ndarray | float, a: np.ndarray | float) -> np.ndarray:
    """Area of the part of a disk of radius ``r`` beyond a line at signed distance ``a`` from
    its centre: ``r² acos(a/r) - a sqrt(r² - a²)`` (0 for ``a >= r``, the disk for ``a <= -r``).

    Examples
    --------
    >>> float(cap_area(1.0, 0.0)) == np.pi / 2
    True
    """
    r = np.asarray(r, dtype=float)
    q = np.clip(np.asarray(a, dtype=float) / np.where(r > 0, r, 1), -1, 1)
    return r * r * (np.arccos(q) - q * np.sqrt(1 - q * q))


@dataclass(frozen=True, eq=False)
class Radii:
    """Radii estimated from the supports.

    Attributes
    ----------
    radius_px : ndarray, shape (n,)
        ``sqrt(A / π)`` with the overlap given back (NaN where no support was found).
    area_px : ndarray, shape (n,)
        The pixel count ``A`` of each obstacle's share of the binarised support.
    centroid_xy : ndarray, shape (n, 2)
        Centroid of each share.
    floor_level, obstacle_level : ndarray, shape (n,)
        The local levels the threshold sat between.
    area_radius_px : ndarray, shape (n,)
        The radius from the area alone (eq. 10, the overlap given back).
    edge_rays : ndarray, shape (n,)
        How many of the :data:`EDGE_RAYS` rays found the obstacle's edge (0 with
        ``method="area"``); :attr:`radius_px` is the edges' where at least a quarter did.
    edge_spread_px : ndarray, shape (n,)
        The interquartile range of those rays' radii, px (NaN where too few found an edge):
        a disk's edge is at one radius from its centre in every direction.
    edge_spread_circle_px : ndarray, shape (n,)
        The same about the centre of :attr:`edge_fit` instead of the peak, px.
    edge_fit : ndarray, shape (n, 4)
        The circle through the rays' edge points ``(x, y, r)`` (least squares, the points 3
        robust spreads off left out) and the median distance of the edge points from it,
        px: a disk's edge is that circle (a few tenths of a px off), a box's corners are
        not. NaN where fewer than half the rays found an edge.
    floor_grain : ndarray, shape (n,)
        The fraction of the floor's pixels around each obstacle (away from every peak) that
        its threshold takes for obstacle: 0 on a clean floor, a few % on a grainy one.
    edge_blocked : ndarray, shape (n,)
        How many of the rays a neighbour's share or the image's border stopped before an
        edge (walled-in obstacles: most); the others that found no edge ran out of the
        support's box, or found no rise there.
    rising_fit : ndarray, shape (n, 4)
        As :attr:`edge_fit`, through the edge points of the rays that rise to the floor only
        (those into a darker marking left out), where a quarter of the rays do and some do
        not (NaN elsewhere).
    edge_darker : ndarray, shape (n,)
        How many rays left the obstacle's support without a rise to the floor
        (:data:`RISE_FRACTION`): into a darker marking.
    """

    radius_px: np.ndarray
    area_px: np.ndarray
    centroid_xy: np.ndarray
    floor_level: np.ndarray
    obstacle_level: np.ndarray
    area_radius_px: np.ndarray
    edge_rays: np.ndarray
    edge_spread_px: np.ndarray
    # None: filled in by __post_init__ (NaN fits, no grain, no blocked or darker rays).
    edge_fit: np.ndarray = None  # type: ignore[assignment]
    floor_grain: np.ndarray = None  # type: ignore[assignment]
    edge_blocked: np.ndarray = None  # type: ignore[assignment]
    rising_fit: np.ndarray = None  # type: ignore[assignment]
    edge_darker: np.ndarray = None  # type: ignore[assignment]
    edge_spread_circle_px: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        """NaN edge fits, no grain and no blocked rays when none were given."""
        n = len(self.radius_px)
        for name in ("edge_fit", "rising_fit"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full((n, 4), np.nan))
        if self.edge_darker is None:
            object.__setattr__(self, "edge_darker", np.zeros(n, np.int64))
        if self.edge_spread_circle_px is None:
            object.__setattr__(self, "edge_spread_circle_px", np.full(n, np.nan))
        if self.floor_grain is None:
            object.__setattr__(self, "floor_grain", np.zeros(n))
        if self.edge_blocked is None:
            object.__setattr__(self, "edge_blocked", np.zeros(n, np.int64))


@njit
def _radius_with_caps(area, j, cx, cy, radii, neigh, n_neigh, give_back):
    """Solve ``π r² = area + Σ_k cap(r, a_k)``, ``a_k = (d_k² + r² - r_k²) / (2 d_k)`` the
    distance from the centre to the radical line with neighbour ``k``, by fixed-point
    iteration (a cap grows slowly with r: a few steps converge).
    """
    r = max(math.sqrt(area / math.pi), 0.5)
    if not give_back or n_neigh == 0:
        return r
    for _ in range(6):
        extra = 0.0
        for m in range(n_neigh):
            k = neigh[m]
            d = math.hypot(cx[k] - cx[j], cy[k] - cy[j])
            rk = radii[k]
            if 0.0 < d < r + rk:
                q = max(-1.0, min(1.0, (d * d + r * r - rk * rk) / (2.0 * d * r)))
                extra += r * r * (math.acos(q) - q * math.sqrt(1.0 - q * q))
        r_new = math.sqrt((area + extra) / math.pi)
        if abs(r_new - r) < 1e-4:
            return r_new
        r = r_new
    return r


@njit
def _flood(mask, label, r0, c0, lab, stack):
    """Give label ``lab`` to the 4-connected component of ``mask`` holding pixel (r0, c0);
    return its pixel count and the sums of its rows and columns.

    A scanline fill: each popped pixel's row is filled left and right as far as it goes,
    and the rows above and below are searched for runs to push. ``mask`` and ``label`` must
    be C-contiguous (they are read through flat views); ``stack`` must hold twice their
    size (a run can be pushed from above and from below).
    """
    h, w = mask.shape
    m, lf = mask.ravel(), label.ravel()
    stack[0] = r0 * w + c0
    top = 0
    n, sr, sc = 0, 0.0, 0.0
    while top >= 0:
        p = stack[top]
        top -= 1
        if lf[p] != 0:
            continue  # its run was filled since it was pushed
        r = p // w
        row = r * w
        xl = xr = p - row
        while xl > 0 and m[row + xl - 1] and lf[row + xl - 1] == 0:
            xl -= 1
        while xr < w - 1 and m[row + xr + 1] and lf[row + xr + 1] == 0:
            xr += 1
        for x in range(xl, xr + 1):
            lf[row + x] = lab
        k = xr - xl + 1
        n += k
        sr += r * k
        sc += 0.5 * (xl + xr) * k
        for rr in (r - 1, r + 1):
            if rr < 0 or rr >= h:
                continue
            q0 = rr * w
            inside = False
            for x in range(xl, xr + 1):
                free = m[q0 + x] and lf[q0 + x] == 0
                if free and not inside:
                    top += 1
                    stack[top] = q0 + x
                inside = free
    return n, sr, sc


@njit
def _lower_median(values, n):
    """Median of ``values[:n]`` (the lower middle for an even count), by quickselect in place.

    Written out rather than ``np.partition``, which numba takes eight seconds to compile.
    """
    k = (n - 1) // 2
    lo, hi = 0, n - 1
    while lo < hi:
        pivot = values[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while values[i] < pivot:
                i += 1
            while values[j] > pivot:
                j -= 1
            if i <= j:
                values[i], values[j] = values[j], values[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return values[k]


@njit
def _neighbours(cx, cy, prior):
    """For each obstacle, the others that can reach into its support box (1.25 prior radii
    and 2 px from its centre): those closer than 1.5 box half-sides plus their own prior
    radius. Returns the lists (rows of indices) and their lengths.
    """
    n = cx.shape[0]
    neigh = np.zeros((n, n), np.int64)
    n_neigh = np.zeros(n, np.int64)
    for j in range(n):
        box_half = int(math.ceil(1.25 * prior[j])) + 2
        for k in range(n):
            if k != j and math.hypot(cx[k] - cx[j], cy[k] - cy[j]) < box_half * 1.5 + prior[k]:
                neigh[j, n_neigh[j]] = k
                n_neigh[j] += 1
    return neigh, n_neigh


@njit
def _clipped_box(x, y, half, h, w):
    """The rows ``y0:y1`` and columns ``x0:x1`` within ``half`` px of the pixel nearest
    ``(x, y)``, clipped to an ``h`` x ``w`` image.
    """
    xr, yr = int(round(x)), int(round(y))
    return max(yr - half, 0), min(yr + half + 1, h), max(xr - half, 0), min(xr + half + 1, w)


@njit
def _local_levels(smooth, near, cx, cy, prior, window_frac, floor_lv, body_lv):
    """Per obstacle, in its window (``window_frac`` prior radii and 2 px): the obstacle's
    level, the median within 0.7 prior radii of its centre, and the floor's, the median of
    the window's pixels away from every peak (``near`` false) on a checkerboard (the
    texture is correlated over pixels: half the samples give the same median at half the
    cost; at least 8 of them, else NaN).
    """
    h, w = smooth.shape
    most = 0
    for j in range(cx.shape[0]):
        most = max(most, (2 * (int(math.ceil(window_frac * prior[j])) + 2) + 1) ** 2)
    floor_px = np.empty(most, np.float32)
    core_px = np.empty(most, np.float32)
    for j in range(cx.shape[0]):
        half = int(math.ceil(window_frac * prior[j])) + 2
        y0, y1, x0, x1 = _clipped_box(cx[j], cy[j], half, h, w)
        if x1 - x0 < 3 or y1 - y0 < 3:
            continue
        n_floor = n_core = 0
        core2 = (0.7 * prior[j]) ** 2
        for yy in range(y0, y1):
            dy2 = (yy - cy[j]) * (yy - cy[j])
            for xx in range(x0, x1):
                if dy2 + (xx - cx[j]) * (xx - cx[j]) <= core2:
                    core_px[n_core] = smooth[yy, xx]
                    n_core += 1
                elif (xx + yy) % 2 == 0 and not near[yy, xx]:
                    floor_px[n_floor] = smooth[yy, xx]
                    n_floor += 1
        if n_core == 0:
            continue
        body_lv[j] = _lower_median(core_px, n_core)
        if n_floor >= 8:
            floor_lv[j] = _lower_median(floor_px, n_floor)


@njit
def _mean_floor(floor_lv, idx, count):
    """The mean of ``floor_lv[idx[:count]]`` that are known (their sum and number)."""
    total, known = 0.0, 0
    for m in range(count):
        v = floor_lv[idx[m]]
        if not math.isnan(v):
            total += v
            known += 1
    return total, known


@njit
def _borrow_floor(floor_lv, body_lv, neigh, n_neigh):
    """An obstacle walled in by its neighbours (the middle of a block) has no floor in its
    window: it takes its neighbours' floor level (their mean), else every obstacle's.
    """
    n = floor_lv.shape[0]
    borrowed = np.full(n, np.nan)
    everyone = np.arange(n)
    for j in range(n):
        if not math.isnan(floor_lv[j]) or math.isnan(body_lv[j]):
            continue
        total, count = _mean_floor(floor_lv, neigh[j], n_neigh[j])
        if count == 0:
            total, count = _mean_floor(floor_lv, everyone, n)
        if count:
            borrowed[j] = total / count
    for j in range(n):
        if not math.isnan(borrowed[j]):
            floor_lv[j] = borrowed[j]


@njit
def _on_support(v, mid, body):
    """Whether a pixel of value ``v`` looks like the obstacle: past the threshold ``mid`` on
    the obstacle's side, but not more than half as far again beyond the obstacle's own level
    ``body`` (a quarter of the contrast): a black tape under a grey obstacle is no obstacle,
    and a ray leaving the obstacle into it finds no edge of the obstacle's there.
    """
    if body < mid:
        return 2.0 * body - 0.5 * mid - 0.5 * body < v < mid
    return mid < v < 2.0 * body - 0.5 * mid - 0.5 * body


@njit
def _floor_grain(smooth, near, cx, cy, prior, window_frac, floor_lv, body_lv, grain):
    """Per obstacle, the fraction of its window's floor pixels (away from every peak) that
    its threshold takes for obstacle: the floor's grain (0 on the bundled carpet).
    """
    h, w = smooth.shape
    for j in range(cx.shape[0]):
        floor, body = floor_lv[j], body_lv[j]
        if math.isnan(floor) or math.isnan(body) or abs(body - floor) < 1e-6:
            continue
        mid = 0.5 * (floor + body)
        half = int(math.ceil(window_frac * prior[j])) + 2
        y0, y1, x0, x1 = _clipped_box(cx[j], cy[j], half, h, w)
        n_floor = n_cross = 0
        for yy in range(y0, y1):
            for xx in range(x0, x1):
                if not near[yy, xx]:
                    n_floor += 1
                    n_cross += _on_support(smooth[yy, xx], mid, body)
        grain[j] = n_cross / n_floor if n_floor else 0.0


@njit
def _threshold_boxes(smooth, cx, cy, prior, floor_lv, body_lv, masks, origin, holes):
    """Per obstacle with both levels, its support box (1.25 prior radii and 2 px: an
    obstacle up to 25 % larger than its prior fits) thresholded at mid-contrast into
    ``masks[j]``; ``origin[j]`` = (y0, x0, rows, cols) of the box, and ``holes[j]`` whether
    some row holds two runs of the support (only then can it enclose a hole).
    """
    h, w = smooth.shape
    for j in range(cx.shape[0]):
        floor, body = floor_lv[j], body_lv[j]
        if math.isnan(floor) or math.isnan(body) or abs(body - floor) < 1e-6:
            continue
        mid = 0.5 * (floor + body)
        box_half = int(math.ceil(1.25 * prior[j])) + 2
        y0, y1, x0, x1 = _clipped_box(cx[j], cy[j], box_half, h, w)
        if x1 - x0 < 3 or y1 - y0 < 3:
            continue
        rows, cols = y1 - y0, x1 - x0
        for r in range(rows):
            runs, prev = 0, False
            for c in range(cols):
                on = _on_support(smooth[y0 + r, x0 + c], mid, body)
                masks[j, r, c] = on
                if on and not prev:
                    runs += 1
                prev = on
            holes[j] |= runs > 1
        origin[j, 0], origin[j, 1], origin[j, 2], origin[j, 3] = y0, x0, rows, cols


@njit
def _fill_holes(mask, floor, label, stack):
    """Fill the holes of ``mask`` in place (the marking): its floor pieces, 4-connected,
    that do not reach the border. ``floor`` and ``label`` are scratch of ``mask``'s shape.
    """
    rows, cols = mask.shape
    for r in range(rows):
        for c in range(cols):
            floor[r, c] = not mask[r, c]
            label[r, c] = 0
    for r in range(rows):
        step = 1 if r == 0 or r == rows - 1 else cols - 1  # the border's pixels only
        for c in range(0, cols, step):
            if floor[r, c] and label[r, c] == 0:
                _flood(floor, label, r, c, 1, stack)
    for r in range(rows):
        for c in range(cols):
            if label[r, c] == 0:
                mask[r, c] = True


def _binarise_supports(smooth, near, cx, cy, prior, window_frac, floor_lv, body_lv):
    """Per obstacle: its local levels, its neighbours and its binarised support (holes
    filled) in a box of 1.25 prior radii; returns the masks, each box's origin and size, the
    neighbour lists, and the fraction of the window's floor pixels (away from every peak)
    that the threshold takes for obstacle (the floor's grain). ``floor_lv`` and
    ``body_lv`` are filled in.
    """
    n = len(cx)
    # Every support box must fit in a mask of this side, whatever window_frac is: numba does
    # not check bounds, so a box larger than its mask would write past it.
    half = int(np.ceil(max(window_frac, 1.25) * prior.max())) + 2 if n else 0
    side = 2 * half + 1
    masks = np.zeros((n, side, side), np.bool_)
    origin = np.full((n, 4), -1, np.int64)  # y0, x0, rows, cols of each box
    grain = np.zeros(n)
    holes = np.zeros(n, np.bool_)
    neigh, n_neigh = _neighbours(cx, cy, prior)
    _local_levels(smooth, near, cx, cy, prior, window_frac, floor_lv, body_lv)
    _borrow_floor(floor_lv, body_lv, neigh, n_neigh)
    _floor_grain(smooth, near, cx, cy, prior, window_frac, floor_lv, body_lv, grain)
    _threshold_boxes(smooth, cx, cy, prior, floor_lv, body_lv, masks, origin, holes)
    if holes.any():
        # The flood reads its arrays through flat views: they must be C-contiguous.
        floor = np.empty(side * side, np.bool_)
        label = np.empty(side * side, np.int32)
        stack = np.zeros(2 * side * side + 2, np.int64)
        for j in np.flatnonzero(holes):
            rows, cols = origin[j, 2], origin[j, 3]
            shape = (rows, cols)
            _fill_holes(
                masks[j, :rows, :cols],
                floor[: rows * cols].reshape(shape),
                label[: rows * cols].reshape(shape),
                stack,
            )
    return masks, origin, neigh, n_neigh, grain


@njit
def _owns(j, px, py, cx, cy, radii, neigh_j, n_neigh_j):
    """Whether pixel (px, py) is obstacle j's by the power diagram: its power distance
    ``|p - c|² - r²`` is the smallest of j's and its neighbours' (ties on the radical line
    go to the lower index).
    """
    pj = (px - cx[j]) ** 2 + (py - cy[j]) ** 2 - radii[j] ** 2
    for m in range(n_neigh_j):
        k = neigh_j[m]
        pk = (px - cx[k]) ** 2 + (py - cy[k]) ** 2 - radii[k] ** 2
        if (k < j and not pj < pk) or (k > j and not pj <= pk):
            return False
    return True


@njit
def _own_share(j, masks, origin, neigh, n_neigh, cx, cy, radii, own):
    """Obstacle j's share of its support by the power diagram into ``own`` (its box); its
    pixel count, the sums of its rows and columns, and whether it is one 4-connected piece
    as far as its runs tell (every row one run, the rows consecutive, each run overlapping
    the last: a disk cut by straight lines always is, and needs no flood).
    """
    y0, x0, rows, cols = origin[j, 0], origin[j, 1], origin[j, 2], origin[j, 3]
    cnt, sr, sc = 0, 0.0, 0.0
    one_piece, last_row, last_a, last_b = True, -2, 0, 0
    for r in range(rows):
        a, b, runs, prev = -1, -1, 0, False
        for c in range(cols):
            o = masks[j, r, c] and _owns(j, x0 + c, y0 + r, cx, cy, radii, neigh[j], n_neigh[j])
            own[r, c] = o
            if o:
                cnt += 1
                sr += r
                sc += c
                if not prev:
                    runs += 1
                    a = c
                b = c
            prev = o
        if runs == 0:
            continue
        if runs > 1 or (last_row >= 0 and (last_row != r - 1 or a > last_b or b < last_a)):
            one_piece = False
        last_row, last_a, last_b = r, a, b
    return cnt, sr, sc, one_piece


@njit
def _central_piece(own, ir, ic, stack):
    """The 4-connected piece of ``own`` holding pixel (ir, ic), or the largest one where
    that pixel is not on it: its pixel count and the sums of its rows and columns.
    """
    rows, cols = own.shape
    lab = np.zeros((rows, cols), np.int32)
    if own[ir, ic]:
        return _flood(own, lab, ir, ic, 1, stack)
    cnt, sr, sc, nxt = 0, 0.0, 0.0, 1
    for r in range(rows):
        for c in range(cols):
            if own[r, c] and lab[r, c] == 0:
                m, a, b = _flood(own, lab, r, c, nxt, stack)
                nxt += 1
                if m > cnt:
                    cnt, sr, sc = m, a, b
    return cnt, sr, sc


@njit
def _split_supports(
    masks, origin, neigh, n_neigh, cx, cy, prior, give_back, iterations, radius, area, cen_x, cen_y
):
    """Split the supports by the power diagram with the current radii, count each share,
    give the caps back; the split is redone ``iterations`` times with the new radii.
    """
    n = cx.shape[0]
    stack = np.zeros(2 * masks.shape[1] * masks.shape[2] + 2, np.int64)
    radii = prior.copy()
    for _ in range(max(1, iterations)):
        new = radii.copy()
        for j in range(n):
            if origin[j, 0] < 0:
                continue
            y0, x0, rows, cols = origin[j, 0], origin[j, 1], origin[j, 2], origin[j, 3]
            own = np.zeros((rows, cols), np.bool_)
            cnt, sr, sc, one_piece = _own_share(
                j, masks, origin, neigh, n_neigh, cx, cy, radii, own
            )
            if cnt == 0:
                continue
            if not one_piece:
                ir = min(max(int(round(cy[j])) - y0, 0), rows - 1)
                ic = min(max(int(round(cx[j])) - x0, 0), cols - 1)
                cnt, sr, sc = _central_piece(own, ir, ic, stack)
            area[j] = cnt
            cen_x[j] = x0 + sc / cnt
            cen_y[j] = y0 + sr / cnt
            new[j] = _radius_with_caps(
                float(cnt), j, cx, cy, radii, neigh[j], n_neigh[j], give_back
            )
        radii = new
    for j in range(n):
        radius[j] = radii[j] if np.isfinite(area[j]) else np.nan


#: Rays per obstacle for its edge radius, and the fraction of them that must find an edge.
EDGE_RAYS = 64
MIN_EDGE_FRACTION = 0.25
#: A ray's edge rises to the floor by at least this fraction of the obstacle's contrast;
#: one that does not leaves the obstacle into a darker marking (black tape), and its
#: steepest point is noise.
RISE_FRACTION = 0.5
#: The edge radius is the mean of the rays' radii between these quantiles (the middle fifth:
#: as robust as the median, a little less noisy).
EDGE_TRIM = 0.4


@njit
def _bilinear(s, x, y):
    h, w = s.shape
    x = min(max(x, 0.0), w - 1.001)
    y = min(max(y, 0.0), h - 1.001)
    i, j = int(y), int(x)
    fy, fx = y - i, x - j
    return (1 - fy) * ((1 - fx) * s[i, j] + fx * s[i, j + 1]) + fy * (
        (1 - fx) * s[i + 1, j] + fx * s[i + 1, j + 1]
    )


@njit
def _walk_out(j, cx, cy, radii, masks, origin, neigh, n_neigh, dx, dy, h, w):
    """How far a ray from obstacle j's centre walks through its share of the support (from
    half its radius, 0.5 px at a time) before it leaves the support: an edge. -1 where it
    runs into a neighbour's share (the radical line, no edge) or off the image, -2 where it
    runs out of the support's box (the shape is larger than the obstacle there).
    """
    y0, x0, rows, cols = origin[j, 0], origin[j, 1], origin[j, 2], origin[j, 3]
    t = 0.5 * radii[j]
    while True:
        ic = int(round(cx[j] + t * dx)) - x0
        ir = int(round(cy[j] + t * dy)) - y0
        if ir < 0 or ic < 0 or ir >= rows or ic >= cols:
            at_border = min(ir + y0, ic + x0) < 0 or ir + y0 >= h or ic + x0 >= w
            return -1.0 if at_border else -2.0
        if not masks[j, ir, ic]:
            return t
        if not _owns(j, ic + x0, ir + y0, cx, cy, radii, neigh[j], n_neigh[j]):
            return -1.0
        t += 0.5


@njit
def _steepest(prof, n):
    """The steepest rise of ``prof[:n]`` (samples 0.25 px apart), sub-sample by a parabola
    through the derivative; -1 where it lies at the profile's start.
    """
    best, bi = 0.0, -1
    for m in range(1, n - 2):
        d = prof[m + 1] - prof[m - 1]
        if d > best:
            best, bi = d, m
    if bi < 2:
        return -1.0
    dm, dp = prof[bi] - prof[bi - 2], prof[bi + 2] - prof[bi]
    den = dm - 2.0 * best + dp
    off = 0.5 * (dm - dp) / den if den < 0 else 0.0
    return bi + min(max(off, -0.5), 0.5)


@njit
def _middle_of_rise(prof, n):
    """The middle of ``prof[:n]``'s rise: the centroid of its derivative over the stretch
    around its peak where it is above half the peak (a blurred edge's derivative is the
    camera's blur across it: the middle of a motion's plateau, where the steepest point
    would wander); -1 where the rise touches the profile's ends.
    """
    best, bi = 0.0, -1
    for m in range(1, n - 1):
        d = prof[m + 1] - prof[m - 1]
        if d > best:
            best, bi = d, m
    if bi < 0:
        return -1.0
    lo = hi = bi
    while lo > 1 and prof[lo] - prof[lo - 2] > 0.5 * best:
        lo -= 1
    while hi < n - 2 and prof[hi + 2] - prof[hi] > 0.5 * best:
        hi += 1
    if lo <= 1 or hi >= n - 2:
        return -1.0
    w = s = 0.0
    for m in range(lo, hi + 1):
        d = prof[m + 1] - prof[m - 1]
        w += d
        s += d * m
    return s / w


@njit
def _trimmed(rs, nv, trim):
    """The mean of ``rs[:nv]`` between its ``trim`` and ``1 - trim`` quantiles, and their
    interquartile range (sorted in place by insertion: a few dozen values; np.sort takes
    numba seconds to compile).
    """
    for a in range(1, nv):
        v, b = rs[a], a - 1
        while b >= 0 and rs[b] > v:
            rs[b + 1] = rs[b]
            b -= 1
        rs[b + 1] = v
    lo = int(trim * nv)
    return rs[lo : nv - lo].mean(), rs[(3 * nv) // 4] - rs[nv // 4]


@njit
def _edge_radii(
    smooth,
    masks,
    origin,
    neigh,
    n_neigh,
    cx,
    cy,
    radii,
    floor_lv,
    body_lv,
    n_rays,
    min_fraction,
    trim,
    blur,
    ray_radius,
    blocked,
    darker,
):
    """Per obstacle, the trimmed mean of its rays' edge radii (NaN where too few rays found
    an edge), the number that did and the interquartile range of their radii; each ray's
    radius into ``ray_radius`` (NaN: none), and into ``blocked`` how many rays a neighbour's
    share (or the image's border) stopped; into ``darker`` 1 where a ray left the support
    without a rise to the floor by :data:`RISE_FRACTION` of the contrast (it leaves the
    obstacle into a darker marking), NaN elsewhere. ``blur`` (xx, xy, yy, frame px²) is
    the camera's
    blur beyond the template's: zero, each ray's edge is its steepest point within 2.5 px
    inside to 2 px outside where it leaves the support; else the window grows by twice the
    blur across the edge and the edge is the middle of its rise. See the module docstring.
    """
    n = cx.shape[0]
    out = np.full(n, np.nan)
    spread = np.full(n, np.nan)
    found = np.zeros(n, np.int64)
    rs = np.empty(n_rays)
    blurred = blur[0] > 0 or blur[2] > 0
    widest = math.sqrt(max(blur[0], blur[2]) + abs(blur[1]))
    prof = np.empty(19 + int(16 * widest) + 2)
    for j in range(n):
        ray_radius[j, :] = np.nan
        fl, bd = floor_lv[j], body_lv[j]
        if origin[j, 0] < 0 or math.isnan(radii[j]) or math.isnan(fl) or math.isnan(bd):
            continue
        sign = 1.0 if fl > bd else -1.0  # the profile rises from the obstacle to the floor
        nv = 0
        for k in range(n_rays):
            a = 2.0 * math.pi * (k + 0.5) / n_rays
            dx, dy = math.cos(a), math.sin(a)
            t = _walk_out(
                j,
                cx,
                cy,
                radii,
                masks,
                origin,
                neigh,
                n_neigh,
                dx,
                dy,
                smooth.shape[0],
                smooth.shape[1],
            )
            if t < 0:
                blocked[j] += t == -1.0
                continue
            across = math.sqrt(
                max(blur[0] * dx * dx + 2 * blur[1] * dx * dy + blur[2] * dy * dy, 0)
            )
            inside, outside = 2.5 + 2.0 * across, 2.0 + 2.0 * across
            t0 = max(t - inside, 0.0)
            m = int((inside + outside) / 0.25 + 0.5) + 1
            for q in range(m):
                prof[q] = sign * _bilinear(
                    smooth, cx[j] + (t0 + 0.25 * q) * dx, cy[j] + (t0 + 0.25 * q) * dy
                )
            at = _middle_of_rise(prof, m) if blurred else _steepest(prof, m)
            if at < 0 or prof[m - 1] - prof[0] < RISE_FRACTION * abs(fl - bd):
                darker[j, k] = 1.0
            if at < 0:
                continue
            rs[nv] = t0 + 0.25 * at
            ray_radius[j, k] = rs[nv]
            nv += 1
        found[j] = nv
        if nv >= max(int(min_fraction * n_rays), 3):
            out[j], spread[j] = _trimmed(rs, nv, trim)
    return out, found, spread


#: The opening is skipped where fewer than this fraction of the floor's pixels around an
#: obstacle cross its threshold: there is no grain to cut off (the bundled maps' carpet:
#: none), and it costs about 0.15 ms per obstacle.
GRAIN_FRACTION = 0.002


def _open_supports(
    masks: np.ndarray, origin: np.ndarray, prior: np.ndarray, opening_frac: float, grain: np.ndarray
) -> None:
    """Open each support (erode, then dilate) by a disk of ``opening_frac`` prior radii, in
    place, where the floor around it has grain (:data:`GRAIN_FRACTION`). A union of disks
    larger than that disk is left as it is; what a textured floor attaches to an obstacle's
    edge (dark grains of grass or gravel, narrower than the disk) is cut off. A support the
    opening would empty is kept as it was.
    """
    for j in range(len(masks)):
        y0, x0, rows, cols = origin[j]
        k = int(round(opening_frac * prior[j]))
        if y0 < 0 or k < 1 or grain[j] < GRAIN_FRACTION:
            continue
        m = masks[j, :rows, :cols]
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
        # Padded with support outside the box, so the box's edge is not eroded away.
        opened = cv2.morphologyEx(
            m.view(np.uint8), cv2.MORPH_OPEN, disk, borderType=cv2.BORDER_REPLICATE
        )
        if opened.any():
            # The digital disk does not fit the digital edge everywhere: it takes a few
            # small pieces from every obstacle's edge (0.05 px of radius). Put back what it
            # took in pieces of at most k pixels; a floor grain is larger.
            taken = (m & ~(opened > 0)).view(np.uint8)
            n_pieces, label, stats, _ = cv2.connectedComponentsWithStats(taken, connectivity=8)
            small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] <= k)
            keep = opened > 0
            keep |= np.isin(label, small[small > 0])
            m[:] = keep


RADIUS_METHODS = ("edges", "area")


def estimate_radii(
    image: np.ndarray,
    centres_xy: np.ndarray,
    prior_radius_px,
    *,
    smooth_sigma_px: float = 1.0,
    window_frac: float = 1.6,
    give_back_overlap: bool = True,
    iterations: int = 2,
    opening_frac: float = 0.5,
    method: str = "edges",
    blur_cov_px2=None,
) -> Radii:
    """Radius of each obstacle from its binarised support (eq. 9-10), split between touching
    neighbours by the power diagram, and by default measured at its edge along rays (see the
    module docstring).

    Parameters
    ----------
    image : ndarray
        The gray scene.
    centres_xy : ndarray, shape (n, 2)
        Obstacle centres (the correlation peaks).
    prior_radius_px : float or ndarray, shape (n,)
        Expected radii (the template's, or its scale in the bank that answered best): they set
        the windows, the core and floor regions and the first power diagram.
    smooth_sigma_px : float
        Gaussian smoothing before binarising, px (0 for none).
    window_frac : float
        Half-size of each window as a fraction of its prior radius.
    give_back_overlap : bool
        Add back the analytic cap of each overlapping neighbour's lens.
    iterations : int
        Power-diagram passes; each later pass uses the previous pass's radii.
    opening_frac : float
        Open each binarised support by a disk of this fraction of its prior radius (0: not
        at all). Obstacles, and walls of them, come through unchanged; the floor's dark
        grains that touch an obstacle's edge do not. On grass and gravel photographed at
        their own contrast they made radii 1.1-1.2 px too large.
    method : {"edges", "area"}
        ``"edges"``: the trimmed mean of the edge radii along :data:`EDGE_RAYS` rays, the
        area's radius where too few rays find an edge; ``"area"``: ``sqrt(A / π)`` (eq. 10).
        Measured (``benchmarks/bench_floors.py``, ``bench_detection.py``): on ten
        photographed floors at their own contrast the worst layout's RE is 0.07-0.29 px
        against 0.05-0.68 px by area, on walls 0.15 against 0.17 px; on the bundled maps
        it rises from 0.057 to 0.088 px (the edges sit 0.09 px inside the table's radii
        there).
    blur_cov_px2 : array_like, shape (2, 2), optional
        The camera's blur beyond the template's (frame px², x then y): with it each ray's
        edge is looked for in a window grown by twice the blur across it, and is the middle
        of its rise (a motion's plateau has no steepest point). None: none.

    Examples
    --------
    >>> from pbpf_lab.scene import synthesize_scene
    >>> s = synthesize_scene([(40, 40, 12), (63, 40, 12)], shape=(80, 110), rng=0)
    >>> np.round(estimate_radii(s.image, np.array([[40, 40], [63, 40]]), 12).radius_px)
    array([12., 12.])
    """
    img = np.asarray(image, dtype=np.float32)
    window_frac = checks.positive("window_frac", window_frac, SettingsError)
    smooth_sigma_px = checks.non_negative("smooth_sigma_px", smooth_sigma_px, SettingsError)
    opening_frac = checks.in_range("opening_frac", opening_frac, 0.0, 1.0, SettingsError)
    checks.one_of("method", method, RADIUS_METHODS, SettingsError)
    blur = _blur_terms(blur_cov_px2)
    c = np.asarray(centres_xy, dtype=float).reshape(-1, 2)
    n = len(c)
    prior = np.broadcast_to(np.asarray(prior_radius_px, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(prior) & (prior > 0)):
        raise SettingsError("prior radii must be finite and > 0")
    crop, (x0, y0) = _crop(img, c, prior, window_frac, smooth_sigma_px)
    if n == 0 or crop.size == 0:  # nothing to measure, or every centre far outside the image
        nan = np.full(n, np.nan)
        return Radii(nan, nan, np.column_stack([nan, nan]), nan, nan, nan, np.zeros(n, int), nan)
    s = cv2.GaussianBlur(crop, (0, 0), smooth_sigma_px) if smooth_sigma_px > 0 else crop
    s = np.ascontiguousarray(s)
    cx, cy = c[:, 0] - x0, c[:, 1] - y0
    floor_lv, body_lv = np.full(n, np.nan), np.full(n, np.nan)
    masks, origin, neigh, n_neigh, grain = _binarise_supports(
        s, _near_peaks(s.shape, cx, cy, prior), cx, cy, prior, window_frac, floor_lv, body_lv
    )
    if opening_frac > 0:
        _open_supports(masks, origin, prior, opening_frac, grain)
    radius, area = np.full(n, np.nan), np.full(n, np.nan)
    cen_x, cen_y = np.full(n, np.nan), np.full(n, np.nan)
    _split_supports(
        masks,
        origin,
        neigh,
        n_neigh,
        cx,
        cy,
        prior,
        bool(give_back_overlap),
        int(iterations),
        radius,
        area,
        cen_x,
        cen_y,
    )
    by_area = radius.copy()
    rays, spread, fit = np.zeros(n, np.int64), np.full(n, np.nan), np.full((n, 4), np.nan)
    circle_spread = np.full(n, np.nan)
    blocked = np.zeros(n, np.int64)
    centre, n_darker = np.full((n, 4), np.nan), np.zeros(n, np.int64)
    if method == "edges":
        ray_radius = np.full((n, EDGE_RAYS), np.nan)
        darker = np.full((n, EDGE_RAYS), np.nan)
        edges, rays, spread = _edge_radii(
            s,
            masks,
            origin,
            neigh,
            n_neigh,
            cx,
            cy,
            by_area,
            floor_lv,
            body_lv,
            EDGE_RAYS,
            MIN_EDGE_FRACTION,
            EDGE_TRIM,
            blur,
            ray_radius,
            blocked,
            darker,
        )
        radius = np.where(np.isfinite(edges) & np.isfinite(by_area), edges, by_area)
        fit = edge_circles(cx, cy, ray_radius)
        circle_spread = _spread_about_circle(cx, cy, ray_radius, fit)
        n_darker = np.isfinite(darker).sum(axis=1)
        if n_darker.any():
            rising = np.where(np.isfinite(darker), np.nan, ray_radius)
            centre = edge_circles(cx, cy, rising, EDGE_RAYS // 4)
        fit[:, :2] += (x0, y0)
        centre[:, :2] += (x0, y0)
    centroid = np.column_stack([cen_x + x0, cen_y + y0])
    return Radii(
        radius,
        area,
        centroid,
        floor_lv,
        body_lv,
        by_area,
        rays,
        spread,
        fit,
        grain,
        blocked,
        centre,
        n_darker,
        circle_spread,
    )


def _blur_terms(cov) -> np.ndarray:
    """``(xx, xy, yy)`` of a blur covariance (zeros for None), checked."""
    if cov is None:
        return np.zeros(3)
    c = np.asarray(cov, dtype=float).reshape(2, 2)
    if not np.all(np.isfinite(c)) or c[0, 0] < 0 or c[1, 1] < 0:
        raise SettingsError("blur_cov_px2 must be a finite 2 x 2 covariance")
    return np.array([c[0, 0], 0.5 * (c[0, 1] + c[1, 0]), c[1, 1]])


def _crop(img, c, prior, window_frac, smooth_sigma_px):
    """The part of the image the windows cover, with the margin the smoothing needs (so the
    result equals smoothing the whole image), and its corner.
    """
    if not len(c):
        return img[:0, :0], (0, 0)
    reach = window_frac * prior + 3
    margin = int(np.ceil(4 * smooth_sigma_px)) + 1
    h, w = img.shape
    x0 = max(int(np.floor((c[:, 0] - reach).min())) - margin, 0)
    y0 = max(int(np.floor((c[:, 1] - reach).min())) - margin, 0)
    x1 = min(int(np.ceil((c[:, 0] + reach).max())) + margin + 1, w)
    y1 = min(int(np.ceil((c[:, 1] + reach).max())) + margin + 1, h)
    return img[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)], (x0, y0)


def _near_peaks(shape, cx, cy, prior) -> np.ndarray:
    """Pixels "away from every peak" (the local floor) are 0, drawn once for the whole
    crop: 1 within 1.4 prior radii of a peak.
    """
    near = np.zeros(shape, np.uint8)
    for x, y, r in zip(cx.tolist(), cy.tolist(), prior.tolist(), strict=True):
        cv2.circle(
            near, (round(x * 16), round(y * 16)), round(1.4 * r * 16), 1, thickness=-1, shift=4
        )
    return near


def _spread_about_circle(cx, cy, ray_radius, fit) -> np.ndarray:
    """The interquartile range of the edge points' distances from their circle's own centre
    (NaN without a circle). A disk's edge is one radius from its centre in every direction;
    from a peak a few px off that centre (a small obstacle seen at a tilt) the rays' radii
    spread by about 1.4 times the offset, and a disk was taken for no circle.
    """
    n_rays = ray_radius.shape[1]
    a = 2 * np.pi * (np.arange(n_rays) + 0.5) / n_rays
    px = np.asarray(cx, float)[:, None] + ray_radius * np.cos(a)
    py = np.asarray(cy, float)[:, None] + ray_radius * np.sin(a)
    out = np.full(len(fit), np.nan)
    ok = np.isfinite(fit[:, 0]) & (np.isfinite(ray_radius).sum(axis=1) >= 3)
    if ok.any():
        d = np.hypot(px[ok] - fit[ok, :1], py[ok] - fit[ok, 1:2])
        q1, q3 = np.nanpercentile(d, [25, 75], axis=1)
        out[ok] = q3 - q1
    return out


def edge_circles(cx, cy, ray_radius, min_rays: int | None = None) -> np.ndarray:
    """The circle through each obstacle's rays' edge points (rays at the angles of
    :func:`_edge_radii`, from centres ``(cx, cy)``): rows ``(x, y, r, median residual)``,
    NaN where fewer than ``min_rays`` (default half the rays) found an edge (see
    :attr:`Radii.edge_fit`).
    """
    n_rays = ray_radius.shape[1]
    angle = np.broadcast_to(2 * np.pi * (np.arange(n_rays) + 0.5) / n_rays, ray_radius.shape)
    out = np.full((len(cx), 4), np.nan)
    _circles_from_rays(
        np.asarray(cx, float),
        np.asarray(cy, float),
        np.ascontiguousarray(ray_radius, dtype=float),
        np.ascontiguousarray(angle),
        n_rays // 2 if min_rays is None else int(min_rays),
        CIRCLE_KEEP,
        out,
    )
    return out


#: The edge circle is fitted to this fraction of its points, those nearest it (refitted
#: three times): a tape or a neighbour's shadow spoils the rays it crosses, not the rest.
CIRCLE_KEEP = 0.75


@njit
def _kasa(px, py, keep):
    """The least-squares circle ``x² + y² + D x + E y + F = 0`` through the kept points
    (Kåsa's fit, the 3 x 3 normal equations by Cramer's rule): (x, y, r), NaN if none.
    """
    sxx = sxy = syy = sx = sy = n = bx = by = b1 = 0.0
    for k in range(px.shape[0]):
        if keep[k]:
            x, y = px[k], py[k]
            z = -(x * x + y * y)
            sxx += x * x
            sxy += x * y
            syy += y * y
            sx += x
            sy += y
            n += 1.0
            bx += x * z
            by += y * z
            b1 += z
    det = sxx * (syy * n - sy * sy) - sxy * (sxy * n - sy * sx) + sx * (sxy * sy - syy * sx)
    if n < 3 or abs(det) < 1e-12:
        return np.nan, np.nan, np.nan
    d = (bx * (syy * n - sy * sy) - sxy * (by * n - sy * b1) + sx * (by * sy - syy * b1)) / det
    e = (sxx * (by * n - b1 * sy) - bx * (sxy * n - sy * sx) + sx * (sxy * b1 - by * sx)) / det
    f = sxx * (syy * b1 - by * sy) - sxy * (sxy * b1 - by * sx) + bx * (sxy * sy - syy * sx)
    cx, cy = -d / 2, -e / 2
    return cx, cy, math.sqrt(max(cx * cx + cy * cy - f / det, 0.0))


@njit
def _sorted_quantile(values, n, q):
    """The ``q`` quantile of ``values[:n]`` (linear interpolation, as numpy's), sorting
    them in place.
    """
    for a in range(1, n):
        v, b = values[a], a - 1
        while b >= 0 and values[b] > v:
            values[b + 1] = values[b]
            b -= 1
        values[b + 1] = v
    at = q * (n - 1)
    lo = int(at)
    hi = min(lo + 1, n - 1)
    return values[lo] + (at - lo) * (values[hi] - values[lo])


@njit
def _trimmed_circle(px, py, keep_frac):
    """:func:`robust_circle` compiled: (x, y, r, median residual of the points kept)."""
    n = px.shape[0]
    keep = np.ones(n, np.bool_)
    res = np.empty(n)
    work = np.empty(n)
    x = y = r = med = np.nan
    for _ in range(4):
        kept = 0
        for k in range(n):
            kept += keep[k]
        if kept < 3:
            break
        x, y, r = _kasa(px, py, keep)
        if math.isnan(r):
            break
        m = 0
        for k in range(n):
            res[k] = abs(math.hypot(px[k] - x, py[k] - y) - r)
            if keep[k]:
                work[m] = res[k]
                m += 1
        med = _sorted_quantile(work, m, 0.5)
        for k in range(n):
            work[k] = res[k]
        q = _sorted_quantile(work, n, keep_frac)
        for k in range(n):
            keep[k] = res[k] <= q
    return x, y, r, med


@njit
def _circles_from_rays(cx, cy, ray_radius, angle, min_rays, keep_frac, out):
    """Per obstacle, :func:`_trimmed_circle` through its rays' edge points (``ray_radius``
    along ``angle`` from ``(cx, cy)``) into ``out``'s row, where at least ``min_rays``
    found an edge.
    """
    for j in range(cx.shape[0]):
        n = 0
        for k in range(ray_radius.shape[1]):
            n += not math.isnan(ray_radius[j, k])
        if n < max(min_rays, 3):
            continue
        px = np.empty(n)
        py = np.empty(n)
        m = 0
        for k in range(ray_radius.shape[1]):
            if not math.isnan(ray_radius[j, k]):
                px[m] = cx[j] + ray_radius[j, k] * math.cos(angle[j, k])
                py[m] = cy[j] + ray_radius[j, k] * math.sin(angle[j, k])
                m += 1
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = _trimmed_circle(px, py, keep_frac)


def robust_circle(px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """The least-squares circle through points (Kåsa's algebraic fit), refitted three times
    to the :data:`CIRCLE_KEEP` of them nearest it: ``(x, y, r, the median distance of those
    points from it)``.

    Examples
    --------
    >>> a = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    >>> np.round(robust_circle(3 + 5 * np.cos(a), -1 + 5 * np.sin(a)), 6).tolist()
    [3.0, -1.0, 5.0, 0.0]
    """
    px = np.ascontiguousarray(px, dtype=float)
    py = np.ascontiguousarray(py, dtype=float)
    return np.array(_trimmed_circle(px, py, CIRCLE_KEEP))
