"""Obstacle detection: GMF correlation, peaks, radii, quality (paper eq. 3, 7-12).

A :class:`Detector` is the designed filter a caller keeps: built from a template (the bundled
one by default), it designs its bank of filters for a frame's size on the first frame it
sees and reuses it for every later frame of that size (:meth:`Detector.detect`).
:func:`detect` is the one call: a detector for one frame. The steps, each also callable on
its own:

1. :func:`pbpf_lab.template.make_template` (or :func:`~pbpf_lab.template.disk_template`,
   :func:`~pbpf_lab.template.bundled_template`): the rotation-averaged template.
2. :func:`pbpf_lab.gmf.floor_statistics` and :func:`pbpf_lab.gmf.design_gmf`: the GMF (eq. 3),
   for the frame's scale, exposure, polarity and blur (:class:`Design` says what was used).
3. :func:`pbpf_lab.correlation.correlate`: the correlation plane (eq. 7).
4. :func:`pbpf_lab.correlation.find_peaks`: obstacle centres (eq. 8).
5. :func:`pbpf_lab.radius.estimate_radii`: radii from the binarised support,
   ``r = sqrt(A / π)`` (eq. 9-10, with the erratum of docs/method.md §4; the paper prints
   ``sqrt(A·π)``), or by default at each obstacle's edge along 64 rays; a peak whose edge is
   no circle, or whose radius the bank was not designed for, is dropped.
6. :func:`pbpf_lab.metrics.discrimination_capability`: DC (eq. 12).

Radii of touching obstacles are split between their peaks by the power diagram: see
:mod:`pbpf_lab.radius`.

**Scale.** A template that knows its scale (the bundled one: ``template.json``) is scaled to
the frame's: given ``metres_per_px`` of the frame, the obstacles are looked for at the
template's size times the ratio of the scales; given nothing, the frame is taken to span the
template camera's field of view (1.74 m across its width) and the obstacles' size is checked
against the frame itself (:mod:`pbpf_lab.probe`). Obstacles larger than the template's own
size are correlated on the frame reduced to the template's scale (a 1280 x 960 frame at half
its size), and measured on the frame itself.
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import cached_property

import cv2
import numpy as np

from . import checks
from ._jit import njit
from .colour import Projection, frame_projection
from .correlation import TAPER_PX, TILE_PX, Peaks, Scratch, correlate_frame, find_peaks
from .errors import ImageError, SettingsError, TemplateError
from .gmf import GMF, FloorStatistics, GMFSettings, design_gmf, floor_statistics
from .image_input import MAX_IMAGE_PIXELS
from .metrics import discrimination_capability
from .output import printable
from .probe import Probe, probe_frame
from .radius import (  # noqa: F401  (cap_area: re-exported)
    EDGE_RAYS,
    MIN_EDGE_FRACTION,
    RADIUS_METHODS,
    Radii,
    cap_area,
    estimate_radii,
)
from .scale import ImageScale, as_scale, from_obstacle_diameter
from .scene import Scene, load_image
from .template import Template, bundled_template, disk_template, make_template
from .workspace import Workspace

_REFINE = ("auto", "edges", "parabolic", "centroid", "none")
#: What :attr:`DetectionSettings.polarity` may say the obstacles are against their floor.
POLARITIES = ("template", "dark", "bright")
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
    bank = tuple(round(v, 4) for v in reversed(scales))
    if bank[0] < 0.25 or bank[-1] > 4.0:
        raise SettingsError(
            f"radius range {r_min:g}:{r_max:g} px needs filters from "
            f"{bank[0]:.2g}x to {bank[-1]:.2g}x the template's "
            f"{template_radius_px:.1f} px radius; at most 0.25x-4x"
        )
    return bank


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
        plane is normalised so that this peak is 1). Default 0.4: an obstacle standing
        across two black tape lanes answers 0.46 (its floor is darker than it on two
        sides); what else passes is left to the tests on its radius and edge (tape, boxes,
        print, robots and the photographed floors give no false obstacle at 0.4).
    min_separation : float
        Non-maximum suppression distance, as a fraction of the template's radius. Default 1.5:
        two rigid obstacles' centres are at least two radii apart, while the point where two
        touching obstacles meet is one radius from each and, in a wall, answers up to 0.56 of
        a clean obstacle (measured on the sweep without an illumination gradient); with one
        radius it survived as a false obstacle.
    refine : {"auto", "edges", "parabolic", "centroid", "none"}
        Sub-pixel centre: the centre of the circle through the obstacle's edge points
        (``"edges"``, where its floor is clean; elsewhere the parabola), a parabola through
        the correlation peak, the centroid of the obstacle's (split) support, or the peak
        pixel. ``"auto"`` (the default) is ``"edges"`` where the filter is designed for a
        camera blurrier than the template's (there the peak is broad: 15 px of motion put it
        up to 2.3 px off, the edges 0.72 px) and the parabola elsewhere. Measured, the edges
        are nearer everywhere the floor is clean (the bundled maps' worst LE 0.059 px against
        the parabola's 0.083; 0.07-0.08 against 0.09-0.29 on the photographed floors at a
        contrast of 0.06) but they leave the correlation peak's own location aside, which
        the course's lab on the template's rotations measures; on a grainy floor (the
        photos' own contrast) the grains spoil the edge and the parabola is nearer. The
        parabola is more accurate than the centroid next to touching neighbours, whose split
        support biases a centroid.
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
    recentre_off_circle_px : float or None
        With a value, px: a peak more than this far from the circle its edge points lie on
        (a tight one, :data:`OFF_CIRCLE_RESIDUAL`) is placed at that circle's centre and its
        edge judged about it. An obstacle seen at a tilt is an ellipse the bank's disks
        answer a few px aside (3 px at 15 degrees and 10 px radii). Default None: the peak
        stands, as the labs read it; :func:`pbpf_lab.floor_detection.detect_on_floor` sets
        1.5 px on a calibrated floor.
    taper_px : int
        Border taper before the DFT (see :mod:`pbpf_lab.correlation`), px. Default 8.
    radius_range_px : (float, float) or None
        Obstacles' radii to look for, ``(r_min, r_max)`` frame px: the bank becomes
        :func:`bank_for_range` of it (as many filters as the range needs), replacing
        ``gmf.scales``; the radius is still measured from the support. None: ``gmf.scales``
        times the obstacles' expected size in the frame (the default bank covers 90-102 %
        of it). Default None.
    max_overlap : float
        Rigid obstacles do not sink into each other: two obstacles' centres are at least
        ``(1 - max_overlap)`` times the sum of their radii apart (each radius the larger of
        the measured one and its filter's), or the weaker peak is dropped and the radii
        measured again without it. It removes the pocket amid four touching obstacles of a
        block (1.41 radii from each, where their rings add up to a peak) and the contact
        points of large obstacles that the suppression distance, set by the bank's smallest
        radius, does not reach. The bundled maps' obstacles overlap by at most 4.3 %.
        Default 0.2.
    polarity : {"template", "dark", "bright"}
        Whether the obstacles are darker or brighter than their floor: as the template shows
        (``"template"``), or said (``"dark"``, ``"bright"``: the template's contrast turned
        round where it shows the other). ``pbpf-lab detect --bright-obstacles`` sets
        ``"bright"``; the detection widget's bright/dark toggle binds here. A frame whose
        obstacles answer the other way round gives none found and says so. Default
        ``"template"``.
    scene_blur_px : float or None
        The camera's blur (a Gaussian's sigma, frame px), for a filter designed for it; None:
        measured on the frame's obstacles' edges when the filter is designed
        (:mod:`pbpf_lab.probe`). Default None.
    radius_tolerance : float
        A peak whose measured radius (at its edge, or from its support's area) lies outside
        the bank's radii (each filter covers :data:`BANK_COVER` of its own) by more than
        this fraction is dropped: tape crossings and small marks answer at other sizes, a
        robot's or a printed sheet's support is larger. Default 0.15 (true obstacles:
        within 0.1 on the photographed floors).
    max_edge_residual : float
        With ``radius_method="edges"``: a peak whose edge points lie farther from the circle
        through them than this fraction of its radius (their median distance; the quarter
        farthest left out, so a tape or a grain spoils only the rays it crosses) is
        dropped: a box's corners are no circle. Halved on a clean floor (see
        :data:`RESIDUAL_PER_BLUR_PX`). Default 0.04 (true obstacles on the photographed floors
        at their own contrast: at most 0.034).
    colour : {"auto", "luma"}
        How a colour frame becomes the one channel the filter sees: through the template's
        colour projection (a template photographed in colour, :mod:`pbpf_lab.colour`), or,
        for a gray template, one the first frame separates its obstacles from its floor
        with better than with luma (``"auto"``); or always luma. Default ``"auto"``.
    gmf : GMFSettings
        The filter's design. Default: the defaults with the bank :data:`BANK_SCALES`, designed
        for :data:`DESIGN_BLUR_PX` of extra blur.
    """

    threshold: float = 0.4
    min_separation: float = 1.5
    refine: str = "auto"
    smooth_sigma_px: float = 1.0
    window_frac: float = 1.6
    give_back_overlap: bool = True
    opening_frac: float = 0.5
    radius_method: str = "edges"
    max_edge_spread: float = 0.35
    recentre_off_circle_px: float | None = None
    taper_px: int = TAPER_PX
    radius_range_px: tuple | None = None
    max_overlap: float = 0.2
    polarity: str = "template"
    scene_blur_px: float | None = None
    radius_tolerance: float = 0.15
    max_edge_residual: float = 0.04
    colour: str = "auto"
    gmf: GMFSettings = GMFSettings(scales=BANK_SCALES, design_blur_px=DESIGN_BLUR_PX)

    def __post_init__(self) -> None:
        """Check every setting (:class:`~pbpf_lab.errors.SettingsError`)."""
        checks.setting(self, "threshold", checks.in_range, 0.01, 10)
        checks.setting(self, "min_separation", checks.in_range, 0.05, 10)
        checks.setting(self, "refine", checks.one_of, _REFINE)
        checks.setting(self, "smooth_sigma_px", checks.in_range, 0, 20)
        checks.setting(self, "window_frac", checks.in_range, 1.1, 10)
        checks.setting(self, "give_back_overlap", checks.boolean)
        checks.setting(self, "opening_frac", checks.in_range, 0, 1)
        checks.setting(self, "radius_method", checks.one_of, RADIUS_METHODS)
        checks.setting(self, "max_edge_spread", checks.in_range, 0.0, 100.0)
        if self.recentre_off_circle_px is not None:
            checks.setting(self, "recentre_off_circle_px", checks.in_range, 0.0, 1e6)
        checks.setting(self, "taper_px", checks.integer, lo=0, hi=1000)
        checks.setting(self, "max_overlap", checks.in_range, 0.0, 1.0)
        checks.setting(self, "polarity", checks.one_of, POLARITIES)
        if self.scene_blur_px is not None:
            checks.setting(self, "scene_blur_px", checks.in_range, 0.0, 20.0)
        checks.setting(self, "radius_tolerance", checks.in_range, 0.0, 10.0)
        checks.setting(self, "max_edge_residual", checks.in_range, 0.0, 100.0)
        checks.setting(self, "colour", checks.one_of, ("auto", "luma"))
        if self.radius_range_px is not None:
            object.__setattr__(self, "radius_range_px", _check_range(self.radius_range_px))
        if not isinstance(self.gmf, GMFSettings):
            raise SettingsError("gmf must be a GMFSettings")


