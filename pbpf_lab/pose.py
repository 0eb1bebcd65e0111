"""The robot's pose from the overhead frame: an ArUco marker on the robot (``DICT_4X4_50``).

The robot carries one marker, centred on it, its top edge as printed toward the robot's
heading (docs/robot.md). :func:`find_robot` finds it and measures the pose:

1. **Detection**: OpenCV's ArUco detector (``cv2.aruco.ArucoDetector``) gives the marker's
   four corners to about half a pixel. A marker of two pixels per cell (13 px at the
   paper's scale) is missed in one frame in four at full resolution; with a little more
   blur (1 px, or a frame resampled in perspective: a tilted camera's) the decoder misses
   nearly all of them. It still finds the marker's black square, though, and cannot read
   its bits: so the squares it could not read are compared with the marker's whole
   pattern, blurred as the frame is, in its four rotations (:func:`match_candidates`), and
   the best aligned with the frame as in step 3; one that reaches the tracking's
   correlation is the marker. Only where that fails too is the frame searched again
   upsampled (``upsample``).
2. **Tracking**: while the robot drives, its last pose and the motion since predict where
   the marker is (``prior``, ``expected_m``); its pattern is aligned with the frame from
   there (step 3) without decoding its bits, and accepted where it matches (correlation
   0.9: this marker 0.98, another of the dictionary 0.72). Blur the decoder cannot read
   through does not stop it.
3. **Refinement**: the marker's whole pattern is known, so the corners are refined by
   aligning it with the frame (enhanced correlation, ``cv2.findTransformECC``, over a
   homography: the marker under any camera's perspective), using every pixel of its
   edges rather than four corners: 0.02-0.05 px instead of 0.2-0.4 px, and headings to
   0.1° instead of 1° (``benchmarks/bench_robot.py``). Where the alignment fails or moves
   a corner by more than a cell, the raw corners are kept, and the pose says so.
4. **Pose**: the corners are mapped to the floor (the image's scale, or a camera model's
   pixel-to-floor mapping), the centre is the intersection of the diagonals (the square's
   centre under perspective too), and the heading is the direction from the middle of the
   bottom edge to the middle of the top edge.

The robot's chassis would look like an obstacle to the detector, so :func:`without_robot`
fills its disk (with a margin) from the floor round it before detection.

Positions in metres, image frame (origin top-left, x right, y down); headings as seen from
the camera, 0 deg along +x, counter-clockwise (:mod:`pbpf_lab.commands`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from functools import lru_cache

import cv2
import numpy as np

from . import checks
from .errors import InputError, SettingsError
from .robot_scene import ARUCO_DICTIONARY, MARKER_CELLS, MARKER_IDS, marker_cells
from .scale import ImageScale, as_scale
from .scene import as_gray

#: Template pixels per marker cell for the refinement.
_CELL_PX = 8
#: Corner offsets, in cells, that the refinement may not exceed (else the raw corners stay).
_MAX_SHIFT_CELLS = 1.0
#: The correlation a tracked marker's pattern must reach with the frame (1 is a perfect
#: match: the frames of benchmarks/bench_robot.py reach 0.98; another marker of the
#: dictionary in its place 0.72, its black border matching).
_TRACK_CORRELATION = 0.9
#: The smallest undecoded quad matched by its pattern, px a side (4/3 px a cell): smaller
#: quads of blurred texture reach the correlation above without being a marker (measured
#: on the frames of benchmarks/bench_robot.py: up to 0.89 at 6 px, 0.85 from 8 px).
_MATCH_MIN_SIDE_PX = 8.0
#: Template pixels per marker cell where undecoded quads are compared with the pattern.
_COARSE_CELL_PX = 3
#: Undecoded quads aligned by their pattern, best correlated first.
_MATCH_TRIES = 3
#: The decoder's quad against the marker's black square on blurred frames (0.91-0.94).
_CONTOUR_GROWTH = 1.0 / 0.92


class SightingOutcome(str, Enum):
    """Whether the robot's marker was in the frame."""

    FOUND = "found"
    NOT_FOUND = "not found"


