"""Obstacle detection: GMF correlation, peaks, radii, quality (paper eq. 3, 7-12).

:func:`detect` runs the whole vision stage; each step is also callable on its own:

1. :func:`pbpf_lab.template.make_template` (or :func:`~pbpf_lab.template.disk_template`,
   :func:`~pbpf_lab.template.bundled_template`): the rotation-averaged template.
2. :func:`pbpf_lab.gmf.floor_statistics` and :func:`pbpf_lab.gmf.design_gmf`: the GMF (eq. 3).
3. :func:`pbpf_lab.correlation.correlate`: the correlation plane (eq. 7).
4. :func:`pbpf_lab.correlation.find_peaks`: obstacle centres (eq. 8).
5. :func:`pbpf_lab.radius.estimate_radii`: radii from the binarised support,
   ``r = sqrt(A / π)`` (eq. 9-10, with the erratum of docs/method.md §4; the paper prints
   ``sqrt(A·π)``), or by default at each obstacle's edge along 64 rays; a peak whose edge is
   no circle is dropped.
6. :func:`pbpf_lab.metrics.discrimination_capability`: DC (eq. 12).

Radii of touching obstacles are split between their peaks by the power diagram: see
:mod:`pbpf_lab.radius`.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np

from . import checks
from ._jit import njit
from .correlation import TAPER_PX, TILE_PX, Peaks, correlate_frame, find_peaks
from .errors import SettingsError, TemplateError
from .gmf import GMF, GMFSettings, design_gmf, floor_statistics
from .image_input import MAX_IMAGE_PIXELS
from .metrics import discrimination_capability
from .output import printable
from .radius import RADIUS_METHODS, Radii, cap_area, estimate_radii  # noqa: F401
from .scale import ImageScale, as_scale, from_obstacle_diameter
from .scene import Scene, load_image
from .template import Template, bundled_template, disk_template, make_template
from .workspace import METRES_PER_PX, Workspace

_REFINE = ("parabolic", "centroid", "none")
#: The filter bank :func:`detect` uses: the template at 92 % and 100 % of its size, designed
#: for 1.0 px more blur than the template's (:attr:`GMFSettings.design_blur_px`). Measured on
#: the bundled maps (table radii 17.8-19.8 px, a 19.8 px template) and the blur, noise and
#: lighting sweep of ``benchmarks/bench_detection.py``: one sharp filter misses map4's 17.8 px
#: obstacle, four sharp ones (90-105 %) miss every obstacle 0.8 px blurrier than the
#: template; these two miss none, at half the cost of four.
BANK_SCALES = (0.92, 1.0)
DESIGN_BLUR_PX = 1.0
#: A bank for a range of radii (:attr:`DetectionSettings.radius_range_px`): filters a factor
#: :data:`BANK_STEP` apart, each taken to cover radii from ``BANK_COVER[0]`` to
#: ``BANK_COVER[1]`` times its own (where a clean obstacle answers at least 0.6 of its peak
#: through 0.7 px of blur, measured). For the range 90-102 % of the template's radius it is
#: :data:`BANK_SCALES`.
BANK_STEP = 0.92
BANK_COVER = (0.94, 1.02)
#: Widest template, as a fraction of the image's shorter side, checked before the template is
#: built. The filter's design and the floor's masks cost the image's pixels times the
#: template's: a disk of radius 990 px on a 6 MP frame ran past a minute, a line template
#: 19 kB long, averaged over rotations, ran out of memory before it was refused.
MAX_TEMPLATE_FRACTION = 0.5
#: Most filters times image pixels a radius range may ask, checked before the bank is made:
#: each filter costs about a second per 6 MP to design and to correlate (a range of 20:45 px,
#: ten filters, took 30 s on 6 MP). Four filters at the largest image; a bank of
#: :data:`BANK_SCALES`' size is always allowed.
MAX_BANK_PIXELS = 4 * MAX_IMAGE_PIXELS


def bank_for_range(
    radius_range_px: tuple[float, float], template_radius_px: float
) -> tuple[float, ...]:
    """The template scales of a filter bank that spans ``radius_range_px = (r_min, r_max)``:
    the largest filter answers ``r_max`` at the top of its cover, each next one is
    :data:`BANK_STEP` times smaller, until one covers ``r_min``. As many filters as the range
    needs; each costs one inverse DFT per frame.

    Raises
    ------
    SettingsError
        The range needs filters beyond 0.25x-4x the template, or more than 16 of them.

    Examples
    --------
    >>> bank_for_range((17.82, 20.196), 19.8)        # 90-102 %: the default bank
    (0.92, 1.0)
    >>> len(bank_for_range((0.8 * 19.8, 1.6 * 19.8), 19.8))
    9
    """
    r_min, r_max = _check_range(radius_range_px)
    template_radius_px = checks.positive("template_radius_px", template_radius_px)
    z = r_max / (BANK_COVER[1] * template_radius_px)
    scales = [z]
    while BANK_COVER[0] * scales[-1] > r_min / template_radius_px * (1 + 1e-9):
        scales.append(scales[-1] * BANK_STEP)
        if len(scales) > 16:
            raise SettingsError(
                f"radius range {r_min:g}:{r_max:g} px needs more than 16 "
                f"filters for a template of {template_radius_px:.1f} px; "
                "narrow it, or use a template nearer its middle"
            )
    scales = tuple(round(v, 4) for v in reversed(scales))
    if scales[0] < 0.25 or scales[-1] > 4.0:
        raise SettingsError(
            f"radius range {r_min:g}:{r_max:g} px needs filters from "
            f"{scales[0]:.2g}x to {scales[-1]:.2g}x the template's "
            f"{template_radius_px:.1f} px radius; at most 0.25x-4x"
        )
    return scales


def parse_radius_range(text: str) -> tuple[float, float]:
    """Parse ``"RMIN:RMAX"`` (px) as given to ``--radius-range``.

    Raises
    ------
    SettingsError
        Not two numbers separated by a colon, or not ``0 < RMIN < RMAX`` (finite).

    Examples
    --------
    >>> parse_radius_range("15:32.5")
    (15.0, 32.5)
    """
    parts = str(text).split(":")
    if len(parts) != 2:
        raise SettingsError(f"radius range must be RMIN:RMAX in px, got {text!r}")
    return _check_range(tuple(v.strip() for v in parts))


def _check_range(value) -> tuple[float, float]:
    try:
        r_min, r_max = value
    except (TypeError, ValueError):
        raise SettingsError(
            f"radius_range_px must be (r_min, r_max) in px, got {checks.describe(value)}"
        ) from None
    r_min, r_max = (checks.finite("radius range", v) for v in (r_min, r_max))
    if not 0 < r_min < r_max:
        raise SettingsError(f"radius range must have 0 < RMIN < RMAX, got {r_min:g}:{r_max:g}")
    return r_min, r_max


class DetectionOutcome(str, Enum):
    """Whether a detection found obstacles (a string enum, as every outcome of the package)."""

    DETECTED = "detected"
    NONE = "none"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class DetectionSettings:
    """How :func:`detect` finds obstacles.

    Attributes
    ----------
    threshold : float
        A peak must exceed this fraction of the peak a clean obstacle gives (the correlation
        plane is normalised so that this peak is 1). Default 0.5.
    min_separation : float
        Non-maximum suppression distance, as a fraction of the template's radius. Default 1.5:
        two rigid obstacles' centres are at least two radii apart, while the point where two
        touching obstacles meet is one radius from each and, in a wall, answers up to 0.56 of
        a clean obstacle (measured on the sweep without an illumination gradient); with one
        radius it survived as a false obstacle.
    refine : {"parabolic", "centroid", "none"}
        Sub-pixel centre: a parabola through the correlation peak, the centroid of the
        obstacle's (split) support, or the peak pixel. Default "parabolic" (measured more
        accurate next to touching neighbours, whose split support biases a centroid).
    smooth_sigma_px : float
        Gaussian smoothing before binarising the support, px. Default 1.0.
    window_frac : float
        Half-size of the window around each peak for its support, as a fraction of the
        template's radius. Default 1.6.
    give_back_overlap : bool
        Add back the analytic cap of each overlapping neighbour's lens. Default True.
    opening_frac : float
        Open each binarised support by a disk of this fraction of its radius (see
        :func:`~pbpf_lab.radius.estimate_radii`): obstacles and walls of them pass unchanged,
        the dark grains a textured floor attaches to an obstacle's edge do not. Default 0.5
        (on grass and gravel at their photos' contrast RE 1.1-1.2 px without it).
    radius_method : {"edges", "area"}
        How each radius is measured (:func:`~pbpf_lab.radius.estimate_radii`): at the
        obstacle's edge along 64 rays (a floor's grain spoils only the rays it touches), or
        from the support's area as the paper does (eq. 10). Default "edges" (on ten photographed
        floors at their own contrast the worst RE 0.07-0.29 px against 0.05-0.68 px by
        area; on the bundled maps 0.088 against 0.057 px).
    max_edge_spread : float
        With ``radius_method="edges"``: a peak whose rays' edge radii spread (interquartile
        range) over more than this fraction of its radius is dropped, for its edge is no
        circle. Default 0.35: measured, true obstacles spread 0.007-0.25 (touching ones, on
        stone, jute and grass floors at their photos' contrast), the dark blobs of a granite
        floor at its photo's 56 % contrast that pass the threshold 0.54-0.73. An obstacle too
        walled in for its rays is kept.
    taper_px : int
        Border taper before the DFT (see :mod:`pbpf_lab.correlation`), px. Default 8.
    radius_range_px : (float, float) or None
        Obstacles' radii to look for, ``(r_min, r_max)`` px: the bank becomes
        :func:`bank_for_range` of it (as many filters as the range needs), replacing
        ``gmf.scales``; the radius is still measured from the support. None: ``gmf.scales``
        (the default bank covers 90-102 % of the template's radius). Default None.
    max_overlap : float
        Rigid obstacles do not sink into each other: two obstacles' centres are at least
        ``(1 - max_overlap)`` times the sum of their radii apart (each radius the larger of
        the measured one and its filter's), or the weaker peak is dropped and the radii
        measured again without it. It removes the pocket amid four touching obstacles of a
        block (1.41 radii from each, where their rings add up to a peak) and the contact
        points of large obstacles that the suppression distance, set by the bank's smallest
        radius, does not reach. The bundled maps' obstacles overlap by at most 4.3 %.
        Default 0.2.
    gmf : GMFSettings
        The filter's design. Default: the defaults with the bank :data:`BANK_SCALES`, designed
        for :data:`DESIGN_BLUR_PX` of extra blur.
    """

    threshold: float = 0.5
    min_separation: float = 1.5
    refine: str = "parabolic"
    smooth_sigma_px: float = 1.0
    window_frac: float = 1.6
    give_back_overlap: bool = True
    opening_frac: float = 0.5
    radius_method: str = "edges"
    max_edge_spread: float = 0.35
    taper_px: int = TAPER_PX
    radius_range_px: tuple | None = None
    max_overlap: float = 0.2
    gmf: GMFSettings = GMFSettings(scales=BANK_SCALES, design_blur_px=DESIGN_BLUR_PX)

    def __post_init__(self) -> None:
        checks.setting(self, "threshold", checks.in_range, 0.01, 10)
        checks.setting(self, "min_separation", checks.in_range, 0.05, 10)
        checks.setting(self, "refine", checks.one_of, _REFINE)
        checks.setting(self, "smooth_sigma_px", checks.in_range, 0, 20)
        checks.setting(self, "window_frac", checks.in_range, 1.1, 10)
        checks.setting(self, "give_back_overlap", checks.boolean)
        checks.setting(self, "opening_frac", checks.in_range, 0, 1)
        checks.setting(self, "radius_method", checks.one_of, RADIUS_METHODS)
        checks.setting(self, "max_edge_spread", checks.in_range, 0.0, 100.0)
        checks.setting(self, "taper_px", checks.integer, lo=0, hi=1000)
        checks.setting(self, "max_overlap", checks.in_range, 0.0, 1.0)
        if self.radius_range_px is not None:
            object.__setattr__(self, "radius_range_px", _check_range(self.radius_range_px))
        if not isinstance(self.gmf, GMFSettings):
            raise SettingsError("gmf must be a GMFSettings")


# --------------------------------------------------------------------------------------------
# The whole stage
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Detection:
    """What :func:`detect` found, and how.

    Attributes
    ----------
    obstacles_px : ndarray, shape (n, 3)
        Obstacles ``(x_px, y_px, r_px)``, strongest correlation first.
    metres_per_px : float
        The scale used for the metre columns.
    image_shape : (int, int)
        ``(height, width)`` of the image, px.
    dc_per_obstacle : ndarray, shape (n,)
        DC of each obstacle (eq. 12) on the detected supports.
    dc : float
        Image DC: that of the weakest obstacle (NaN when none was found).
    peak_values : ndarray, shape (n,)
        Correlation peak of each obstacle, as a fraction of a clean obstacle's peak.
    scales : ndarray, shape (n,)
        The bank's template scale that answered best at each obstacle.
    plane : ndarray
        The correlation plane ``c`` (eq. 7).
    gmf : GMF
        The filter, with its template and rotations (``gmf.template``).
    peaks : Peaks
        The peaks over the threshold the radii were measured for: those the overlap test or
        the circle test (``max_edge_spread``) dropped are not among them; those without a
        support (NaN radius) are.
    radii : Radii
        The radius step's details (areas, local levels).
    image : ndarray
        The gray image that was searched (the caller's array itself when it was float32
        gray already: it is not copied).
    outcome : DetectionOutcome
        ``DETECTED`` or ``NONE`` (a string enum: ``== "detected"`` holds too).
    reason : str
        A sentence saying why.
    seconds : float
        Wall time of the whole call, s.
    timings_s : dict
        Wall time of each step, s.
    image_path : str or None
        The file read, when given one.
    scale : ImageScale
        Where :attr:`metres_per_px` came from (the default, a given number, the obstacles'
        known diameter, or two points a known distance apart).
    """

    obstacles_px: np.ndarray
    metres_per_px: float
    image_shape: tuple
    dc_per_obstacle: np.ndarray
    dc: float
    peak_values: np.ndarray
    scales: np.ndarray
    plane: np.ndarray
    gmf: GMF
    peaks: Peaks
    radii: Radii
    image: np.ndarray
    outcome: DetectionOutcome
    reason: str
    seconds: float
    timings_s: dict = field(default_factory=dict)
    image_path: str | None = None
    scale: ImageScale | None = None

    def __post_init__(self) -> None:
        if self.scale is None:
            object.__setattr__(self, "scale", as_scale(self.metres_per_px))

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles found."""
        return len(self.obstacles_px)

    @property
    def template(self) -> Template:
        """The rotation-averaged template the filter was built from."""
        return self.gmf.template

    @property
    def obstacles_m(self) -> np.ndarray:
        """Obstacles ``(x_m, y_m, r_m)``: every column times :attr:`metres_per_px`."""
        return self.obstacles_px * self.metres_per_px

    def workspace(self) -> Workspace:
        """The detected obstacles as a :class:`~pbpf_lab.workspace.Workspace` (metres), the
        image's footprint as its bounds.
        """
        h, w = self.image_shape
        return Workspace.from_px(self.obstacles_px, self.metres_per_px, (w, h))

    def to_dict(self) -> dict:
        """The ``pbpf-lab detect --json`` shape (readable by ``Workspace.from_json``)."""
        h, w = self.image_shape
        s = self.metres_per_px
        obs = [
            {
                "x_px": float(x),
                "y_px": float(y),
                "r_px": float(r),
                "x_m": float(x * s),
                "y_m": float(y * s),
                "r_m": float(r * s),
                "dc": float(dc),
            }
            for (x, y, r), dc in zip(self.obstacles_px, self.dc_per_obstacle)
        ]
        return {
            "image": {
                "path": None if self.image_path is None else printable(self.image_path),
                "width": int(w),
                "height": int(h),
            },
            "metres_per_px": float(s),
            "scale": self.scale.to_dict(),
            "obstacles": obs,
            "dc": None if not np.isfinite(self.dc) else float(self.dc),
            "seconds": float(self.seconds),
            "outcome": self.outcome.value,
            "reason": self.reason,
            "template": {
                "source": self.template.source,
                "radius_px": self.template.radius_px,
                "rotations_deg": list(self.template.angles_deg),
            },
            "floor": {
                "source": self.gmf.floor.source,
                "mean": self.gmf.floor.mean,
                "noise_sigma": self.gmf.floor.noise_sigma,
            },
            "timings_s": {k: float(v) for k, v in self.timings_s.items()},
        }

    def plot(self, ax=None, truth_px=None, **kwargs):
        """Draw the scene with the detected (and, if given, true) circles; returns the Figure."""
        from .figures import vision

        return vision.plot_detection(self, ax=ax, truth_px=truth_px, **kwargs)


def estimate_levels(image: np.ndarray) -> tuple[float, float]:
    """Floor and obstacle levels of a scene, for a template given only by its radius.

    The floor is the median; obstacles are the pixels farther than 5 robust spreads
    (1.4826 · MAD) from it, and their level is their median. With too few such pixels (no
    obstacle in view) the obstacles are assumed dark, with the bundled template's
    obstacle-to-floor ratio.
    """
    f = np.asarray(image, dtype=np.float32)
    floor = float(np.median(f))
    dev = f - floor
    spread = 1.4826 * float(np.median(np.abs(dev)))
    far = np.abs(dev) > max(5 * spread, 0.02)
    if far.sum() >= 50:
        return floor, float(np.median(f[far]))
    t = bundled_template()
    return floor, floor * t.obstacle_level / t.floor_level


def _widest_template_px(shape) -> int:
    return max(1, int(min(shape) * MAX_TEMPLATE_FRACTION))


def _check_template_side(side: int, shape) -> None:
    cap = _widest_template_px(shape)
    if side > cap:
        raise TemplateError(
            f"template ({side} x {side} px) is larger than the image allows ({shape[1]} x "
            f"{shape[0]} px: at most {MAX_TEMPLATE_FRACTION:g} of its shorter side, {cap} px)"
        )


def _resolve_template(image: np.ndarray, template, radius_px, sized: bool = True) -> Template:
    # sized: the template is used at its own size (a radius range scales it: checked there).
    if template is not None and radius_px is not None:
        raise SettingsError("give a template or a radius, not both")
    if isinstance(template, Template):
        if sized:
            _check_template_side(template.size_px, image.shape)
        return template
    if template is not None:
        # The rotated template's size is known from its support: refused before the averaging.
        return make_template(template, max_side_px=_widest_template_px(image.shape))
    if radius_px is not None:
        r = checks.positive("radius_px", radius_px, SettingsError)
        side = 2 * (math.ceil(r) + 2) + 1  # disk_template's size: refused before it is built
        cap = _widest_template_px(image.shape)
        if side > cap:
            raise TemplateError(
                f"a disk of radius {r:g} px ({side} x {side} px) is larger than the "
                f"{image.shape[1]} x {image.shape[0]} px image allows (at most "
                f"{MAX_TEMPLATE_FRACTION:g} of its shorter side, {cap} px)"
            )
        floor, body = estimate_levels(image)
        if abs(body - floor) < 1e-3:
            body = floor - 0.1
        return disk_template(r, obstacle_level=body, floor_level=floor)
    t = bundled_template()
    if sized:
        _check_template_side(t.size_px, image.shape)
    return t


def _gmf_settings(settings: DetectionSettings, template: Template, shape) -> GMFSettings:
    """The filter's settings, with the bank for :attr:`DetectionSettings.radius_range_px`."""
    if settings.radius_range_px is None:
        return settings.gmf
    r_min, r_max = settings.radius_range_px
    if 2 * (math.ceil(r_max) + 2) + 1 > _widest_template_px(shape):
        raise SettingsError(
            f"radius range {r_min:g}:{r_max:g} px: an obstacle of {r_max:g} px "
            f"is larger than the {shape[1]} x {shape[0]} px image"
        )
    scales = bank_for_range((r_min, r_max), template.radius_px)
    cost = len(scales) * shape[0] * shape[1]
    if len(scales) > len(BANK_SCALES) and cost > MAX_BANK_PIXELS:
        raise SettingsError(
            f"radius range {r_min:g}:{r_max:g} px needs {len(scales)} filters on a "
            f"{shape[1]} x {shape[0]} px image, over the budget of {MAX_BANK_PIXELS / 1e6:g} "
            "MP of filters (pbpf_lab.detection.MAX_BANK_PIXELS): narrow the range, or scale "
            "the image down"
        )
    return replace(settings.gmf, scales=scales)


def _measure(img, xy, prior, settings: DetectionSettings) -> Radii:
    return estimate_radii(
        img,
        xy,
        prior,
        smooth_sigma_px=settings.smooth_sigma_px,
        window_frac=settings.window_frac,
        give_back_overlap=settings.give_back_overlap,
        opening_frac=settings.opening_frac,
        method=settings.radius_method,
    )


def _apart(xy: np.ndarray, radius: np.ndarray, max_overlap: float) -> np.ndarray:
    """Which obstacles to keep, strongest first, so that no two kept ones are closer than
    ``(1 - max_overlap)`` times the sum of their radii (NaN radii: never in the way).
    """
    return _apart_kernel(
        np.ascontiguousarray(xy[:, 0], dtype=np.float64),
        np.ascontiguousarray(xy[:, 1], dtype=np.float64),
        np.nan_to_num(np.asarray(radius, dtype=np.float64), nan=0.0),
        1.0 - float(max_overlap),
    )


@njit
def _apart_kernel(x, y, r, factor):
    keep = np.ones(x.shape[0], np.bool_)
    for j in range(1, x.shape[0]):
        for i in range(j):
            if keep[i] and math.hypot(x[i] - x[j], y[i] - y[j]) < factor * (r[i] + r[j]):
                keep[j] = False
                break
    return keep


def detect(
    image,
    template=None,
    *,
    radius_px: float | None = None,
    background=None,
    metres_per_px: float | ImageScale = METRES_PER_PX,
    obstacle_diameter_m: float | None = None,
    settings: DetectionSettings = DetectionSettings(),
    gmf: GMF | None = None,
) -> Detection:
    """Find the circular obstacles in an overhead image (the paper's vision stage).

    Parameters
    ----------
    image : path, array or Scene
        The scene: a file (PNG, JPEG, TIFF, BMP; 8/16-bit; gray/colour) or an array.
    template : path, array or Template, optional
        An image of one obstacle (see :func:`~pbpf_lab.template.make_template`) or a built
        template. With neither ``template`` nor ``radius_px``: the bundled template.
    radius_px : float, optional
        Use a uniform disk of this radius as the template (levels from the image).
    background : path or array, optional
        An image of the empty workspace: the floor statistics come from it instead of the
        scene.
    metres_per_px : float or ImageScale
        Scale for the metre columns, m/px, or an :class:`~pbpf_lab.scale.ImageScale` (e.g.
        :func:`~pbpf_lab.scale.from_points`). Default: the paper's 1.74 m / 640 px.
    obstacle_diameter_m : float, optional
        The obstacles' known diameter, m: the scale is then measured from the picture
        (:func:`~pbpf_lab.scale.from_obstacle_diameter` of the detected radii), replacing
        ``metres_per_px``.
    settings : DetectionSettings
        Every knob.
    gmf : GMF, optional
        A filter designed earlier (:func:`~pbpf_lab.gmf.design_gmf`); a stream of frames
        passes the first frame's ``detection.gmf`` so each frame costs one DFT pair.

    Returns
    -------
    Detection
        Obstacles in px and m, DC, the correlation plane, the filter and timings. A scene
        without obstacles gives an empty detection (``outcome == "none"``), not an error.

    Raises
    ------
    ImageError, TemplateError, SettingsError
        Unreadable or invalid image, template or settings; a scale from the obstacles'
        diameter when none was detected.

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> d = detect(paper_map("map0").image_path)
    >>> d.n_obstacles, d.dc > 0.9
    (9, True)
    """
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    if not isinstance(settings, DetectionSettings):
        raise SettingsError("settings must be a DetectionSettings")
    scale = as_scale(metres_per_px)
    if obstacle_diameter_m is not None:
        checks.positive("obstacle diameter (m)", obstacle_diameter_m)
    path = os.fspath(image) if isinstance(image, (str, os.PathLike)) else None
    img = image.image if isinstance(image, Scene) else load_image(image, copy=False)
    timings["load"] = time.perf_counter() - t_start

    t0 = time.perf_counter()
    if gmf is None:
        tpl = _resolve_template(img, template, radius_px, settings.radius_range_px is None)
        bank = _gmf_settings(settings, tpl, img.shape)  # a range too wide: before any work
        if background is not None:
            floor = floor_statistics(load_image(background), empty=True, settings=settings.gmf)
        else:
            floor = floor_statistics(img, tpl, settings=settings.gmf)
        gmf = design_gmf(tpl, floor, img.shape, bank)
        timings["design"] = time.perf_counter() - t0
    elif template is not None or radius_px is not None or background is not None:
        raise SettingsError("gmf already fixes the template and floor: pass it alone")
    elif not isinstance(gmf, GMF):
        raise TemplateError(f"gmf must be a GMF, got {type(gmf).__name__}")

    t0 = time.perf_counter()
    corr = correlate_frame(img, gmf, taper_px=settings.taper_px)
    plane, planes = corr.plane, corr.planes
    timings["correlate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    r0 = gmf.template.radius_px
    peaks = find_peaks(
        plane,
        settings.threshold,
        settings.min_separation * r0 * min(gmf.scales),
        subpixel=settings.refine == "parabolic",
        tile_absmax=corr.tile_absmax,
    )
    i, j = peaks.ij[:, 0], peaks.ij[:, 1]
    best = np.argmax([p[i, j] for p in planes], axis=0) if len(peaks) else np.zeros(0, int)
    scales = np.asarray(gmf.scales)[best]
    timings["peaks"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    prior = r0 * scales
    radii = _measure(img, peaks.xy_px, prior, settings)
    # A disk's edge is one radius from its centre every way: a blob of the floor is not.
    with np.errstate(invalid="ignore"):
        round_ = ~(radii.edge_spread_px > settings.max_edge_spread * radii.radius_px)
    n_not_round = int((~round_).sum())
    keep = round_.copy()
    keep[keep] = _apart(
        peaks.xy_px[keep], np.fmax(radii.radius_px, prior)[keep], settings.max_overlap
    )
    if not keep.all():  # the dropped peaks took part in the split: measure again without
        peaks = Peaks(peaks.xy_px[keep], peaks.ij[keep], peaks.values[keep], peaks.threshold)
        scales, prior = scales[keep], prior[keep]
        radii = _measure(img, peaks.xy_px, prior, settings)
    ok = np.isfinite(radii.radius_px)
    xy = radii.centroid_xy if settings.refine == "centroid" else peaks.xy_px
    obstacles = np.column_stack([xy[ok], radii.radius_px[ok]]) if ok.any() else np.zeros((0, 3))
    obstacles.setflags(write=False)
    timings["radii"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    dc_per, dc = discrimination_capability(
        plane, obstacles, tile_absmax=corr.tile_absmax, tile_px=TILE_PX
    )
    timings["dc"] = time.perf_counter() - t0

    if obstacle_diameter_m is not None:
        scale = from_obstacle_diameter(obstacles[:, 2], obstacle_diameter_m)
    n_drop = int((~ok).sum())
    if len(obstacles):
        outcome = DetectionOutcome.DETECTED
        reason = (
            f"{len(obstacles)} correlation peak(s) above {settings.threshold:g} of a clean "
            f"obstacle's peak"
        )
    else:
        outcome = DetectionOutcome.NONE
        best = float(plane.max()) if plane.size else 0.0
        reason = (
            f"no correlation peak above {settings.threshold:g} of a clean obstacle's peak "
            f"(the strongest reaches {best:.2f})"
        )
    if n_drop:
        reason += f"; {n_drop} peak(s) dropped: no support stands out from the floor there"
    if n_not_round:
        reason += (
            f"; {n_not_round} peak(s) dropped: their edge is no circle (its radius "
            f"varies by more than {settings.max_edge_spread:g} of it around them)"
        )
    return Detection(
        obstacles_px=obstacles,
        metres_per_px=scale.metres_per_px,
        image_shape=img.shape,
        dc_per_obstacle=dc_per,
        dc=dc,
        peak_values=peaks.values[ok],
        scales=scales[ok],
        plane=plane,
        gmf=gmf,
        peaks=peaks,
        radii=radii,
        image=img,
        outcome=outcome,
        reason=reason,
        seconds=time.perf_counter() - t_start,
        timings_s=timings,
        image_path=path,
        scale=scale,
    )
