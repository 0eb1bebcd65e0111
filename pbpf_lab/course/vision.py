"""Lab 1, vision: the rotation-averaged template (eq. 3), the plain matched filter beside the
GMF and OpenCV's normalised cross-correlation, and the discrimination capability (eq. 12).

The student writes three functions; the shown cases' expected values (stored, see
:class:`~pbpf_lab.course.grading.Spec`) are the library's:

- ``rotation_average(patch, angles_deg)``: :func:`pbpf_lab.template.rotation_average`.
- ``matched_filter_plane(image, template, floor_mean)``: the GMF of
  :func:`pbpf_lab.gmf.design_gmf` on a *white* floor, which is the plain matched filter on the
  obstacle's contrast ``t̄ - m_b w̄`` (docs/method.md §2: for a white floor the GMF becomes an
  ordinary matched filter), correlated by :func:`pbpf_lab.correlation.correlate`.
- ``discrimination_capability(plane, targets_px)``:
  :func:`pbpf_lab.metrics.discrimination_capability` (the image DC).

Each case names the mistakes it is built to catch (angles in radians, the sum for the mean,
a kernel off its centre, x and y swapped, a background that starts at half the radius, ...)
and a failure shows the hint of the one the answer matches.

:func:`compare_filters` then runs the three filters on one scene and scores each plane with
the library's peaks, radii and LE/RE, and the student's DC.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..correlation import find_peaks
from ..detection import detect
from ..maps import data_path, paper_map
from ..metrics import Score, score
from ..radius import estimate_radii
from ..scene import Scene, SceneSettings, synthesize_scene
from ..template import Template, make_template
from . import shown_values
from .grading import Case, Report, Spec, close, run_check
from .limits import Limits, guarded

#: Rotation sets of the checks: each is its own mirror image (a, -a mod 360), so the answer
#: does not depend on which way a student's rotation turns.
ANGLE_SETS = ((0,), (0, 180), (0, 120, 240), (0, 90, 180, 270), tuple(range(0, 360, 20)))

#: Time and memory of the student's code within one of the lab's experiments.
EXPERIMENT_LIMITS = Limits(seconds=60.0, memory_mb=2048)

#: The angle counts of the "LE falls as the rotations grow" experiment.
ROTATION_COUNTS = (1, 2, 3, 6, 18)


# -------------------------------------------------------------------------------------------
# Exercise 1: the template averaged over rotations
# -------------------------------------------------------------------------------------------


def one_obstacle() -> Template:
    """The bundled template photo's obstacle, not averaged (one angle, 0°): ``image`` is the
    obstacle ``t · w`` centred on the middle pixel, ``support`` its mask.
    """
    return make_template(data_path("template.png"), angles_deg=(0,))


def marked_patch(
    size: int, radius: float, mark_angle_deg: float, *, body: float = 0.25, mark: float = 0.85
) -> np.ndarray:
    """A dark disk with an off-centre bright marking, as the obstacles of the maps, centred on
    the middle pixel of a ``size`` x ``size`` patch (0 outside), edges anti-aliased.
    """
    k = size // 2
    sub = (np.arange(size * 4) + 0.5) / 4 - 0.5 - k
    xx, yy = np.meshgrid(sub, sub)
    a = np.radians(mark_angle_deg)
    mx, my = 0.45 * radius * np.cos(a), -0.45 * radius * np.sin(a)
    disk = (xx**2 + yy**2 <= radius**2).astype(float)
    dot = ((xx - mx) ** 2 + (yy - my) ** 2 <= (0.3 * radius) ** 2) * disk
    fine = disk * body + dot * (mark - body)
    return fine.reshape(size, 4, size, 4).mean(axis=(1, 3))


#: The mistakes a rotation average is checked for, with what to tell (their answers are
#: stored with each case's expected value).
ROTATION_MISTAKES = (
    (
        "radians",
        "the angles went in as radians: cv2.getRotationMatrix2D (and scipy's "
        "rotate) take degrees, as angles_deg already is",
    ),
    (
        "as_radians",
        "degrees were used as radians: np.cos and np.sin take radians "
        "(np.radians(angle)), or use cv2.getRotationMatrix2D, which takes degrees",
    ),
    (
        "as_radians_cw",
        "degrees were used as radians: np.cos and np.sin take radians "
        "(np.radians(angle)), or use cv2.getRotationMatrix2D, which takes degrees",
    ),
    ("sum", "that is the sum of the rotations: divide by the number of angles (the mean)"),
    ("half", "each rotation is half its angle: rotate by the angle itself"),
    (
        "centre",
        "rotated about (size/2, size/2), half a pixel off: rotate about the middle "
        "pixel (k, k), k = size // 2",
    ),
    ("corner", "rotated about the corner (0, 0): rotate about the middle pixel (k, k)"),
)

HINT_ANGLES = (
    "average over exactly the angles given (each a rotation about the middle pixel), not "
    "over half of them or a fixed set"
)


def rotation_average_specs() -> list[Spec]:
    """The shown cases of ``rotation_average``: the photo's obstacle over 1, 2 and 18 angles."""
    cmp = close(atol=0.01, rtol=0.0)
    photo = one_obstacle().image
    return [
        Spec(
            "rotation_average/0",
            "the photo's obstacle, 1 angle (0°): the patch itself",
            (photo, (0,)),
            cmp,
            "with one angle of 0° nothing moves: return the patch (as floats)",
        ),
        Spec(
            "rotation_average/1",
            "the photo's obstacle, 2 angles (0°, 180°)",
            (photo, (0, 180)),
            cmp,
            HINT_ANGLES,
            ROTATION_MISTAKES,
        ),
        Spec(
            "rotation_average/2",
            "the photo's obstacle, the paper's 18 angles",
            (photo, ANGLE_SETS[-1]),
            cmp,
            "rotate about the middle pixel (size // 2), bilinear, zero outside; then take the "
            "mean, not the sum",
            ROTATION_MISTAKES,
        ),
    ]