@dataclass(frozen=True)
class PoseSettings:
    """How the robot's marker is found and measured.

    Attributes
    ----------
    refine : bool
        Refine the corners by aligning the marker's pattern with the frame. Default True.
    match_undecoded : bool
        Where the decoder finds the marker's square but cannot read its bits, identify it
        by its whole pattern (:func:`match_candidates`) before searching upsampled.
        Default True.
    upsample : int
        Where the marker is not found at full resolution, search again with the frame (or
        the region round ``hint_px``) upsampled this many times; 1 for never. Default 3.
    blur_px : float
        The blur the refinement expects in the frame (optics and pixels, Gaussian sigma),
        px. Default 1.0.
    marker_side_m : float
        Side of the marker's black square as printed, m. Default 0.036.
    chassis_radius_m : float
        Radius of the robot's footprint seen from above, m: the disk :func:`without_robot`
        fills, and the robot radius of the safety checks. Default 0.03.
    mask_margin_m : float
        Added to the chassis' radius where it is filled, m: the blur round its edge and the
        pose's error. Default 0.006 (about 2 px at the paper's scale).
    """

    refine: bool = True
    match_undecoded: bool = True
    upsample: int = 3
    blur_px: float = 1.0
    marker_side_m: float = 0.036
    chassis_radius_m: float = 0.03
    mask_margin_m: float = 0.006

    def __post_init__(self) -> None:
        """Check every setting's range."""
        checks.setting(self, "refine", checks.boolean)
        checks.setting(self, "match_undecoded", checks.boolean)
        checks.setting(self, "upsample", checks.integer, lo=1, hi=4)
        checks.setting(self, "blur_px", checks.in_range, 0.1, 5.0)
        checks.setting(self, "marker_side_m", checks.in_range, 0.005, 1.0)
        checks.setting(self, "chassis_radius_m", checks.in_range, 0.005, 1.0)
        checks.setting(self, "mask_margin_m", checks.in_range, 0.0, 0.5)


@dataclass(frozen=True, eq=False)
class RobotPose:
    """The robot's pose as the camera measured it.

    Attributes
    ----------
    x_m, y_m : float
        The marker's centre on the floor, m (image frame, or the calibrated floor's).
    heading_deg : float
        The robot's heading, deg, CCW from +x as seen from the camera, in (-180, 180].
    marker_id : int
    corners_px : ndarray, shape (4, 2)
        The marker's corners in the frame, px (top-left, top-right, bottom-right,
        bottom-left as printed), refined where ``refined``.
    raw_corners_px : ndarray, shape (4, 2)
        The corners as ``cv2.aruco`` gave them (tracked: as predicted).
    refined : bool
        Whether the refinement was used.
    side_px : float
        The marker's mean side in the frame, px.
    floor : str
        What the metres are measured on: ``"image scale"`` or ``"calibrated floor"``.
    source : str
        ``"detected"`` (decoded by ``cv2.aruco``) or ``"tracked"`` (its pattern aligned from
        a predicted pose).
    """

    x_m: float
    y_m: float
    heading_deg: float
    marker_id: int
    corners_px: np.ndarray = field(repr=False)
    raw_corners_px: np.ndarray = field(repr=False)
    refined: bool = True
    side_px: float = 0.0
    floor: str = "image scale"
    source: str = "detected"

    @property
    def centre_px(self) -> tuple[float, float]:
        """The marker's centre in the frame (diagonals' intersection), px."""
        c = _centre(self.corners_px)
        return (float(c[0]), float(c[1]))

    @property
    def pose_m(self) -> tuple[float, float, float]:
        """``(x_m, y_m, heading_deg)``."""
        return (self.x_m, self.y_m, self.heading_deg)

    def to_dict(self) -> dict:
        """JSON-ready form: ``x_m, y_m, heading_deg, marker_id`` and how they were had."""
        return {
            "x_m": self.x_m,
            "y_m": self.y_m,
            "heading_deg": self.heading_deg,
            "marker_id": self.marker_id,
            "dictionary": ARUCO_DICTIONARY,
            "centre_px": list(self.centre_px),
            "corners_px": self.corners_px.tolist(),
            "refined": self.refined,
            "floor": self.floor,
            "source": self.source,
        }