# --------------------------------------------------------------------------------------------
# What was designed, and what was found
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Design:
    """How a :class:`Detector`'s filter was designed for frames of one size: what it looks
    for, and what it took from the first frame.

    Attributes
    ----------
    gmf : GMF
        The bank of filters, at the working resolution.
    frame_shape : (int, int)
        ``(height, width)`` of the frames it is for, px.
    working_shape : (int, int)
        ``(height, width)`` the correlation runs at: the frame reduced by :attr:`factor`.
    factor : float
        Working px per frame px (1: the frame itself).
    radius_px : float
        The obstacles' expected radius, frame px (the bank's largest filter is designed
        for it: the default bank covers 90-102 % of it).
    radius_source : str
        Where it came from: a sentence.
    bank_radii_px : tuple of float
        Each filter's radius, frame px.
    blur_cov_px2 : ndarray, shape (2, 2)
        The blur the filter was designed for beyond the template's own (x then y, frame
        px²): the camera's defocus and motion relative to the template's camera, measured on
        the first frame's obstacles or given (zero: none).
    blur_source : str
        How it was had: a sentence.
    polarity : {"dark", "bright"}
        What the filter looks for against the floor.
    gain : float
        The frame's floor level over the template's: the template's contrast is carried to
        the frame's exposure by it.
    scale : ImageScale
        The frame's metres per pixel as the design took it (given, or the default: the
        template camera's field of view, or from the obstacles' size).
    seconds : float
        Time to design it, s.
    template : Template
        The template as given (:attr:`gmf`'s is it scaled, carried to the frame's exposure
        and polarity, and blurred).
    projection : Projection or None
        How a colour frame is seen (:mod:`pbpf_lab.colour`): the template's own projection,
        or one the first colour frame separated its obstacles from its floor better with
        than with luma; None: luma (or a gray frame as it is).
    needs_colour : bool
        Whether the template tells its obstacle by colour (a gray frame is refused).
    """

    gmf: GMF
    frame_shape: tuple
    working_shape: tuple
    factor: float
    radius_px: float
    radius_source: str
    bank_radii_px: tuple
    blur_cov_px2: np.ndarray
    blur_source: str
    polarity: str
    gain: float
    scale: ImageScale
    seconds: float
    template: Template
    projection: Projection | None = None
    needs_colour: bool = False

    def gray(self, frame: np.ndarray) -> np.ndarray:
        """A frame (gray, or RGB) as the filter sees it: through :attr:`projection` (a colour
        frame's RGB projected so the obstacles stand out best), or luma.
        """
        return _gray(frame, self.projection, self.needs_colour)

    @property
    def radius_range_px(self) -> tuple[float, float]:
        """The radii the bank covers, frame px (each filter :data:`BANK_COVER` of its own)."""
        return (BANK_COVER[0] * min(self.bank_radii_px), BANK_COVER[1] * max(self.bank_radii_px))

    @cached_property
    def blur_px(self) -> float:
        """The designed-for blur as one number: the sigma of its larger axis, frame px."""
        return float(np.sqrt(max(np.linalg.eigvalsh(self.blur_cov_px2).max(), 0.0)))

    def summary(self) -> str:
        """One sentence: the size, scale, blur, polarity and exposure the filter is for."""
        lo, hi = self.radius_range_px
        work = (
            ""
            if self.factor == 1
            else f", correlated at {self.working_shape[1]} x {self.working_shape[0]} px"
        )
        return (
            f"{self.polarity} obstacles of {lo:.1f}-{hi:.1f} px radius ({self.radius_source})"
            f"{work}; blur {self.blur_px:.2f} px beyond the template's ({self.blur_source}); "
            f"exposure x{self.gain:.2f} of the template's"
            + ("" if self.projection is None else f"; {self.projection.summary()}")
        )

    def to_dict(self) -> dict:
        """JSON-ready form (``report.json``'s and ``pbpf-lab detect --json``'s ``design``)."""
        return {
            "frame_size_px": [int(self.frame_shape[1]), int(self.frame_shape[0])],
            "working_size_px": [int(self.working_shape[1]), int(self.working_shape[0])],
            "radius_px": float(self.radius_px),
            "radius_range_px": [float(v) for v in self.radius_range_px],
            "radius_source": self.radius_source,
            "bank_radii_px": [float(v) for v in self.bank_radii_px],
            "blur_cov_px2": np.asarray(self.blur_cov_px2, float).round(4).tolist(),
            "blur_px": self.blur_px,
            "blur_source": self.blur_source,
            "polarity": self.polarity,
            "exposure_gain": float(self.gain),
            "colour_projection": None
            if self.projection is None
            else {"rgb_weights": list(self.projection.weights), "offset": self.projection.offset},
            "seconds": float(self.seconds),
        }