def rotation_average_cases() -> list[Case]:
    """The shown cases of ``rotation_average``, with their stored expected values."""
    values = shown_values()
    return [s.case(values) for s in rotation_average_specs()]


def check_rotation_average(fn) -> Report:
    """Check a student's ``rotation_average(patch, angles_deg)`` on the shown cases."""
    return run_check("rotation_average", fn, rotation_average_cases())


def template_from(fn, angles_deg) -> Template:
    """A template built with the student's ``rotation_average``: the photo's obstacle and its
    support, each averaged over ``angles_deg``, with the photo's floor and obstacle levels.
    """
    one = one_obstacle()
    image = np.asarray(fn(one.image, tuple(angles_deg)), dtype=np.float32)
    support = np.clip(np.asarray(fn(one.support, tuple(angles_deg)), dtype=np.float32), 0, 1)
    return Template(
        image=image,
        support=support,
        rotations=image[None],
        angles_deg=tuple(float(a) for a in angles_deg),
        floor_level=one.floor_level,
        obstacle_level=one.obstacle_level,
        source=f"rotation_average, {len(angles_deg)} angles",
    )


@dataclass(frozen=True)
class RotationRow:
    """Detection on a map with a template averaged over ``n_angles`` rotations: its score
    against the truth (found, missed, false, LE, RE) and the detection's image DC.
    """

    n_angles: int
    score: Score
    dc: float


def le_by_rotations(fn, map_name: str = "map0", counts=ROTATION_COUNTS) -> list[RotationRow]:
    """Detect ``map_name`` with templates averaged by ``fn`` over 1, 2, ... equally spaced
    angles; score each against the truth.
    """
    m = paper_map(map_name)
    rows = []
    for n in counts:
        angles = tuple(360.0 * i / n for i in range(n))
        with guarded("rotation_average", EXPERIMENT_LIMITS):
            tpl = template_from(fn, angles)
        d = detect(m.image_path, template=tpl)
        rows.append(RotationRow(n, score(d.obstacles_px, m.truth_px), d.dc))
    return rows


