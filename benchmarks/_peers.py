"""Two detectors beside the GMF, for the benchmarks only (scikit-image is the `bench` extra).

- :func:`hough` -- OpenCV's ``HoughCircles`` (gradient method) on a median-filtered copy, with
  fixed parameters chosen once on the bundled maps (:data:`HOUGH`), the radius bounds of the
  case at hand.
- :func:`ncc` -- scikit-image's ``match_template`` (normalised cross-correlation) with the same
  rotation-averaged template the GMF is designed from, put on its own floor, then
  ``peak_local_max``; threshold and minimum distance fixed once on the bundled maps
  (:data:`NCC`). It has no radius of its own: each obstacle gets the template's.

Both return rows ``(x_px, y_px, r_px)`` like :attr:`pbpf_lab.detection.Detection.obstacles_px`.
"""

from __future__ import annotations

import cv2
import numpy as np

#: HoughCircles settings (dp, Canny high threshold, accumulator threshold, median kernel):
#: the middle of the settings with no obstacle missed or false on the six bundled maps
#: (``python benchmarks/_peers.py`` prints the grid: with Canny 100 and the median filter,
#: every accumulator threshold from 12 to 30 is clean there).
HOUGH = dict(dp=1.0, param1=100, param2=22, median=5)
#: match_template + peak_local_max settings: the correlation a peak must reach, and the
#: minimum distance between peaks in template radii (as the GMF's suppression). The only
#: threshold of 0.3-0.7 with no obstacle missed or false on the bundled maps.
NCC = dict(threshold=0.5, min_distance=1.4)


def hough(
    image: np.ndarray,
    radius_range_px: tuple[float, float],
    dp=HOUGH["dp"],
    param1=HOUGH["param1"],
    param2=HOUGH["param2"],
    median=HOUGH["median"],
) -> np.ndarray:
    """Circles found by ``cv2.HoughCircles`` with radii in ``radius_range_px``."""
    g = np.rint(np.clip(image, 0, 1) * 255).astype(np.uint8)
    if median:
        g = cv2.medianBlur(g, median)
    r_min, r_max = radius_range_px
    found = cv2.HoughCircles(
        g,
        cv2.HOUGH_GRADIENT,
        dp,
        minDist=1.4 * r_min,
        param1=param1,
        param2=param2,
        minRadius=int(np.floor(r_min)),
        maxRadius=int(np.ceil(r_max)),
    )
    return np.zeros((0, 3)) if found is None else found[0].astype(float)


def ncc(
    image: np.ndarray, template, threshold=NCC["threshold"], min_distance=NCC["min_distance"]
) -> np.ndarray:
    """Peaks of scikit-image's normalised cross-correlation with ``template`` (a
    :class:`pbpf_lab.template.Template`), each given the template's radius."""
    from skimage.feature import match_template, peak_local_max

    tpl = template.image + template.floor_level * (1.0 - template.support)
    plane = match_template(np.asarray(image, np.float32), tpl, pad_input=True)
    ij = peak_local_max(
        plane,
        min_distance=max(1, int(min_distance * template.radius_px)),
        threshold_abs=threshold,
        exclude_border=False,
    )
    return (
        np.column_stack([ij[:, 1], ij[:, 0], np.full(len(ij), template.radius_px)]).astype(float)
        if len(ij)
        else np.zeros((0, 3))
    )


def _tune() -> None:
    """Print missed + false on the bundled maps over a grid of each peer's settings."""
    import itertools

    from pbpf_lab.maps import paper_maps
    from pbpf_lab.metrics import score
    from pbpf_lab.template import bundled_template

    maps = [(m, m.scene().image) for m in paper_maps()]
    r0 = bundled_template().radius_px
    for p1, p2, med in itertools.product((40, 60, 100), (12, 15, 18, 22, 26, 30), (0, 5)):
        bad = sum(
            s.missed + s.false
            for s in (
                score(hough(img, (0.85 * r0, 1.1 * r0), 1.0, p1, p2, med), m.truth_px)
                for m, img in maps
            )
        )
        print("hough", p1, p2, med, bad)
    for th, md in itertools.product((0.3, 0.4, 0.5, 0.6, 0.7), (1.0, 1.4)):
        bad = sum(
            s.missed + s.false
            for s in (score(ncc(img, bundled_template(), th, md), m.truth_px) for m, img in maps)
        )
        print("ncc", th, md, bad)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    _tune()