@dataclass(frozen=True, eq=False)
class Sighting:
    """What :func:`find_robot` saw: the robot's pose, or why there is none.

    Attributes
    ----------
    outcome : SightingOutcome
    reason : str
        A sentence: where the robot is, or that its marker is not in the frame (and which
        markers are).
    pose : RobotPose or None
    marker_id : int
        The marker looked for.
    others : tuple of int
        Ids of the other ``DICT_4X4_50`` markers in the frame.
    """

    outcome: SightingOutcome
    reason: str
    pose: RobotPose | None
    marker_id: int
    others: tuple[int, ...] = ()

    @property
    def found(self) -> bool:
        """Whether the marker was in the frame."""
        return self.outcome is SightingOutcome.FOUND

    def to_dict(self) -> dict | None:
        """The pose's :meth:`RobotPose.to_dict`, or None without a robot."""
        return None if self.pose is None else self.pose.to_dict()


def _check_marker_id(marker_id) -> int:
    return checks.integer("marker_id", marker_id, lo=0, hi=len(MARKER_IDS) - 1, error=InputError)


@lru_cache(maxsize=1)
def _detector() -> cv2.aruco.ArucoDetector:
    # Built once per process: the detector keeps no state between frames.
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTIONARY))
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE  # refined here
    # A marker of 2-3 px per cell: its bits read from the middle of each cell (a third of it
    # ignored at each side, 8 samples a cell) and its outline allowed 5 % of its perimeter;
    # with OpenCV's defaults (0.13, 4, 3 %) 15 % of such markers were found, with these 75 %
    # (measured on the frames of benchmarks/bench_robot.py).
    p.perspectiveRemoveIgnoredMarginPerCell = 0.3
    p.perspectiveRemovePixelPerCell = 8
    p.polygonalApproxAccuracyRate = 0.05
    return cv2.aruco.ArucoDetector(d, p)


def _aruco(gray8: np.ndarray) -> dict[int, np.ndarray]:
    return _aruco_and_candidates(gray8)[0]


def _aruco_and_candidates(gray8: np.ndarray) -> tuple[dict[int, np.ndarray], list[np.ndarray]]:
    # The decoded markers, and the quads the decoder found but could not read.
    corners, ids, rejected = _detector().detectMarkers(gray8)
    out: dict[int, np.ndarray] = {}
    if ids is not None:
        for c, i in zip(corners, ids.ravel(), strict=True):
            out.setdefault(int(i), np.asarray(c, dtype=np.float64).reshape(4, 2))
    return out, [np.asarray(c, dtype=np.float64).reshape(4, 2) for c in rejected]