# -------------------------------------------------------------------------------------------
# Exercise 2: the plain matched filter
# -------------------------------------------------------------------------------------------


def _disk(radius: float, level: float = 0.25, floor: float = 0.6) -> Template:
    from ..template import disk_template

    return disk_template(radius, obstacle_level=level, floor_level=floor)


#: A floor without texture, light gradient, blur or noise: the plain scenes of the checks.
PLAIN = SceneSettings(
    texture_amplitude=0.0, gradient=0.0, marking_level=0.25, blur_sigma_px=0.0, noise_sigma=0.0
)

HINT_MATCHED = (
    "correlate the zero-mean image with the contrast t̄ - m_b·w̄ centred on the "
    "template's middle pixel, then divide by Σ(t̄ - m_b·w̄)²"
)

#: The mistakes a matched filter is checked for (answers stored with the expected planes).
MATCHED_MISTAKES = (
    (
        "template",
        "that is the correlation with the template t̄ itself: use its contrast "
        "against the floor, t̄ - m_b·w̄ (and divide by Σ of its square)",
    ),
    (
        "floor_everywhere",
        "the floor was taken off everywhere (t̄ - m_b): only inside the "
        "support, t̄ - m_b·w̄, so the kernel is 0 outside the obstacle",
    ),
    (
        "convolution",
        "that is a convolution (the kernel turned by 180°): correlate, i.e. "
        "multiply by the conjugate of the kernel's spectrum",
    ),
)


def matched_scene(obstacles, settings: SceneSettings, seed: int) -> Scene:
    """A 120 x 160 scene of a matched filter case."""
    return synthesize_scene(obstacles, (120, 160), settings=settings, rng=seed)


def matched_filter_specs() -> list[Spec]:
    """The shown cases of ``matched_filter_plane``: small scenes on plain and textured floors,
    and one with the photo's obstacle as it is (not symmetric: a convolution shows).
    """
    cmp = close(atol=0.02, rtol=0.0)
    specs = [
        ("one obstacle on a plain floor, no noise", [(80, 60, 8)], PLAIN, 8.0),
        ("three obstacles on a plain floor", [(40, 40, 8), (110, 50, 8), (80, 100, 8)], PLAIN, 8.0),
        (
            "two obstacles on the textured, lit floor of the maps",
            [(50, 60, 8), (115, 70, 8)],
            SceneSettings(),
            8.0,
        ),
    ]
    out = []
    for k, (name, obs, settings, r) in enumerate(specs):
        scene = matched_scene(obs, settings, k)
        tpl = _disk(r, floor=settings.floor_level)
        mb = float(np.median(scene.image))
        out.append(
            Spec(
                f"matched_filter/{k}",
                name,
                (scene.image, tpl, mb),
                cmp,
                HINT_MATCHED,
                MATCHED_MISTAKES[:2] if k == 0 else (),
                diagnose=plane_diagnosis,
            )
        )
    scene = matched_scene([(60, 55, 19.8)], PLAIN, 3)
    out.append(
        Spec(
            "matched_filter/3",
            "the photo's obstacle, one angle (its marking off centre: not symmetric)",
            (scene.image, one_obstacle(), float(np.median(scene.image))),
            cmp,
            HINT_MATCHED,
            MATCHED_MISTAKES,
            diagnose=plane_diagnosis,
        )
    )
    return out


