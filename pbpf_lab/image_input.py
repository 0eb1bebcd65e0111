"""Image and camera input: files, bytes and arrays as float gray, and frames from a camera.

Everything a user hands the vision stage comes through here, so this is where hostile input
is refused, each time with a typed error (:class:`~pbpf_lab.errors.ImageError`,
:class:`~pbpf_lab.errors.CameraError`) and one line saying why:

- a missing, empty, corrupt or truncated file, something that is not a regular file (a FIFO
  would block, ``/dev/zero`` never ends), a file over :data:`MAX_FILE_BYTES`;
- a **decompression bomb**: before any pixel is decoded, the header of every format OpenCV
  reads (:mod:`pbpf_lab._image_headers`) gives the size the decoder would allocate, which
  must stay within :data:`MAX_IMAGE_PIXELS`, :data:`MAX_CHANNELS` and, for tiled or
  progressive files, :data:`MAX_TILES` and :data:`MAX_JPEG_SCANS`. AVIF and JPEG XL hold a
  codestream whose frames may be larger than their container declares: they are decoded in
  a child process limited to :data:`CHILD_MEMORY_BYTES` of address space and
  :data:`CHILD_SECONDS` of time;
- an array of the wrong shape, with NaNs, or too large;
- a camera that is absent, out of OpenCV's index range, or silent (a stream that never
  answers is given up after :data:`CAMERA_TIMEOUT_S`).

What the C libraries print while decoding (libpng, libjpeg, FFmpeg) does not reach the
terminal: it is captured, and its last line ends the error message when decoding fails.

Conventions as in :mod:`pbpf_lab.scene`: float32 gray, intensities in [0, 1].
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
import subprocess
import sys
import tempfile
from collections.abc import Iterator

import cv2
import numpy as np

from . import _child, _image_headers, checks, output
from .errors import CameraError, ImageError

#: Largest image accepted, in pixels (width x height): 6 MP, 3000 x 2000. A camera frame is
#: 0.3 MP. The whole ``pbpf-lab run`` of an image at the limit (a 10 kB PNG of zeros is one)
#: takes 12-15 s and 1 GB here (``benchmarks/bench_limits.py``); at 8 MP it took up to 19 s
#: and at 12 MP 18 s and 1.7 GB with both cores busy, too near the 20 s a hostile input may
#: cost. Beyond the limit an image is a mistake or a decompression bomb: scale it down.
MAX_IMAGE_PIXELS = 6_000_000
#: Most samples per pixel a file may declare (gray, gray + alpha, colour, colour + alpha).
MAX_CHANNELS = 4
#: Most tiles a JPEG 2000 or TIFF file may declare (JPEG 2000's own limit: 16 bits).
MAX_TILES = 65_535
#: Most scans a progressive JPEG may hold: each is a pass over the whole image, so
#: thousands of tiny scans make a small file decode for minutes (encoders write about 10).
MAX_JPEG_SCANS = 100
#: Largest image file read, bytes: the raw pixels of the largest image (float RGBA) fit.
MAX_FILE_BYTES = 16 * MAX_IMAGE_PIXELS + (1 << 20)
#: Address space given to the child process that decodes AVIF and JPEG XL (Linux), bytes,
#: on top of what it holds after importing OpenCV.
CHILD_MEMORY_BYTES = 1 << 30
#: Time given to that child, s.
CHILD_SECONDS = 15.0
#: How long a camera stream (a URL) may take to open or to deliver a frame, s (so a
#: stream that never answers fails within 5 s).
CAMERA_TIMEOUT_S = 4.0


def _check_pixels(width: int, height: int, what: str) -> None:
    if width * height > MAX_IMAGE_PIXELS:
        raise ImageError(
            f"{what} is too large: {width} x {height} px is over the limit of "
            f"{MAX_IMAGE_PIXELS} px (pbpf_lab.image_input.MAX_IMAGE_PIXELS)"
        )


def check_declared(data: bytes, name: str = "image") -> _image_headers.Declared:
    """Read what an image file's header declares and refuse a bomb before decoding.

    Returns
    -------
    Declared
        The format, size, channels, tiles and scans the header declares.

    Raises
    ------
    ImageError
        The bytes are no image format OpenCV reads, the header is malformed, or it declares
        more than :data:`MAX_IMAGE_PIXELS`, :data:`MAX_CHANNELS`, :data:`MAX_TILES` or
        :data:`MAX_JPEG_SCANS` allow.

    Examples
    --------
    >>> import struct
    >>> gif = b"GIF89a" + struct.pack("<HH", 30000, 30000) + bytes(7)
    >>> try:
    ...     check_declared(gif, "bomb.gif")
    ... except ImageError as exc:
    ...     print(str(exc)[:45])
    image bomb.gif is too large: 30000 x 30000 px
    """
    try:
        d = _image_headers.declared(data)
    except _image_headers.Malformed as exc:
        raise ImageError(f"cannot decode {name}: {exc}") from None
    what = f"{d.format} image {name}"
    if d.width <= 0 or d.height <= 0:
        raise ImageError(
            f"cannot decode {name}: its {d.format} header declares {d.width} x {d.height} px"
        )
    _check_pixels(d.width, d.height, f"image {name}")
    if d.channels > MAX_CHANNELS:
        raise ImageError(
            f"{what} declares {d.channels} channels; at most {MAX_CHANNELS} are "
            "read (gray, colour, alpha)"
        )
    if d.buffer_px > MAX_IMAGE_PIXELS:
        raise ImageError(
            f"{what} declares a tile of {d.buffer_px} px, over the limit of {MAX_IMAGE_PIXELS} px"
        )
    if d.tiles > MAX_TILES:
        raise ImageError(f"{what} declares {d.tiles} tiles, over the limit of {MAX_TILES}")
    if d.scans > MAX_JPEG_SCANS:
        raise ImageError(
            f"{what} holds {d.scans} scans, over the limit of {MAX_JPEG_SCANS} "
            "(a progressive JPEG made to decode for minutes)"
        )
    return d


def _as_float32(arr: np.ndarray, what: str, copy: bool) -> np.ndarray:
    # Intensities in [0, 1]: integers scaled by their type's maximum, floats finite.
    if np.issubdtype(arr.dtype, np.integer):
        info = np.iinfo(arr.dtype)
        scale = float(info.max) if info.max <= 65535 else float(arr.max() or 1)
        if arr.min() < 0:
            raise ImageError(f"{what} has negative integer intensities")
        return arr.astype(np.float32) / np.float32(scale)
    with np.errstate(over="ignore"):  # beyond float32's range becomes inf, refused next
        out = arr.astype(np.float32, copy=copy)
    # One sum (OpenCV's, accumulated in float64) is NaN or inf exactly when some value is:
    # far cheaper than a full boolean mask on every frame.
    if not all(np.isfinite(cv2.sumElems(out))):
        raise ImageError(f"{what} contains NaN or infinite values")
    return out


def as_gray(
    image: np.ndarray,
    what: str = "image",
    colour_order: str = "RGB",
    *,
    copy: bool = True,
    colour: bool = False,
) -> np.ndarray:
    """Validate an image array and return it as float32 gray (``colour=True``: a colour
    image as float32 RGB ``(h, w, 3)``, alpha dropped; a gray one stays 2-D).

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
    out = _as_float32(arr, what, copy)
    return _channels(out, colour_order, colour)