def match_candidates(
    image: np.ndarray,
    candidates_px,
    marker_id: int,
    blur_px: float = 1.0,
    tries: int = _MATCH_TRIES,
) -> np.ndarray | None:
    """The marker among quads the decoder found but could not read, by its whole pattern.

    Each quad of at least ``_MATCH_MIN_SIDE_PX`` a side is sampled in the marker's frame and
    correlated with the marker's (blurred) pattern in its four rotations; the ``tries`` best
    are aligned with the frame (:func:`refine_corners`) and the first to reach the tracking's
    correlation is the marker: its corners, top-left first as printed. None where none does.
    A blur the bits cannot be thresholded through (a frame resampled in perspective, or a
    softer lens) leaves the pattern's correlation high: 0.97 for this marker against at most
    0.85 for any other quad of the frames of ``benchmarks/bench_robot.py``.
    """
    img = np.asarray(image, dtype=np.float32)
    if img.max() > 1.5:  # 8-bit
        img = (img / 255.0).astype(np.float32)
    scored = []
    for q in candidates_px:
        q = np.asarray(q, dtype=np.float64).reshape(4, 2)
        side = float(np.mean(np.hypot(*(q - np.roll(q, -1, axis=0)).T)))
        if side < _MATCH_MIN_SIDE_PX:
            continue
        # The quad traced by the decoder lies inside the blurred border: grown to its edge.
        c = q.mean(axis=0)
        q = c + (q - c) * _CONTOUR_GROWTH
        turns, src = _coarse_templates(marker_id, round(blur_px * MARKER_CELLS / side, 1))
        patch = cv2.warpPerspective(
            img,
            cv2.getPerspectiveTransform(src, q.astype(np.float32)),
            turns.shape[1:][::-1],
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        )
        patch = patch - patch.mean()
        norm = float(np.sqrt((patch * patch).sum()))
        if norm == 0:
            continue
        rho = turns.reshape(4, -1) @ patch.ravel() / norm
        # The printed top-left at q[r]: the patch shows the pattern turned r quarters
        # clockwise.
        scored += [(float(rho[r]), np.roll(q, -r, axis=0)) for r in range(4)]
    scored.sort(key=lambda a: -a[0])
    for _, q in scored[:tries]:
        out = refine_corners(img, q, marker_id, blur_px, _TRACK_CORRELATION)
        if out is not None:
            return out
    return None


@lru_cache(maxsize=256)
def _coarse_templates(marker_id: int, blur_cells: float) -> tuple[np.ndarray, np.ndarray]:
    # The marker's pattern at _COARSE_CELL_PX a cell (enough to tell markers apart), zero
    # mean and unit norm, turned 0-3 quarters clockwise; and its corners (as _template's).
    cells = np.pad(marker_cells(marker_id), 1, constant_values=1.0)
    t = np.kron(cells, np.ones((_COARSE_CELL_PX, _COARSE_CELL_PX))).astype(np.float32)
    t = np.asarray(cv2.GaussianBlur(t, (0, 0), max(blur_cells, 0.05) * _COARSE_CELL_PX))
    t -= t.mean()
    t /= np.sqrt((t * t).sum())
    turns = np.stack([np.rot90(t, -r) for r in range(4)])
    turns.setflags(write=False)
    a, b = _COARSE_CELL_PX - 0.5, (MARKER_CELLS + 1) * _COARSE_CELL_PX - 0.5
    return turns, np.array([[a, a], [b, a], [b, b], [a, b]], dtype=np.float32)


def _uint8(image) -> np.ndarray:
    img = np.asarray(image)
    return img if img.dtype == np.uint8 else np.rint(np.clip(img, 0, 1) * 255).astype(np.uint8)


