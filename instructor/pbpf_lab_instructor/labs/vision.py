"""Lab 1 (vision), the instructor's side: the reference answers, the answers of the mistakes
the cases name, and the hidden cases.

The shown cases are :mod:`pbpf_lab.course.vision`'s specs; their values are worked out here
and stored in the student package (``python -m pbpf_lab_instructor.shown``).
"""

from __future__ import annotations

import cv2
import numpy as np

from pbpf_lab.correlation import correlate
from pbpf_lab.course import vision as lab
from pbpf_lab.course.grading import Spec, close
from pbpf_lab.gmf import FloorStatistics, GMFSettings, design_gmf
from pbpf_lab.metrics import discrimination_capability as library_dc
from pbpf_lab.scene import SceneSettings
from pbpf_lab.template import rotation_average

from ._values import Lab

# -------------------------------------------------------------------------------------------
# rotation_average
# -------------------------------------------------------------------------------------------


def reference_rotation_average(patch: np.ndarray, angles_deg) -> np.ndarray:
    """The library's rotation average of a square patch about its middle pixel, on the
    patch's own grid (what ``rotation_average`` should return).
    """
    p = np.asarray(patch, dtype=np.float32)
    k = p.shape[0] // 2
    t = rotation_average(
        p, np.ones_like(p), (k, k), tuple(angles_deg), floor_level=0.0, obstacle_level=1.0
    )
    c = t.centre_px
    return t.image[c - k : c + k + 1, c - k : c + k + 1].astype(np.float64)


def warped_average(patch, angles_deg, centre) -> np.ndarray:
    """The mean of ``patch`` rotated by each angle (degrees, as cv2 takes them) about
    ``centre``, on the patch's grid: how a student writes it, mistakes included.
    """
    p = np.asarray(patch, dtype=np.float32)
    total = np.zeros(p.shape)
    for a in angles_deg:
        m = cv2.getRotationMatrix2D((float(centre[0]), float(centre[1])), float(a), 1.0)
        total += cv2.warpAffine(p, m, p.shape[::-1], flags=cv2.INTER_LINEAR)
    return total / len(angles_deg)


def _mid(patch) -> tuple[int, int]:
    k = np.asarray(patch).shape[0] // 2
    return (k, k)


#: Each mistake of :data:`pbpf_lab.course.vision.ROTATION_MISTAKES`, written as a student
#: would.
ROTATION_MISTAKES = {
    "radians": lambda p, a: warped_average(p, np.radians(np.asarray(a, float)), _mid(p)),
    "as_radians": lambda p, a: warped_average(p, np.degrees(np.asarray(a, float)), _mid(p)),
    "as_radians_cw": lambda p, a: warped_average(p, -np.degrees(np.asarray(a, float)), _mid(p)),
    "sum": lambda p, a: len(a) * warped_average(p, a, _mid(p)),
    "half": lambda p, a: warped_average(p, np.asarray(a, float) / 2, _mid(p)),
    "centre": lambda p, a: warped_average(p, a, (_mid(p)[0] + 0.5, _mid(p)[1] + 0.5)),
    "corner": lambda p, a: warped_average(p, a, (0, 0)),
}


def rotation_average_hidden() -> list[Spec]:
    """Random marked patches of three sizes over the angle sets (one not symmetric)."""
    rng = np.random.default_rng(7310)
    out = []
    for k in range(6):
        size = int(rng.choice([21, 31, 41]))
        radius = float(rng.uniform(0.25, 0.4) * size)
        mark = float(rng.uniform(0, 360))
        patch = lab.marked_patch(size, radius, mark)
        angles = lab.ANGLE_SETS[k % len(lab.ANGLE_SETS)] if k < 5 else (0, 45, 315)
        out.append(
            Spec(
                f"rotation_average/hidden/{k}",
                f"hidden: a {size} x {size} patch, marking at {mark:.0f}°, {len(angles)} angle(s)",
                (patch, angles),
                close(atol=0.01, rtol=0.0),
                lab.HINT_ANGLES,
                lab.ROTATION_MISTAKES if len(angles) > 1 else (),
            )
        )
    return out


# -------------------------------------------------------------------------------------------
# matched_filter_plane
# -------------------------------------------------------------------------------------------


