"""Image and camera input: files, bytes and arrays as float gray, and frames from a camera.

Everything a user hands the vision stage comes through here, so this is where hostile input
is refused: a missing, empty, corrupt or truncated file, an array of the wrong shape or with
NaNs, an image larger than :data:`MAX_IMAGE_PIXELS` (checked from a PNG or BMP header before
any pixel is decoded), a camera that is absent or silent. Each raises a typed error
(:class:`~pbpf_lab.errors.ImageError`, :class:`~pbpf_lab.errors.CameraError`) with one line
saying why.

Conventions as in :mod:`pbpf_lab.scene`: float32 gray, intensities in [0, 1].
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from .errors import CameraError, ImageError

#: Largest image accepted by :func:`load_image`, in pixels (width x height): 40 MP, about
#: 8 k x 5 k. A camera frame is 0.3 MP; anything near this is a mistake or a decompression bomb.
MAX_IMAGE_PIXELS = 40_000_000


def _check_pixels(width: int, height: int, what: str) -> None:
    if width * height > MAX_IMAGE_PIXELS:
        raise ImageError(f"{what} is too large: {width} x {height} px is over the limit of "
                         f"{MAX_IMAGE_PIXELS} px (pbpf_lab.image_input.MAX_IMAGE_PIXELS)")


def _header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG or BMP header, without decoding; None for other formats."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:2] == b"BM" and len(data) >= 26:
        return (abs(int.from_bytes(data[18:22], "little", signed=True)),
                abs(int.from_bytes(data[22:26], "little", signed=True)))
    return None


def as_gray(image: np.ndarray, what: str = "image", colour_order: str = "RGB") -> np.ndarray:
    """Validate an image array and return it as float32 gray.

    Integer arrays are scaled by their type's maximum (``uint8`` by 255, ``uint16`` by
    65535); float arrays are taken as intensities already and must be finite. Colour
    arrays ``(h, w, 3)`` or ``(h, w, 4)`` are converted with the ITU-R 601 weights of
    :func:`cv2.cvtColor` (alpha is dropped); ``colour_order`` is ``"RGB"`` for arrays,
    ``"BGR"`` for what OpenCV decodes.

    Raises
    ------
    ImageError
        Zero-size, 1-D, 4-D or wrongly-shaped arrays, non-numeric or non-finite values,
        images over :data:`MAX_IMAGE_PIXELS`.
    """
    try:
        arr = np.asarray(image)
    except (TypeError, ValueError) as exc:
        raise ImageError(f"{what} is not an array: {exc}") from None
    if arr.dtype == bool:
        arr = arr.astype(np.float32)
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ImageError(f"{what} must hold numbers, got dtype {arr.dtype}")
    if arr.size == 0:
        raise ImageError(f"{what} is empty (shape {arr.shape})")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim == 3 and arr.shape[2] not in (3, 4) or arr.ndim not in (2, 3):
        raise ImageError(f"{what} must be 2-D gray or (h, w, 3|4) colour, got shape {arr.shape}")
    _check_pixels(arr.shape[1], arr.shape[0], what)
    if np.issubdtype(arr.dtype, np.integer):
        info = np.iinfo(arr.dtype)
        scale = float(info.max) if info.max <= 65535 else float(arr.max() or 1)
        if arr.min() < 0:
            raise ImageError(f"{what} has negative integer intensities")
        out = arr.astype(np.float32) / np.float32(scale)
    else:
        with np.errstate(over="ignore"):  # beyond float32's range becomes inf, refused next
            out = arr.astype(np.float32)
        # One sum (OpenCV's, accumulated in float64) is NaN or inf exactly when some value
        # is: far cheaper than a full boolean mask on every frame.
        if not all(np.isfinite(cv2.sumElems(out))):
            raise ImageError(f"{what} contains NaN or infinite values")
    if out.ndim == 3:
        code = {("RGB", 3): cv2.COLOR_RGB2GRAY, ("RGB", 4): cv2.COLOR_RGBA2GRAY,
                ("BGR", 3): cv2.COLOR_BGR2GRAY, ("BGR", 4): cv2.COLOR_BGRA2GRAY}
        out = cv2.cvtColor(np.ascontiguousarray(out), code[(colour_order, out.shape[2])])
    return np.ascontiguousarray(out)


def load_image(image: str | os.PathLike | np.ndarray) -> np.ndarray:
    """Read an image (file or array) as float32 gray with intensities in [0, 1].

    Files: PNG, JPEG, TIFF, BMP (whatever OpenCV decodes), gray, RGB or RGBA, 8- or 16-bit.
    Arrays: see :func:`as_gray` (RGB channel order).

    Raises
    ------
    ImageError
        The file is missing, not a file, empty, unreadable (corrupt, truncated, not an
        image), or the image is zero-size, non-finite or larger than
        :data:`MAX_IMAGE_PIXELS` (checked from the PNG/BMP header before decoding).

    Examples
    --------
    >>> load_image(np.array([[0, 255]], dtype=np.uint8)).tolist()
    [[0.0, 1.0]]
    """
    if not isinstance(image, (str, os.PathLike)):
        return as_gray(image)
    path = Path(image)
    if not path.exists():
        raise ImageError(f"image file not found: {path}")
    if not path.is_file():
        raise ImageError(f"not a file: {path}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ImageError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not data:
        raise ImageError(f"image file is empty: {path}")
    return decode_image(data, str(path))


def decode_image(data: bytes, name: str = "image") -> np.ndarray:
    """Decode the bytes of an image file (an upload, a download) as :func:`load_image` reads
    a file: float32 gray in [0, 1], the size checked from the header before decoding.

    Raises
    ------
    ImageError
        The bytes are not an image (or are corrupt or truncated), or it is too large.

    Examples
    --------
    >>> png = cv2.imencode(".png", np.full((2, 3), 255, np.uint8))[1].tobytes()
    >>> decode_image(png).shape
    (2, 3)
    """
    size = _header_size(data)
    if size is not None:
        _check_pixels(*size, f"image {name}")
    with quiet_opencv():
        arr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if arr is None or arr.size == 0:
        raise ImageError(f"cannot decode {name}: not an image, or corrupt or truncated")
    return as_gray(arr, what=f"image {name}", colour_order="BGR")


@contextlib.contextmanager
def quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own log lines (WARN on stderr) inside the block; restore the level."""
    logging = cv2.utils.logging
    level = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        logging.setLogLevel(level)


def capture_frame(device: int | str = 0) -> np.ndarray:
    """Grab one frame from a camera through :class:`cv2.VideoCapture`, as float32 gray.

    ``device`` is a camera index or a video file/stream URL. OpenCV neither raises nor
    returns anything useful without a camera (it prints warnings, which are silenced here):
    both cases become a :class:`~pbpf_lab.errors.CameraError`.

    Raises
    ------
    CameraError
        No camera could be opened, or it delivered no frame.
    """
    with quiet_opencv():
        cap = cv2.VideoCapture(device)
        try:
            if not cap.isOpened():
                raise CameraError(f"no camera at {device!r}: OpenCV could not open it")
            ok, frame = cap.read()
        finally:
            cap.release()
    if not ok or frame is None or frame.size == 0:
        raise CameraError(f"camera {device!r} opened but delivered no frame")
    return as_gray(frame, what="camera frame", colour_order="BGR")