def detect_markers(
    image: np.ndarray,
    upsample: int = 1,
    hint_px: tuple[float, float] | None = None,
    roi_px: float = 80.0,
) -> dict[int, np.ndarray]:
    """``DICT_4X4_50`` markers in a gray frame: id → corners (4, 2) in px, as ``cv2.aruco``
    gives them (top-left first, clockwise as printed).

    With ``upsample > 1`` the frame (or, with ``hint_px``, a square of ``roi_px`` round the
    hint) is searched upsampled, and the corners mapped back to the frame's pixels.
    """
    upsample = checks.integer("upsample", upsample, lo=1, hi=8)
    roi_px = checks.positive("roi_px", roi_px)
    gray8 = _uint8(image)
    if upsample <= 1:
        return _aruco(gray8)
    x0 = y0 = 0
    if hint_px is not None:
        h, w = gray8.shape
        half = roi_px / 2
        x0 = int(np.clip(round(hint_px[0] - half), 0, max(w - 1, 0)))
        y0 = int(np.clip(round(hint_px[1] - half), 0, max(h - 1, 0)))
        gray8 = gray8[y0 : int(min(h, y0 + roi_px)), x0 : int(min(w, x0 + roi_px))]
    if gray8.size == 0:
        return {}
    big = cv2.resize(gray8, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
    # Pixel centres at integers: a big pixel's centre i is at (i + 0.5) / k - 0.5 small.
    return {
        i: (c + 0.5) / upsample - 0.5 + np.array([x0, y0], dtype=float)
        for i, c in _aruco(big).items()
    }


def _template(marker_id: int, blur_cells: float) -> tuple[np.ndarray, np.ndarray]:
    # The marker with a one-cell light rim, _CELL_PX template px per cell, blurred as the
    # frame is; and its four corners in template px (pixel centres at integers).
    cells = np.pad(marker_cells(marker_id), 1, constant_values=1.0)
    t: np.ndarray = np.kron(cells, np.ones((_CELL_PX, _CELL_PX))).astype(np.float32)
    if blur_cells > 0:
        t = np.asarray(cv2.GaussianBlur(t, (0, 0), blur_cells * _CELL_PX))
    a, b = _CELL_PX - 0.5, (MARKER_CELLS + 1) * _CELL_PX - 0.5
    return t, np.array([[a, a], [b, a], [b, b], [a, b]], dtype=np.float32)


def refine_corners(
    image: np.ndarray,
    corners_px: np.ndarray,
    marker_id: int,
    blur_px: float = 1.0,
    min_correlation: float = 0.0,
) -> np.ndarray | None:
    """The marker's corners refined by aligning its known pattern with the frame.

    Enhanced correlation (``cv2.findTransformECC``) over a homography, started from
    ``corners_px``; it is invariant to the marker's contrast and brightness. None where the
    alignment does not converge, ends below ``min_correlation`` (the pattern is not this
    marker's, or not there) or moves a corner by more than a cell.
    """
    q = np.asarray(corners_px, dtype=np.float64).reshape(4, 2)
    side = float(np.mean(np.hypot(*(q - np.roll(q, -1, axis=0)).T)))
    cell_px = side / MARKER_CELLS
    if not cell_px > 0.5:
        return None
    tmpl, src = _template(marker_id, blur_px / cell_px)
    img = np.asarray(image, dtype=np.float32)
    if img.max() > 1.5:  # 8-bit
        img = (img / 255.0).astype(np.float32)
    warp = cv2.getPerspectiveTransform(src, q.astype(np.float32)).astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-6)
    try:
        # (OpenCV's stubs want a mask array where None means no mask.)
        rho, warp = cv2.findTransformECC(  # type: ignore[call-overload]
            tmpl, img, warp, cv2.MOTION_HOMOGRAPHY, criteria, None, 1
        )
    except cv2.error:
        return None
    out = cv2.perspectiveTransform(src[None].astype(np.float64), warp.astype(np.float64))[0]
    if (
        not np.all(np.isfinite(out))
        or rho < min_correlation
        or np.hypot(*(out - q).T).max() > _MAX_SHIFT_CELLS * cell_px
    ):
        return None
    return out


def predict_corners(
    prior: RobotPose, expected_m: tuple[float, float, float], to_floor=None
) -> np.ndarray:
    """Where the marker's corners should be (px) once the robot has moved from ``prior`` to
    ``expected_m`` = ``(x_m, y_m, heading_deg)``: the prior's corners moved rigidly on the
    floor and brought back to the frame by the affine map that fits the prior's four
    corners (exact for the image's scale, to first order for a camera model).
    """
    mapping, _ = floor_mapping(to_floor)
    q_px = prior.corners_px
    q_m = np.asarray(mapping(q_px), dtype=np.float64).reshape(4, 2)
    a = math.radians(expected_m[2] - prior.heading_deg)
    # A CCW turn as seen from the camera, in coordinates whose y runs down.
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    c0 = np.array([prior.x_m, prior.y_m])
    moved = (q_m - c0) @ rot.T + np.asarray(expected_m[:2], dtype=float)
    design = np.hstack([q_m, np.ones((4, 1))])
    affine, *_ = np.linalg.lstsq(design, q_px, rcond=None)
    return np.hstack([moved, np.ones((4, 1))]) @ affine


