"""Where the floor lies in the picture: a plane homography from the camera's pixels to floor
metres (obstacles found in pixels are placed on it by :mod:`pbpf_lab.floor_detection`).

A flat floor seen through a pinhole camera is a projective image of the plane: an ideal
(undistorted) pixel ``(u, v)`` and the floor point ``(x, y)`` it sees are related by a 3 x 3
homography ``H``, ``(x, y, 1) ~ H (u, v, 1)`` (Hartley and Zisserman, *Multiple View
Geometry*, §4.1). :class:`FloorMap` holds ``H`` and, when the lens is known, the
:class:`~pbpf_lab.camera.CameraModel` that turns pixels of the frame as taken into ideal ones
first; without it the lens is taken as distortion-free. ``H`` is had

- from four or more pixels with their floor positions (:meth:`FloorMap.from_points`: measured
  with a tape, clicked in the detection widget, or the corners of printed ArUco markers,
  :mod:`pbpf_lab.markers`), fitted by ``cv2.findHomography`` (least squares over all points);
- from a known pose of the camera over the floor (:meth:`FloorMap.from_pose`):
  ``H⁻¹ = K [r1 r2 t]``;
- from one scale for the whole frame (:meth:`FloorMap.from_scale`, ``H = diag(s, s, 1)``), what
  the library does without a calibration.

The map is vectorised both ways (:meth:`FloorMap.to_floor`, :meth:`FloorMap.to_pixels`: an
``(n, 2)`` array in, an ``(n, 2)`` array out). A detected circle ``(x_px, y_px, r_px)`` goes to
the floor as its centre's image and, for the radius, the disk of the same floor *area* as the
circle's footprint (32 points of its edge mapped; :meth:`FloorMap.circles_to_floor`): under a
tilt the footprint is an ellipse and its area is what a radius can keep;
:func:`pbpf_lab.floor_detection.locate` does this for a whole detection. The largest
rectangle ``[0, W] x [0, H]`` from the floor's origin that the camera sees bounds the
planner's workspace (:meth:`FloorMap.bounds_m`, unless bounds are given).

The floor frame is the one the points are given in; the planner's conventions (x to the right,
y down as the camera sees it, origin at the workspace's upper-left corner) make its figures
read like the camera's picture.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from . import checks
from .camera import CameraModel, read_json
from .errors import CalibrationError
from .workspace import MAX_EXTENT_M, check_scale

if TYPE_CHECKING:
    pass

#: How a floor map was had (:attr:`FloorMap.source`).
FLOOR_SOURCES = ("scale", "floor points", "clicked points", "markers", "pose")
#: Points of a circle's edge mapped to the floor for its radius there.
CIRCLE_SAMPLES = 32
#: Largest floor points file read, bytes.
MAX_POINTS_FILE_BYTES = 1 << 20
#: Most floor points accepted.
MAX_POINTS = 10_000
#: A point set whose homography is less determined than this (the ratio of the DLT system's
#: two smallest singular values, normalised coordinates) is degenerate: three of four points
#: in a line, or all of them.
DEGENERATE = 1e-6
#: Cells per side of the grid on which the view's largest rectangle is found.
BOUNDS_GRID = 400
#: Widening of the radius range the floor implies, each way (the detector's own radii wander
#: by a few per cent around the edge's true one).
RADIUS_MARGIN = 0.04


def _homogeneous(h: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = p @ h[:, :2].T + h[:, 2]
    return q[:, :2] / q[:, 2:3], q[:, 2]


def _dlt_conditioning(src: np.ndarray, dst: np.ndarray) -> float:
    """Ratio of the two smallest singular values of the normalised DLT system: near 0 when the
    points do not fix one homography.
    """

    def normalise(p):
        c = p - p.mean(0)
        s = math.sqrt(2) / max(float(np.sqrt((c**2).sum(1)).mean()), 1e-300)
        return c * s

    a, b = normalise(src), normalise(dst)
    rows = []
    for (x, y), (u, v) in zip(a, b, strict=True):
        rows.append([-x, -y, -1, 0, 0, 0, u * x, u * y, u])
        rows.append([0, 0, 0, -x, -y, -1, v * x, v * y, v])
    sv = np.linalg.svd(np.asarray(rows), compute_uv=False)
    if len(sv) < 9:  # fewer than 9 rows: 4 points give 8; the null space is sv's 9th, 0
        sv = np.concatenate([sv, np.zeros(9 - len(sv))])
    return float(sv[-2] / sv[0])


def parse_floor_points(data: object, source: str = "floor points") -> np.ndarray:
    """Floor points as an ``(n, 4)`` array of ``[u_px, v_px, x_m, y_m]``, checked.

    Raises
    ------
    CalibrationError
        Not a list of four numbers per point, a NaN or infinite value, fewer than 4 points.
    """
    try:
        p = np.array(data, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CalibrationError(
            f"{source}: must be a list of [u_px, v_px, x_m, y_m] numbers"
        ) from None
    if p.ndim != 2 or p.shape[1] != 4:
        raise CalibrationError(
            f"{source}: must be a list of [u_px, v_px, x_m, y_m], got shape {p.shape}"
        )
    if not np.all(np.isfinite(p)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(p), axis=1))[0])
        raise CalibrationError(f"{source}: point {bad + 1} holds NaN or infinite values")
    if len(p) < 4:
        raise CalibrationError(
            f"{source}: {len(p)} points, and the floor's homography needs at least 4"
        )
    if len(p) > MAX_POINTS:
        raise CalibrationError(f"{source}: more than {MAX_POINTS} points")
    if np.abs(p[:, 2:]).max() > MAX_EXTENT_M or np.abs(p[:, :2]).max() > 1e6:
        raise CalibrationError(f"{source}: a coordinate is out of any workspace's range")
    return p


def read_floor_points(path: str | os.PathLike) -> np.ndarray:
    """Read a floor points file: a JSON list of ``[u_px, v_px, x_m, y_m]`` (pixels of the
    frame as taken, before any undistortion), as :func:`parse_floor_points` checks it.
    """
    data = read_json(path, MAX_POINTS_FILE_BYTES, "floor points")
    if isinstance(data, dict) and "points" in data:
        data = data["points"]
    return parse_floor_points(data, f"floor points {os.fsdecode(path)}")


def parse_bounds(value) -> tuple[float, float]:
    """``(W, H)`` m from a pair or ``"W,H"``, each finite and > 0."""
    parts: Any = value.split(",") if isinstance(value, str) else value
    try:
        w, h = parts
    except (TypeError, ValueError):
        raise CalibrationError(f"floor bounds must be W,H in metres, got {value!r}") from None
    return (
        checks.in_range("floor bounds width (m)", w, 1e-3, MAX_EXTENT_M, CalibrationError),
        checks.in_range("floor bounds height (m)", h, 1e-3, MAX_EXTENT_M, CalibrationError),
    )


@dataclass(frozen=True, eq=False)
class FloorMap:
    """Pixels of the frame ↔ floor metres, for frames of one size.

    Parameters
    ----------
    homography : array_like, shape (3, 3)
        Ideal (undistorted) pixels → floor metres, homogeneous.
    image_size : (int, int)
        ``(width, height)`` of the frames, px.
    camera : CameraModel, optional
        The lens; None: taken as without distortion.
    source : str
        One of :data:`FLOOR_SOURCES`.
    detail : str
        A sentence saying how it was had.
    points : ndarray, shape (n, 4)
        The ``[u_px, v_px, x_m, y_m]`` it was fitted to (empty when none).
    marker_quads_px : ndarray, shape (k, 4, 2)
        Printed markers found in the frame, their corners in px (detections on them are no
        obstacles).
    fixed_bounds : (float, float) or None
        ``(width_m, height_m)`` of the workspace when the map sets them itself (one scale:
        the frame's footprint as the library has always had it).
    undone : CameraModel, optional
        The lens already undone in the frames this map takes (:meth:`undistorted`): their
        pixels are ideal ones, and ``camera`` is None.

    Examples
    --------
    Four marks on the floor of a slightly tilted view, 1 m apart:

    >>> pts = [[100, 80, 0, 0], [540, 90, 1, 0], [560, 420, 1, 1], [90, 400, 0, 1]]
    >>> fm = FloorMap.from_points(pts, (640, 480))
    >>> (np.round(fm.to_floor([[100, 80], [560, 420]]), 6) + 0.0).tolist()
    [[0.0, 0.0], [1.0, 1.0]]
    >>> np.round(fm.to_pixels([[1.0, 0.0]]), 6).tolist()
    [[540.0, 90.0]]
    """

    homography: np.ndarray
    image_size: tuple[int, int]
    camera: CameraModel | None = None
    source: str = "floor points"
    detail: str = ""
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    marker_quads_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 2)))
    fixed_bounds: tuple[float, float] | None = None
    undone: CameraModel | None = None
    _inverse: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Check the homography and the size; keep its inverse."""
        h = np.array(self.homography, dtype=np.float64)
        if h.shape != (3, 3) or not np.all(np.isfinite(h)):
            raise CalibrationError("the floor homography must be a finite 3 x 3 matrix")
        if abs(np.linalg.det(h)) < 1e-300:
            raise CalibrationError("the floor homography is singular")
        h = h / h[2, 2] if abs(h[2, 2]) > 1e-12 else h
        hinv = np.linalg.inv(h)
        for a in (h, hinv):
            a.setflags(write=False)
        object.__setattr__(self, "homography", h)
        object.__setattr__(self, "_inverse", hinv)
        w, ht = (int(v) for v in self.image_size)
        object.__setattr__(self, "image_size", (w, ht))
        checks.setting(self, "source", checks.one_of, FLOOR_SOURCES, CalibrationError)
        for name in ("camera", "undone"):
            cam = getattr(self, name)
            if cam is not None:
                if not isinstance(cam, CameraModel):
                    raise CalibrationError(f"{name} must be a CameraModel")
                object.__setattr__(self, name, cam.for_image_size((w, ht)))
        for name, shape in (("points", (-1, 4)), ("marker_quads_px", (-1, 4, 2))):
            a = np.array(getattr(self, name), dtype=np.float64).reshape(shape)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.horizon_in_view:
            raise CalibrationError(
                "these points put the horizon inside the picture (the floor they describe "
                "runs off to infinity in view): check their order and floor positions"
            )

    # -- making one --------------------------------------------------------------------------

    @classmethod
    def from_points(
        cls,
        points,
        image_size: tuple[int, int],
        camera: CameraModel | None = None,
        *,
        source: str = "floor points",
        marker_quads_px=None,
    ) -> FloorMap:
        """Fit the floor to four or more ``[u_px, v_px, x_m, y_m]`` (pixels of the frame as
        taken; the lens, when given, is undone first).

        Raises
        ------
        CalibrationError
            Fewer than four points, NaN, a pixel outside the frame, or points that do not fix
            a plane's homography (three of four in a line, repeated points).
        """
        p = parse_floor_points(points, source)
        w, h = (int(v) for v in image_size)
        outside = (p[:, 0] < -0.5) | (p[:, 0] > w - 0.5) | (p[:, 1] < -0.5) | (p[:, 1] > h - 0.5)
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            raise CalibrationError(
                f"{source}: point {k + 1} at ({p[k, 0]:g}, {p[k, 1]:g}) px lies outside the "
                f"{w} x {h} px frame"
            )
        cam = None if camera is None else camera.for_image_size((w, h))
        ideal = p[:, :2] if cam is None else cam.undistort_points(p[:, :2])
        if min(_dlt_conditioning(ideal, p[:, 2:]), _dlt_conditioning(p[:, 2:], ideal)) < DEGENERATE:
            raise CalibrationError(
                f"{source}: the points do not fix the floor's plane: three of four lie on one "
                "line (or points repeat) in the picture or on the floor; spread them over "
                "the floor, e.g. its four corners"
            )
        hm, _ = cv2.findHomography(ideal, p[:, 2:], 0)
        if hm is None:
            raise CalibrationError(f"{source}: no homography fits these points")
        fm = cls(
            hm,
            (w, h),
            cam,
            source,
            "",
            p,
            marker_quads_px if marker_quads_px is not None else np.zeros((0, 4, 2)),
        )
        res = fm.residuals_m()
        lens = (
            "lens undone first"
            if cam is not None and cam.has_distortion
            else (
                "no lens model: distortion not corrected"
                if cam is None
                else "lens without distortion"
            )
        )
        fit = (
            f"RMS {1000 * float(np.sqrt(np.mean(res**2))):.1f} mm at the points "
            f"(worst {1000 * float(res.max()):.1f} mm, point {int(res.argmax()) + 1})"
            if len(p) > 4
            else "four points: an exact fit, with nothing left to check it"
        )
        object.__setattr__(
            fm, "detail", f"{source}: homography from {len(p)} points ({lens}); {fit}"
        )
        return fm

    @classmethod
    def from_scale(
        cls, metres_per_px: float, image_size: tuple[int, int], camera: CameraModel | None = None
    ) -> FloorMap:
        """One scale for the whole frame: ``x_m = s u``, ``y_m = s v`` (ideal pixels when a
        lens is given), the workspace the frame's footprint ``w s x h s``.

        Examples
        --------
        >>> fm = FloorMap.from_scale(0.005, (640, 480))
        >>> fm.to_floor([[100, 20]]).tolist(), fm.bounds_m()
        ([[0.5, 0.1]], (3.2, 2.4))
        """
        s = check_scale(metres_per_px, CalibrationError)
        w, h = (int(v) for v in image_size)
        lens = "" if camera is None else ", lens undone first"
        return cls(
            np.diag([s, s, 1.0]),
            (w, h),
            camera,
            "scale",
            f"one scale for the whole frame, {s:.6g} m/px{lens}: no floor calibration",
            fixed_bounds=(w * s, h * s),
        )

    @classmethod
    def from_pose(cls, camera: CameraModel, rvec, tvec) -> FloorMap:
        """The floor ``z = 0`` seen by ``camera`` at pose ``(rvec, tvec)`` (OpenCV's: a floor
        point ``X`` is at ``R X + t`` in the camera's frame, ``R`` the Rodrigues rotation of
        ``rvec``; metres).
        """
        r, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))
        t = np.asarray(tvec, dtype=np.float64).reshape(3)
        floor_to_ideal = camera.camera_matrix @ np.column_stack([r[:, 0], r[:, 1], t])
        return cls(
            np.linalg.inv(floor_to_ideal),
            camera.image_size,
            camera,
            "pose",
            "from the camera's pose over the floor",
        )

    def undistorted(self) -> FloorMap:
        """The same floor for frames whose lens is undone (:meth:`CameraModel.undistort_image
        <pbpf_lab.camera.CameraModel.undistort_image>`): ideal pixels in, the same metres
        out. Its points and markers are moved to the ideal pixels too.

        Examples
        --------
        >>> cam = CameraModel([[300, 0, 159.5], [0, 300, 119.5], [0, 0, 1]], [-0.2, 0, 0, 0, 0],
        ...                   (320, 240))
        >>> fm = FloorMap.from_scale(0.01, (320, 240), cam)
        >>> seen = [[300.0, 220.0]]
        >>> ideal = cam.undistort_points(seen)
        >>> bool(np.allclose(fm.to_floor(seen), fm.undistorted().to_floor(ideal)))
        True
        """
        cam = self.camera
        if cam is None or not cam.has_distortion:
            return self  # nothing to undo: its pixels are ideal ones already
        return self._repixelled(cam.undistort_points, camera=None, undone=cam)

    def _repixelled(self, move, camera: CameraModel | None, undone: CameraModel | None):
        # The same floor with its points' and markers' pixels moved by ``move``.
        pts = self.points.copy()
        if len(pts):
            pts[:, :2] = move(pts[:, :2])
        quads = self.marker_quads_px
        if len(quads):
            quads = move(quads.reshape(-1, 2)).reshape(-1, 4, 2)
        return FloorMap(
            self.homography,
            self.image_size,
            camera,
            self.source,
            self.detail,
            pts,
            quads,
            self.fixed_bounds,
            undone=undone,
        )

    def as_taken(self) -> FloorMap:
        """The same floor for frames as the camera takes them: :meth:`undistorted` undone
        (the lens applied again by the map), or this map when no lens was undone. A drive
        measures the robot's marker on frames as taken, with this map.

        Examples
        --------
        >>> cam = CameraModel([[300, 0, 159.5], [0, 300, 119.5], [0, 0, 1]], [-0.2, 0, 0, 0, 0],
        ...                   (320, 240))
        >>> fm = FloorMap.from_scale(0.01, (320, 240), cam)
        >>> back = fm.undistorted().as_taken()
        >>> back.camera is not None, bool(np.allclose(back.to_floor([[300, 220]]),
        ...                                           fm.to_floor([[300, 220]])))
        (True, True)
        """
        cam = self.undone
        if cam is None:
            return self
        return self._repixelled(cam.distort_points, camera=cam, undone=None)

    @property
    def lens(self) -> CameraModel | None:
        """The lens model, applied by this map (``camera``) or undone before it (``undone``)."""
        return self.camera if self.camera is not None else self.undone

    # -- the map -----------------------------------------------------------------------------

    def ideal(self, points_px) -> np.ndarray:
        """Pixels of the frame → ideal pixels (the lens undone, when known)."""
        p = _pairs(points_px)
        return p if self.camera is None else self.camera.undistort_points(p)

    def to_floor(self, points_px) -> np.ndarray:
        """Pixels of the frame as taken → floor positions, m (vectorised).

        Parameters
        ----------
        points_px : array_like, shape (n, 2)
            ``(u, v)`` px.

        Returns
        -------
        ndarray, shape (n, 2)
            ``(x, y)`` m; NaN for a pixel above the horizon (one that sees no floor).
        """
        q, wgt = _homogeneous(self.homography, self.ideal(points_px))
        q[wgt * self._floor_side <= 0] = np.nan
        return q

    def pixels_to_floor_m(self, points_px) -> np.ndarray:
        """:meth:`to_floor` by the name :func:`pbpf_lab.pose.floor_mapping` looks for: a
        floor map is a robot's ``to_floor`` as it is.
        """
        return self.to_floor(points_px)

    def to_pixels(self, points_m) -> np.ndarray:
        """Floor positions, m → pixels of the frame as taken (the lens applied), vectorised."""
        q, _ = _homogeneous(self._inverse, _pairs(points_m))
        return q if self.camera is None else self.camera.distort_points(q)

    @property
    def _floor_side(self) -> float:
        # The sign of H's third row at the frame's centre: pixels that see the floor share it.
        w, h = self.image_size
        c = np.array([[(w - 1) / 2, (h - 1) / 2]])
        c = c if self.camera is None else self.camera.undistort_points(c)
        return float(np.sign(self.homography[2, :2] @ c[0] + self.homography[2, 2]))

    @property
    def horizon_in_view(self) -> bool:
        """Whether some pixel of the frame sees no floor (the homography's horizon crosses
        the frame).
        """
        border = self.ideal(_border_px(self.image_size, 16))
        wgt = border @ self.homography[2, :2] + self.homography[2, 2]
        return bool(np.any(wgt > 0) and np.any(wgt < 0))

    def residuals_m(self) -> np.ndarray:
        """Distance between each fitted point's floor position and where the map puts its
        pixel, m.
        """
        if len(self.points) == 0:
            return np.zeros(0)
        got = self.to_floor(self.points[:, :2])
        return np.hypot(*(got - self.points[:, 2:]).T)

    def circles_to_floor(self, circles_px) -> np.ndarray:
        """Circles ``(x_px, y_px, r_px)`` of the frame → ``(x_m, y_m, r_m)`` on the floor.

        The centre is the centre pixel's floor position; the radius that of the disk with the
        area of the circle's footprint (its edge, :data:`CIRCLE_SAMPLES` points, mapped).

        Examples
        --------
        >>> FloorMap.from_scale(0.01, (64, 48)).circles_to_floor([[10, 20, 5]]).round(9).tolist()
        [[0.1, 0.2, 0.05]]
        """
        c = np.asarray(circles_px, dtype=np.float64).reshape(-1, 3)
        if len(c) == 0:
            return np.zeros((0, 3))
        hm = self.homography
        if (
            self.camera is None
            and hm[2, 0] == hm[2, 1] == hm[0, 1] == hm[1, 0] == 0
            and (hm[0, 0] == hm[1, 1])
        ):  # one scale: every column times it, as the library always had it
            return np.column_stack([c[:, :2] * hm[0, 0] + hm[:2, 2], c[:, 2] * abs(hm[0, 0])])
        n = CIRCLE_SAMPLES
        a = 2 * np.pi * np.arange(n) / n
        edge = c[:, None, :2] + c[:, None, 2:3] * np.stack([np.cos(a), np.sin(a)], -1)[None]
        centre = self.to_floor(c[:, :2])
        e = self.to_floor(edge.reshape(-1, 2)).reshape(len(c), n, 2)
        x, y = e[..., 0], e[..., 1]
        area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, axis=1))
        # The inscribed n-gon holds (n / 2π) sin(2π / n) of its circle's area.
        area /= n / (2 * np.pi) * np.sin(2 * np.pi / n)
        return np.column_stack([centre, np.sqrt(area / np.pi)])

    def jacobian(self, points_px, step_px: float = 0.5) -> np.ndarray:
        """The map's local derivative at each pixel, ``(n, 2, 2)`` m/px (central differences)."""
        p = _pairs(points_px)
        d = []
        for e in ((step_px, 0.0), (0.0, step_px)):
            d.append((self.to_floor(p + e) - self.to_floor(p - e)) / (2 * step_px))
        return np.stack(d, axis=-1)

    def metres_per_px_at(self, points_px) -> np.ndarray:
        """The local scale at each pixel, m/px: the square root of the map's area factor."""
        return np.sqrt(np.abs(np.linalg.det(self.jacobian(points_px))))

    def median_metres_per_px(self) -> float:
        """The local scale at the frame's centre, m/px (what one scale for the frame would be)."""
        w, h = self.image_size
        return float(self.metres_per_px_at([[(w - 1) / 2, (h - 1) / 2]])[0])

    def radius_range_px(
        self, radius_m: float, bounds_m: tuple[float, float] | None = None
    ) -> tuple[float, float]:
        """The radii, px, at which this camera sees a floor disk of ``radius_m``: the range a
        detector must search.

        Under a tilt or a lens the disk is seen as an ellipse; a detector fits it with the
        circle of the same area, whose radius is ``radius_m / sqrt(σ1 σ2)`` with ``σ1, σ2``
        the singular values of the map's local derivative (m/px). The range spans it over a
        17 x 13 grid, widened by :data:`RADIUS_MARGIN` each way.

        Parameters
        ----------
        radius_m : float
            The obstacles' radius on the floor, m.
        bounds_m : (float, float), optional
            Only where the frame sees the workspace ``[0, W] x [0, H]``; default: over the
            whole frame.

        Examples
        --------
        >>> FloorMap.from_scale(0.0025, (640, 480)).radius_range_px(0.05)
        (19.2, 20.8)
        """
        r = checks.positive("obstacle radius (m)", radius_m, CalibrationError)
        w, h = self.image_size
        if bounds_m is None:
            gu, gv = np.meshgrid(np.linspace(0, w - 1, 17), np.linspace(0, h - 1, 13))
            grid = np.column_stack([gu.ravel(), gv.ravel()])
        else:
            bw, bh = parse_bounds(bounds_m)
            gx, gy = np.meshgrid(np.linspace(0, bw, 17), np.linspace(0, bh, 13))
            grid = self.to_pixels(np.column_stack([gx.ravel(), gy.ravel()]))
            grid = grid[
                (grid[:, 0] >= 0)
                & (grid[:, 0] <= w - 1)
                & (grid[:, 1] >= 0)
                & (grid[:, 1] <= h - 1)
            ]
        sv = np.linalg.svd(self.jacobian(grid), compute_uv=False) if len(grid) else np.zeros((0, 2))
        sv = sv[np.all(np.isfinite(sv), axis=1)]
        if len(sv) == 0:
            raise CalibrationError("the frame sees no floor")
        # A detector fits a circle to the disk's elliptic image: the circle of its area.
        seen = r / np.sqrt(sv[:, 0] * sv[:, 1])
        lo, hi = float(seen.min()), float(seen.max())
        return (round(lo * (1 - RADIUS_MARGIN), 2), round(hi * (1 + RADIUS_MARGIN), 2))

    # -- what the camera sees of the floor ---------------------------------------------------

    def footprint_m(self, samples: int = 64) -> np.ndarray:
        """The frame's edge on the floor, a closed polygon ``(m, 2)`` in metres."""
        return self.to_floor(_border_px(self.image_size, samples))

    def bounds_m(self) -> tuple[float, float]:
        """``(width_m, height_m)`` of the largest rectangle ``[0, W] x [0, H]`` from the floor's
        origin that lies in the camera's view (one scale: the frame's footprint).

        Raises
        ------
        CalibrationError
            The floor's origin is not in view.
        """
        if self.fixed_bounds is not None:
            return self.fixed_bounds
        poly = self.footprint_m()
        if cv2.pointPolygonTest(poly.astype(np.float32).reshape(-1, 1, 2), (0.0, 0.0), False) < 0:
            lo, hi = poly.min(0), poly.max(0)
            raise CalibrationError(
                "the floor's origin (0, 0) is not in the camera's view, which spans x "
                f"{lo[0]:.3f} to {hi[0]:.3f} m and y {lo[1]:.3f} to {hi[1]:.3f} m: give the "
                "floor positions from the workspace's corner in view, or the bounds"
            )
        return _largest_origin_rectangle(poly)

    def bounds_outside_view_m(self, bounds_m: tuple[float, float]) -> float:
        """How far the rectangle ``[0, W] x [0, H]`` reaches beyond the camera's view, m (0
        when it is all in view).
        """
        w, h = bounds_m
        t = np.linspace(0, 1, 50)
        edge = np.concatenate(
            [
                np.column_stack([t * w, 0 * t]),
                np.column_stack([w + 0 * t, t * h]),
                np.column_stack([t * w, h + 0 * t]),
                np.column_stack([0 * t, t * h]),
            ]
        )
        poly = self.footprint_m().astype(np.float32).reshape(-1, 1, 2)
        d = [cv2.pointPolygonTest(poly, (float(x), float(y)), True) for x, y in edge]
        return max(0.0, -min(d))

    def rectify(
        self,
        image: np.ndarray,
        metres_per_px: float | None = None,
        region_m: tuple[float, float, float, float] | None = None,
    ) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """The floor seen from straight above: the frame resampled on a grid of the floor.

        Parameters
        ----------
        image : ndarray, shape (height, width)
            A frame of this map's size.
        metres_per_px : float, optional
            The floor grid's spacing (default: the frame's scale at its centre).
        region_m : (x0, x1, y0, y1), optional
            The floor rectangle shown (default: the footprint's bounding box).

        Returns
        -------
        floor : ndarray
            The rectified floor (float32; NaN where the camera sees no floor).
        extent : (x0, x1, y1, y0)
            The rectangle it covers, m, as matplotlib's ``imshow(extent=...)`` takes it.
        """
        img = np.asarray(image, dtype=np.float32)
        h, w = img.shape[:2]
        if (w, h) != self.image_size:
            raise CalibrationError(
                f"the frame is {w} x {h} px and the floor map is for "
                f"{self.image_size[0]} x {self.image_size[1]} px frames"
            )
        if region_m is None:
            poly = self.footprint_m()
            poly = poly[np.all(np.isfinite(poly), axis=1)]
            (x0, y0), (x1, y1) = poly.min(0), poly.max(0)
        else:
            x0, x1, y0, y1 = (float(v) for v in region_m)
        s = metres_per_px or self.median_metres_per_px()
        nx = int(np.clip(round((x1 - x0) / s), 2, 4000))
        ny = int(np.clip(round((y1 - y0) / s), 2, 4000))
        gx, gy = np.meshgrid(
            x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx, y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
        )
        px = self.to_pixels(np.column_stack([gx.ravel(), gy.ravel()])).astype(np.float32)
        maps = px.reshape(ny, nx, 2)
        out = cv2.remap(
            img,
            maps[..., 0],
            maps[..., 1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=float("nan"),
        )
        return out, (x0, x1, y1, y0)

    def render_floor(
        self,
        floor_image: np.ndarray,
        metres_per_px: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        supersample: int = 2,
        fill: float = 0.0,
    ) -> np.ndarray:
        """What the camera sees of a floor drawn top-down: the inverse of :meth:`rectify`.

        ``floor_image[i, j]`` shows the floor at ``origin_m + (j, i) * metres_per_px``; each
        frame pixel is the mean of ``supersample²`` samples of it (bilinear), and what lies
        off the drawing is ``fill``. Used to render tilted and distorted frames.
        """
        floor = np.asarray(floor_image, dtype=np.float32)
        w, h = self.image_size
        k = checks.integer("supersample", supersample, 1, 8, CalibrationError)
        s = checks.positive("metres_per_px", metres_per_px, CalibrationError)
        su = (np.arange(w * k) + 0.5) / k - 0.5
        sv = (np.arange(h * k) + 0.5) / k - 0.5
        gu, gv = np.meshgrid(su, sv)
        xy = self.to_floor(np.column_stack([gu.ravel(), gv.ravel()]))
        maps = ((xy - np.asarray(origin_m, dtype=np.float64)) / s).astype(np.float32)
        maps = np.nan_to_num(maps, nan=-1e6).reshape(h * k, w * k, 2)
        out = cv2.remap(
            floor,
            maps[..., 0],
            maps[..., 1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=float(fill),
        )
        if k > 1:
            out = cv2.resize(out, (w, h), interpolation=cv2.INTER_AREA)
        return out

    # -- what it says ------------------------------------------------------------------------

    def describe(self) -> str:
        """One line: how the floor was calibrated, and the lens."""
        lens = self.lens
        if lens is None:
            return self.detail
        undone = ", undone in the frame before detection" if self.undone is not None else ""
        return f"{self.detail}; {lens.describe()}{undone}"

    def to_dict(self) -> dict:
        """JSON-ready: the source, the homography, the fit at the points, the lens."""
        res = self.residuals_m()
        return {
            "source": self.source,
            "detail": self.detail,
            "image_size": list(self.image_size),
            "homography": self.homography.tolist(),
            "metres_per_px_at_centre": self.median_metres_per_px(),
            "points": self.points.tolist(),
            "rms_residual_m": float(np.sqrt(np.mean(res**2))) if len(res) else None,
            "max_residual_m": float(res.max()) if len(res) else None,
            "markers_found": len(self.marker_quads_px),
            "camera_model": None if self.lens is None else self.lens.to_dict(),
            "pixels": "lens undone" if self.undone is not None else "as taken",
        }


def _pairs(points) -> np.ndarray:
    try:
        p = np.array(points, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CalibrationError("points must be (x, y) pairs of numbers") from None
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim == 1 and p.shape[0] == 2:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 2:
        raise CalibrationError(f"points must have shape (n, 2), got {p.shape}")
    return p


def _border_px(image_size: tuple[int, int], samples: int) -> np.ndarray:
    """The frame's outer edge (pixel centres at integers: the edge at -0.5), clockwise."""
    w, h = image_size
    t = np.linspace(0, 1, samples, endpoint=False)
    x0, x1, y0, y1 = -0.5, w - 0.5, -0.5, h - 0.5
    return np.concatenate(
        [
            np.column_stack([x0 + t * (x1 - x0), np.full(samples, y0)]),
            np.column_stack([np.full(samples, x1), y0 + t * (y1 - y0)]),
            np.column_stack([x1 - t * (x1 - x0), np.full(samples, y1)]),
            np.column_stack([np.full(samples, x0), y1 - t * (y1 - y0)]),
        ]
    )


def _largest_origin_rectangle(poly: np.ndarray) -> tuple[float, float]:
    """The ``(W, H)`` of largest area with ``[0, W] x [0, H]`` inside ``poly`` (which holds
    the origin), on a :data:`BOUNDS_GRID` grid, less one cell each way to stay inside.
    """
    poly = poly[np.all(np.isfinite(poly), axis=1)]
    hi = np.maximum(poly.max(0), 1e-9)
    n = BOUNDS_GRID
    cell = hi / n  # cells from the origin towards +x and +y only
    grid: np.ndarray = np.zeros((n, n), np.uint8)
    pts = np.rint(poly / cell * 16).astype(np.int32)  # 4 fractional bits for fillPoly
    cv2.fillPoly(grid, [pts.reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=4)
    # A cell the edge crosses is filled: one cell less all round keeps to cells wholly in.
    grid = cv2.erode(grid, np.ones((3, 3), np.uint8))
    outside = (grid == 0).astype(np.int64)
    blocked = outside.cumsum(0).cumsum(1) > 0  # [0..i] x [0..j] holds a cell out of view
    iy, ix = np.nonzero(~blocked)
    if len(ix) == 0:
        raise CalibrationError("the camera sees no floor at the origin's +x, +y side")
    area = (ix + 1.0) * (iy + 1.0)
    k = int(np.argmax(area))
    return (float(ix[k] * cell[0]), float(iy[k] * cell[1]))
