"""The camera's lens: OpenCV's pinhole model with radial-tangential distortion, calibrated from
checkerboard photos (Zhang's method, as ``cv2.calibrateCamera`` implements it).

A point ``(X, Y, Z)`` in front of the camera is seen at the *ideal* (undistorted) pixel
``u = fx X/Z + cx``, ``v = fy Y/Z + cy`` (the camera matrix ``K``), and the lens moves it to
the pixel of the frame as taken by the distortion of its normalised coordinates
``x = X/Z, y = Y/Z``, ``r² = x² + y²``::

    x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
    y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y

(``k1 < 0`` is the barrel of a wide webcam lens). :class:`CameraModel` holds ``K``, the
coefficients ``(k1, k2, p1, p2, k3)`` and the image size they were measured at, turns pixels
of the frame into ideal pixels and back (:meth:`CameraModel.undistort_points`,
:meth:`CameraModel.distort_points`), and is saved as the *camera file* (JSON) that
``pbpf-lab detect``, ``run`` and the widgets take with ``--camera-model``.

:func:`calibrate_lens` measures it from photos of a printed checkerboard: the inner corners
are found (``cv2.findChessboardCorners``) and refined to a fraction of a pixel
(``cv2.cornerSubPix``), and ``cv2.calibrateCamera`` fits ``K`` and the coefficients to every
photo's corners at once; the RMS distance between the corners found and the corners the
fitted model projects is the reprojection error. Where the floor lies (the camera's pose over
it) is :mod:`pbpf_lab.floor`'s business.
"""

from __future__ import annotations

import json
import math
import os
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from . import checks
from .errors import CalibrationError, ImageError

#: The ``kind`` a camera file declares.
CAMERA_FILE_KIND = "pbpf_lab camera model"
#: Largest camera file read, bytes (one is about 2 kB, with a hundred photos' names 10 kB).
MAX_CAMERA_FILE_BYTES = 1 << 20
#: Fewest photos with the board found that a calibration is made from. Each photo of a plane
#: fixes two of the intrinsics; with three the five distortion coefficients are still loose,
#: so ten or more are advised (docs/camera.md).
MIN_PHOTOS = 3
#: The distortion vector lengths OpenCV's model has (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]).
DIST_LENGTHS = (4, 5, 8, 12, 14)
#: Undistortion iterates until a point moves less than this many pixels (or 50 times):
#: OpenCV's default of 5 fixed iterations leaves about 0.3 px near a k1 = -0.3 lens's corners.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-9)
#: Largest checkerboard accepted, inner corners per side.
MAX_PATTERN = 100