def marker_corners_m(
    pose_m: tuple[float, float, float], marker_side_m: float = 0.036
) -> np.ndarray:
    """The corners of a marker mounted as docs/robot.md says, on a robot at ``pose_m`` =
    ``(x_m, y_m, heading_deg)``: top-left, top-right, bottom-right, bottom-left as printed,
    the top edge toward the heading. Shape (4, 2), m.

    Examples
    --------
    >>> marker_corners_m((0.0, 0.0, 90.0), 2.0).round(9).tolist()   # heading up the image
    [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
    """
    x, y, h = pose_m
    marker_side_m = checks.in_range("marker_side_m", marker_side_m, 0.0, 1e8)
    a = math.radians(h)
    f = np.array([math.cos(a), -math.sin(a)])  # forward, y down
    r = np.array([-f[1], f[0]])  # the printed marker's right
    c, k = np.array([x, y], dtype=float), marker_side_m / 2
    return np.array([c + k * (f - r), c + k * (f + r), c - k * (f - r), c - k * (f + r)])


def _centre(q: np.ndarray) -> np.ndarray:
    # Intersection of the diagonals q0-q2 and q1-q3: a square's centre under any homography.
    d1, d2 = q[2] - q[0], q[3] - q[1]
    m = np.array([d1, -d2]).T
    if abs(np.linalg.det(m)) < 1e-12:
        return q.mean(axis=0)
    s = np.linalg.solve(m, q[1] - q[0])[0]
    return q[0] + s * d1


def _heading_deg(q: np.ndarray) -> float:
    # From the middle of the bottom edge to the middle of the top edge, y down.
    top, bottom = (q[0] + q[1]) / 2, (q[2] + q[3]) / 2
    v = top - bottom
    h = math.degrees(math.atan2(-v[1], v[0]))
    return 180.0 if h == -180.0 else h


FloorMap = Callable[[np.ndarray], np.ndarray]


def floor_mapping(to_floor) -> tuple[FloorMap, str]:
    """The pixel-to-floor mapping of ``to_floor`` and its name.

    ``to_floor`` is a scale (m/px, an :class:`~pbpf_lab.scale.ImageScale`, None for the
    default), an object with a ``pixels_to_floor_m(points_px)`` method (a camera model), or
    a function of an (n, 2) array of px returning (n, 2) m.
    """
    if to_floor is None or isinstance(to_floor, (int, float, ImageScale)):
        s = as_scale(to_floor).metres_per_px
        return (lambda p: np.asarray(p, dtype=float) * s), "image scale"
    method = getattr(to_floor, "pixels_to_floor_m", None)
    if callable(method):
        return method, "calibrated floor"
    if callable(to_floor):
        return to_floor, "calibrated floor"
    raise SettingsError(
        "to_floor must be a scale, a camera model (pixels_to_floor_m) or a function of "
        f"pixel points, got {type(to_floor).__name__}"
    )


def pose_from_corners(
    corners_px: np.ndarray,
    marker_id: int,
    to_floor=None,
    raw_corners_px=None,
    refined: bool = False,
    source: str = "detected",
) -> RobotPose:
    """The robot's pose from its marker's corners (px): mapped to the floor, the centre the
    diagonals' intersection, the heading from the bottom edge's middle to the top edge's.

    Examples
    --------
    >>> q = [(10, 10), (20, 10), (20, 20), (10, 20)]     # upright: the top edge up
    >>> p = pose_from_corners(q, 0, to_floor=0.01)
    >>> round(p.x_m, 6), round(p.y_m, 6), p.heading_deg
    (0.15, 0.15, 90.0)
    """
    q = np.asarray(corners_px, dtype=np.float64).reshape(4, 2)
    mapping, name = floor_mapping(to_floor)
    qm = np.asarray(mapping(q), dtype=np.float64).reshape(4, 2)
    c = _centre(qm)
    side = float(np.mean(np.hypot(*(q - np.roll(q, -1, axis=0)).T)))
    return RobotPose(
        x_m=float(c[0]),
        y_m=float(c[1]),
        heading_deg=_heading_deg(qm),
        marker_id=int(marker_id),
        corners_px=q,
        raw_corners_px=q if raw_corners_px is None else np.asarray(raw_corners_px, float),
        refined=refined,
        side_px=side,
        floor=name,
        source=source,
    )