@dataclass(frozen=True, eq=False)
class Detection:
    """What a :class:`Detector` (or :func:`detect`) found, and how.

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
        The bank's template scale that answered best at each obstacle (at the working
        resolution: the filter's radius is ``scales * template.radius_px / design.factor``
        frame px).
    working_plane : ndarray
        The correlation plane ``c`` (eq. 7) at the working resolution (:attr:`plane` is it
        at the frame's).
    design : Design
        The filter and what it was designed for.
    detector : Detector
        The detector that found them: ``detection.detector.detect(next_frame)`` goes on
        with the same filter.
    peaks : Peaks
        The peaks over the threshold the radii were measured for (frame px): those the
        overlap test or the circle tests dropped are not among them; those without a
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
    working_plane: np.ndarray
    design: Design
    detector: Detector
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
        """The scale as an :class:`~pbpf_lab.scale.ImageScale` when only a number was given."""
        if self.scale is None:
            object.__setattr__(self, "scale", as_scale(self.metres_per_px))

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles found."""
        return len(self.obstacles_px)

    @property
    def gmf(self) -> GMF:
        """The bank of filters (:attr:`design`'s), with its template and floor statistics."""
        return self.design.gmf

    @property
    def template(self) -> Template:
        """The rotation-averaged template the filter was built from (as given, before it was
        scaled to the frame).
        """
        return self.design.template

    @cached_property
    def plane(self) -> np.ndarray:
        """The correlation plane at the frame's resolution (the working plane itself, or it
        enlarged bilinearly to the frame's size).
        """
        if self.design.factor == 1:
            return self.working_plane
        h, w = self.image_shape
        return cv2.resize(self.working_plane, (w, h), interpolation=cv2.INTER_LINEAR)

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
            for (x, y, r), dc in zip(self.obstacles_px, self.dc_per_obstacle, strict=True)
        ]
        tpl = self.template
        return {
            "image": {
                "path": None if self.image_path is None else printable(self.image_path),
                "width": int(w),
                "height": int(h),
            },
            "metres_per_px": float(s),
            "scale": None if self.scale is None else self.scale.to_dict(),
            "obstacles": obs,
            "dc": None if not np.isfinite(self.dc) else float(self.dc),
            "seconds": float(self.seconds),
            "outcome": self.outcome.value,
            "reason": self.reason,
            "template": {
                "source": tpl.source,
                "radius_px": tpl.radius_px,
                "rotations_deg": list(tpl.angles_deg),
            },
            "floor": {
                "source": self.gmf.floor.source,
                "mean": self.gmf.floor.mean,
                "noise_sigma": self.gmf.floor.noise_sigma,
            },
            "design": self.design.to_dict(),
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
    return max(1, int(min(shape[:2]) * MAX_TEMPLATE_FRACTION))


def _check_template_side(side: float, shape) -> None:
    cap = _widest_template_px(shape)
    if side > cap:
        raise TemplateError(
            f"template ({side:.0f} x {side:.0f} px) is larger than the image allows "
            f"({shape[1]} x {shape[0]} px: at most {MAX_TEMPLATE_FRACTION:g} of its shorter "
            f"side, {cap} px)"
        )


def _disk_for(image: np.ndarray, radius_px) -> Template:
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


def _range_bank(radius_range_px, r_t: float, shape) -> tuple:
    """The bank for a radius range, refused before any work when an obstacle of its largest
    radius is wider than the image allows, or its filters over :data:`MAX_BANK_PIXELS`.
    """
    r_min, r_max = radius_range_px
    if 2 * (math.ceil(r_max) + 2) + 1 > _widest_template_px(shape):
        raise SettingsError(
            f"radius range {r_min:g}:{r_max:g} px: an obstacle of {r_max:g} px "
            f"is larger than the {shape[1]} x {shape[0]} px image"
        )
    scales = bank_for_range((r_min, r_max), r_t)
    if len(scales) > len(BANK_SCALES) and len(scales) * shape[0] * shape[1] > MAX_BANK_PIXELS:
        raise SettingsError(
            f"radius range {r_min:g}:{r_max:g} px needs {len(scales)} filters on a "
            f"{shape[1]} x {shape[0]} px image, over the budget of {MAX_BANK_PIXELS / 1e6:g} "
            "MP of filters (pbpf_lab.detection.MAX_BANK_PIXELS): narrow the range, or scale "
            "the image down"
        )
    return scales


def _measure(img, xy, prior, settings: DetectionSettings, blur=None) -> Radii:
    return estimate_radii(
        img,
        xy,
        prior,
        smooth_sigma_px=settings.smooth_sigma_px,
        window_frac=settings.window_frac,
        give_back_overlap=settings.give_back_overlap,
        opening_frac=settings.opening_frac,
        method=settings.radius_method,
        blur_cov_px2=blur,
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


# --------------------------------------------------------------------------------------------
# The detector
# --------------------------------------------------------------------------------------------

#: The settings a filter's design depends on; the others (threshold, radii, tests) act on a
#: frame's correlation plane, and a change of them reuses the filter.
DESIGN_FIELDS = ("gmf", "radius_range_px", "polarity", "scene_blur_px", "colour")


def _smooth(n: int) -> bool:
    """Whether ``n`` has no prime factor above 5 (a fast DFT length)."""
    for p in (2, 3, 5):
        while n % p == 0 and n > 1:
            n //= p
    return n == 1


def working_shape(shape: tuple[int, int], k: float) -> tuple[int, int]:
    """The frame ``shape`` reduced by about ``k`` (at most 1), to a size whose sides have no
    prime factor above 5 (a DFT of 487 rows costs several times one of 486): the factor
    nearest ``k`` within 0.95-1.03 of it for which both sides are such numbers, else ``k``.

    Examples
    --------
    >>> working_shape((1080, 1920), 0.4455)  # 481 rows would be 13 x 37
    (486, 864)
    >>> working_shape((480, 640), 1.0)
    (480, 640)
    """
    h, w = (int(v) for v in shape)
    if k >= 0.999:
        return h, w
    best = None
    for ww in range(max(int(w * k * 0.95), 8), int(w * k * 1.03) + 2):
        wh = round(h * ww / w)
        if _smooth(ww) and _smooth(wh) and wh >= 8:
            cost = abs(ww / w - k)
            if best is None or cost < best[0]:
                best = (cost, (wh, ww))
    return best[1] if best else (max(round(h * k), 1), max(round(w * k), 1))


def _to_frame(xy_work: np.ndarray, kx: float, ky: float) -> np.ndarray:
    """Working-resolution positions to frame positions (pixel centres at integers)."""
    return np.column_stack([(xy_work[:, 0] + 0.5) / kx - 0.5, (xy_work[:, 1] + 0.5) / ky - 0.5])


def _to_work(xy: np.ndarray, kx: float, ky: float) -> np.ndarray:
    return np.column_stack([(xy[:, 0] + 0.5) * kx - 0.5, (xy[:, 1] + 0.5) * ky - 0.5])


class Detector:
    """The vision stage as a thing to keep: a template and settings, and the filter designed
    for each frame size it meets.

    The first frame of a size designs the filter for it: its scale (from the template's and
    the frame's metres per pixel), the floor's statistics (from ``background`` or that
    frame), its exposure, polarity and blur. Later frames of that size reuse it: one forward
    and a few inverse DFTs a frame. A change of the settings that shape the filter
    (:data:`DESIGN_FIELDS`, or another ``metres_per_px``) designs another, kept beside it.

    Parameters
    ----------
    template : path, array or Template, optional
        An image of one obstacle (see :func:`~pbpf_lab.template.make_template`) or a built
        template. With neither ``template`` nor ``radius_px``: the bundled template.
    radius_px : float, optional
        Use a uniform disk of this radius as the template (levels from the first frame).
    background : path or array, optional
        An image of the empty workspace: the floor statistics come from it instead of the
        frame (its fixed markings, tape or print, masked out).
    metres_per_px : float or ImageScale, optional
        The frames' scale, m/px: the filter follows it when the template knows its own
        scale (the bundled one does). None: the paper's camera's field of view, 1.74 m
        across the frame's width, with the obstacles' size checked on the frame.
    settings : DetectionSettings
        Every knob.

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> det = Detector()
    >>> frames = [paper_map("map0").image_path, paper_map("map1").image_path]
    >>> [det.detect(f).n_obstacles for f in frames]  # one filter, designed on the first
    [9, 9]
    """

    def __init__(
        self,
        template=None,
        *,
        radius_px: float | None = None,
        background=None,
        metres_per_px: float | ImageScale | None = None,
        settings: DetectionSettings = DetectionSettings(),
    ) -> None:
        self.settings = _checked_settings(settings)
        if template is not None and radius_px is not None:
            raise SettingsError("give a template or a radius, not both")
        self._radius_px = (
            None if radius_px is None else checks.positive("radius_px", radius_px, SettingsError)
        )
        if radius_px is not None:
            self.template: Template | None = None
        elif isinstance(template, Template):
            self.template = template
        elif template is not None:
            self.template = make_template(template)
        else:
            self.template = bundled_template()
        self.background = None if background is None else _read(background)[1]
        self.scale = None if metres_per_px is None else as_scale(metres_per_px)
        self._designs: dict = {}
        self._lock = threading.Lock()
        self._scratch = Scratch()

    def __repr__(self) -> str:
        """Its template and how many designs it keeps."""
        what = self.template.source if self.template else f"disk r={self._radius_px:g} px"
        return f"Detector({what}, {len(self._designs)} design(s))"

    # -- the filter ---------------------------------------------------------------------------

    def design(
        self, image, *, settings: DetectionSettings | None = None, metres_per_px=None
    ) -> Design:
        """The filter for frames of ``image``'s size: the one designed already, or one
        designed now from ``image``.
        """
        settings = _checked_settings(settings or self.settings)
        scale = self.scale if metres_per_px is None else as_scale(metres_per_px)
        return self._design_for(_read(image)[1], settings, scale)[0]

    def _design_for(self, img: np.ndarray, settings, scale) -> tuple[Design, bool]:
        key = (
            img.shape,
            tuple(getattr(settings, f) for f in DESIGN_FIELDS),
            None if scale is None else (scale.metres_per_px, scale.source),
        )
        with self._lock:
            got = self._designs.get(key)
        if got is not None:
            return got, False
        design = self._new_design(img, settings, scale)
        with self._lock:
            self._designs.setdefault(key, design)
        return design, True

    def _new_design(self, frame: np.ndarray, settings: DetectionSettings, scale) -> Design:
        t0 = time.perf_counter()
        projection = None if self.template is None else self.template.projection
        needs_colour = projection is not None
        if frame.ndim == 3 and projection is None and settings.colour == "auto":
            dark = self.template is None or self.template.contrast < 0
            projection = frame_projection(frame, dark != (settings.polarity == "bright"))
        img = _gray(frame, projection, needs_colour)
        tpl = self.template or _disk_for(img, self._radius_px)
        given = scale if scale is not None and scale.source != "default" else None
        flip = _flips(tpl, settings.polarity)
        size = _expected_size(img, tpl, settings, given, dark=(tpl.contrast < 0) != flip)
        if settings.radius_range_px is None:  # a range's widest filter is checked with it
            _check_template_side(tpl.size_px * max(size.bank), img.shape)
        h, w = img.shape
        # Reduced so that the bank's largest filter is at most the template's own size, or
        # its smallest at least the default bank's: a 1280 x 960 frame of the template's
        # obstacles is correlated at 640 x 480, a wide range at the frame's own size.
        k = max(BANK_SCALES[0] / min(size.bank), 1.0 / max(size.bank))
        work_shape = working_shape((h, w), min(1.0, k))
        kx, ky = work_shape[1] / w, work_shape[0] / h
        k = math.sqrt(kx * ky)
        work_bank = tuple(round(z * k, 6) for z in size.bank)
        work = _resized(img, work_shape)
        bg = None
        if self.background is not None:
            bg = _resized(_gray(self.background, projection, needs_colour), work_shape)
        floor = _floor(work, bg, tpl.scaled(max(work_bank)), settings.gmf)
        gain = floor.mean / tpl.floor_level if tpl.floor_level > 0 else 1.0
        adapted = tpl.on_floor(floor.mean, gain, flip)
        cov, blur_source = _blur_for(settings, size.probe, tpl, k, max(work_bank))
        gmf = design_gmf(
            adapted,
            floor,
            work_shape,
            replace(settings.gmf, scales=work_bank),
            blur_cov_px2=None if not cov.any() else cov * k * k,
        )
        return Design(
            gmf=gmf,
            frame_shape=(h, w),
            working_shape=work_shape,
            factor=1.0 if work_shape == (h, w) else k,
            radius_px=size.radius_px,
            radius_source=size.source,
            bank_radii_px=tuple(tpl.radius_px * z for z in size.bank),
            blur_cov_px2=cov,
            blur_source=blur_source,
            polarity="bright" if (tpl.contrast > 0) != flip else "dark",
            gain=float(gain),
            scale=size.frame_scale,
            seconds=time.perf_counter() - t0,
            template=tpl,
            projection=projection,
            needs_colour=needs_colour,
        )

    # -- a frame ------------------------------------------------------------------------------

    def detect(
        self,
        image,
        *,
        settings: DetectionSettings | None = None,
        metres_per_px: float | ImageScale | None = None,
        obstacle_diameter_m: float | None = None,
    ) -> Detection:
        """Find the circular obstacles in a frame (the paper's vision stage).

        Parameters
        ----------
        image : path, array or Scene
            The frame: a file (PNG, JPEG, TIFF, BMP; 8/16-bit; gray/colour) or an array.
        settings : DetectionSettings, optional
            Other settings for this frame (default the detector's): those of
            :data:`DESIGN_FIELDS` shape the filter, and a change of them designs another.
        metres_per_px : float or ImageScale, optional
            This frame's scale, instead of the detector's.
        obstacle_diameter_m : float, optional
            The obstacles' known diameter, m: the scale is then measured from the picture
            (:func:`~pbpf_lab.scale.from_obstacle_diameter` of the detected radii).

        Returns
        -------
        Detection
            Obstacles in px and m, DC, the correlation plane, the filter and timings. A
            frame without obstacles gives an empty detection (``outcome == "none"``), not an
            error.

        Raises
        ------
        ImageError, TemplateError, SettingsError
            Unreadable or invalid image or settings; a scale from the obstacles' diameter
            when none was detected.
        """
        t_start = time.perf_counter()
        settings = _checked_settings(settings or self.settings)
        scale = self.scale if metres_per_px is None else as_scale(metres_per_px)
        if obstacle_diameter_m is not None:
            checks.positive("obstacle diameter (m)", obstacle_diameter_m)
        path, frame = _read(image)
        return self._detect_frame(path, frame, settings, scale, obstacle_diameter_m, t_start)

    def _detect_frame(
        self, path, frame, settings: DetectionSettings, scale, obstacle_diameter_m, t_start
    ) -> Detection:
        timings: dict[str, float] = {"load": time.perf_counter() - t_start}
        t0 = time.perf_counter()
        design, fresh = self._design_for(frame, settings, scale)
        if fresh:
            timings["design"] = time.perf_counter() - t0
        img = design.gray(frame)
        found = self._find(img, design, settings, timings)
        if obstacle_diameter_m is not None:
            frame_scale = from_obstacle_diameter(found.obstacles[:, 2], obstacle_diameter_m)
        elif scale is not None and (scale.source != "default" or design.scale.source == "default"):
            # A default given (a field of view across this frame's width) stands unless the
            # design measured the frame's scale from its obstacles.
            frame_scale = scale
        else:
            frame_scale = design.scale
        return Detection(
            obstacles_px=found.obstacles,
            metres_per_px=frame_scale.metres_per_px,
            image_shape=img.shape,
            dc_per_obstacle=found.dc_per,
            dc=found.dc,
            peak_values=found.peak_values,
            scales=found.scales,
            working_plane=found.plane,
            design=design,
            detector=self,
            peaks=found.peaks,
            radii=found.radii,
            image=img,
            outcome=DetectionOutcome.DETECTED if len(found.obstacles) else DetectionOutcome.NONE,
            reason=found.reason,
            seconds=time.perf_counter() - t_start,
            timings_s=timings,
            image_path=path,
            scale=frame_scale,
        )

    def _find(self, img, design: Design, settings: DetectionSettings, timings) -> _Found:
        t0 = time.perf_counter()
        work = _resized(img, design.working_shape)
        corr = correlate_frame(work, design.gmf, taper_px=settings.taper_px, scratch=self._scratch)
        timings["correlate"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        peaks, scales = _peaks(corr, design, settings)
        timings["peaks"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        kept = _measured(img, peaks, scales, design, settings)
        timings["radii"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        obstacles = kept.obstacles
        wrong_way = _wrong_polarity(img, corr, design, settings, kept.peaks.values[kept.ok])
        if wrong_way:
            obstacles = np.zeros((0, 3))
            obstacles.setflags(write=False)
        kx, ky = design.working_shape[1] / img.shape[1], design.working_shape[0] / img.shape[0]
        in_work = np.column_stack([_to_work(obstacles[:, :2], kx, ky), obstacles[:, 2] * kx])
        dc_per, dc = discrimination_capability(
            corr.plane, in_work, tile_absmax=corr.tile_absmax, tile_px=TILE_PX
        )
        timings["dc"] = time.perf_counter() - t0
        reason = _reason(corr, design, settings, kept, len(obstacles), wrong_way)
        ok = kept.ok if not wrong_way else np.zeros(len(kept.ok), bool)
        return _Found(
            obstacles,
            dc_per,
            dc,
            kept.peaks.values[ok],
            kept.scales[ok],
            corr.plane,
            kept.peaks,
            kept.radii,
            reason,
        )


@dataclass(frozen=True, eq=False)
class _Found:
    obstacles: np.ndarray
    dc_per: np.ndarray
    dc: float
    peak_values: np.ndarray
    scales: np.ndarray
    plane: np.ndarray
    peaks: Peaks
    radii: Radii
    reason: str


@dataclass(frozen=True, eq=False)
class _Kept:
    """The peaks that passed the tests, their radii, and how many each test dropped."""

    obstacles: np.ndarray
    peaks: Peaks
    scales: np.ndarray
    radii: Radii
    ok: np.ndarray
    not_round: int
    off_size: int


def _checked_settings(settings) -> DetectionSettings:
    if not isinstance(settings, DetectionSettings):
        raise SettingsError("settings must be a DetectionSettings")
    return settings


def _read(image) -> tuple[str | None, np.ndarray]:
    """The frame's path (or None) and the frame: float32 gray ``(h, w)`` or RGB
    ``(h, w, 3)``.
    """
    path = os.fspath(image) if isinstance(image, (str, os.PathLike)) else None
    if isinstance(image, Scene):
        return path, image.image
    return path, load_image(image, copy=False, colour=True)


def _gray(frame: np.ndarray, projection, needs_colour: bool) -> np.ndarray:
    """A frame as the filter sees it: a colour one through ``projection`` (or as luma), a
    gray one as it is (refused when the template tells its obstacle by colour).
    """
    if frame.ndim == 2:
        if needs_colour:
            raise ImageError(
                "the template tells its obstacle from the floor by colour: give a colour "
                "frame (or a template photographed in gray)"
            )
        return frame
    if projection is not None:
        return projection.apply(frame)
    return cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)


def _resized(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``img`` reduced to ``shape`` by area averaging (``img`` itself at its own size)."""
    if img.shape == tuple(shape):
        return img
    return cv2.resize(img, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)


def _flips(tpl: Template, polarity: str) -> bool:
    """Whether the template's contrast is turned round for ``polarity``."""
    if polarity == "template":
        return False
    return (tpl.contrast > 0) != (polarity == "bright")


def _floor(work, background, tpl_for_mask: Template, gmf_settings) -> FloorStatistics:
    if background is not None:  # its fixed markings left out
        return floor_statistics(background, tpl_for_mask, empty=True, settings=gmf_settings)
    return floor_statistics(work, tpl_for_mask, settings=gmf_settings)


#: A relative blur (the frame's beyond the template's, working px²) whose larger axis is
#: below this is taken for none: the probe's own scatter on the template's camera (the
#: bundled maps measure 0.3-1.0 px² against the template photo's 1.0 px²).
BLUR_SNAP_PX2 = 1.0
#: The filter is designed for this many times the variance of the blur measured beyond the
#: template's. The probe measures 15 px of motion short (its variance by a third to a half,
#: the direction by up to 20°): designed for what it measured, one layout of six lost 8 of
#: its 11 obstacles; for twice it, none, and a defocus of 2-3 px or 9 px of motion gave the
#: same obstacles and LE.
BLUR_DESIGN_FACTOR = 2.0
#: Given no scale, the frame is searched for obstacles from half to three times the
#: template's radius (a camera twice as high, or three times as near: a 16:9 webcam at
#: 1920 x 1080 sees them 2.2 times larger); their size is taken from the frame only when
#: at least this many disks agree on it, and it lies outside this range of the template's
#: size (the default bank's reach).
SIZE_SEARCH = (0.5, 3.0)
MIN_DISKS = 4
SIZE_AGREES = (0.87, 1.06)


@dataclass(frozen=True, eq=False)
class _Size:
    bank: tuple
    radius_px: float
    source: str
    frame_scale: ImageScale
    probe: Probe | None


def _blur_for(settings: DetectionSettings, probe, tpl: Template, k: float, z_work: float):
    """The blur the filter is designed for beyond the template's own, frame px², and how it
    was had: given, or the probe's measurement less the template's (both in working px),
    or none.
    """
    if settings.scene_blur_px is not None:
        s = float(settings.scene_blur_px)
        return np.eye(2) * s * s, f"given: {s:g} px"
    if probe is None or probe.blur_cov_px2 is None:
        return np.zeros((2, 2)), "no obstacle edge to measure: the template's"
    own = np.zeros((2, 2)) if tpl.blur_cov_px2 is None else tpl.blur_cov_px2 * z_work**2
    rel = k * k * probe.blur_cov_px2 - own
    w, u = np.linalg.eigh(0.5 * (rel + rel.T))
    w = np.maximum(w, 0.0)
    how = f"measured on {probe.n_disks} obstacles' edges, {probe.n_rays} rays"
    if w.max() < BLUR_SNAP_PX2:
        return np.zeros((2, 2)), how + ": as the template's"
    # Designed for a blurrier camera than measured: a filter matched to a blurrier edge
    # still answers a sharper one, not the converse (the measure falls short in motion).
    how += f", designed for {BLUR_DESIGN_FACTOR:g}x its variance"
    return BLUR_DESIGN_FACTOR * (u * w) @ u.T / (k * k), how


def _probe(img, r_e: float, span: tuple, dark: bool, tpl: Template) -> Probe:
    """:func:`~pbpf_lab.probe.probe_frame` for obstacles of about ``r_e`` px (``span``
    times it), blobs at least 0.3 of a clean one's expected strength.
    """
    gain = float(np.median(img[::4, ::4])) / tpl.floor_level if tpl.floor_level > 0 else 1.0
    clean = 0.74 * abs(tpl.contrast) * max(gain, 0.05)  # a clean obstacle's blob strength
    lo = max(span[0] * r_e, 3.0)
    hi = min(span[1] * r_e, 0.45 * min(img.shape))
    return probe_frame(img, (lo, max(hi, lo * 1.3)), dark, 0.3 * clean, 1.8 * clean)


def _expected_size(img, tpl: Template, settings, given: ImageScale | None, dark: bool) -> _Size:
    """The bank (template scales, frame px), the expected radius, where it came from, the
    frame's scale as the design takes it, and what the probe saw of the frame.
    """
    r_t = tpl.radius_px
    frame_scale = given or as_scale(None)
    if settings.radius_range_px is not None:
        r_min, r_max = settings.radius_range_px
        bank = _range_bank((r_min, r_max), r_t, img.shape)
        probe = _probe(img, 0.5 * (r_min + r_max), (0.7, 1.4), dark, tpl)
        return _Size(
            bank,
            r_max / BANK_COVER[1],
            f"the radius range {r_min:g}:{r_max:g} px",
            frame_scale,
            probe,
        )
    if tpl.metres_per_px is None:
        z, source = 1.0, "the template's own size: it does not say its scale"
    elif given is not None:
        z = tpl.metres_per_px / given.metres_per_px
        source = (
            f"the template's {r_t:.1f} px at {tpl.metres_per_px:.4g} m/px, the frame's "
            f"{given.metres_per_px:.4g} m/px ({given.source})"
        )
    else:
        return _size_from_frame(img, tpl, settings, dark)
    bank = _bank_at(settings, z, r_t, frame_scale)
    probe = _probe(img, r_t * z * 0.96, (0.75, 1.35), dark, tpl)
    return _Size(bank, r_t * max(bank), source, frame_scale, probe)


def _bank_at(settings, z: float, r_t: float, frame_scale: ImageScale) -> tuple:
    bank = tuple(s * z for s in settings.gmf.scales)
    for s in bank:
        if not 0.05 <= s <= 40:
            raise SettingsError(
                f"at {frame_scale.metres_per_px:.4g} m/px the template's obstacles would be "
                f"{r_t * s:.3g} px in radius: check metres_per_px"
            )
    return bank


def _size_from_frame(img, tpl: Template, settings, dark: bool) -> _Size:
    """No scale given: the template's size, unless the frame's disks agree on another (then
    the frame's scale follows from the template's obstacles' size in metres).
    """
    assert tpl.metres_per_px is not None  # the caller measures a template of known scale
    r_t = tpl.radius_px
    probe = _probe(img, r_t, SIZE_SEARCH, dark, tpl)
    # Only disks of about the obstacles' contrast (the template's at the frame's exposure)
    # speak for their size: a grainy floor's own dark spots are disks too, fainter.
    gain = float(np.median(img[::4, ::4])) / tpl.floor_level if tpl.floor_level > 0 else 1.0
    strong = probe.disks[probe.disks[:, 3] >= 0.5 * abs(tpl.contrast) * gain]
    r = float(np.median(strong[:, 2])) if len(strong) else float("nan")
    top = r_t * max(settings.gmf.scales)
    if len(strong) < MIN_DISKS or SIZE_AGREES[0] * top <= r <= SIZE_AGREES[1] * top:
        why = (
            f"the template's {r_t:.1f} px at its {tpl.metres_per_px:.4g} m/px, the frame "
            "taken at the same scale"
        )
        if len(strong) >= MIN_DISKS:
            why += f" (its {len(strong)} disks agree: {r:.1f} px)"
        bank = _bank_at(settings, 1.0, r_t, as_scale(None))
        return _Size(bank, top, why, as_scale(None), probe)
    z = r / (0.96 * top)  # the disks' median at 96 % of the bank's largest filter
    metres = tpl.metres_per_px * r_t / r  # the frame's obstacles taken as the template's
    d_m = 2 * r_t * tpl.metres_per_px
    scale = ImageScale(
        metres,
        "obstacle diameter",
        f"from the template's obstacles' size ({d_m:.4g} m across, template's scale) and "
        f"their median radius in the frame, {r:.2f} px ({len(strong)} disks, estimated)",
    )
    source = f"estimated from the frame: {len(strong)} disks of median radius {r:.1f} px"
    bank = _bank_at(settings, z, r_t, scale)
    return _Size(bank, r_t * max(bank), source, scale, probe)


def _peaks(corr, design: Design, settings: DetectionSettings) -> tuple[Peaks, np.ndarray]:
    """The plane's peaks in frame px, and the bank's scale that answered best at each."""
    gmf = design.gmf
    r0 = gmf.template.radius_px
    peaks = find_peaks(
        corr.plane,
        settings.threshold,
        settings.min_separation * r0 * min(gmf.scales),
        subpixel=settings.refine in ("auto", "edges", "parabolic"),
        tile_absmax=corr.tile_absmax,
    )
    i, j = peaks.ij[:, 0], peaks.ij[:, 1]
    best = np.argmax([p[i, j] for p in corr.planes], axis=0) if len(peaks) else np.zeros(0, int)
    scales = np.asarray(gmf.scales)[best]
    if design.factor != 1:
        h, w = design.frame_shape
        kx, ky = design.working_shape[1] / w, design.working_shape[0] / h
        xy = _to_frame(peaks.xy_px, kx, ky)
        ij = np.column_stack([np.rint(xy[:, 1]), np.rint(xy[:, 0])]).astype(int)
        peaks = Peaks(xy, ij, peaks.values, peaks.threshold)
    return peaks, scales


def _measured(img, peaks: Peaks, scales, design: Design, settings: DetectionSettings) -> _Kept:
    """Radii of the peaks, and the peaks that pass the tests: round, of the bank's size, not
    sunk into a stronger obstacle. The dropped peaks took part in the split of the supports:
    the others are measured again without them, and tested again (at most three rounds).
    """
    r0 = design.gmf.template.radius_px / design.factor
    blur = design.blur_cov_px2 if design.blur_cov_px2.any() else None
    not_round = off_size = 0
    for _ in range(3):
        prior = r0 * scales
        radii = _measure(img, peaks.xy_px, prior, settings, blur)
        round_ = _round(radii, design, settings, peaks)
        sized = _sized(radii, design, settings)
        keep = round_ & sized
        keep[keep] = _apart(
            peaks.xy_px[keep], np.fmax(radii.radius_px, prior)[keep], settings.max_overlap
        )
        not_round += int((~round_).sum())
        off_size += int((round_ & ~sized).sum())
        if keep.all():
            break
        peaks = Peaks(peaks.xy_px[keep], peaks.ij[keep], peaks.values[keep], peaks.threshold)
        scales = scales[keep]
    else:
        radii = _measure(img, peaks.xy_px, r0 * scales, settings, blur)
    ok = np.isfinite(radii.radius_px)
    refine = settings.refine
    if refine == "auto":
        refine = "edges" if design.blur_cov_px2.any() else "parabolic"
    xy = _centres(peaks, radii, refine, settings)
    obstacles = np.column_stack([xy[ok], radii.radius_px[ok]]) if ok.any() else np.zeros((0, 3))
    obstacles.setflags(write=False)
    return _Kept(obstacles, peaks, scales, radii, ok, not_round, off_size)


def _sized(radii: Radii, design: Design, settings: DetectionSettings) -> np.ndarray:
    """Which peaks' radii are of the bank's (within :attr:`DetectionSettings.\
radius_tolerance`): both the edge's and the area's, as a robot's or a sheet's rays can find
    a radius of the bank's while its support is larger. NaN (no support) passes.
    """
    lo, hi = design.radius_range_px
    lo, hi = lo * (1 - settings.radius_tolerance), hi * (1 + settings.radius_tolerance)
    with np.errstate(invalid="ignore"):
        out = ~((radii.radius_px < lo) | (radii.radius_px > hi))
        out &= ~((radii.area_radius_px < lo) | (radii.area_radius_px > hi))
    return out


#: On a clean floor (no grain around an obstacle, :data:`~pbpf_lab.radius.GRAIN_FRACTION`)
#: an obstacle's edge is a circle to a few hundredths of its radius: there its edge points
#: may lie at most half :attr:`DetectionSettings.max_edge_residual` off the circle through
#: them, the whole of it where :data:`GRAINY` of the floor around it takes its grain for
#: obstacle (linearly between), plus :data:`RESIDUAL_PER_BLUR_PX` of the radius per px of
#: the camera's blur beyond the template's (its larger sigma). Measured: true obstacles on
#: clean floors lie within 0.01 of their radius (0.015 at a defocus of 3 px, 0.027 in 15 px
#: of motion), on the photographed floors at their own contrast within 0.034 (grain 0.03 or
#: more); a square box of an obstacle's size 0.03-0.05 off (its corners).
GRAINY = 0.15
RESIDUAL_PER_BLUR_PX = 0.003
#: The radius from a peak's support's area over the one at its edge: a disk's are one (true
#: obstacles measured 0.88-1.11 on the photographed floors and through the webcam model,
#: touching ones and ones standing on tape among them); a robot's or a printed sheet's
#: support is larger than its edge's circle (1.2-1.3).
AREA_TO_EDGE = (0.85, 1.15)


#: An obstacle with at least this many of its edge rays leaving it into a darker marking
#: (:data:`~pbpf_lab.radius.RISE_FRACTION`) stands against one (black tape).
MIN_DARKER_RAYS = 8
#: ... and is then centred on the circle through its other rays where their edge points lie
#: within this fraction of the radius of it (median; measured 0.002-0.004 against tape,
#: 0.01-0.03 where a grainy floor's joints spoil the rays).
PULLED_RESIDUAL = 0.006


def _centres(peaks: Peaks, radii: Radii, refine: str, settings: DetectionSettings) -> np.ndarray:
    """The obstacles' centres: the supports' centroids, the peaks' (parabolic), or the
    centre of the circle through each obstacle's edge points where its floor is clean (no
    grain: there its edge is exact; on a grainy floor the peak is nearer).
    """
    from .radius import GRAIN_FRACTION

    if refine == "centroid":
        return radii.centroid_xy
    xy = peaks.xy_px.copy()
    if refine == "edges":
        use = np.isfinite(radii.edge_fit[:, 0]) & (radii.floor_grain < GRAIN_FRACTION)
        xy[use] = radii.edge_fit[use, :2]
    if refine in ("edges", "parabolic"):
        # A darker marking against the obstacle (black tape) pulls its peak towards it:
        # there the centre is the circle through the rays that rise to the floor.
        # Only where that circle is exact: on a grainy floor (flagstones' joints) rays
        # without a rise are common, and the circle through the others no nearer.
        fit = radii.rising_fit
        with np.errstate(invalid="ignore"):
            pulled = radii.edge_darker >= MIN_DARKER_RAYS
            pulled &= fit[:, 3] <= PULLED_RESIDUAL * fit[:, 2]
        xy[pulled] = fit[pulled, :2]
        astray = _astray(peaks, radii, settings) & ~pulled
        xy[astray] = radii.edge_fit[astray, :2]
    return xy


#: A circle the edge points lie within this fraction of its radius of (median) is tight
#: enough to centre an obstacle on (:attr:`DetectionSettings.recentre_off_circle_px`): a
#: tilted obstacle's ellipse 0.013-0.016 at 15 degrees, a box's corners 0.05 and more.
OFF_CIRCLE_RESIDUAL = 0.025


def _astray(peaks: Peaks, radii: Radii, settings: DetectionSettings) -> np.ndarray:
    """Which peaks lie off their edge's tight circle by more than the setting allows."""
    if settings.recentre_off_circle_px is None:
        return np.zeros(len(peaks.xy_px), bool)
    edge = radii.edge_fit
    with np.errstate(invalid="ignore"):
        off = np.hypot(*(edge[:, :2] - peaks.xy_px).T)
        return (off > settings.recentre_off_circle_px) & (
            edge[:, 3] <= OFF_CIRCLE_RESIDUAL * edge[:, 2]
        )


def _round(
    radii: Radii, design: Design, settings: DetectionSettings, peaks: Peaks | None = None
) -> np.ndarray:
    """Which peaks' edges are circles: their rays' radii agree (interquartile range about
    the peak, at most :attr:`DetectionSettings.max_edge_spread` of the radius) and their edge
    points lie on the circle through them (median residual, the limit tighter on a clean
    floor: see :data:`RESIDUAL_PER_BLUR_PX`).
    """
    from .radius import GRAIN_FRACTION

    grain = np.where(radii.floor_grain >= GRAIN_FRACTION, radii.floor_grain, 0.0)
    residual_max = settings.max_edge_residual * (0.5 + 0.5 * np.minimum(grain / GRAINY, 1.0))
    residual_max += RESIDUAL_PER_BLUR_PX * design.blur_px
    with np.errstate(invalid="ignore"):
        spread_px = radii.edge_spread_px
        if peaks is not None:  # an obstacle centred on its edge's circle is judged about it
            spread_px = np.where(
                _astray(peaks, radii, settings), radii.edge_spread_circle_px, spread_px
            )
        spread = spread_px > settings.max_edge_spread * radii.radius_px
        off = radii.edge_fit[:, 3] > residual_max * radii.edge_fit[:, 2]
        # A disk's support is its edge's circle: a robot's, a sheet's is larger.
        ratio = radii.area_radius_px / radii.radius_px
        off |= (ratio > AREA_TO_EDGE[1]) | (ratio < AREA_TO_EDGE[0])
    # Too few rays on an edge to judge, and not because neighbours wall it in: most of its
    # rays ran out of the support's box (a robot, a sheet) or found no rise.
    n = EDGE_RAYS if settings.radius_method == "edges" else 0
    unseen = n - radii.edge_rays
    lone = (radii.edge_rays < MIN_EDGE_FRACTION * n) & (radii.edge_blocked < 0.5 * unseen)
    return ~(spread | off | lone)


def _wrong_polarity(img, corr, design: Design, settings: DetectionSettings, found) -> int:
    """How many obstacles of the other polarity the frame holds (troughs of the plane below
    ``-threshold``, as deep as the obstacles found are high, that pass the obstacles' tests:
    round, of the bank's size), when they outnumber the obstacles found (then the template's
    polarity is the frame's opposite); else 0. ``found``: the found ones' peak values.

    A grainy floor's bright patches answer just past ``-threshold`` (grass at its photo's
    contrast: 31 of them beside 9 obstacles answering 1): not as deep as the obstacles.
    """
    n_found = len(found)
    gmf = design.gmf
    neg = find_peaks(
        corr.plane,
        settings.threshold,
        settings.min_separation * gmf.template.radius_px * min(gmf.scales),
        subpixel=False,
        tile_absmax=corr.tile_absmax,
        negative=True,
    )
    deep = -neg.values >= (float(np.median(found)) if n_found else settings.threshold)
    neg = Peaks(neg.xy_px[deep], neg.ij[deep], neg.values[deep], neg.threshold)
    if len(neg) < 2 or len(neg) <= n_found:
        return 0
    h, w = design.frame_shape
    kx, ky = design.working_shape[1] / w, design.working_shape[0] / h
    prior = np.full(len(neg), gmf.template.radius_px * max(gmf.scales) / design.factor)
    blur = design.blur_cov_px2 if design.blur_cov_px2.any() else None
    radii = _measure(img, _to_frame(neg.xy_px, kx, ky), prior, settings, blur)
    with np.errstate(invalid="ignore"):
        like = _round(radii, design, settings) & _sized(radii, design, settings)
        like &= np.isfinite(radii.radius_px)
    n = int(like.sum())
    return n if n >= 2 and n > n_found else 0


def _reason(corr, design: Design, settings, kept: _Kept, n_found: int, wrong_way: int) -> str:
    thr = settings.threshold
    if wrong_way:
        other = "bright" if design.polarity == "dark" else "dark"
        return (
            f"none found: {wrong_way} obstacle-sized spots answer the filter the other way "
            f"round (they are {other}er than the floor, the filter looks for "
            f"{design.polarity} obstacles), more than the {n_found} it would have found; "
            f'for {other} obstacles pass polarity="{other}" (pbpf-lab --{other}-obstacles'
            f"{'' if other == 'bright' else ' is the default of a dark template'})"
        )
    if n_found:
        reason = f"{n_found} correlation peak(s) above {thr:g} of a clean obstacle's peak"
    else:
        best = float(corr.plane.max()) if corr.plane.size else 0.0
        lo, hi = design.radius_range_px
        reason = (
            f"no correlation peak above {thr:g} of a clean obstacle's peak (the strongest "
            f"reaches {best:.2f}); looked for {design.polarity} obstacles of {lo:.1f}-{hi:.1f} "
            f"px radius ({design.radius_source}); if they are another size, pass the frame's "
            "metres_per_px (--metres-per-px) or radius_range_px (--radius-range RMIN:RMAX)"
        )
    n_drop = int((~kept.ok).sum())
    if n_drop:
        reason += f"; {n_drop} peak(s) dropped: no support stands out from the floor there"
    if kept.not_round:
        reason += (
            f"; {kept.not_round} peak(s) dropped: their edge is no circle (its radius "
            f"varies by more than {settings.max_edge_spread:g} of it around them)"
        )
    if kept.off_size:
        lo, hi = design.radius_range_px
        reason += (
            f"; {kept.off_size} peak(s) dropped: their radius is not of the bank's "
            f"{lo:.1f}-{hi:.1f} px"
        )
    return reason


def detect(
    image,
    template=None,
    *,
    radius_px: float | None = None,
    background=None,
    metres_per_px: float | ImageScale | None = None,
    obstacle_diameter_m: float | None = None,
    settings: DetectionSettings = DetectionSettings(),
) -> Detection:
    """Find the circular obstacles in an overhead image (the paper's vision stage): a
    :class:`Detector` for one frame (keep one for a stream of frames).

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
    metres_per_px : float or ImageScale, optional
        The frame's scale, m/px, or an :class:`~pbpf_lab.scale.ImageScale` (e.g.
        :func:`~pbpf_lab.scale.from_points`): the filter follows it. Default: the paper's
        camera's field of view, 1.74 m across the frame's width (1.74 m / 640 px for the
        bundled maps).
    obstacle_diameter_m : float, optional
        The obstacles' known diameter, m: the scale is then measured from the picture
        (:func:`~pbpf_lab.scale.from_obstacle_diameter` of the detected radii), replacing
        ``metres_per_px`` for the metre columns.
    settings : DetectionSettings
        Every knob.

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
    settings = _checked_settings(settings)
    if obstacle_diameter_m is not None:
        checks.positive("obstacle diameter (m)", obstacle_diameter_m)
    path, frame = _read(image)
    if template is not None and radius_px is None and not isinstance(template, Template):
        # The rotated template's size is known from its support: refused before averaging.
        template = make_template(template, max_side_px=_widest_template_px(frame.shape))
    det = Detector(
        template,
        radius_px=radius_px,
        background=background,
        metres_per_px=metres_per_px,
        settings=settings,
    )
    return det._detect_frame(path, frame, settings, det.scale, obstacle_diameter_m, t_start)