@dataclass(frozen=True, eq=False)
class CameraModel:
    """A camera's intrinsics and lens distortion (OpenCV's model), at one image size.

    Parameters
    ----------
    camera_matrix : array_like, shape (3, 3)
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, px.
    dist_coeffs : array_like, shape (4,), (5,), (8,), (12,) or (14,)
        ``(k1, k2, p1, p2[, k3, ...])``; all zero for a lens without distortion.
    image_size : (int, int)
        ``(width, height)`` of the frames it was measured on, px.
    reprojection_error_px : float
        RMS distance between the corners found and those the model projects, px (NaN when
        the model was given, not measured).
    calibration : dict
        How it was measured (pattern, square size, photos used and refused, each photo's
        error); empty when given.

    Examples
    --------
    >>> cam = CameraModel([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [-0.3, 0, 0, 0, 0],
    ...                   (640, 480))
    >>> seen = cam.distort_points([[620.0, 440.0]])       # barrel: pulled towards the centre
    >>> np.round(seen, 1).tolist()
    [[573.2, 408.8]]
    >>> np.round(cam.undistort_points(seen), 6).tolist()   # and back
    [[620.0, 440.0]]
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int]
    reprojection_error_px: float = float("nan")
    calibration: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check every field; store the arrays read-only."""
        k = _matrix(self.camera_matrix)
        d = _coefficients(self.dist_coeffs)
        try:
            w, h = self.image_size
        except (TypeError, ValueError):
            raise CalibrationError(
                f"image_size must be (width, height) in px, got {self.image_size!r}"
            ) from None
        size = tuple(
            checks.integer(f"image {s}", v, 1, 100_000, CalibrationError)
            for s, v in (("width", w), ("height", h))
        )
        err = self.reprojection_error_px
        if err is None or (isinstance(err, float) and math.isnan(err)):
            err = float("nan")
        else:
            err = checks.non_negative("reprojection_error_px", err, CalibrationError)
        for a in (k, d):
            a.setflags(write=False)
        object.__setattr__(self, "camera_matrix", k)
        object.__setattr__(self, "dist_coeffs", d)
        object.__setattr__(self, "image_size", size)
        object.__setattr__(self, "reprojection_error_px", err)
        if not isinstance(self.calibration, dict):
            raise CalibrationError("calibration must be a dict")

    # -- the model ---------------------------------------------------------------------------

    @property
    def has_distortion(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return bool(np.any(self.dist_coeffs != 0))

    def undistort_points(self, points_px) -> np.ndarray:
        """Pixels of the frame as taken → ideal pixels (the same ``K``, no distortion).

        Parameters
        ----------
        points_px : array_like, shape (n, 2)
            ``(u, v)`` pixels of the frame, px.

        Returns
        -------
        ndarray, shape (n, 2)
            Where a pinhole camera with the same ``K`` and no lens would see them, px.
        """
        p = _points(points_px)
        if not self.has_distortion or len(p) == 0:
            return p.copy()
        k = self.camera_matrix
        out = cv2.undistortPoints(
            p.reshape(-1, 1, 2), k, self.dist_coeffs, P=k, criteria=UNDISTORT_CRITERIA
        )
        return out.reshape(-1, 2)

    def distort_points(self, points_px) -> np.ndarray:
        """Ideal pixels → pixels of the frame as taken (the lens applied): the inverse of
        :meth:`undistort_points`.
        """
        p = _points(points_px)
        if not self.has_distortion or len(p) == 0:
            return p.copy()
        k = self.camera_matrix
        rays = np.column_stack(
            [(p[:, 0] - k[0, 2]) / k[0, 0], (p[:, 1] - k[1, 2]) / k[1, 1], np.ones(len(p))]
        )
        out, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, self.dist_coeffs)
        return out.reshape(-1, 2)

    def undistort_image(self, image: np.ndarray) -> np.ndarray:
        """The frame as a lens without distortion (same ``K``, same size) would have taken
        it: each ideal pixel read (bilinear) where the lens put it; the maps are made once
        (a frame then costs one ``cv2.remap``, about 4 ms at 640 x 480). Where the lens saw
        nothing (the corners of a pincushion) the edge is repeated, not drawn black: a black
        border would answer like an obstacle's edge.
        """
        img = np.asarray(image)
        self.check_frame(img.shape[:2])
        if not self.has_distortion:
            return img.copy()
        maps = self.__dict__.get("_undistort_maps")
        if maps is None:
            maps = cv2.initUndistortRectifyMap(
                self.camera_matrix,
                self.dist_coeffs,
                None,
                self.camera_matrix,
                self.image_size,
                cv2.CV_16SC2,
            )
            object.__setattr__(self, "_undistort_maps", maps)
        map1, map2 = maps
        return cv2.remap(img, map1, map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def for_image_size(self, size: tuple[int, int]) -> CameraModel:
        """The same camera at another resolution of the same field of view, ``(width,
        height)`` px: ``K`` scaled (the distortion, in normalised coordinates, stays).

        Raises
        ------
        CalibrationError
            The frame's aspect ratio is not the calibration's (a cropped mode of the camera:
            it needs a calibration of its own).
        """
        w, h = int(size[0]), int(size[1])
        w0, h0 = self.image_size
        if (w, h) == (w0, h0):
            return self
        if abs(w / h - w0 / h0) > 0.01 * (w0 / h0):
            raise CalibrationError(
                f"the camera model was measured on {w0} x {h0} px frames and this frame is "
                f"{w} x {h} px, another aspect ratio (a cropped mode): calibrate the lens "
                "at this resolution"
            )
        sx, sy = w / w0, h / h0
        k = self.camera_matrix.copy()
        k[0] *= sx
        k[1] *= sy
        # Pixel centres at integer coordinates: the image's edge is at -0.5 at either size.
        k[0, 2] = (self.camera_matrix[0, 2] + 0.5) * sx - 0.5
        k[1, 2] = (self.camera_matrix[1, 2] + 0.5) * sy - 0.5
        return CameraModel(
            k,
            self.dist_coeffs,
            (w, h),
            self.reprojection_error_px * math.sqrt(sx * sy),
            {**self.calibration, "scaled_from": [w0, h0]},
        )

    def check_frame(self, shape: tuple[int, int]) -> None:
        """Raise :class:`CalibrationError` unless a frame of ``(height, width)`` is the size
        this model was measured at.
        """
        h, w = int(shape[0]), int(shape[1])
        if (w, h) != self.image_size:
            raise CalibrationError(
                f"the frame is {w} x {h} px but the camera model is for "
                f"{self.image_size[0]} x {self.image_size[1]} px frames"
            )

    # -- the camera file ---------------------------------------------------------------------

    def describe(self) -> str:
        """One line: focal length, centre, k1, and how well the model fits."""
        k, d = self.camera_matrix, self.dist_coeffs
        err = (
            f", reprojection error {self.reprojection_error_px:.3f} px"
            if math.isfinite(self.reprojection_error_px)
            else ""
        )
        n = self.calibration.get("photos_used")
        photos = f" from {len(n)} checkerboard photos" if n else ""
        return (
            f"lens{photos}: f = {k[0, 0]:.1f} x {k[1, 1]:.1f} px, centre ({k[0, 2]:.1f}, "
            f"{k[1, 2]:.1f}) px, k1 = {d[0]:.4f}, k2 = {d[1]:.4f}{err}"
        )

    def to_dict(self) -> dict:
        """The camera file's content (JSON-ready; :meth:`from_mapping` reads it back)."""
        return {
            "kind": CAMERA_FILE_KIND,
            "version": 1,
            "model": "OpenCV pinhole, radial-tangential distortion (k1, k2, p1, p2, k3)",
            "image_size": list(self.image_size),
            "camera_matrix": self.camera_matrix.tolist(),
            "dist_coeffs": self.dist_coeffs.tolist(),
            "reprojection_error_px": self.reprojection_error_px,
            "calibration": self.calibration,
        }

    @classmethod
    def from_mapping(cls, data: object, source: str = "camera file") -> CameraModel:
        """A model from decoded JSON: ``camera_matrix``, ``dist_coeffs``, ``image_size``
        (``[width, height]``), optionally ``reprojection_error_px`` and ``calibration``.
        """
        if not isinstance(data, dict):
            raise CalibrationError(f"{source}: expected a JSON object")
        missing = [k for k in ("camera_matrix", "dist_coeffs", "image_size") if k not in data]
        if missing:
            raise CalibrationError(f"{source}: no {', '.join(missing)}")
        if data.get("kind", CAMERA_FILE_KIND) != CAMERA_FILE_KIND:
            raise CalibrationError(f"{source}: not a camera file (kind {data['kind']!r})")
        try:
            return cls(
                data["camera_matrix"],
                data["dist_coeffs"],
                tuple(data["image_size"]),
                _nan_if_none(data.get("reprojection_error_px")),
                data.get("calibration") or {},
            )
        except CalibrationError as exc:
            raise CalibrationError(f"{source}: {exc}") from None
        except TypeError:
            raise CalibrationError(f"{source}: image_size must be [width, height]") from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write the camera file (JSON), whole or not at all."""
        from .output import write_json

        return write_json(os.fspath(path), self.to_dict())


def _nan_if_none(value):
    # JSON has no NaN: a model given, not measured, is saved with null.
    return float("nan") if value is None else value


def load_camera_model(path: str | os.PathLike) -> CameraModel:
    """Read a camera file written by :meth:`CameraModel.save` (``pbpf-lab calibrate``).

    Raises
    ------
    CalibrationError
        Missing, unreadable, not JSON, or a matrix, coefficient or size that is not one.
    """
    data = read_json(path, MAX_CAMERA_FILE_BYTES, "camera file")
    return CameraModel.from_mapping(data, f"camera file {os.fsdecode(path)}")


def read_json(path: str | os.PathLike, max_bytes: int, what: str) -> object:
    """The decoded JSON of a calibration's file (a camera file, floor points, a marker
    layout), or :class:`CalibrationError` naming ``what`` and why it cannot be read.
    """
    shown = os.fsdecode(path)
    raw = checks.read_regular_file(path, max_bytes, CalibrationError, what)
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CalibrationError(f"cannot read {what} {shown}: {exc}") from None
    except RecursionError:
        raise CalibrationError(f"cannot read {what} {shown}: nested too deep") from None


def _matrix(value) -> np.ndarray:
    try:
        k = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CalibrationError("camera_matrix must be a 3 x 3 matrix of numbers") from None
    if k.shape != (3, 3):
        raise CalibrationError(f"camera_matrix must be 3 x 3, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise CalibrationError("camera_matrix holds NaN or infinite values")
    if not (k[0, 0] > 0 and k[1, 1] > 0 and np.allclose(k[2], (0, 0, 1)) and k[1, 0] == 0):
        raise CalibrationError(
            "camera_matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"
        )
    return k


def _coefficients(value) -> np.ndarray:
    try:
        d = np.array(value, dtype=np.float64).ravel()
    except (TypeError, ValueError, OverflowError):
        raise CalibrationError("dist_coeffs must be a list of numbers") from None
    if len(d) not in DIST_LENGTHS:
        raise CalibrationError(
            f"dist_coeffs must hold {', '.join(map(str, DIST_LENGTHS))} numbers, got {len(d)}"
        )
    if not np.all(np.isfinite(d)):
        raise CalibrationError("dist_coeffs hold NaN or infinite values")
    return d


def _points(points_px) -> np.ndarray:
    try:
        p = np.array(points_px, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CalibrationError("points must be (u, v) pairs of numbers") from None
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] != 2:
        raise CalibrationError(f"points must have shape (n, 2), got {p.shape}")
    return p


# --------------------------------------------------------------------------------------------
# Calibration from checkerboard photos
# --------------------------------------------------------------------------------------------


def parse_pattern(text: str) -> tuple[int, int]:
    """``"COLSxROWS"`` (inner corners) as ``(cols, rows)``.

    Examples
    --------
    >>> parse_pattern("9x6")
    (9, 6)
    """
    parts = str(text).lower().replace("×", "x").split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError:
        raise CalibrationError(
            f"the pattern must be COLSxROWS inner corners, e.g. 9x6, got {text!r}"
        ) from None
    return check_pattern((cols, rows))


def check_pattern(pattern) -> tuple[int, int]:
    """``(cols, rows)`` of inner corners, each in [2, :data:`MAX_PATTERN`], or raise."""
    try:
        cols, rows = pattern
    except (TypeError, ValueError):
        raise CalibrationError(f"the pattern must be (cols, rows), got {pattern!r}") from None
    cols = checks.integer("pattern columns", cols, 2, MAX_PATTERN, CalibrationError)
    rows = checks.integer("pattern rows", rows, 2, MAX_PATTERN, CalibrationError)
    if cols == rows:
        # A square board's corners have no first corner: its pose is ambiguous by 90°.
        raise CalibrationError(
            f"the pattern {cols}x{rows} is square: use a board with unequal sides (e.g. 9x6)"
        )
    return cols, rows


def _gray_u8(image) -> np.ndarray:
    from .image_input import as_gray

    g = as_gray(image, "photo")
    return np.rint(np.clip(g, 0.0, 1.0) * 255).astype(np.uint8)


def find_board(image, pattern: tuple[int, int]) -> np.ndarray | None:
    """The inner corners of a checkerboard in a photo, refined to sub-pixel, or None.

    Parameters
    ----------
    image : array_like
        The photo (gray or colour; floats in [0, 1] or 8-bit).
    pattern : (int, int)
        Inner corners ``(cols, rows)``.

    Returns
    -------
    ndarray, shape (cols * rows, 2) or None
        The corners, row by row as OpenCV orders them, px; None when the whole board is not
        found.

    Examples
    --------
    >>> board = np.kron((np.indices((7, 8)).sum(0) % 2), np.ones((20, 20)))
    >>> photo = np.pad(board, 30, constant_values=1.0)
    >>> find_board(photo, (7, 6)).shape
    (42, 2)
    """
    cols, rows = check_pattern(pattern)
    g = _gray_u8(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(g, (cols, rows), flags=flags)
    if not ok or corners is None:
        return None
    c = corners.reshape(-1, 2)
    # The search window: a third of the spacing of neighbouring corners, so that it never
    # reaches the next corner, and at most 11 px either side.
    grid = c.reshape(rows, cols, 2)
    spacing = min(
        float(np.median(np.hypot(*(grid[:, 1:] - grid[:, :-1]).reshape(-1, 2).T))),
        float(np.median(np.hypot(*(grid[1:] - grid[:-1]).reshape(-1, 2).T))),
    )
    half = int(np.clip(spacing / 3, 2, 11))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 60, 1e-3)
    refined = cv2.cornerSubPix(g, corners.astype(np.float32), (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def board_points_m(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """The board's inner corners on its own plane, ``(x, y, 0)`` m, in :func:`find_board`'s
    order.
    """
    cols, rows = check_pattern(pattern)
    s = checks.positive("square size (m)", square_m, CalibrationError)
    j, i = np.mgrid[0:rows, 0:cols]
    return np.column_stack([i.ravel() * s, j.ravel() * s, np.zeros(cols * rows)])


@dataclass(frozen=True, eq=False)
class LensCalibration:
    """What :func:`calibrate_lens` made of the photos.

    Attributes
    ----------
    camera : CameraModel
        The fitted model (its ``calibration`` says how).
    used : tuple of str
        The photos whose board was found, in the order given.
    rejected : tuple of (str, str)
        The photos left out, each with the reason (board not found, another size).
    per_photo_error_px : ndarray
        Each used photo's RMS reprojection error, px.
    reason : str
        A sentence saying what was done.
    """

    camera: CameraModel
    used: tuple
    rejected: tuple
    per_photo_error_px: np.ndarray
    reason: str

    @property
    def reprojection_error_px(self) -> float:
        """RMS over every corner of every used photo, px."""
        return self.camera.reprojection_error_px


def _photo(photo, name: str):
    from .image_input import load_image

    try:
        return load_image(photo)
    except ImageError as exc:
        raise CalibrationError(f"photo {name}: {exc}") from None


def calibrate_lens(
    photos: Sequence,
    pattern: tuple[int, int],
    square_m: float,
    *,
    names: Sequence[str] | None = None,
) -> LensCalibration:
    """Measure the lens from photos of a flat checkerboard (OpenCV's model, five coefficients).

    Parameters
    ----------
    photos : sequence of path or array
        Photos of the board, from different angles and distances, all at one resolution.
    pattern : (int, int)
        Inner corners ``(cols, rows)`` of the board (a board of 10 x 7 squares has 9 x 6).
    square_m : float
        Side of one square as printed, m (only the extrinsics depend on it).
    names : sequence of str, optional
        What to call each photo in messages (default: its path, or ``photo k``).

    Returns
    -------
    LensCalibration

    Raises
    ------
    CalibrationError
        Fewer than :data:`MIN_PHOTOS` photos with the board found (the message names those
        without it), an unreadable photo, a bad pattern or square size.

    Examples
    --------
    >>> from pbpf_lab.floor import FloorMap
    >>> cam = CameraModel([[600, 0, 319.5], [0, 600, 239.5], [0, 0, 1]], [0] * 5, (640, 480))
    >>> squares = np.kron(np.indices((7, 10)).sum(0) % 2, np.ones((25, 25)))
    >>> board = np.pad(squares.astype(float), 25, constant_values=1.0)  # 2.5 cm at 1 mm/px
    >>> photos = [FloorMap.from_pose(cam, (0.3 * a, 0.3 * b, 0), (-0.15, -0.11, 0.5))
    ...           .render_floor(board, 0.001, fill=1.0)
    ...           for a, b in ((0, 0), (1, 0), (0, 1), (-1, 0.5), (0.5, -1))]
    >>> cal = calibrate_lens(photos, (9, 6), 0.025)
    >>> len(cal.used), bool(cal.reprojection_error_px < 0.2)
    (5, True)
    >>> round(float(cal.camera.camera_matrix[0, 0]) / 600, 2)
    1.0
    """
    pattern = check_pattern(pattern)
    objp = board_points_m(pattern, square_m).astype(np.float32)
    photos = list(photos)
    if names is not None and len(names) != len(photos):
        raise CalibrationError(f"{len(names)} names for {len(photos)} photos")
    if names is None:
        names = [
            os.fsdecode(p) if isinstance(p, (str, os.PathLike)) else f"photo {k + 1}"
            for k, p in enumerate(photos)
        ]
    used: list[str] = []
    rejected: list[tuple[str, str]] = []
    corners: list[np.ndarray] = []
    size: tuple[int, int] | None = None
    for photo, name in zip(photos, names, strict=True):
        img = _photo(photo, name)
        h, w = img.shape[:2]
        if size is not None and (w, h) != size:
            rejected.append((name, f"{w} x {h} px, the others {size[0]} x {size[1]} px"))
            continue
        found = find_board(img, pattern)
        if found is None:
            rejected.append((name, f"no {pattern[0]}x{pattern[1]} board found"))
            continue
        size = (w, h)
        used.append(name)
        corners.append(found.astype(np.float32).reshape(-1, 1, 2))
    if len(used) < MIN_PHOTOS:
        refused = "; ".join(f"{n}: {why}" for n, why in rejected) or "none refused"
        raise CalibrationError(
            f"{len(used)} of {len(photos)} photos show the {pattern[0]}x{pattern[1]} board, "
            f"and a calibration needs at least {MIN_PHOTOS} ({refused})"
        )
    assert size is not None  # MIN_PHOTOS or more were used, each of this size
    rms, k, d, rvecs, tvecs = cv2.calibrateCamera([objp] * len(corners), corners, size, None, None)
    per_photo = np.array(
        [
            float(
                np.sqrt(
                    np.mean(
                        np.sum(
                            (cv2.projectPoints(objp, rv, tv, k, d)[0] - c).reshape(-1, 2) ** 2,
                            axis=1,
                        )
                    )
                )
            )
            for c, rv, tv in zip(corners, rvecs, tvecs, strict=True)
        ]
    )
    camera = CameraModel(
        k,
        d.ravel(),
        size,
        float(rms),
        {
            "method": "checkerboard (cv2.findChessboardCorners, cornerSubPix, calibrateCamera)",
            "pattern": list(pattern),
            "square_m": float(square_m),
            "photos_used": list(used),
            "photos_rejected": [{"photo": n, "reason": why} for n, why in rejected],
            "per_photo_error_px": per_photo.tolist(),
        },
    )
    reason = f"{len(used)} of {len(photos)} photos used, RMS reprojection error {rms:.3f} px"
    if rejected:
        reason += "; left out: " + "; ".join(f"{n} ({why})" for n, why in rejected)
    return LensCalibration(camera, tuple(used), tuple(rejected), per_photo, reason)


# --------------------------------------------------------------------------------------------
# Sheets to print
# --------------------------------------------------------------------------------------------


def board_sheet(pattern: tuple[int, int], square_m: float, dpi: int = 300) -> np.ndarray:
    """A printable checkerboard with ``pattern`` inner corners and squares of ``square_m``, as
    an 8-bit image at ``dpi`` (a white margin of one square around it).

    Examples
    --------
    >>> board_sheet((9, 6), 0.025, dpi=100).shape   # 10 x 7 squares of 98 px, and a margin
    (882, 1176)
    """
    cols, rows = check_pattern(pattern)
    s = checks.positive("square size (m)", square_m, CalibrationError)
    dpi = checks.integer("dpi", dpi, 50, 1200, CalibrationError)
    side = max(4, round(s / 0.0254 * dpi))
    if (cols + 3) * (rows + 3) * side * side > 200e6:
        raise CalibrationError("the board would be over 200 megapixels: use a lower dpi")
    squares = (np.indices((rows + 1, cols + 1)).sum(0) % 2 == 1).astype(np.uint8)
    board = np.kron(squares, np.ones((side, side), np.uint8)) * 255
    return np.pad(board, side, constant_values=255)


def png_bytes(image: np.ndarray, dpi: int | None = None) -> bytes:
    """``image`` (8-bit) as PNG, with its print resolution when ``dpi`` is given (a ``pHYs``
    chunk, which OpenCV does not write), so that "actual size" prints it to scale.
    """
    ok, buf = cv2.imencode(".png", np.asarray(image))
    if not ok:
        raise CalibrationError("could not encode the sheet as PNG")
    data = buf.tobytes()
    if dpi is None:
        return data
    ppm = round(dpi / 0.0254)
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    end_of_ihdr = 8 + 8 + 13 + 4  # the signature, then IHDR's length, type, data and CRC
    return data[:end_of_ihdr] + chunk + data[end_of_ihdr:]