def reference_matched_filter(image: np.ndarray, template, floor_mean: float) -> np.ndarray:
    """The lab's matched filter (its eq.): the zero-mean image correlated with the contrast
    ``t̄ - m_b·w̄`` centred on the template's middle pixel, divided by ``Σ(t̄ - m_b·w̄)²``.

    The library's GMF of a white floor (:func:`library_matched_filter`) is the same filter
    up to its normalisation (1 % on the checks' disks, 5 % on the photo's soft-edged
    obstacle): the lab states this formula, so the checks grade it.
    """
    return fft_plane(image, _contrast(template, floor_mean), template.centre_px)


def library_matched_filter(image: np.ndarray, template, floor_mean: float) -> np.ndarray:
    """The GMF of a white floor of mean ``floor_mean`` (its denominator is then a constant),
    correlated without a border taper, as the library builds it.
    """
    img = np.asarray(image, dtype=np.float32)
    white = FloorStatistics.white(float(floor_mean), 0.05, 0.01, img.shape)
    g = design_gmf(template, white, img.shape, GMFSettings(scales=(1.0,), design_blur_px=0.0))
    return correlate(img, g, taper_px=0).astype(np.float64)


def _contrast(template, floor_mean):
    return template.image - floor_mean * template.support


def fft_plane(image, kernel, centre_px: int, *, conj: bool = True) -> np.ndarray:
    """The zero-mean image correlated (or, ``conj=False``, convolved) with ``kernel`` centred
    on its pixel ``(centre_px, centre_px)``, divided by ``Σ kernel²``: a student's FFT.
    """
    f = np.asarray(image, dtype=float)
    h, w = f.shape
    k = np.zeros((h, w))
    k[: kernel.shape[0], : kernel.shape[1]] = kernel
    k = np.roll(k, (-centre_px, -centre_px), axis=(0, 1))
    spec = np.fft.rfft2(k)
    c = np.fft.irfft2(np.fft.rfft2(f - f.mean()) * (np.conj(spec) if conj else spec), s=(h, w))
    return c / np.sum(kernel**2)


#: Each mistake of :data:`pbpf_lab.course.vision.MATCHED_MISTAKES`, written as a student
#: would.
MATCHED_MISTAKES = {
    "template": lambda f, t, mb: fft_plane(f, t.image, t.centre_px),
    "floor_everywhere": lambda f, t, mb: fft_plane(f, t.image - mb, t.centre_px),
    "convolution": lambda f, t, mb: fft_plane(f, _contrast(t, mb), t.centre_px, conj=False),
}


def matched_filter_hidden() -> list[Spec]:
    """Random scenes: plain and noisy textured floors, obstacles of several radii, and the
    photo's obstacle as it is.
    """
    rng = np.random.default_rng(5521)
    out = []
    for k in range(4):
        r = float(rng.uniform(6, 9))
        obs = [
            (float(rng.uniform(25, 135)), float(rng.uniform(25, 95)), r)
            for _ in range(int(rng.integers(1, 4)))
        ]
        settings = lab.PLAIN if k % 2 == 0 else SceneSettings(noise_sigma=0.03)
        scene = lab.matched_scene(obs, settings, k)
        out.append(
            Spec(
                f"matched_filter/hidden/{k}",
                f"hidden: {len(obs)} obstacle(s) of radius {r:.1f} px, "
                f"{'plain' if k % 2 == 0 else 'textured, noisy'} floor",
                (
                    scene.image,
                    lab._disk(r, floor=settings.floor_level),
                    float(np.median(scene.image)),
                ),
                close(atol=0.02, rtol=0.0),
                lab.HINT_MATCHED,
                lab.MATCHED_MISTAKES[:2],
                diagnose=lab.plane_diagnosis,
            )
        )
    scene = lab.matched_scene([(100, 60, 19.8)], SceneSettings(noise_sigma=0.02), 9)
    out.append(
        Spec(
            "matched_filter/hidden/4",
            "hidden: the photo's obstacle, one angle, on a textured floor",
            (scene.image, lab.one_obstacle(), float(np.median(scene.image))),
            close(atol=0.02, rtol=0.0),
            lab.HINT_MATCHED,
            lab.MATCHED_MISTAKES,
            diagnose=lab.plane_diagnosis,
        )
    )
    return out