def _channels(out: np.ndarray, colour_order: str, colour: bool) -> np.ndarray:
    """A checked float32 image as gray, or (``colour``) a colour one as RGB ``(h, w, 3)``."""
    if out.ndim == 3 and colour:
        rgb = out[..., :3] if colour_order == "RGB" else out[..., 2::-1]
        return np.ascontiguousarray(rgb)
    if out.ndim == 3:
        code = {
            ("RGB", 3): cv2.COLOR_RGB2GRAY,
            ("RGB", 4): cv2.COLOR_RGBA2GRAY,
            ("BGR", 3): cv2.COLOR_BGR2GRAY,
            ("BGR", 4): cv2.COLOR_BGRA2GRAY,
        }
        out = cv2.cvtColor(np.ascontiguousarray(out), code[(colour_order, out.shape[2])])
    return np.ascontiguousarray(out)


def load_image(
    image: str | os.PathLike | np.ndarray, *, copy: bool = True, colour: bool = False
) -> np.ndarray:
    """Read an image (file or array) as float32 gray with intensities in [0, 1]
    (``colour=True``: a colour image as float32 RGB ``(h, w, 3)``).

    Files: whatever OpenCV decodes (PNG, JPEG, TIFF, BMP, WebP, JPEG 2000, ...; see
    :mod:`pbpf_lab._image_headers`), gray, RGB or RGBA, 8- or 16-bit or float. Arrays: see
    :func:`as_gray` (RGB channel order; ``copy=False``: a float32 gray array is not copied).

    Raises
    ------
    ImageError
        The file is missing, not a regular file, empty, larger than :data:`MAX_FILE_BYTES`,
        unreadable (corrupt, truncated, not an image), or its header declares more than the
        limits allow (:func:`check_declared`, before decoding); the image is zero-size or
        non-finite.

    Examples
    --------
    >>> load_image(np.array([[0, 255]], dtype=np.uint8)).tolist()
    [[0.0, 1.0]]
    """
    if not isinstance(image, (str, os.PathLike)):
        return as_gray(image, copy=copy, colour=colour)
    data = checks.read_regular_file(image, MAX_FILE_BYTES, ImageError, "image file")
    if not data:
        raise ImageError(f"image file is empty: {output.printable(image)}")
    return decode_image(data, output.printable(image), colour=colour)


