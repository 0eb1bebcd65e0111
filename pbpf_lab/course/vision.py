"""Lab 1, vision: the rotation-averaged template (eq. 3), the plain matched filter beside the
GMF and OpenCV's normalised cross-correlation, and the discrimination capability (eq. 12).

The student writes three functions; each check compares them with the library:

- ``rotation_average(patch, angles_deg)``: :func:`pbpf_lab.template.rotation_average`.
- ``matched_filter_plane(image, template, floor_mean)``: the GMF of
  :func:`pbpf_lab.gmf.design_gmf` on a *white* floor, which is the plain matched filter on the
  obstacle's contrast ``t̄ - m_b w̄`` (docs/method.md §2: for a white floor the GMF becomes an
  ordinary matched filter), correlated by :func:`pbpf_lab.correlation.correlate`.
- ``discrimination_capability(plane, targets_px)``:
  :func:`pbpf_lab.metrics.discrimination_capability` (the image DC).

:func:`compare_filters` then runs the three filters on one scene and scores each plane with
the library's peaks, radii and LE/RE, and the student's DC.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..correlation import correlate, find_peaks
from ..detection import detect
from ..gmf import FloorStatistics, GMFSettings, design_gmf
from ..maps import data_path, paper_map
from ..metrics import Score, score
from ..metrics import discrimination_capability as library_dc
from ..radius import estimate_radii
from ..scene import Scene, SceneSettings, synthesize_scene
from ..template import Template, make_template, rotation_average
from .grading import Case, Report, case, close, run_check

#: Rotation sets of the checks: each is its own mirror image (a, -a mod 360), so the answer
#: does not depend on which way a student's rotation turns.
ANGLE_SETS = ((0,), (0, 180), (0, 120, 240), (0, 90, 180, 270), tuple(range(0, 360, 20)))

#: The angle counts of the "LE falls as the rotations grow" experiment.
ROTATION_COUNTS = (1, 2, 3, 6, 18)


# -------------------------------------------------------------------------------------------
# Exercise 1: the template averaged over rotations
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


def rotation_average_cases(hidden: bool = False) -> list[Case]:
    """Cases of ``rotation_average``: the shown ones, or (``hidden``) random patches."""
    cmp = close(atol=0.01, rtol=0.0)
    hint_angles = (
        "average over exactly the angles given (each a rotation about the middle "
        "pixel), not over half of them or a fixed set"
    )
    if not hidden:
        photo = one_obstacle().image
        return [
            case(
                "the photo's obstacle, 1 angle (0°): the patch itself",
                (photo, (0,)),
                reference_rotation_average(photo, (0,)),
                cmp,
                hint="with one angle of 0° nothing moves: return the patch (as floats)",
            ),
            case(
                "the photo's obstacle, 2 angles (0°, 180°)",
                (photo, (0, 180)),
                reference_rotation_average(photo, (0, 180)),
                cmp,
                hint=hint_angles,
            ),
            case(
                "the photo's obstacle, the paper's 18 angles",
                (photo, ANGLE_SETS[-1]),
                reference_rotation_average(photo, ANGLE_SETS[-1]),
                cmp,
                hint="rotate about the middle pixel (size // 2), bilinear, zero outside; "
                "then take the mean, not the sum",
            ),
        ]
    rng = np.random.default_rng(7310)
    out = []
    for k in range(6):
        size = int(rng.choice([21, 31, 41]))
        radius = float(rng.uniform(0.25, 0.4) * size)
        mark = float(rng.uniform(0, 360))
        patch = marked_patch(size, radius, mark)
        angles = ANGLE_SETS[k % len(ANGLE_SETS)] if k < 5 else (0, 45, 315)
        out.append(
            case(
                f"hidden: a {size} x {size} patch, marking at {mark:.0f}°, {len(angles)} angle(s)",
                (patch, angles),
                reference_rotation_average(patch, angles),
                cmp,
                hint=hint_angles,
            )
        )
    return out


def check_rotation_average(fn, hidden: bool = False) -> Report:
    """Check a student's ``rotation_average(patch, angles_deg)`` against the library."""
    return run_check("rotation_average", fn, rotation_average_cases(hidden), hidden=hidden)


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
        d = detect(m.image_path, template=template_from(fn, angles))
        rows.append(RotationRow(n, score(d.obstacles_px, m.truth_px), d.dc))
    return rows


# -------------------------------------------------------------------------------------------
# Exercise 2: the plain matched filter
# -------------------------------------------------------------------------------------------


def reference_matched_filter(
    image: np.ndarray, template: Template, floor_mean: float
) -> np.ndarray:
    """The matched filter as the library builds it: the GMF of a white floor of mean
    ``floor_mean`` (its denominator is then a constant), correlated without a border taper;
    normalised so a clean obstacle answers 1.
    """
    img = np.asarray(image, dtype=np.float32)
    white = FloorStatistics.white(float(floor_mean), 0.05, 0.01, img.shape)
    g = design_gmf(template, white, img.shape, GMFSettings(scales=(1.0,), design_blur_px=0.0))
    return correlate(img, g, taper_px=0).astype(np.float64)


def _disk(radius: float, level: float = 0.25, floor: float = 0.6) -> Template:
    from ..template import disk_template

    return disk_template(radius, obstacle_level=level, floor_level=floor)


