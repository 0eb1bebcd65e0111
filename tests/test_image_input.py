"""Image input against hostile files: every format OpenCV reads is sized from its header
before a pixel is decoded, and a bomb is refused unread."""

import os
import socket
import struct
import threading
import time
import zlib

import cv2
import numpy as np
import pytest

from pbpf_lab import image_input
from pbpf_lab._image_headers import declared
from pbpf_lab.errors import CameraError, ImageError
from pbpf_lab.image_input import capture_frame, check_declared, decode_image, load_image

BIG = 30_000  # 900 MP declared: far over the limit, a few hundred bytes on disk


# --- crafted headers, one per format --------------------------------------------------------


def _png_chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png(w, h):
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IEND", b"")


def bmp(w, h):
    info = struct.pack("<IiiHHIIiiII", 40, w, h, 1, 24, 0, 0, 2835, 2835, 0, 0)
    return b"BM" + struct.pack("<IHHI", 54 + len(info), 0, 0, 54) + info


def jpeg(w, h, components=3, scans=1):
    sof = struct.pack(">BHHB", 8, h, w, components) + b"".join(
        bytes([k + 1, 0x11, 0]) for k in range(components)
    )
    sos = b"\xff\xda" + struct.pack(">HB", 8, 1) + b"\x01\x00\x00\x3f\x00"
    return (
        b"\xff\xd8"
        + b"\xff\xe0"
        + struct.pack(">H", 16)
        + b"JFIF\0\x01\x01"
        + bytes(7)
        + b"\xff\xc2"
        + struct.pack(">H", 2 + len(sof))
        + sof
        + sos * scans
        + b"\xff\xd9"
    )


def j2k(w, h, components=3, tile=None):
    t = tile or (w, h)
    siz = struct.pack(">HIIIIIIIIH", 0, w, h, 0, 0, t[0], t[1], 0, 0, components)
    siz += b"\x07\x01\x01" * components
    return b"\xff\x4f\xff\x51" + struct.pack(">H", 2 + len(siz)) + siz + b"\xff\xd9"


def jp2(w, h, **kw):
    def box(kind, body):
        return struct.pack(">I", 8 + len(body)) + kind + body

    ihdr = box(b"ihdr", struct.pack(">IIHBBBB", h, w, 3, 7, 7, 0, 0))
    return (
        b"\x00\x00\x00\x0cjP  \r\n\x87\n"
        + box(b"ftyp", b"jp2 \0\0\0\0jp2 ")
        + box(b"jp2h", ihdr)
        + box(b"jp2c", j2k(w, h, **kw))
    )


def tiff(w, h, samples=1, tile=None, strip_count=1):
    tags = [
        (256, 4, 1, w),
        (257, 4, 1, h),
        (258, 3, 1, 8),
        (259, 3, 1, 1),
        (262, 3, 1, 1),
        (273, 4, strip_count, 8),
        (277, 3, 1, samples),
    ]
    if tile:
        tags += [(322, 4, 1, tile[0]), (323, 4, 1, tile[1])]
    ifd = struct.pack("<H", len(tags)) + b"".join(struct.pack("<HHII", *t) for t in tags)
    return b"II*\0" + struct.pack("<I", 8) + ifd + struct.pack("<I", 0)


def bigtiff(w, h):
    tags = [(256, 16, 1, w), (257, 16, 1, h)]
    ifd = struct.pack("<Q", len(tags)) + b"".join(struct.pack("<HHQQ", *t) for t in tags)
    return b"II+\0" + struct.pack("<HHQ", 8, 0, 16) + ifd + struct.pack("<Q", 0)


def webp(w, h, kind):
    if kind == "VP8X":
        body = (
            b"VP8X"
            + struct.pack("<I", 10)
            + bytes(4)
            + (w - 1).to_bytes(3, "little")
            + (h - 1).to_bytes(3, "little")
        )
    elif kind == "VP8L":
        bits = (w - 1) | (h - 1) << 14
        body = b"VP8L" + struct.pack("<I", 5) + b"\x2f" + struct.pack("<I", bits)
    else:
        frame = b"\x00\x00\x00\x9d\x01\x2a" + struct.pack("<HH", w, h)
        body = b"VP8 " + struct.pack("<I", len(frame)) + frame
    return b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WEBP" + body


def gif(w, h):
    return b"GIF89a" + struct.pack("<HHBBB", w, h, 0, 0, 0) + b"\x3b"


def pnm(w, h):
    return b"P5\n# a comment\n%d %d\n255\n" % (w, h)


def pam(w, h, depth=1):
    return b"P7\nWIDTH %d\nHEIGHT %d\nDEPTH %d\nMAXVAL 255\nENDHDR\n" % (w, h, depth)


def pfm(w, h):
    return b"PF\n%d %d\n-1.0\n" % (w, h)


def sun(w, h):
    return struct.pack(">8I", 0x59A66A95, w, h, 8, w * h, 1, 0, 0)


