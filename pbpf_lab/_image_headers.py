"""The size an image file declares, read from its header before any pixel is decoded.

A decoder allocates what the header asks for: a 331-byte JPEG can ask for 30000 x 30000 px.
:func:`declared` reads, for every format OpenCV decodes, the numbers that decide what its
decoder will allocate (width and height; channels; the tiles of a TIFF or JPEG 2000 file;
the scans of a progressive JPEG) so :mod:`pbpf_lab.image_input` can refuse a bomb unread.

Formats (identified by their signature, as OpenCV's decoders do): PNG (and APNG), BMP/DIB,
JPEG, JPEG 2000 (JP2 and raw codestreams, HTJ2K included), TIFF and BigTIFF, WebP (lossy,
lossless, extended), GIF, PBM/PGM/PPM/PAM, PFM, Sun raster, Radiance HDR, OpenEXR, QOI.
AVIF and JPEG XL wrap a codestream whose frames may be larger than the container says, so
for them :attr:`Declared.bounded` is False and the caller decodes under a memory limit
instead. Bytes in no format listed here are no image OpenCV reads: :class:`Malformed`.

Not the paper's: a guard of the vision stage's input.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass
from typing import Literal


class Malformed(ValueError):
    """The bytes are in no format read here, or their header is cut short or inconsistent."""


@dataclass(frozen=True)
class Declared:
    """What a header declares.

    Attributes
    ----------
    format : str
        The format's name, e.g. ``"PNG"``.
    width, height : int
        The image's size, px.
    channels : int
        Samples per pixel (1 gray, 3 colour, 4 with alpha; more is declared by some formats).
    buffer_px : int
        The largest buffer other than the image the decoder allocates, px (a TIFF tile, a
        JPEG 2000 tile); 0 when there is none.
    tiles : int
        Tiles the decoder keeps a structure for (JPEG 2000, TIFF); 1 for untiled formats.
    scans : int
        Scans of a progressive JPEG (each one a pass over the whole image); 1 otherwise.
    bounded : bool
        Whether the numbers above bound the decoder's allocations (False: AVIF, JPEG XL).
    """

    format: str
    width: int
    height: int
    channels: int = 1
    buffer_px: int = 0
    tiles: int = 1
    scans: int = 1
    bounded: bool = True

    @property
    def pixels(self) -> int:
        return self.width * self.height


def _u(
    data: bytes, at: int, n: int, order: Literal["big", "little"] = "big", signed: bool = False
) -> int:
    if at < 0 or at + n > len(data):
        raise Malformed("the header is cut short")
    return int.from_bytes(data[at : at + n], order, signed=signed)


# --- PNG, BMP, GIF, QOI, Sun raster: fixed headers -----------------------------------------


#: Most ancillary chunks a PNG may hold (text, colour profiles, private chunks): libpng
#: keeps up to 1000, and a real file has a handful.
MAX_PNG_ANCILLARY = 256
#: Most bytes the compressed ancillary chunks of a PNG (zTXt, iTXt, iCCP) may inflate to,
#: together. libpng inflates each of them while reading the header, up to 8 MB apiece: a
#: 6.8 MB file of a thousand of them asked 3.4 GB and a minute.
MAX_PNG_INFLATED_BYTES = 8 << 20


def _inflated_size(body: bytes, kind: bytes, budget: int) -> int:
    # What a compressed ancillary chunk inflates to, counted up to budget + 1 bytes.
    name_end = body.find(b"\0")
    if name_end < 0:
        return 0
    if kind == b"iTXt":  # keyword, flag, method, language, translated keyword, text
        if body[name_end + 1 : name_end + 2] != b"\1":
            return 0  # uncompressed text: its size is its length, counted with the file
        rest = body[name_end + 3 :]
        for _ in range(2):
            cut = rest.find(b"\0")
            if cut < 0:
                return 0
            rest = rest[cut + 1 :]
        stream = rest
    else:  # zTXt, iCCP: keyword, method, stream
        stream = body[name_end + 2 :]
    out = zlib.decompressobj()
    try:
        return len(out.decompress(stream, budget + 1))
    except zlib.error:
        return 0  # libpng gives up on it too


def _png_chunks(d: bytes):
    # (type, body) of each chunk after IHDR, through IEND, as libpng reads them.
    i = 8 + 12 + 13
    while i + 8 <= len(d):
        n, kind = _u(d, i, 4), d[i + 4 : i + 8]
        if n > len(d) - i - 12:
            name = kind.decode("ascii", "backslashreplace")
            raise Malformed(f"corrupt or truncated: its PNG chunk {name} runs past the file's end")
        if kind == b"IEND":
            return
        yield kind, d[i + 8 : i + 8 + n]
        i += 12 + n


def _png(d: bytes) -> Declared:
    # The ancillary chunks are read (the compressed ones inflated) before and after the
    # image data: they are bounded too.
    if d[12:16] != b"IHDR" or _u(d, 8, 4) != 13:
        raise Malformed("a PNG must start with its IHDR header")
    w, h, colour = _u(d, 16, 4), _u(d, 20, 4), _u(d, 25, 1)
    channels = {0: 1, 2: 3, 3: 4, 4: 2, 6: 4}.get(colour, 4)  # palette + tRNS: 4
    ancillary, inflated, frames = 0, 0, 0
    for kind, body in _png_chunks(d):
        if kind == b"fcTL":  # an APNG frame: inside the canvas, or the decoder refuses it
            frames += 1
            fw, fh, fx, fy = (_u(body, 4 * k, 4) for k in range(1, 5))
            if fx + fw > w or fy + fh > h:
                raise Malformed("an APNG frame lies outside its canvas")
        if kind[:1].isupper():
            continue  # critical: PLTE, IDAT (the image, sized by IHDR)
        ancillary += 1
        if kind in (b"zTXt", b"iTXt", b"iCCP"):
            inflated += _inflated_size(body, kind, max(0, MAX_PNG_INFLATED_BYTES - inflated))
    if ancillary > MAX_PNG_ANCILLARY:
        raise Malformed(f"a PNG with over {MAX_PNG_ANCILLARY} ancillary chunks (text, profiles)")
    if inflated > MAX_PNG_INFLATED_BYTES:
        raise Malformed(
            "its compressed PNG text and profiles inflate to over "
            f"{MAX_PNG_INFLATED_BYTES >> 20} MB"
        )
    return Declared("PNG", w, h, channels, tiles=max(1, frames))


def _bmp(d: bytes) -> Declared:
    size = _u(d, 14, 4, "little")
    if size == 12:  # OS/2 1.x: 16-bit sizes
        w, h = _u(d, 18, 2, "little"), _u(d, 20, 2, "little")
    else:  # negative height: top-down rows
        w, h = abs(_u(d, 18, 4, "little", True)), abs(_u(d, 22, 4, "little", True))
    bits = _u(d, 28 if size != 12 else 24, 2, "little")
    return Declared("BMP", w, h, 4 if bits == 32 else 3 if bits > 8 else 1)


def _gif(d: bytes) -> Declared:
    # Every frame must lie inside the logical screen (OpenCV asserts it before allocating).
    return Declared("GIF", _u(d, 6, 2, "little"), _u(d, 8, 2, "little"), 4)


def _qoi(d: bytes) -> Declared:
    return Declared("QOI", _u(d, 4, 4), _u(d, 8, 4), _u(d, 12, 1))


def _sun(d: bytes) -> Declared:
    depth = _u(d, 12, 4)
    return Declared("Sun raster", _u(d, 4, 4), _u(d, 8, 4), max(1, depth // 8))


# --- JPEG ----------------------------------------------------------------------------------

_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _jpeg(d: bytes) -> Declared:
    i = 2
    while True:
        if _u(d, i, 1) != 0xFF:
            raise Malformed("a JPEG marker is corrupt")
        m = _u(d, i + 1, 1)
        if m == 0xFF:  # fill byte
            i += 1
        elif m in (0x01, 0xD8) or 0xD0 <= m <= 0xD7:  # markers without a length
            i += 2
        elif m in (0xD9, 0xDA):
            raise Malformed("a JPEG without a frame header")
        elif m in _SOF:
            h, w, nf = _u(d, i + 5, 2), _u(d, i + 7, 2), _u(d, i + 9, 1)
            # A scan marker cannot appear inside entropy-coded data (0xFF there is always
            # followed by 0x00 or a restart marker): this counts the scans, or more.
            return Declared("JPEG", w, h, nf, scans=max(1, d.count(b"\xff\xda")))
        else:  # APPn, DQT, DHT, COM ...: skip
            i += 2 + _u(d, i + 2, 2)


# --- JPEG 2000 ----------------------------------------------------------------------------


def _j2k_codestream(d: bytes, at: int, fmt: str) -> Declared:
    if d[at : at + 4] != b"\xff\x4f\xff\x51":
        raise Malformed("a JPEG 2000 codestream must start with SOC and SIZ")
    s = at + 4
    xsiz, ysiz, xo, yo = (_u(d, s + 4 + 4 * k, 4) for k in range(4))
    xt, yt, xto, yto = (_u(d, s + 20 + 4 * k, 4) for k in range(4))
    comps = _u(d, s + 36, 2)
    w, h = xsiz - xo, ysiz - yo
    if w <= 0 or h <= 0 or xt == 0 or yt == 0 or xto > xo or yto > yo:
        raise Malformed("its JPEG 2000 image and tile sizes are inconsistent")
    tiles = -(-(xsiz - xto) // xt) * -(-(ysiz - yto) // yt)
    return Declared(fmt, w, h, comps, buffer_px=min(xt, w) * min(yt, h), tiles=tiles)


def _boxes(d: bytes, start: int, end: int):
    # ISO base media / JP2 boxes: (type, content start, content end).
    i = start
    while i + 8 <= end:
        size, kind = _u(d, i, 4), d[i + 4 : i + 8]
        head = 8
        if size == 1:
            size, head = _u(d, i + 8, 8), 16
        elif size == 0:
            size = end - i
        if size < head or i + size > end:
            raise Malformed("a box of its container is cut short")
        yield kind, i + head, i + size
        i += size


def _jp2(d: bytes) -> Declared:
    for kind, a, _ in _boxes(d, 0, len(d)):
        if kind == b"jp2c":
            return _j2k_codestream(d, a, "JPEG 2000")
    raise Malformed("a JP2 file without a codestream")


# --- TIFF ----------------------------------------------------------------------------------

_TIFF_SIZES = {
    1: 1,
    2: 1,
    3: 2,
    4: 4,
    5: 8,
    6: 1,
    7: 1,
    8: 2,
    9: 4,
    10: 8,
    11: 4,
    12: 8,
    13: 4,
    16: 8,
    17: 8,
    18: 8,
}


def _tiff(d: bytes) -> Declared:
    order: Literal["big", "little"] = "little" if d[:2] == b"II" else "big"
    big = _u(d, 2, 2, order) == 43
    if big:
        ifd, count_n, entry_n, value_n = _u(d, 8, 8, order), 8, 20, 8
    else:
        ifd, count_n, entry_n, value_n = _u(d, 4, 4, order), 2, 12, 4
    n = _u(d, ifd, count_n, order)
    if ifd + count_n + n * entry_n > len(d):
        raise Malformed("its TIFF directory runs past the end of the file")
    tags: dict[int, list[int]] = {}
    for k in range(n):
        e = ifd + count_n + k * entry_n
        tag, kind = _u(d, e, 2, order), _u(d, e + 2, 2, order)
        count = _u(d, e + 4, value_n, order)
        size = _TIFF_SIZES.get(kind, 0)
        if size * count > len(d):
            # libtiff would allocate for it before finding the file too short.
            raise Malformed(f"TIFF tag {tag} declares more data than the file holds")
        if tag in (256, 257, 277, 322, 323) and size in (2, 4, 8) and count:
            where = e + 4 + value_n
            if size * count > value_n:
                where = _u(d, where, value_n, order)
            # A tag given twice: readers differ on which they keep (libtiff the first), so
            # the larger bounds both.
            tags[tag] = [max(tags.get(tag, [0])[0], _u(d, where, size, order))]
    if 256 not in tags or 257 not in tags:
        raise Malformed("a TIFF without its image width and length")
    w, h = tags[256][0], tags[257][0]
    spp = tags.get(277, [1])[0]
    tw, th = tags.get(322, [0])[0], tags.get(323, [0])[0]
    tiles = -(-w // tw) * -(-h // th) if tw and th else 1
    return Declared("BigTIFF" if big else "TIFF", w, h, spp, buffer_px=tw * th, tiles=tiles)


# --- WebP ----------------------------------------------------------------------------------


def _webp(d: bytes) -> Declared:
    chunk = d[12:16]
    if chunk == b"VP8 ":
        if d[23:26] != b"\x9d\x01\x2a":
            raise Malformed("a lossy WebP frame without its start code")
        return Declared("WebP", _u(d, 26, 2, "little") & 0x3FFF, _u(d, 28, 2, "little") & 0x3FFF, 3)
    if chunk == b"VP8L":
        bits = _u(d, 21, 4, "little")
        return Declared("WebP", (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1, 4)
    if chunk == b"VP8X":  # the canvas bounds every frame (libwebp checks it)
        return Declared("WebP", _u(d, 24, 3, "little") + 1, _u(d, 27, 3, "little") + 1, 4)
    raise Malformed("a WebP file of an unknown kind")


# --- Netpbm (PBM, PGM, PPM, PAM), PFM, Radiance HDR: text headers -------------------------

_HEADER_BYTES = 1 << 16  # text headers end well before this; past it, the file is not one


def _tokens(d: bytes, start: int, n: int) -> list[int]:
    text = re.sub(rb"#[^\n\r]*", b" ", d[start:_HEADER_BYTES])
    parts = text.split(None, n)[:n]
    if len(parts) < n or not all(p.isdigit() for p in parts):
        raise Malformed("its Netpbm header does not give the image size")
    return [int(p) for p in parts]


def _pnm(d: bytes) -> Declared:
    kind = d[1:2]
    if kind == b"7":  # PAM: KEY value lines up to ENDHDR
        head = d[:_HEADER_BYTES].split(b"ENDHDR", 1)[0]
        fields = dict(re.findall(rb"^\s*(WIDTH|HEIGHT|DEPTH)\s+(\d+)", head, re.M))
        if b"WIDTH" not in fields or b"HEIGHT" not in fields:
            raise Malformed("a PAM header without its width and height")
        return Declared(
            "PAM", int(fields[b"WIDTH"]), int(fields[b"HEIGHT"]), int(fields.get(b"DEPTH", b"1"))
        )
    if kind in (b"F", b"f"):
        return _pfm(d, kind)
    w, h = _tokens(d, 2, 2)
    return Declared("PNM", w, h, 3 if kind in (b"3", b"6") else 1)


_INT_MAX = 2**31 - 1


def _c_int(text: bytes) -> int:
    # atoi / sscanf("%d"): optional sign and digits after leading white space, else 0. A
    # value beyond a C int is refused (the decoder's would wrap).
    m = re.match(rb"[ \t\n\v\f\r]*([-+]?\d+)", text)
    value = int(m.group(1)[:12]) if m else 0
    if abs(value) > _INT_MAX:
        raise Malformed("its header gives a size beyond a C int")
    return value


def _pfm(d: bytes, kind: bytes) -> Declared:
    # OpenCV: "PF" or "Pf", a newline, then each number up to the next white-space byte.
    if d[2:3] != b"\n":
        raise Malformed("a PFM header without its line break")
    fields = re.match(rb"([^ \t\n\v\f\r]{0,2048})[ \t\n\v\f\r]([^ \t\n\v\f\r]{0,2048})", d[3:8192])
    if not fields:
        raise Malformed("a PFM header without its width and height")
    w, h = _c_int(fields.group(1)), _c_int(fields.group(2))
    return Declared("PFM", w, h, 3 if kind == b"F" else 1)


def _fgets(d: bytes, limit: int = 128):
    # The lines C's fgets(buf, 128) returns: a line longer than 127 bytes comes in pieces.
    i = 0
    while i < len(d) and i < _HEADER_BYTES:
        end = d.find(b"\n", i, i + limit - 1)
        end = i + limit - 1 if end < 0 else end + 1
        yield d[i:end]
        i = end


def _hdr(d: bytes) -> Declared:
    # OpenCV's RGBE reader: the first line, then lines up to one that starts with a newline
    # (the header's end), then the resolution line, read as sscanf("-Y %d +X %d").
    lines = _fgets(d)
    next(lines, None)
    for line in lines:
        if line[:1] == b"\n":
            break
    else:
        raise Malformed("a Radiance HDR header without its end")
    size = next(lines, b"").split(b"\0")[0]
    m = re.match(rb"-Y[ \t\n\v\f\r]*([-+]?\d+)[ \t\n\v\f\r]*\+X[ \t\n\v\f\r]*([-+]?\d+)", size)
    if not m:
        raise Malformed("a Radiance HDR header without its resolution line (-Y H +X W)")
    return Declared("HDR", _c_int(m.group(2)), _c_int(m.group(1)), 3)


# --- OpenEXR -------------------------------------------------------------------------------


def _exr_attributes(d: bytes):
    # (name, value start, value size) of each attribute of an OpenEXR header.
    i = 8
    while True:
        name_end = d.find(b"\0", i, i + 256)
        if name_end < 0:
            raise Malformed("an OpenEXR header is cut short")
        if name_end == i:
            return  # the header's end
        type_end = d.find(b"\0", name_end + 1, name_end + 257)
        if type_end < 0:
            raise Malformed("an OpenEXR header is cut short")
        size = _u(d, type_end + 1, 4, "little")
        v = type_end + 5
        if v + size > len(d):
            raise Malformed("an OpenEXR attribute runs past the end of the file")
        yield d[i:name_end], v, size
        i = v + size


def _exr_channels(d: bytes, v: int, size: int) -> int:
    j, n = v, 0
    while j < v + size and d[j] != 0:
        k = d.find(b"\0", j, v + size)
        if k < 0:
            raise Malformed("an OpenEXR channel list is cut short")
        j = k + 17  # the name, then 16 bytes of layout
        n += 1
    return n


def _exr(d: bytes) -> Declared:
    # An attribute given twice: the larger bounds whichever the decoder keeps.
    w = h = channels = tile = 0
    window = False
    for name, v, size in _exr_attributes(d):
        if name == b"dataWindow":
            x0, y0, x1, y1 = (_u(d, v + 4 * k, 4, "little", True) for k in range(4))
            bw, bh = max(0, x1 - x0 + 1), max(0, y1 - y0 + 1)
            if not window or bw * bh > w * h:
                w, h = bw, bh
            window = True
        elif name == b"channels":
            channels = max(channels, _exr_channels(d, v, size))
        elif name == b"tiles":
            tile = max(tile, _u(d, v, 4, "little") * _u(d, v + 4, 4, "little"))
    if not window:
        raise Malformed("an OpenEXR header without its data window")
    return Declared("OpenEXR", w, h, channels, buffer_px=tile)


# --- AVIF, JPEG XL: containers of a codestream -------------------------------------------


def _avif(d: bytes) -> Declared:
    # ispe gives the container's claim; the AV1 frames inside may be larger.
    sizes = [
        (_u(d, m.start() + 8, 4), _u(d, m.start() + 12, 4))
        for m in re.finditer(rb"ispe", d[: 1 << 20])
        if m.start() + 16 <= len(d)
    ]
    w, h = max(sizes, key=lambda s: s[0] * s[1], default=(1, 1))
    return Declared("AVIF", w, h, 4, bounded=False)


def _jxl(d: bytes) -> Declared:
    return Declared("JPEG XL", 1, 1, 4, bounded=False)


# --- Dispatch ------------------------------------------------------------------------------

_AVIF_BRANDS = (b"avif", b"avis")


def _is_avif(d: bytes) -> bool:
    if len(d) < 12 or d[4:8] != b"ftyp":
        return False
    box = d[8 : min(len(d), _u(d, 0, 4))]
    return box[:4] in _AVIF_BRANDS or any(
        box[k : k + 4] in _AVIF_BRANDS for k in range(8, len(box) - 3, 4)
    )


_FORMATS = (
    (lambda d: d.startswith(b"\x89PNG\r\n\x1a\n"), _png),
    (lambda d: d.startswith(b"BM"), _bmp),
    (lambda d: d.startswith(b"\xff\xd8\xff"), _jpeg),
    (lambda d: d.startswith(b"\x00\x00\x00\x0cjP  \r\n\x87\n"), _jp2),
    (
        lambda d: d.startswith(b"\xff\x4f\xff\x51"),
        lambda d: _j2k_codestream(d, 0, "JPEG 2000 codestream"),
    ),
    (lambda d: d[:4] in (b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"), _tiff),
    (lambda d: d[:4] == b"RIFF" and d[8:12] == b"WEBP", _webp),
    (lambda d: d[:6] in (b"GIF87a", b"GIF89a"), _gif),
    (lambda d: re.match(rb"P[1-7Ff]\s", d[:3]) is not None, _pnm),
    (lambda d: d.startswith(b"\x59\xa6\x6a\x95"), _sun),
    (lambda d: d.startswith((b"#?RGBE", b"#?RADIANCE")), _hdr),
    (lambda d: d.startswith(b"\x76\x2f\x31\x01"), _exr),
    (lambda d: d.startswith(b"qoif"), _qoi),
    (_is_avif, _avif),
    (lambda d: d.startswith((b"\xff\x0a", b"\x00\x00\x00\x0cJXL \r\n\x87\n")), _jxl),
)

#: The formats :func:`declared` knows, for messages.
FORMAT_NAMES = (
    "PNG",
    "BMP",
    "JPEG",
    "JPEG 2000",
    "TIFF",
    "WebP",
    "GIF",
    "PBM/PGM/PPM/PAM",
    "PFM",
    "Sun raster",
    "Radiance HDR",
    "OpenEXR",
    "QOI",
    "AVIF",
    "JPEG XL",
)


def is_image(head: bytes) -> bool:
    """Whether bytes start with the signature of a format :func:`declared` reads."""
    return any(matches(head) for matches, _ in _FORMATS)


def declared(data: bytes) -> Declared:
    """What the header of an image file's bytes declares, without decoding a pixel.

    Raises
    ------
    Malformed
        The bytes are in none of :data:`FORMAT_NAMES`, or the header is cut short or
        inconsistent.

    Examples
    --------
    >>> import struct
    >>> d = declared(b"GIF89a" + struct.pack("<HH", 640, 480) + bytes(7))
    >>> d.format, d.width, d.height
    ('GIF', 640, 480)
    """
    for matches, read in _FORMATS:
        if matches(data):
            return read(data)
    raise Malformed("not an image in a format pbpf_lab reads (" + ", ".join(FORMAT_NAMES) + ")")