def decode_image(data: bytes, name: str = "image", *, colour: bool = False) -> np.ndarray:
    """Decode the bytes of an image file (an upload, a download) as :func:`load_image` reads
    a file: float32 gray in [0, 1], what the header declares checked before decoding.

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
    declared = check_declared(data, name)
    if declared.bounded:
        with quiet_opencv(), captured_stderr() as said:
            try:
                arr = _imdecode(data, declared.format)
            except cv2.error:
                arr = None
    else:
        arr, said = _decode_in_child(data, name, declared.format)
    if arr is None or arr.size == 0:
        why = f" ({said[-1].strip()[:120]})" if said else ""
        raise ImageError(f"cannot decode {name}: not an image, or corrupt or truncated{why}")
    _check_pixels(arr.shape[1], arr.shape[0], f"image {name}")
    return as_gray(arr, what=f"image {name}", colour_order="BGR", colour=colour)


# The child decoder: the only code that runs under the memory limit. It reads the file's
# bytes on stdin and writes the decoded array (.npy) on stdout. (The prelude of
# pbpf_lab._child has set its import path, its memory limit and its death with the parent.)
_CHILD = """
import cv2, numpy as np
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
data = sys.stdin.buffer.read()
arr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
if arr is None:
    sys.exit(3)
if arr.shape[0] * arr.shape[1] > int(sys.argv[1]):
    sys.exit(4)