def find_robot(
    image,
    marker_id: int = 0,
    *,
    to_floor=None,
    settings: PoseSettings = PoseSettings(),
    prior: RobotPose | None = None,
    expected_m: tuple[float, float, float] | None = None,
) -> Sighting:
    """Find the robot's marker in a frame and measure its pose.

    Parameters
    ----------
    image : ndarray
        The overhead frame, gray (float in [0, 1] or 8-bit) or colour.
    marker_id : int
        The robot's marker in ``DICT_4X4_50`` (0-49).
    to_floor : float, ImageScale, camera model or callable, optional
        Pixel-to-floor mapping (:func:`floor_mapping`). Default: the paper's scale.
    settings : PoseSettings
        Refinement and upsampling.
    prior : RobotPose, optional
        The robot's last pose. Given, the marker is first tracked: its pattern aligned with
        the frame from where ``expected_m`` (default: the prior pose) puts it, which needs
        no decoding of its bits, then searched for near there.
    expected_m : (float, float, float), optional
        Where the robot should be now (the prior pose moved by the commands since), m, m,
        deg.

    Returns
    -------
    Sighting
        ``found`` with the pose, or ``not found`` with the ids of any other markers seen.

    Examples
    --------
    >>> from pbpf_lab.robot_scene import FrameRenderer
    >>> frame = FrameRenderer([], shape=(240, 320)).render((0.4, 0.3, 30.0), rng=0)
    >>> s = find_robot(frame, 0, to_floor=1.74 / 640)
    >>> s.outcome.value, abs(s.pose.x_m - 0.4) < 0.003, abs(s.pose.heading_deg - 30) < 2
    ('found', True, True)
    """
    marker_id = _check_marker_id(marker_id)
    if not isinstance(settings, PoseSettings):
        raise SettingsError("settings must be a PoseSettings")
    gray = as_gray(image)
    hint = None
    if prior is not None:
        guess = predict_corners(prior, expected_m or prior.pose_m, to_floor)
        tracked = refine_corners(gray, guess, marker_id, settings.blur_px, _TRACK_CORRELATION)
        if tracked is not None:
            pose = pose_from_corners(tracked, marker_id, to_floor, guess, True, "tracked")
            return _found(pose, ())
        hint = tuple(_centre(guess))
    found = _search(gray, marker_id, settings, hint)
    others = tuple(sorted(i for i in found if i != marker_id))
    if marker_id not in found:
        seen = ""
        if others:
            ids = ", ".join(map(str, others))
            seen = f"; marker {ids} is" if len(others) == 1 else f"; markers {ids} are"
        return Sighting(
            SightingOutcome.NOT_FOUND,
            f"no robot: marker {marker_id} ({ARUCO_DICTIONARY}) is not in the frame{seen}",
            None,
            marker_id,
            others,
        )
    return _found(_measure(gray, found[marker_id], marker_id, to_floor, settings), others)


def _search(gray, marker_id: int, settings: PoseSettings, hint) -> dict[int, np.ndarray]:
    # Near the prediction first (a small region upsampled: fast), then the whole frame, its
    # undecoded quads matched by the marker's pattern, then the whole frame upsampled.
    k = settings.upsample
    found = detect_markers(gray, k, hint) if hint is not None and k > 1 else {}
    if marker_id not in found:
        decoded, undecoded = _aruco_and_candidates(_uint8(gray))
        found = {**decoded, **found}
        if marker_id not in found and settings.match_undecoded:
            q = match_candidates(gray, undecoded, marker_id, settings.blur_px)
            if q is not None:
                found[marker_id] = q
    if marker_id not in found and k > 1:
        found = {**detect_markers(gray, k), **found}
    return found