def hdr(w, h):
    return b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n" % (h, w)


def exr(w, h, channels=("B", "G", "R")):
    def attr(name, kind, value):
        return name + b"\0" + kind + b"\0" + struct.pack("<I", len(value)) + value

    chlist = (
        b"".join(c.encode() + b"\0" + struct.pack("<iBxxxii", 1, 0, 1, 1) for c in channels) + b"\0"
    )
    box = struct.pack("<4i", 0, 0, w - 1, h - 1)
    return (
        b"\x76\x2f\x31\x01"
        + struct.pack("<I", 2)
        + attr(b"channels", b"chlist", chlist)
        + attr(b"compression", b"compression", b"\0")
        + attr(b"dataWindow", b"box2i", box)
        + attr(b"displayWindow", b"box2i", box)
        + attr(b"lineOrder", b"lineOrder", b"\0")
        + attr(b"pixelAspectRatio", b"float", struct.pack("<f", 1))
        + attr(b"screenWindowCenter", b"v2f", struct.pack("<ff", 0, 0))
        + attr(b"screenWindowWidth", b"float", struct.pack("<f", 1))
        + b"\0"
    )


def qoi(w, h):
    return b"qoif" + struct.pack(">IIBB", w, h, 3, 0) + bytes(7) + b"\x01"


CRAFTED = {
    "PNG": png,
    "BMP": bmp,
    "JPEG": jpeg,
    "JPEG 2000": jp2,
    "JPEG 2000 codestream": j2k,
    "TIFF": tiff,
    "BigTIFF": bigtiff,
    "WebP VP8": lambda w, h: webp(w, h, "VP8 "),
    "WebP VP8L": lambda w, h: webp(w, h, "VP8L"),
    "WebP VP8X": lambda w, h: webp(w, h, "VP8X"),
    "GIF": gif,
    "PGM": pnm,
    "PAM": pam,
    "PFM": pfm,
    "Sun raster": sun,
    "HDR": hdr,
    "OpenEXR": exr,
    "QOI": qoi,
}
#: The largest sides each format's header can hold (VP8 and VP8L: 14 bits; GIF: 16).
SMALL_SIDES = {"WebP VP8": 16383, "WebP VP8L": 16384, "GIF": 65535}


@pytest.fixture
def no_decoding(monkeypatch):
    """Fail the test if anything reaches OpenCV's decoder."""

    def tripwire(*args, **kwargs):
        raise AssertionError("cv2.imdecode was called")

    monkeypatch.setattr(cv2, "imdecode", tripwire)


@pytest.mark.parametrize("fmt", CRAFTED)
def test_every_format_declares_its_size_from_the_header(fmt):
    for w, h in ((640, 480), (33, 7)):
        d = declared(CRAFTED[fmt](w, h))
        assert (d.width, d.height) == (w, h), fmt


@pytest.mark.parametrize("fmt", CRAFTED)
def test_a_bomb_in_every_format_is_refused_unread(fmt, no_decoding, tmp_path):
    side = min(BIG, SMALL_SIDES.get(fmt, BIG))
    data = CRAFTED[fmt](side, side)
    assert len(data) < 400  # a few hundred bytes ...
    with pytest.raises(ImageError, match="too large"):  # ... that would ask for 270-900 MP
        decode_image(data, "bomb")
    f = tmp_path / "bomb.img"
    f.write_bytes(data)
    with pytest.raises(ImageError, match="too large"):
        load_image(f)


def _encoded(ext, w, h, **kw):
    rng = np.random.default_rng(w * h)
    img = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    if ext in (".pfm", ".hdr"):
        img = img.astype(np.float32) / 255
    if ext == ".pgm":
        img = img[..., 0]
    ok, buf = cv2.imencode(ext, img, kw.get("params", []))
    assert ok
    return buf.tobytes()


READABLE = [
    ".png",
    ".bmp",
    ".jpg",
    ".jp2",
    ".tif",
    ".webp",
    ".pgm",
    ".ppm",
    ".pam",
    ".pfm",
    ".ras",
    ".hdr",
    ".gif",
]


@pytest.mark.parametrize("ext", READABLE)
def test_what_opencv_writes_is_sized_as_opencv_reads_it(ext):
    # The parsers against the decoder itself, on real files of odd sizes.
    for w, h in ((97, 61), (320, 240)):
        data = _encoded(ext, w, h)
        d = declared(data)
        arr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert (d.width, d.height) == (arr.shape[1], arr.shape[0]), ext
        assert decode_image(data).shape == (h, w)


def test_the_issues_jpeg_bomb_is_refused_unread(no_decoding):
    # A real JPEG whose frame header was edited to claim 30000 x 30000 px: OpenCV decoded
    # it whole (1.9 GB, 4-6 s) before the size check saw it.
    data = bytearray(_encoded(".jpg", 64, 48))
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", BIG, BIG)
    with pytest.raises(ImageError, match="30000 x 30000 px is over the limit"):
        decode_image(bytes(data), "bomb.jpg")