# -------------------------------------------------------------------------------------------
# discrimination_capability
# -------------------------------------------------------------------------------------------


def reference_dc(plane, targets_px) -> float:
    """The library's image DC."""
    return float(library_dc(plane, np.asarray(targets_px, dtype=float))[1])


def dc_variant(
    plane,
    targets_px,
    *,
    background_r: float = 1.0,
    centre_only: bool = False,
    swapped: bool = False,
    signed: bool = False,
    mean: bool = False,
    squared: bool = True,
) -> float:
    """The image DC computed with one of the usual mistakes (the defaults: none)."""
    c = np.asarray(plane, dtype=float)
    yy, xx = np.mgrid[0 : c.shape[0], 0 : c.shape[1]]
    outside = np.ones(c.shape, bool)
    peaks = []
    for x, y, r in np.asarray(targets_px, dtype=float):
        if swapped:
            x, y = y, x
        d2 = (xx - x) ** 2 + (yy - y) ** 2
        outside &= d2 > (background_r * r) ** 2
        if centre_only:
            peaks.append(c[int(round(y)), int(round(x))])
        else:
            peaks.append(c[d2 <= (0.5 * r) ** 2].max())
    cb = c[outside].max() if signed else np.abs(c[outside]).max()
    ct = np.array(peaks)
    per = 1.0 - (cb**2 / ct**2 if squared else np.abs(cb) / np.abs(ct))
    return float(per.mean() if mean else per[np.argmin(ct)])


#: Each mistake of :data:`pbpf_lab.course.vision.DC_MISTAKES`.
DC_MISTAKES = {
    "half_disk": lambda c, t: dc_variant(c, t, background_r=0.5),
    "centre_pixel": lambda c, t: dc_variant(c, t, centre_only=True),
    "swapped": lambda c, t: dc_variant(c, t, swapped=True),
    "signed": lambda c, t: dc_variant(c, t, signed=True),
    "mean_target": lambda c, t: dc_variant(c, t, mean=True),
    "unsquared": lambda c, t: dc_variant(c, t, squared=False),
}


def dc_hidden() -> list[Spec]:
    """Random planes: several targets, negative backgrounds, broad and off-centre peaks."""
    rng = np.random.default_rng(911)
    out = []
    for k in range(7):
        n = int(rng.integers(1, 4))
        targets = []
        for i in range(n):
            t = [15 + 30 * i + int(rng.integers(0, 5)), int(rng.integers(15, 45)), 7]
            t.append(float(rng.uniform(0.6, 1.2)))
            if k >= 5:  # off-centre peaks
                t += [float(rng.integers(-3, 4)), float(rng.integers(-3, 4))]
            targets.append(tuple(t))
        bx, by = 100 + int(rng.integers(0, 15)), int(rng.integers(5, 55))
        bv = float(rng.uniform(0.1, 0.5)) * (-1 if k % 2 else 1)
        width = 0.45 if k in (3, 4) else 0.15
        plane = lab.plane_with((60, 130), targets, [(bx, by, bv)], seed=100 + k, width=width)
        what = {3: "broad peaks, ", 4: "broad peaks, ", 5: "peaks off centre, "}.get(k, "")
        if k == 6:
            what = "peaks off centre, "
        out.append(
            Spec(
                f"dc/hidden/{k}",
                f"hidden: {n} target(s), {what}background {bv:+.2f}",
                (plane, np.array([t[:3] for t in targets], dtype=float)),
                close(atol=1e-6, rtol=1e-6),
                lab.HINT_DC,
                lab.DC_MISTAKES,
            )
        )
    return out


LAB = Lab(
    "02_lab_vision",
    {
        "rotation_average": (
            lab.rotation_average_specs,
            rotation_average_hidden,
            reference_rotation_average,
            ROTATION_MISTAKES,
        ),
        "matched_filter": (
            lab.matched_filter_specs,
            matched_filter_hidden,
            reference_matched_filter,
            MATCHED_MISTAKES,
        ),
        "dc": (lab.dc_specs, dc_hidden, reference_dc, DC_MISTAKES),
    },
)