def plane_diagnosis(got, expected) -> str | None:
    """What a wrong correlation plane shows, when it is the right one transformed: scaled,
    upside down, offset by a constant, or shifted by whole pixels.

    Examples
    --------
    >>> e = np.outer(np.hanning(20), np.hanning(30))
    >>> print(plane_diagnosis(np.roll(e, (2, -3), axis=(0, 1)), e))  # doctest: +ELLIPSIS
    shifted by 3 px left and 2 px down: put the kernel's middle pixel ...
    >>> print(plane_diagnosis(5 * e, e))  # doctest: +ELLIPSIS
    the right plane, 5 times too large: ...
    """
    g, e = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    if g.shape != e.shape or e.ndim != 2 or not np.isfinite(g).all():
        return None
    norm = float(np.linalg.norm(e - e.mean()))
    if norm == 0:
        return None
    s = float(np.vdot(g - g.mean(), e - e.mean())) / norm**2
    fits = lambda d: float(np.linalg.norm(d)) < 0.05 * norm  # noqa: E731 - a local test
    if fits(g - g.mean() - s * (e - e.mean())) and abs(s - 1) > 0.05:
        if s < 0:
            return "the plane is upside down: an obstacle should answer +1, not -1"
        size = f"{s:.3g} times too {'large' if s > 1 else 'small'}"
        return f"the right plane, {size}: divide by Σ(t̄ - m_b·w̄)², so that an obstacle answers 1"
    if fits(g - e - (g - e).mean()) and abs((g - e).mean()) > 0.02:
        return (
            f"the right plane plus {(g - e).mean():.3g} everywhere: correlate the zero-mean "
            "image (f - its mean), not f"
        )
    spec = np.fft.irfft2(np.fft.rfft2(g) * np.conj(np.fft.rfft2(e)), s=e.shape)
    iy, ix = (int(i) for i in np.unravel_index(int(np.argmax(spec)), e.shape))
    dy = iy if iy <= e.shape[0] // 2 else iy - e.shape[0]
    dx = ix if ix <= e.shape[1] // 2 else ix - e.shape[1]
    if (dx or dy) and fits(g - np.roll(e, (dy, dx), axis=(0, 1))):
        where = " and ".join(
            p
            for p in (
                f"{abs(dx)} px {'right' if dx > 0 else 'left'}" if dx else "",
                f"{abs(dy)} px {'down' if dy > 0 else 'up'}" if dy else "",
            )
            if p
        )
        return (
            f"shifted by {where}: put the kernel's middle pixel (the template's centre_px) "
            "at index (0, 0), e.g. np.roll by -centre_px on both axes"
        )
    return None


def matched_filter_cases() -> list[Case]:
    """The shown cases of ``matched_filter_plane``, with their stored expected planes."""
    values = shown_values()
    return [s.case(values) for s in matched_filter_specs()]


def check_matched_filter(fn) -> Report:
    """Check ``matched_filter_plane(image, template, floor_mean)`` on the shown cases."""
    return run_check("matched_filter_plane", fn, matched_filter_cases())


def ncc_plane(image: np.ndarray, template: Template) -> np.ndarray:
    """OpenCV's normalised cross-correlation (``TM_CCOEFF_NORMED``) of the image with the
    template's obstacle on its floor, placed so that ``plane[y, x]`` scores a template
    centred at ``(x, y)`` (0 where the template does not fit).
    """
    patch = (template.image + template.floor_level * (1.0 - template.support)).astype(np.float32)
    r = cv2.matchTemplate(np.asarray(image, dtype=np.float32), patch, cv2.TM_CCOEFF_NORMED)
    k = template.centre_px
    out = np.zeros(np.shape(image), np.float32)
    out[k : k + r.shape[0], k : k + r.shape[1]] = r
    return out


# -------------------------------------------------------------------------------------------
# Exercise 3: the discrimination capability
# -------------------------------------------------------------------------------------------


def plane_with(shape, targets, background=(), *, seed: int = 0, noise: float = 0.03, width=0.15):
    """A correlation plane by hand: uniform noise of ``±noise``, a Gaussian peak per target
    ``(x, y, r, peak)`` (``sigma = width · r``, or ``(x, y, r, peak, dx, dy)`` for a peak
    ``(dx, dy)`` off the centre), and single background pixels ``(x, y, value)``.
    """
    rng = np.random.default_rng(seed)
    c = rng.uniform(-noise, noise, shape)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    for t in targets:
        x, y, r, peak = t[:4]
        dx, dy = t[4:6] if len(t) >= 6 else (0.0, 0.0)
        c += peak * np.exp(-((xx - x - dx) ** 2 + (yy - y - dy) ** 2) / (2 * (width * r) ** 2))
    for x, y, v in background:
        c[y, x] = v
    return c