out = __import__("io").BytesIO()  # np.save needs a file position, which a pipe lacks
np.save(out, arr, allow_pickle=False)
sys.stdout.buffer.write(out.getbuffer())
"""

#: The pixel types OpenCV's decoders return (an answer of any other is no image).
_DECODED_DTYPES = frozenset(map(np.dtype, ("uint8", "uint16", "int16", "float32", "float64")))


def _child_answer(stdout: bytes, name: str, what: str) -> np.ndarray:
    # What a child wrote, checked: one .npy array of a decoder's type and shape, within the
    # limits. Anything else (a child that printed, died half-way, or was not ours) is refused.
    refused = ImageError(f"cannot decode {name}: its {what} process gave no image")
    if len(stdout) > 16 * MAX_IMAGE_PIXELS + 4096:
        raise refused
    try:
        arr = np.load(io.BytesIO(stdout), allow_pickle=False)
    except Exception:  # noqa: BLE001 - whatever np.load makes of garbage, it is no image
        raise refused from None
    ok = (
        isinstance(arr, np.ndarray)
        and arr.dtype in _DECODED_DTYPES
        and arr.ndim in (2, 3)
        and (arr.ndim == 2 or 1 <= arr.shape[2] <= MAX_CHANNELS)
        and 0 < arr.shape[0] * arr.shape[1] <= MAX_IMAGE_PIXELS
    )
    if not ok:
        raise refused
    return arr


def _run_child(
    code: str, args: list[str], data: bytes, name: str, what: str, memory_bytes: int
) -> subprocess.CompletedProcess:
    if os.name != "posix":  # without setrlimit the child cannot be bounded
        raise ImageError(
            f"cannot decode {name}: {what} is read only where it can be bounded (POSIX systems)"
        )
    try:
        return subprocess.run(
            _child.python_argv(code, *args, memory_bytes=memory_bytes),
            input=data,
            capture_output=True,
            timeout=CHILD_SECONDS,
            env=_child.child_env(),
        )
    except subprocess.TimeoutExpired:
        raise ImageError(f"cannot decode {name}: its {what} ran over {CHILD_SECONDS:g} s") from None
    except OSError as exc:
        raise ImageError(f"cannot decode {name}: its {what} did not start ({exc})") from None


def _decode_in_child(
    data: bytes, name: str, fmt: str, memory_bytes: int | None = None
) -> tuple[np.ndarray, list[str]]:
    """Decode in a child process limited to ``memory_bytes`` of address space (default
    :data:`CHILD_MEMORY_BYTES`) and :data:`CHILD_SECONDS`; the array and what the child said
    on stderr, or :class:`ImageError`.
    """
    budget = max(1, int(CHILD_MEMORY_BYTES if memory_bytes is None else memory_bytes))
    r = _run_child(_CHILD, [str(MAX_IMAGE_PIXELS)], data, name, f"{fmt} decoder", budget)
    said = r.stderr.decode("utf-8", "replace").splitlines()
    if r.returncode == 4:
        raise ImageError(
            f"image {name} is too large: its {fmt} codestream decodes to over "
            f"{MAX_IMAGE_PIXELS} px (pbpf_lab.image_input.MAX_IMAGE_PIXELS)"
        )
    if r.returncode != 0:
        # A decoder refused by the limit fails as a corrupt file does (or is killed).
        raise ImageError(
            f"cannot decode {name}: corrupt or truncated, or its {fmt} decoder "
            f"needed more than {budget / 2**20:.0f} MB"
        )
    return _child_answer(r.stdout, name, f"{fmt} decoder"), said


def _imdecode(data: bytes, fmt: str) -> np.ndarray | None:
    # OpenCV decodes HDR and OpenEXR from a file: given bytes, it writes them to a named
    # temporary file, which a kill leaves in TMPDIR. Here that file has no name (Linux).
    if fmt in ("HDR", "OpenEXR") and os.path.isdir("/proc/self/fd"):
        with tempfile.TemporaryFile() as fh:
            fh.write(data)
            fh.flush()
            return cv2.imread(f"/proc/self/fd/{fh.fileno()}", cv2.IMREAD_UNCHANGED)
    return cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)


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


@contextlib.contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """Route what C libraries write to file descriptor 2 (libpng's warnings, libjpeg's
    "Corrupt JPEG data", FFmpeg's log) into the yielded list of lines, not the terminal.

    Python's own ``sys.stderr`` is flushed first and restored after, so the command line
    still prints exactly one line of its own. If descriptor 2 cannot be duplicated, the
    block runs unchanged.
    """
    lines: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(t for t in tmp.read().decode("utf-8", "replace").splitlines() if t.strip())


#: Largest camera index OpenCV takes (a C int).
_MAX_CAMERA_INDEX = 2**31 - 1


# The child that grabs one frame from a video file or stream (argv: the source, the
# timeout in ms, the largest frame in px); the frame on stdout as .npy.
_CAPTURE_CHILD = """
import cv2, numpy as np
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
source, ms, most = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
timeouts = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms]
cap = cv2.VideoCapture(source, cv2.CAP_ANY, timeouts)
if not cap.isOpened():
    sys.exit(3)