def test_the_frame_header_after_an_exif_thumbnail_is_the_one_read():
    # A phone JPEG's EXIF block holds a thumbnail with its own frame header: skipped by its
    # segment length, so the real frame header is the one read.
    thumb = jpeg(160, 120)
    data = bytearray(jpeg(BIG, BIG))
    app1 = b"\xff\xe1" + struct.pack(">H", 2 + 6 + len(thumb)) + b"Exif\0\0" + thumb
    data[2:2] = app1
    assert (declared(bytes(data)).width, declared(bytes(data)).height) == (BIG, BIG)


@pytest.mark.parametrize(
    "data, message",
    [
        (pam(64, 64, depth=1000), "1000 channels"),
        (tiff(64, 64, samples=500), "500 channels"),
        (jp2(64, 64, components=1000), "1000 channels"),
        (jpeg(64, 64, components=200), "200 channels"),
        (exr(64, 64, channels=[f"c{k}" for k in range(40)]), "40 channels"),
        (jp2(2000, 2000, tile=(1, 1)), "4000000 tiles"),
        (tiff(64, 64, tile=(100_000, 100_000)), "tile of 10000000000 px"),
        (jpeg(640, 480, scans=5000), "5000 scans"),
        (tiff(64, 64, strip_count=2**30), "more data than the file holds"),
    ],
)
def test_bombs_of_other_kinds_are_refused_unread(no_decoding, data, message):
    with pytest.raises(ImageError, match=message):
        decode_image(data, "x")


@pytest.mark.parametrize(
    "data",
    [
        b"hello",
        b"\x89PNG\r\n\x1a\n",
        b"\xff\xd8\xff\xe0\x00",
        b"II*\x00\xff\xff\xff\x00",
        b"P5\nxx yy\n",
        b"RIFF\0\0\0\0WEBPABCD",
        b"#?RADIANCE\nno resolution",
        bytes(100),
    ],
)
def test_malformed_headers_are_one_line_refusals(no_decoding, data):
    with pytest.raises(ImageError, match="cannot decode x: ") as exc:
        decode_image(data, "x")
    assert "\n" not in str(exc.value)


def test_a_library_complaint_ends_the_message_and_stays_off_the_terminal(capfd):
    data = bytearray(_encoded(".png", 64, 48))
    idat = data.index(b"IDAT")
    data[idat + 10 : idat + 20] = bytes(10)  # the image data, and its CRC, broken
    with pytest.raises(ImageError, match=r"cannot decode x.png: .*\(libpng"):
        decode_image(bytes(data), "x.png")
    assert capfd.readouterr().err == ""


def test_avif_is_decoded_in_a_bounded_child(monkeypatch):
    data = _encoded(".avif", 96, 64)
    d = check_declared(data)
    assert d.format == "AVIF" and not d.bounded and (d.width, d.height) == (96, 64)
    assert decode_image(data).shape == (64, 96)
    # Its container's claim is checked first, unread ...
    patched = data.replace(struct.pack(">II", 96, 64), struct.pack(">II", BIG, BIG))
    with pytest.raises(ImageError, match="too large"):
        decode_image(patched, "bomb.avif")
    # ... and the child's limits hold: too little memory, too little time.
    with pytest.raises(ImageError, match="needed more than 0 MB"):
        image_input._decode_in_child(data, "x.avif", "AVIF", memory_bytes=1)
    monkeypatch.setattr(image_input, "CHILD_SECONDS", 0.01)
    with pytest.raises(ImageError, match="ran over"):
        decode_image(data, "x.avif")


def test_files_that_are_not_regular_are_refused_unread(tmp_path):
    fifo = tmp_path / "fifo.png"
    os.mkfifo(fifo)
    with pytest.raises(ImageError, match="not a file"):  # would block for ever if opened
        load_image(fifo)
    with pytest.raises(ImageError, match="not a file"):  # would never end
        load_image("/dev/zero")
    huge = tmp_path / "huge.png"
    with open(huge, "wb") as fh:
        fh.truncate(image_input.MAX_FILE_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(ImageError, match="too large"):
        load_image(huge)


def test_camera_indices_beyond_opencvs_range_are_refused():
    for device in (99999999999999999999, -1, 2**31):
        with pytest.raises(CameraError, match="no camera at"):
            capture_frame(device)


def test_a_stream_that_never_answers_is_given_up():
    # A server that accepts and never replies: OpenCV used to wait 31 s.
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    held = []
    thread = threading.Thread(target=lambda: held.append(server.accept()), daemon=True)
    thread.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(CameraError, match="no camera"):
            capture_frame(f"http://127.0.0.1:{server.getsockname()[1]}/stream.mjpg")
    finally:
        for conn, _ in held:
            conn.close()
        server.close()
    assert time.perf_counter() - t0 < image_input.CAMERA_TIMEOUT_S + 3