#: The mistakes a DC is checked for (answers stored with each case's expected value).
DC_MISTAKES = (
    (
        "half_disk",
        "the background starts at half the radius: c_b is the largest |c| outside "
        "every target's whole disk (distance > r), c_t the largest c within r/2",
    ),
    (
        "centre_pixel",
        "c_t read at the centre pixel only: it is the largest c within half "
        "a radius of the centre (a peak need not sit on the pixel)",
    ),
    (
        "swapped",
        "x and y swapped: a target is (x, y, r) with x the column and y the row, "
        "so its centre is c[y, x]",
    ),
    ("signed", "the background maximum is of |c|: a strong negative answer is a false alarm too"),
    (
        "mean_target",
        "the image DC is that of the weakest target (the smallest c_t), not the mean over targets",
    ),
    ("unsquared", "DC = 1 - |c_b|²/|c_t|²: square both"),
)

HINT_DC = (
    "c_t is the largest c within half a radius of a target's centre; c_b the largest |c| "
    "outside every target's disk; DC = 1 - c_b²/c_t² of the weakest target"
)


def dc_specs() -> list[Spec]:
    """The shown cases of ``discrimination_capability``: hand-made planes whose background
    maximum and weakest target are known, each built to catch a mistake.
    """
    cmp = close(atol=1e-6, rtol=1e-6)
    doc = np.zeros((40, 40))
    doc[10, 10], doc[30, 30], doc[10, 30] = 1.0, 0.5, 0.25
    planes = [
        (
            "the docstring's plane: peaks 1 and 0.5, background 0.25",
            doc,
            [(10, 10, 4), (30, 30, 4)],
        ),
        (
            "a negative background value: c_b is the largest |c|",
            plane_with((60, 80), [(20, 20, 8, 1.0), (60, 40, 8, 0.9)], [(40, 50, -0.6)], seed=3),
            [(20, 20, 8), (60, 40, 8)],
        ),
        (
            "a broad peak: its shoulder inside the disk belongs to the target",
            plane_with(
                (60, 90), [(25, 30, 10, 1.0), (65, 20, 8, 0.8)], [(70, 50, 0.3)], seed=4, width=0.45
            ),
            [(25, 30, 10), (65, 20, 8)],
        ),
        (
            "peaks 2 px off their targets' centres (within half a radius)",
            plane_with(
                (60, 90),
                [(25, 30, 10, 1.0, 2, -2), (65, 25, 8, 0.8, -2, 1)],
                [(10, 55, 0.35)],
                seed=5,
                width=0.12,
            ),
            [(25, 30, 10), (65, 25, 8)],
        ),
        (
            "targets at (x, y) = (45, 15) and (20, 50): x is the column, y the row",
            plane_with((70, 70), [(45, 15, 6, 1.0), (20, 50, 6, 0.8)], [(15, 45, 0.5)], seed=6),
            [(45, 15, 6), (20, 50, 6)],
        ),
    ]
    return [
        Spec(
            f"dc/{k}",
            name,
            (plane, np.array(targets, dtype=float)),
            cmp,
            HINT_DC,
            DC_MISTAKES,
        )
        for k, (name, plane, targets) in enumerate(planes)
    ]


def dc_cases() -> list[Case]:
    """The shown cases of ``discrimination_capability``, with their stored expected values."""
    values = shown_values()
    return [s.case(values) for s in dc_specs()]


def check_discrimination_capability(fn) -> Report:
    """Check ``discrimination_capability(plane, targets_px)`` (the image DC) on the shown
    cases.
    """
    return run_check("discrimination_capability", fn, dc_cases())