def matched_filter_cases(hidden: bool = False) -> list[Case]:
    """Cases of ``matched_filter_plane``: small scenes on white and textured floors."""
    cmp = close(atol=0.02, rtol=0.0)
    hint = (
        "correlate the zero-mean image with the contrast t̄ - m_b·w̄ centred on the "
        "template's middle pixel, then divide by Σ(t̄ - m_b·w̄)²"
    )
    plain = SceneSettings(
        texture_amplitude=0.0, gradient=0.0, marking_level=0.25, blur_sigma_px=0.0, noise_sigma=0.0
    )
    out = []
    if not hidden:
        specs = [
            ("one obstacle on a plain floor, no noise", [(80, 60, 8)], plain, 8.0),
            (
                "three obstacles on a plain floor",
                [(40, 40, 8), (110, 50, 8), (80, 100, 8)],
                plain,
                8.0,
            ),
            (
                "two obstacles on the textured, lit floor of the maps",
                [(50, 60, 8), (115, 70, 8)],
                SceneSettings(),
                8.0,
            ),
        ]
    else:
        rng = np.random.default_rng(5521)
        specs = []
        for k in range(4):
            r = float(rng.uniform(6, 9))
            obs = [
                (float(rng.uniform(25, 135)), float(rng.uniform(25, 95)), r)
                for _ in range(int(rng.integers(1, 4)))
            ]
            settings = plain if k % 2 == 0 else SceneSettings(noise_sigma=0.03)
            specs.append(
                (
                    f"hidden: {len(obs)} obstacle(s) of radius {r:.1f} px, "
                    f"{'plain' if k % 2 == 0 else 'textured, noisy'} floor",
                    obs,
                    settings,
                    r,
                )
            )
    for k, (name, obs, settings, r) in enumerate(specs):
        scene = synthesize_scene(obs, (120, 160), settings=settings, rng=k)
        tpl = _disk(r, floor=settings.floor_level)
        mb = float(np.median(scene.image))
        out.append(
            case(
                name,
                (scene.image, tpl, mb),
                reference_matched_filter(scene.image, tpl, mb),
                cmp,
                hint=hint,
            )
        )
    return out


def check_matched_filter(fn, hidden: bool = False) -> Report:
    """Check ``matched_filter_plane(image, template, floor_mean)`` against the library."""
    return run_check("matched_filter_plane", fn, matched_filter_cases(hidden), hidden=hidden)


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


def _plane_with(shape, targets, background, rng, noise=0.03):
    c = rng.uniform(-noise, noise, shape)
    for x, y, r, peak in targets:
        yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
        c += peak * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * (0.15 * r) ** 2))
    for x, y, v in background:
        c[y, x] = v
    return c


def dc_cases(hidden: bool = False) -> list[Case]:
    """Cases of ``discrimination_capability``: hand-made planes whose background maximum and
    weakest target are known, the image DC from the library.
    """
    cmp = close(atol=1e-6, rtol=1e-6)
    cases = []

    def add(name, plane, targets, hint):
        t = [(x, y, r) for x, y, r, *_ in targets]
        cases.append(
            case(name, (plane, np.array(t, dtype=float)), library_dc(plane, t)[1], cmp, hint=hint)
        )

    if not hidden:
        c = np.zeros((40, 40))
        c[10, 10], c[30, 30], c[10, 30] = 1.0, 0.5, 0.25
        add(
            "the docstring's plane: peaks 1 and 0.5, background 0.25",
            c,
            [(10, 10, 4), (30, 30, 4)],
            "DC = 1 - c_b²/c_t² of the weakest target (the smallest c_t), not the mean",
        )
        rng = np.random.default_rng(3)
        c = _plane_with((60, 80), [(20, 20, 8, 1.0), (60, 40, 8, 0.9)], [(40, 50, -0.6)], rng)
        add(
            "a negative background value: c_b is the largest |c|",
            c,
            [(20, 20, 8), (60, 40, 8)],
            "the background maximum is of |c| outside every target's disk: a strong negative "
            "answer is a false alarm too",
        )
        return cases
    rng = np.random.default_rng(911)
    for k in range(5):
        n = int(rng.integers(1, 4))
        targets = [
            (
                15 + 30 * i + int(rng.integers(0, 5)),
                int(rng.integers(15, 45)),
                7,
                float(rng.uniform(0.6, 1.2)),
            )
            for i in range(n)
        ]
        bx, by = 100 + int(rng.integers(0, 15)), int(rng.integers(5, 55))
        bv = float(rng.uniform(0.1, 0.5)) * (-1 if k % 2 else 1)
        plane = _plane_with((60, 130), targets, [(bx, by, bv)], rng)
        add(
            f"hidden: {n} target(s), background {bv:+.2f}",
            plane,
            targets,
            "c_t is the largest c within half a radius of the centre; c_b the largest |c| "
            "outside every target's disk",
        )
    return cases


def check_discrimination_capability(fn, hidden: bool = False) -> Report:
    """Check ``discrimination_capability(plane, targets_px)`` (the image DC) against the
    library.
    """
    return run_check("discrimination_capability", fn, dc_cases(hidden), hidden=hidden)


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
    planes = {
        "matched filter (yours)": matched_filter(img, tpl, float(np.median(img))),
        "GMF (pbpf_lab.detect)": detect(img).plane,
        "NCC (cv2.matchTemplate)": ncc_plane(img, tpl),
    }
    results = tuple(
        _located(n, img, np.asarray(p, dtype=np.float32), truth, tpl, dc) for n, p in planes.items()
    )
    return FilterComparison(scene_name, scene, results)