if cap.get(cv2.CAP_PROP_FRAME_WIDTH) * cap.get(cv2.CAP_PROP_FRAME_HEIGHT) > most:
    sys.exit(4)
ok, frame = cap.read()
if not ok or frame is None or frame.size == 0:
    sys.exit(5)
if frame.shape[0] * frame.shape[1] > most:
    sys.exit(4)
out = __import__("io").BytesIO()
np.save(out, frame, allow_pickle=False)
sys.stdout.buffer.write(out.getbuffer())
"""

#: The major device number of Linux's video4linux devices (/dev/video*).
_V4L2_MAJOR = 81


def _local_source(device: str) -> np.ndarray | None:
    # A video source that names a local path: an image file is read as one (its header
    # checked), a regular file or a camera device is left to the child, anything else (a
    # FIFO that blocks for ever, /dev/zero, a folder) is refused. None: not a local path.
    try:
        st = os.stat(device)
    except (OSError, ValueError):
        return None  # a URL, an image sequence ("frame%03d.png"), or nothing: the child says
    if stat.S_ISREG(st.st_mode):
        with open(device, "rb") as fh:
            head = fh.read(64)
        if _image_headers.is_image(head):
            try:
                return load_image(device)
            except ImageError as exc:
                raise CameraError(str(exc)) from None
        return None
    if stat.S_ISCHR(st.st_mode) and (
        sys.platform != "linux" or os.major(st.st_rdev) == _V4L2_MAJOR
    ):
        return None
    raise CameraError(
        f"not a camera or a video file: {output.printable(device)} (a FIFO, a device or a folder)"
    )


def _capture_in_child(device: str) -> np.ndarray:
    shown = checks.describe(device)
    ms = int(CAMERA_TIMEOUT_S * 1000)
    try:
        r = _run_child(
            _CAPTURE_CHILD,
            [device, str(ms), str(MAX_IMAGE_PIXELS)],
            b"",
            shown,
            "video reader",
            CHILD_MEMORY_BYTES,
        )
    except ImageError as exc:
        raise CameraError(f"no camera at {shown}: {str(exc).split(': ', 1)[-1]}") from None
    if r.returncode == 3:
        raise CameraError(f"no camera at {shown}: OpenCV could not open it")
    if r.returncode == 4:
        raise CameraError(
            f"camera {shown} delivers frames over the limit of {MAX_IMAGE_PIXELS} px "
            "(pbpf_lab.image_input.MAX_IMAGE_PIXELS)"
        )
    if r.returncode == 5:
        raise CameraError(f"camera {shown} opened but delivered no frame")
    if r.returncode != 0:
        raise CameraError(
            f"no camera at {shown}: its video reader failed, or needed more than "
            f"{CHILD_MEMORY_BYTES >> 20} MB"
        )
    try:
        return _child_answer(r.stdout, shown, "video reader")
    except ImageError as exc:
        raise CameraError(str(exc)) from None


def _check_device(device) -> int | str:
    # A camera index in OpenCV's range, or a file or URL; anything else is CameraError.
    if isinstance(device, (bool, np.bool_)) or not isinstance(device, (int, np.integer, str)):
        raise CameraError(
            f"a camera is an index or a video file or URL, got {checks.describe(device)}"
        )
    if not isinstance(device, str) and not 0 <= int(device) <= _MAX_CAMERA_INDEX:
        raise CameraError(
            f"no camera at {checks.describe(int(device))}: an index is between 0 and "
            f"{_MAX_CAMERA_INDEX}"
        )
    return device if isinstance(device, str) else int(device)


def open_video(device: int | str = 0):
    """A :class:`cv2.VideoCapture` kept open on a camera, a video file or a stream, for a
    loop that grabs many frames (:class:`pbpf_lab.drive.VideoCamera`), checked as
    :func:`capture_frame` checks its source: a local path is a regular file or a camera
    device (an image file with its header checked first), a file or stream is opened with
    :data:`CAMERA_TIMEOUT_S` to open and to read, and its frames must be at most
    :data:`MAX_IMAGE_PIXELS` as it declares them.

    Raises
    ------
    CameraError
        No camera or video can be opened there, or its frames are too large.
    """
    device = _check_device(device)
    if isinstance(device, str):
        _local_source(device)
    ms = int(CAMERA_TIMEOUT_S * 1000)
    with quiet_opencv(), captured_stderr():
        try:
            if isinstance(device, str):
                timeouts = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms]
                cap = cv2.VideoCapture(device, cv2.CAP_ANY, timeouts)
            else:
                cap = cv2.VideoCapture(device)
        except cv2.error as exc:
            raise CameraError(
                f"no camera at {checks.describe(device)}: {str(exc).strip().splitlines()[-1]}"
            ) from None
    if cap.isOpened():
        w, h = cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)
        if w * h > MAX_IMAGE_PIXELS:
            cap.release()
            raise CameraError(
                f"camera {checks.describe(device)} delivers {w:.0f} x {h:.0f} px frames, over "
                f"the limit of {MAX_IMAGE_PIXELS} px (pbpf_lab.image_input.MAX_IMAGE_PIXELS)"
            )
    return cap


def capture_frame(device: int | str = 0) -> np.ndarray:
    """Grab one frame from a camera through :class:`cv2.VideoCapture`, as float32 gray.

    ``device`` is a camera index or a video file/stream URL. OpenCV neither raises nor
    returns anything useful without a camera (it prints warnings, which are silenced here):
    both cases become a :class:`~pbpf_lab.errors.CameraError`. A file or stream is read in
    a child process bounded as the AVIF decoder is (:data:`CHILD_MEMORY_BYTES`,
    :data:`CHILD_SECONDS`, no code from the current folder), with FFmpeg's open and read
    timeouts set to :data:`CAMERA_TIMEOUT_S`, so a server that accepts and never answers
    is given up within seconds and a frame over :data:`MAX_IMAGE_PIXELS` is refused. A
    local path must be a regular file or a camera device (a FIFO would block for ever); an
    image file is read as :func:`load_image` reads it, its header checked first.

    Raises
    ------
    CameraError
        No camera could be opened, it delivered no frame, or its frames are too large.
    """
    device = _check_device(device)
    if isinstance(device, str):
        frame = _local_source(device)
        if frame is not None:
            return frame
        frame = _capture_in_child(device)
        return as_gray(frame, what="camera frame", colour_order="BGR")
    with quiet_opencv(), captured_stderr():
        try:
            cap = cv2.VideoCapture(int(device))
        except cv2.error as exc:
            raise CameraError(
                f"no camera at {device!r}: {str(exc).strip().splitlines()[-1]}"
            ) from None
        try:
            if not cap.isOpened():
                raise CameraError(f"no camera at {device!r}: OpenCV could not open it")
            ok, frame = cap.read()
        finally:
            cap.release()
    if not ok or frame is None or frame.size == 0:
        raise CameraError(f"camera {device!r} opened but delivered no frame")
    return as_gray(frame, what="camera frame", colour_order="BGR")
