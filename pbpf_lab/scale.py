"""The image's scale, metres per pixel, and where it came from.

The planner works in metres; the camera sees pixels. The paper's camera spans 1.74 m in
640 px (:data:`~pbpf_lab.workspace.METRES_PER_PX`), the default. A student's camera hangs at
another height, so the scale can be given as a number, or measured from the picture:

- **a known obstacle diameter** (:func:`from_obstacle_diameter`): the obstacles are all of
  one size, ``D`` metres across; the scale is ``D / (2 r̃)`` with ``r̃`` the median of the
  detected radii (px, eq. 9-10), so one odd radius does not move it;
- **two image points a known distance apart** (:func:`from_points`), say the ends of a
  metre stick on the floor: ``distance / |p2 - p1|``.

Each gives an :class:`ImageScale` that says which was used; the detection, ``report.json``
and the HTML report carry it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import checks
from .errors import SettingsError
from .workspace import METRES_PER_PX, check_scale

#: The ways a scale can be had (:attr:`ImageScale.source`).
SOURCES = ("default", "given", "obstacle diameter", "two points", "floor calibration")


@dataclass(frozen=True)
class ImageScale:
    """Metres per pixel (square pixels) and how the figure was had.

    Attributes
    ----------
    metres_per_px : float
        The scale, m/px.
    source : str
        One of :data:`SOURCES`.
    detail : str
        A sentence saying how it was measured.

    Examples
    --------
    >>> s = from_points((10, 20), (310, 20), 1.5)
    >>> s.metres_per_px, s.source
    (0.005, 'two points')
    """

    metres_per_px: float
    source: str = "given"
    detail: str = ""

    def __post_init__(self) -> None:
        """Check the scale and its source; word the detail when none is given."""
        object.__setattr__(self, "metres_per_px", check_scale(self.metres_per_px, SettingsError))
        checks.setting(self, "source", checks.one_of, SOURCES)
        if not self.detail:
            object.__setattr__(
                self,
                "detail",
                {
                    "default": "the default: the paper's camera, 1.74 m across 640 px",
                    "given": "given",
                }.get(self.source, self.source),
            )

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return asdict(self)


def default_scale() -> ImageScale:
    """The paper's scale, 1.74 m / 640 px."""
    return ImageScale(METRES_PER_PX, "default")


def as_scale(value: float | ImageScale | None) -> ImageScale:
    """An :class:`ImageScale` from a number (``"given"``), a scale, or None (the default)."""
    if value is None:
        return default_scale()
    if isinstance(value, ImageScale):
        return value
    s = check_scale(value, SettingsError)
    return default_scale() if s == METRES_PER_PX else ImageScale(s, "given")


def from_points(p1_px: Sequence[float], p2_px: Sequence[float], distance_m: float) -> ImageScale:
    """The scale from two image points (px) that lie ``distance_m`` metres apart.

    Raises
    ------
    SettingsError
        A point is not two finite numbers, the points are less than 1 px apart, or the
        distance is not finite and > 0.
    """
    d_m = checks.positive("known distance (m)", distance_m)
    try:
        (x1, y1), (x2, y2) = p1_px, p2_px
    except (TypeError, ValueError):
        raise SettingsError(
            "scale points must be two (x, y) pairs in px, got "
            f"{checks.describe(p1_px)}, {checks.describe(p2_px)}"
        ) from None
    x1, y1, x2, y2 = (checks.finite("scale point", v) for v in (x1, y1, x2, y2))
    d_px = math.hypot(x2 - x1, y2 - y1)
    if d_px < 1.0:
        raise SettingsError(
            f"the two scale points ({x1:g}, {y1:g}) and ({x2:g}, {y2:g}) px "
            "are the same point (less than 1 px apart)"
        )
    return ImageScale(
        d_m / d_px,
        "two points",
        f"from two points {d_m:g} m apart: ({x1:g}, {y1:g}) and ({x2:g}, {y2:g}) "
        f"px, {d_px:.1f} px apart",
    )


def from_obstacle_diameter(radii_px: ArrayLike, diameter_m: float) -> ImageScale:
    """The scale from obstacles of a known diameter: ``diameter_m / (2 · median radius)``.

    Raises
    ------
    SettingsError
        The diameter is not finite and > 0, or there is no detected radius to measure.

    Examples
    --------
    >>> round(from_obstacle_diameter([19.5, 20.0, 25.0], 0.1).metres_per_px, 6)
    0.0025
    """
    d_m = checks.positive("obstacle diameter (m)", diameter_m)
    r = np.asarray(radii_px, dtype=float).ravel()
    r = r[np.isfinite(r) & (r > 0)]
    if len(r) == 0:
        raise SettingsError(
            "no obstacle was detected, so none can give the scale from its "
            "diameter; give --metres-per-px or two scale points instead"
        )
    med = float(np.median(r))
    return ImageScale(
        d_m / (2 * med),
        "obstacle diameter",
        f"from the obstacles' known diameter, {d_m:g} m, and their median "
        f"detected radius, {med:.2f} px ({len(r)} obstacles)",
    )


def parse_points(text: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """Parse ``"X1,Y1,X2,Y2"`` (px) as given to ``--scale-points``.

    Examples
    --------
    >>> parse_points("10,20, 310,20")
    ((10.0, 20.0), (310.0, 20.0))
    """
    parts = str(text).split(",")
    if len(parts) != 4:
        raise SettingsError(f"scale points must be X1,Y1,X2,Y2 in px, got {text!r}")
    x1, y1, x2, y2 = (checks.finite("scale point", v.strip()) for v in parts)
    return (x1, y1), (x2, y2)