# -------------------------------------------------------------------------------------------
# The comparison: three filters on one scene
# -------------------------------------------------------------------------------------------

#: Obstacles of the comparison scenes: five apart, the maps' size (19.8 px), on 640 x 480.
APART_PX = (
    (120, 120, 19.8),
    (300, 200, 19.8),
    (500, 350, 19.8),
    (200, 380, 19.8),
    (480, 110, 19.8),
)


def scenes() -> dict[str, Scene]:
    """The comparison's scenes: five obstacles apart on a plain floor and on a textured,
    unevenly lit one, and the bundled map0 (a wall of touching obstacles on the maps' floor).
    """
    return {
        "plain floor": synthesize_scene(
            APART_PX, (480, 640), rng=3, settings=SceneSettings(texture_amplitude=0.0, gradient=0.0)
        ),
        "textured, lit floor": synthesize_scene(
            APART_PX,
            (480, 640),
            rng=3,
            settings=SceneSettings(texture_amplitude=0.08, gradient=0.25),
        ),
        "map0": paper_map("map0").scene(),
    }


@dataclass(frozen=True, eq=False)
class FilterResult:
    """One filter's plane on a scene, what it found, its score against the truth, and the
    image DC of the plane on the true obstacles (by the student's function).
    """

    name: str
    plane: np.ndarray
    obstacles_px: np.ndarray
    score: Score
    dc: float


@dataclass(frozen=True, eq=False)
class FilterComparison:
    """The three filters on one scene."""

    scene_name: str
    scene: Scene
    results: tuple[FilterResult, ...]

    def by_name(self, name: str) -> FilterResult:
        """The result of the filter named ``name``."""
        return next(r for r in self.results if r.name == name)

    def rows(self) -> list[tuple]:
        """``(filter, found, missed, false, LE, RE, DC)`` per filter, for a table."""
        return [
            (
                r.name,
                r.score.n_detected,
                r.score.missed,
                r.score.false,
                round(r.score.le_px, 3),
                round(r.score.re_px, 3),
                round(r.dc, 3),
            )
            for r in self.results
        ]

    def plot(self):
        """The three planes side by side, each titled with its DC, LE and RE."""
        from .figures import plot_filter_comparison

        return plot_filter_comparison(self)


def _located(name, image, plane, truth, template, dc_fn) -> FilterResult:
    r0 = template.radius_px
    peaks = find_peaks(plane, 0.5, 1.5 * r0)
    radii = estimate_radii(image, peaks.xy_px, np.full(len(peaks), r0))
    ok = np.isfinite(radii.radius_px)
    found = (
        np.column_stack([peaks.xy_px[ok], radii.radius_px[ok]]) if ok.any() else np.zeros((0, 3))
    )
    return FilterResult(name, plane, found, score(found, truth), float(dc_fn(plane, truth)))


def compare_filters(scene_name: str, scene: Scene, matched_filter, dc) -> FilterComparison:
    """The student's matched filter, the library's GMF (``detect``) and OpenCV's NCC on one
    scene; each plane's peaks and radii by the library, LE/RE against the truth, and the
    image DC by the student's ``dc`` on the true obstacles.
    """
    from ..template import bundled_template

    tpl = bundled_template()
    img, truth = scene.image, scene.truth_px
    with guarded("matched_filter_plane", EXPERIMENT_LIMITS):
        mine = matched_filter(img, tpl, float(np.median(img)))
    planes = {
        "matched filter (yours)": mine,
        "GMF (pbpf_lab.detect)": detect(img).plane,
        "NCC (cv2.matchTemplate)": ncc_plane(img, tpl),
    }
    results = []
    for n, p in planes.items():
        with guarded("discrimination_capability", EXPERIMENT_LIMITS):
            results.append(_located(n, img, np.asarray(p, dtype=np.float32), truth, tpl, dc))
    return FilterComparison(scene_name, scene, tuple(results))