def _measure(gray, raw, marker_id: int, to_floor, settings: PoseSettings) -> RobotPose:
    corners = None
    if settings.refine:
        corners = refine_corners(gray, raw, marker_id, settings.blur_px, _TRACK_CORRELATION)
        if corners is None and settings.upsample > 1:
            # Corners too rough to start the alignment from: read them again upsampled.
            again = detect_markers(gray, settings.upsample, tuple(_centre(raw)))
            if marker_id in again:
                raw = again[marker_id]
                corners = refine_corners(gray, raw, marker_id, settings.blur_px, _TRACK_CORRELATION)
    return pose_from_corners(
        raw if corners is None else corners, marker_id, to_floor, raw, corners is not None
    )


def _found(pose: RobotPose, others: tuple[int, ...]) -> Sighting:
    return Sighting(
        SightingOutcome.FOUND,
        f"robot (marker {pose.marker_id}) at ({pose.x_m:.3f}, {pose.y_m:.3f}) m, heading "
        f"{pose.heading_deg:.1f} deg",
        pose,
        pose.marker_id,
        others,
    )


def chassis_radius_px(pose: RobotPose, settings: PoseSettings = PoseSettings()) -> float:
    """The chassis' radius in the frame, px, from the marker's apparent size: the masked
    disk needs no scale or calibration.
    """
    return pose.side_px * settings.chassis_radius_m / settings.marker_side_m


def without_robot(
    image, pose: RobotPose | None, settings: PoseSettings = PoseSettings()
) -> np.ndarray:
    """The frame with the robot's chassis (its disk and ``mask_margin_m``) filled in from
    the floor round it (``cv2.inpaint``), so the obstacle detector never takes the robot
    for an obstacle. Without a pose, the gray frame unchanged.

    Returns a float32 gray copy.
    """
    gray = np.array(as_gray(image), dtype=np.float32)
    if pose is None:
        return gray
    cx, cy = pose.centre_px
    r = chassis_radius_px(pose, settings) * (1 + settings.mask_margin_m / settings.chassis_radius_m)
    mask = np.zeros(gray.shape, np.uint8)
    cv2.circle(mask, (round(cx * 16), round(cy * 16)), round(r * 16), 255, -1, cv2.LINE_8, 4)
    return cv2.inpaint(gray, mask, 3, cv2.INPAINT_TELEA)


def detect_with_robot(image, marker_id: int, *, pose_settings: PoseSettings = PoseSettings(), **kw):
    """Obstacles and robot from one frame: the robot found (:func:`find_robot`), its chassis
    filled from the floor round it (:func:`without_robot`), the obstacles detected on the
    rest (:func:`pbpf_lab.detection.detect`, with ``kw``; ``pose_settings`` for the
    robot), the pose in metres on the
    detection's scale (which the obstacles may have measured).

    Returns
    -------
    (Detection, Sighting)

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.robot_scene import FrameRenderer
    >>> m = paper_map("map4")
    >>> frame = FrameRenderer(m.truth_px, seed=1).render((0.3, 0.7, 0.0), rng=0)
    >>> d, robot = detect_with_robot(frame, 0)
    >>> d.n_obstacles == len(m.truth_px), robot.found
    (True, True)
    """
    import dataclasses
    import os

    from .detection import detect
    from .scene import load_image

    frame = load_image(image)
    sight = find_robot(frame, marker_id, to_floor=1.0, settings=pose_settings)
    d = detect(without_robot(frame, sight.pose, pose_settings), **kw)
    if isinstance(image, (str, os.PathLike)):
        d = dataclasses.replace(d, image_path=str(image))
    if sight.pose is not None:
        p = sight.pose
        pose = pose_from_corners(p.corners_px, marker_id, d.scale, p.raw_corners_px, p.refined)
        sight = _found(pose, sight.others)
    return d, sight
