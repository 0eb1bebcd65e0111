"""A webcam over a lab floor, for the benchmarks: a scene on the floor plane, in metres, drawn
through a camera model into a frame, with the truth in pixels.

    frame = render(FloorScene(obstacles_m=((0.5, 0.4, 0.054),)), WebcamConditions(), rng=0)
    frame.image, frame.truth_px, frame.metres_per_px

The model, in the order light goes through it:

1. **The floor** (:func:`floor_reflectance`): a band-limited carpet fixed by its seed and
   defined in metres (so every resolution sees the same carpet), then tape, printed sheets,
   boxes, robots and the obstacles (a disk with an off-centre marking, as the bundled maps'),
   each drawn anti-aliased on a raster finer than the frame's pixels, gray or RGB.
2. **The light**: a linear ramp across the floor (``1 - gradient`` to ``1 + gradient``).
3. **Geometry**: each pixel integrates the floor over its footprint
   (``supersample`` x ``supersample`` samples). By default the camera looks straight down
   (:class:`StraightDown`: the frame's height spans ``field_height_m`` of floor, so a 4:3
   frame spans 1.74 m x 1.305 m at any resolution and a 16:9 one sees more on the sides);
   any other geometry (a tilted camera, a lens) is an object with ``pixel_to_floor(u, v)``
   and ``floor_to_pixel(x, y)`` (arrays in, arrays out; pixel centres at integer
   coordinates, metres on the floor), passed as ``geometry``.
4. **Optics**: defocus (a Gaussian of ``defocus_sigma_px``) and motion during the exposure
   (a line of ``motion_px`` at ``motion_angle_deg``, centred, so a moving obstacle's image
   is centred on its middle position).
5. **Sensor**: exposure gain on every level, white noise, saturation at 1, a response curve
   (``gamma``), 8 bits, and JPEG compression at ``jpeg_quality``.

Colours are RGB triplets in [0, 1]; a gray frame (``colour=False``) is the ITU-R 601 luma
of the colour one (what :func:`pbpf_lab.scene.load_image` makes of a colour frame).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

#: The template's scale (``pbpf_lab/data/template.json``): the paper's 1.74 m over 640 px.
TEMPLATE_M_PER_PX = 1.74 / 640
#: The bundled obstacles' radius, m (19.779 px of the template).
OBSTACLE_R_M = 19.779 * TEMPLATE_M_PER_PX
LUMA = np.array([0.299, 0.587, 0.114])

Colour = tuple  # (r, g, b) in [0, 1], or a single gray level


def _rgb(c) -> np.ndarray:
    a = np.asarray(c, dtype=float).reshape(-1)
    return np.repeat(a, 3) if a.size == 1 else a[:3]


@dataclass(frozen=True)
class Tape:
    """A strip of tape along a polyline ``points_m`` ((x, y) pairs, m), ``width_m`` wide."""

    points_m: tuple
    width_m: float = 0.025
    colour: Colour = (0.08,)


@dataclass(frozen=True)
class Box:
    """A square box seen from above: centre (m), side (m), rotation (degrees), colour."""

    x_m: float
    y_m: float
    side_m: float
    angle_deg: float = 0.0
    colour: Colour = (0.25,)


@dataclass(frozen=True)
class Sheet:
    """A printed sheet: a light rectangle (``size_m``) with lines of dark text on it."""

    x_m: float
    y_m: float
    lines: tuple = ("PBPF LAB", "robot 3", "start")
    size_m: tuple = (0.297, 0.21)
    text_height_m: float = 0.03
    paper: Colour = (0.92,)
    ink: Colour = (0.08,)
    angle_deg: float = 0.0


@dataclass(frozen=True)
class Robot:
    """A small differential-drive robot: a dark body, two black wheels, a white top marker."""

    x_m: float
    y_m: float
    heading_deg: float = 0.0
    length_m: float = 0.15
    width_m: float = 0.11


@dataclass(frozen=True)
class FloorScene:
    """What lies on the floor, in metres (x right, y down from the floor's corner).

    Attributes
    ----------
    obstacles_m : tuple of (x, y, r)
        The circular obstacles.
    obstacle, marking : colour
        The obstacles' top and their off-centre marking (``marking=None``: none).
    marking_radius_frac, marking_offset_frac : float
        The marking's radius and offset as fractions of the obstacle's radius.
    floor : colour
        The carpet's mean reflectance.
    texture_amplitude : float
        The carpet's standard deviation (multiplies the floor colour's direction).
    texture_length_m : float
        The carpet's correlation length (the bundled maps': 2.5 px of 2.72 mm).
    floor_seed : int
        The carpet itself.
    tape, boxes, sheets, robots : tuples
        Other things on the floor, drawn under the obstacles in this order.
    gradient, gradient_angle_deg : float
        The light: ``1 +- gradient`` across the 1.74 m x 1.305 m of the 4:3 view.
    """

    obstacles_m: tuple = ()
    obstacle: Colour = (0.25,)
    marking: Colour | None = (0.85,)
    marking_radius_frac: float = 0.30
    marking_offset_frac: float = 0.45
    floor: Colour = (0.62,)
    texture_amplitude: float = 0.04
    texture_length_m: float = 2.5 * TEMPLATE_M_PER_PX
    floor_seed: int = 20240
    tape: tuple = ()
    boxes: tuple = ()
    sheets: tuple = ()
    robots: tuple = ()
    gradient: float = 0.10
    gradient_angle_deg: float = 30.0
    marking_seed: int = 0


@dataclass(frozen=True)
class WebcamConditions:
    """The camera: resolution, field of view, optics and sensor (see the module docstring)."""

    size_px: tuple = (640, 480)
    field_height_m: float = 1.305
    centre_m: tuple = (0.87, 0.6525)
    defocus_sigma_px: float = 0.7
    motion_px: float = 0.0
    motion_angle_deg: float = 20.0
    exposure: float = 1.0
    noise_sigma: float = 0.02
    gamma: float = 1.0
    jpeg_quality: int | None = None
    colour: bool = False
    supersample: int = 3

    @property
    def metres_per_px(self) -> float:
        """The straight-down camera's scale, m/px."""
        return self.field_height_m / self.size_px[1]


@dataclass(frozen=True)
class StraightDown:
    """The default geometry: a camera looking straight down, square pixels."""

    centre_m: tuple
    metres_per_px: float
    size_px: tuple

    def pixel_to_floor(self, u, v):
        w, h = self.size_px
        s = self.metres_per_px
        return (
            self.centre_m[0] + (np.asarray(u) + 0.5 - w / 2) * s,
            self.centre_m[1] + (np.asarray(v) + 0.5 - h / 2) * s,
        )

    def floor_to_pixel(self, x, y):
        w, h = self.size_px
        s = self.metres_per_px
        return (
            (np.asarray(x) - self.centre_m[0]) / s + w / 2 - 0.5,
            (np.asarray(y) - self.centre_m[1]) / s + h / 2 - 0.5,
        )


@dataclass(frozen=True, eq=False)
class Frame:
    """A rendered frame: the image (uint8, gray ``(h, w)`` or RGB ``(h, w, 3)``), the true
    obstacles ``(x_px, y_px, r_px)`` whose centre is in the frame, and the scale."""

    image: np.ndarray
    truth_px: np.ndarray
    metres_per_px: float
    conditions: WebcamConditions = field(repr=False, default=None)


# --------------------------------------------------------------------------------------------
# The floor
# --------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _carpet_noise(seed: int, length_m: float, bounds: tuple, step_m: float) -> np.ndarray:
    """Unit-variance band-limited noise on the raster of ``bounds`` (x0, y0, x1, y1, m) at
    ``step_m``, a function of floor position: drawn on a fixed 1-mm lattice anchored at the
    floor's origin and interpolated, so every raster sees the same carpet."""
    x0, y0, x1, y1 = bounds
    lat = 0.001
    i0, j0 = int(math.floor(y0 / lat)) - 8, int(math.floor(x0 / lat)) - 8
    i1, j1 = int(math.ceil(y1 / lat)) + 8, int(math.ceil(x1 / lat)) + 8
    # One fixed lattice over a generous floor, cut to the bounds: the carpet at a point does
    # not depend on which view asked for it.
    big = _lattice(seed, length_m)
    oi, oj = 400, 400  # the lattice's index of the floor's origin
    sub = big[i0 + oi : i1 + oi, j0 + oj : j1 + oj]
    ny = int(round((y1 - y0) / step_m))
    nx = int(round((x1 - x0) / step_m))
    xs = ((x0 + (np.arange(nx) + 0.5) * step_m) / lat - 0.5 - j0).astype(np.float32)
    ys = ((y0 + (np.arange(ny) + 0.5) * step_m) / lat - 0.5 - i0).astype(np.float32)
    mx, my = np.meshgrid(xs, ys)
    return cv2.remap(sub, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


@functools.lru_cache(maxsize=4)
def _lattice(seed: int, length_m: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((2400, 3300)).astype(np.float32)  # 2.4 m x 3.3 m at 1 mm
    smooth = cv2.GaussianBlur(white, (0, 0), length_m / 0.001, borderType=cv2.BORDER_REFLECT)
    smooth /= smooth.std()
    return smooth


def _grid(bounds, step_m):
    x0, y0, x1, y1 = bounds
    nx, ny = int(round((x1 - x0) / step_m)), int(round((y1 - y0) / step_m))
    return nx, ny


def _to_raster(bounds, step_m, x, y):
    """Floor metres to raster pixel coordinates (pixel centres at integers)."""
    return (np.asarray(x) - bounds[0]) / step_m - 0.5, (np.asarray(y) - bounds[1]) / step_m - 0.5


def _composite(refl: np.ndarray, cover: np.ndarray, colour) -> None:
    """``refl = refl (1 - cover) + colour cover`` in place (``cover`` uint8 0-255 or float)."""
    c = cover.astype(np.float32) / (255.0 if cover.dtype == np.uint8 else 1.0)
    if refl.ndim == 3:
        c = c[..., None]
        col = np.asarray(colour, np.float32)
    else:
        col = np.float32(colour)
    refl *= 1.0 - c
    refl += c * col


_SHIFT = 4  # OpenCV's drawing: coordinates in 1/16 px


def _pts(bounds, step_m, xy) -> np.ndarray:
    u, v = _to_raster(bounds, step_m, *np.asarray(xy, float).T)
    return np.round(np.column_stack([u, v]) * (1 << _SHIFT)).astype(np.int32)


def _rect(cx, cy, w, h, angle_deg):
    a = math.radians(angle_deg)
    ca, sa = math.cos(a), math.sin(a)
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    return [(cx + ca * x - sa * y, cy + sa * x + ca * y) for x, y in corners]


def _mask(shape) -> np.ndarray:
    return np.zeros(shape, np.uint8)


def _paint_tape(refl, bounds, step_m, t: Tape, conv) -> None:
    m = _mask(refl.shape[:2])
    thick = max(1, int(round(t.width_m / step_m)))
    cv2.polylines(m, [_pts(bounds, step_m, t.points_m)], False, 255, thick, cv2.LINE_AA, _SHIFT)
    _composite(refl, m, conv(t.colour))


def _paint_polygon(refl, bounds, step_m, corners, colour) -> None:
    m = _mask(refl.shape[:2])
    cv2.fillPoly(m, [_pts(bounds, step_m, corners)], 255, cv2.LINE_AA, _SHIFT)
    _composite(refl, m, colour)


def _paint_sheet(refl, bounds, step_m, s: Sheet, conv) -> None:
    _paint_polygon(refl, bounds, step_m, _rect(s.x_m, s.y_m, *s.size_m, s.angle_deg), conv(s.paper))
    m = _mask(refl.shape[:2])
    font = cv2.FONT_HERSHEY_SIMPLEX
    px_h = s.text_height_m / step_m
    scale = px_h / 22.0  # FONT_HERSHEY_SIMPLEX's cap height is about 22 px at scale 1
    thick = max(1, int(round(scale * 2.2)))
    top = s.y_m - s.size_m[1] / 2 + 1.6 * s.text_height_m
    for k, line in enumerate(s.lines):
        u, v = _to_raster(
            bounds, step_m, s.x_m - 0.42 * s.size_m[0], top + 1.6 * k * s.text_height_m
        )
        cv2.putText(m, line, (int(u), int(v)), font, scale, 255, thick, cv2.LINE_AA)
    if s.angle_deg:
        cu, cv_ = _to_raster(bounds, step_m, s.x_m, s.y_m)
        rot = cv2.getRotationMatrix2D((float(cu), float(cv_)), -s.angle_deg, 1.0)
        m = cv2.warpAffine(m, rot, (m.shape[1], m.shape[0]), flags=cv2.INTER_LINEAR)
    _composite(refl, m, conv(s.ink))


def _paint_robot(refl, bounds, step_m, r: Robot, conv) -> None:
    a = math.radians(r.heading_deg)
    ca, sa = math.cos(a), math.sin(a)
    _paint_polygon(
        refl,
        bounds,
        step_m,
        _rect(r.x_m, r.y_m, r.length_m, r.width_m, r.heading_deg),
        conv((0.35,)),
    )
    for side in (-1, 1):  # wheels beside the body
        off = side * (r.width_m / 2 + 0.008)
        cx, cy = r.x_m - sa * off, r.y_m + ca * off
        _paint_polygon(
            refl, bounds, step_m, _rect(cx, cy, 0.06, 0.016, r.heading_deg), conv((0.05,))
        )
    side = 0.06  # a white marker square with a black core, as an ArUco's border
    _paint_polygon(
        refl, bounds, step_m, _rect(r.x_m, r.y_m, side, side, r.heading_deg), conv((0.95,))
    )
    _paint_polygon(
        refl,
        bounds,
        step_m,
        _rect(r.x_m, r.y_m, 0.6 * side, 0.6 * side, r.heading_deg),
        conv((0.05,)),
    )


def _paint_obstacles(refl, bounds, step_m, scene: FloorScene, conv) -> None:
    rng = np.random.default_rng(scene.marking_seed)
    k = 2  # sub-samples per raster pixel side (the raster is already finer than the frame)
    sub = (np.arange(k) + 0.5) / k - 0.5
    body, mark = conv(scene.obstacle), None if scene.marking is None else conv(scene.marking)
    for x, y, r in scene.obstacles_m:
        angle = rng.uniform(0, 2 * np.pi)
        u, v = _to_raster(bounds, step_m, x, y)
        rr = r / step_m
        h, w = refl.shape[:2]
        x0, x1 = max(int(np.floor(u - rr - 1)), 0), min(int(np.ceil(u + rr + 1)) + 1, w)
        y0, y1 = max(int(np.floor(v - rr - 1)), 0), min(int(np.ceil(v + rr + 1)) + 1, h)
        if x0 >= x1 or y0 >= y1:
            continue
        xs = (np.arange(x0, x1)[:, None] + sub[None, :]).ravel() - u
        ys = (np.arange(y0, y1)[:, None] + sub[None, :]).ravel() - v
        inside = xs[None, :] ** 2 + ys[:, None] ** 2 <= rr * rr
        shp = (y1 - y0, k, x1 - x0, k)
        cov = inside.reshape(shp).mean(axis=(1, 3)).astype(np.float32)
        _composite(refl[y0:y1, x0:x1], cov, body)
        if mark is not None:
            mx = scene.marking_offset_frac * rr * math.cos(angle)
            my = scene.marking_offset_frac * rr * math.sin(angle)
            mr = scene.marking_radius_frac * rr
            inm = (xs[None, :] - mx) ** 2 + (ys[:, None] - my) ** 2 <= mr * mr
            cm = inm.reshape(shp).mean(axis=(1, 3)).astype(np.float32)
            _composite(refl[y0:y1, x0:x1], cm, mark)


def floor_reflectance(
    scene: FloorScene, bounds_m: tuple, step_m: float, colour: bool = False
) -> np.ndarray:
    """The floor's reflectance times the light on a raster of ``bounds_m`` = (x0, y0, x1, y1)
    at ``step_m`` (pixel centres at ``x0 + (j + 0.5) step_m``): float32, ``(ny, nx)`` gray
    or ``(ny, nx, 3)`` RGB."""
    nx, ny = _grid(bounds_m, step_m)
    base = _rgb(scene.floor)
    if colour:

        def conv(c):
            return _rgb(c).astype(np.float32)

    else:

        def conv(c):
            return float(_rgb(c) @ LUMA)

    noise = _carpet_noise(scene.floor_seed, scene.texture_length_m, tuple(bounds_m), step_m)
    noise = noise[:ny, :nx]
    direction = base / max(float(base @ LUMA), 1e-6)  # texture scales the floor's colour
    if colour:
        refl = base.astype(np.float32) + scene.texture_amplitude * noise[
            ..., None
        ] * direction.astype(np.float32)
    else:
        refl = np.float32(base @ LUMA) + np.float32(scene.texture_amplitude) * noise
    refl = np.ascontiguousarray(refl, dtype=np.float32)
    for t in scene.tape:
        _paint_tape(refl, bounds_m, step_m, t, conv)
    for s in scene.sheets:
        _paint_sheet(refl, bounds_m, step_m, s, conv)
    for b in scene.boxes:
        _paint_polygon(
            refl,
            bounds_m,
            step_m,
            _rect(b.x_m, b.y_m, b.side_m, b.side_m, b.angle_deg),
            conv(b.colour),
        )
    for r in scene.robots:
        _paint_robot(refl, bounds_m, step_m, r, conv)
    _paint_obstacles(refl, bounds_m, step_m, scene, conv)
    light = _light(scene, bounds_m, step_m, nx, ny)
    return refl * (light[..., None] if colour else light)


def _light(scene: FloorScene, bounds, step_m, nx, ny) -> np.ndarray:
    a = math.radians(scene.gradient_angle_deg)
    xs = bounds[0] + (np.arange(nx) + 0.5) * step_m
    ys = bounds[1] + (np.arange(ny) + 0.5) * step_m
    s = (xs[None, :] * math.cos(a) + ys[:, None] * math.sin(a)).astype(np.float32)
    corners = [c * math.cos(a) + d * math.sin(a) for c in (0, 1.74) for d in (0, 1.305)]
    lo, hi = min(corners), max(corners)
    return 1.0 + scene.gradient * ((s - lo) / (hi - lo) * 2 - 1)


# --------------------------------------------------------------------------------------------
# Optics and sensor
# --------------------------------------------------------------------------------------------


def motion_kernel(length_px: float, angle_deg: float) -> np.ndarray:
    """A centred line of ``length_px`` at ``angle_deg`` (anti-aliased), summing to 1."""
    n = int(math.ceil(length_px)) + 3
    n += 1 - n % 2
    k = np.zeros((n, n), np.uint8)
    c = (n - 1) / 2
    dx = 0.5 * length_px * math.cos(math.radians(angle_deg))
    dy = 0.5 * length_px * math.sin(math.radians(angle_deg))
    p = [(c - dx, c - dy), (c + dx, c + dy)]
    q = [tuple(int(round(v * 16)) for v in pt) for pt in p]
    cv2.line(k, q[0], q[1], 255, 1, cv2.LINE_AA, 4)
    k = k.astype(np.float32)
    # Point-symmetric by construction (the drawn line may not be to the last grey level).
    k = 0.5 * (k + k[::-1, ::-1])
    return k / k.sum()


def expose(light: np.ndarray, cond: WebcamConditions, rng) -> np.ndarray:
    """The optics and the sensor: blur, motion, gain, noise, saturation, response, 8 bits,
    JPEG. ``light`` is float32 at the frame's resolution; returns uint8."""
    gen = np.random.default_rng(rng)
    img = np.ascontiguousarray(light, np.float32)
    if cond.defocus_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), cond.defocus_sigma_px, borderType=cv2.BORDER_REFLECT)
    if cond.motion_px > 0:
        img = cv2.filter2D(
            img,
            -1,
            motion_kernel(cond.motion_px, cond.motion_angle_deg),
            borderType=cv2.BORDER_REFLECT,
        )
    img = img * np.float32(cond.exposure)
    if cond.noise_sigma > 0:
        img = img + (cond.noise_sigma * gen.standard_normal(img.shape)).astype(np.float32)
    np.clip(img, 0.0, 1.0, out=img)
    if cond.gamma != 1.0:
        img = img ** np.float32(1.0 / cond.gamma)
    out = np.rint(img * 255).astype(np.uint8)
    if cond.jpeg_quality is not None:
        bgr = out[..., ::-1] if out.ndim == 3 else out
        ok, buf = cv2.imencode(
            ".jpg", np.ascontiguousarray(bgr), [cv2.IMWRITE_JPEG_QUALITY, int(cond.jpeg_quality)]
        )
        dec = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        out = dec[..., ::-1].copy() if dec.ndim == 3 else dec
    return out


def _view_bounds(geom, size_px, margin_px: float):
    w, h = size_px
    u = np.array([-0.5 - margin_px, w - 0.5 + margin_px, w - 0.5 + margin_px, -0.5 - margin_px])
    v = np.array([-0.5 - margin_px, -0.5 - margin_px, h - 0.5 + margin_px, h - 0.5 + margin_px])
    # Edges sampled too: a lens bends them.
    t = np.linspace(0, 1, 33)
    uu = np.concatenate(
        [
            u[0] + (u[1] - u[0]) * t,
            np.full_like(t, u[1]),
            u[0] + (u[1] - u[0]) * t,
            np.full_like(t, u[0]),
        ]
    )
    vv = np.concatenate(
        [
            np.full_like(t, v[0]),
            v[0] + (v[2] - v[0]) * t,
            np.full_like(t, v[2]),
            v[0] + (v[2] - v[0]) * t,
        ]
    )
    x, y = geom.pixel_to_floor(uu, vv)
    return float(np.min(x)), float(np.min(y)), float(np.max(x)), float(np.max(y))


def render(
    scene: FloorScene, cond: WebcamConditions = WebcamConditions(), rng=0, *, geometry=None
) -> Frame:
    """Draw ``scene`` through the camera ``cond`` (and ``geometry``: default straight down).

    Returns a :class:`Frame` with the true obstacles in pixels: the image of each centre, and
    its radius divided by the local scale (the square root of the floor-to-pixel Jacobian's
    determinant there), for the obstacles whose centre falls inside the frame.
    """
    w, h = cond.size_px
    geom = geometry or StraightDown(tuple(cond.centre_m), cond.metres_per_px, (w, h))
    s = int(cond.supersample)
    margin = 4 + 3 * cond.defocus_sigma_px + cond.motion_px
    if geometry is None:
        # Straight down: the raster is the frame's pixels split s x s, summed back exactly.
        step = cond.metres_per_px / s
        mu = int(math.ceil(margin))
        x0, y0 = geom.pixel_to_floor(-mu - 0.5, -mu - 0.5)
        bounds = (
            float(x0),
            float(y0),
            float(x0) + (w + 2 * mu) * s * step,
            float(y0) + (h + 2 * mu) * s * step,
        )
        light = floor_reflectance(scene, bounds, step, cond.colour)
        light = cv2.resize(light, (w + 2 * mu, h + 2 * mu), interpolation=cv2.INTER_AREA)
        img = expose(light, cond, rng)[mu : mu + h, mu : mu + w]
    else:
        bounds = _view_bounds(geom, (w, h), margin)
        step = _finest_footprint(geom, (w, h)) / s
        light_floor = floor_reflectance(scene, bounds, step, cond.colour)
        light = _sample(light_floor, bounds, step, geom, (w, h), s, margin)
        mu = int(math.ceil(margin))
        img = expose(light, cond, rng)[mu : mu + h, mu : mu + w]
    return Frame(np.ascontiguousarray(img), _truth(scene, geom, (w, h)), cond.metres_per_px, cond)


def _finest_footprint(geom, size_px) -> float:
    w, h = size_px
    u, v = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9))
    x0, y0 = geom.pixel_to_floor(u, v)
    x1, y1 = geom.pixel_to_floor(u + 1, v)
    x2, y2 = geom.pixel_to_floor(u, v + 1)
    return float(min(np.hypot(x1 - x0, y1 - y0).min(), np.hypot(x2 - x0, y2 - y0).min()))


def _sample(light_floor, bounds, step, geom, size_px, s, margin):
    """Each pixel (of the frame grown by ``margin``) as the mean of s x s samples of the floor
    raster at the floor points ``geom`` gives them."""
    w, h = size_px
    mu = int(math.ceil(margin))
    u, v = np.meshgrid(
        np.arange(-mu, w + mu, dtype=np.float64), np.arange(-mu, h + mu, dtype=np.float64)
    )
    acc = None
    for a in range(s):
        for b in range(s):
            x, y = geom.pixel_to_floor(u + (a + 0.5) / s - 0.5, v + (b + 0.5) / s - 0.5)
            ru, rv = _to_raster(bounds, step, x, y)
            got = cv2.remap(
                light_floor,
                ru.astype(np.float32),
                rv.astype(np.float32),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            acc = got if acc is None else acc + got
    return acc / (s * s)


def _truth(scene: FloorScene, geom, size_px) -> np.ndarray:
    if not scene.obstacles_m:
        return np.zeros((0, 3))
    o = np.asarray(scene.obstacles_m, float)
    u, v = geom.floor_to_pixel(o[:, 0], o[:, 1])
    d = 1e-4
    ux, vx = geom.floor_to_pixel(o[:, 0] + d, o[:, 1])
    uy, vy = geom.floor_to_pixel(o[:, 0], o[:, 1] + d)
    jac = np.abs((ux - u) * (vy - v) - (uy - u) * (vx - v)) / (d * d)
    r = o[:, 2] * np.sqrt(jac)
    w, h = size_px
    inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    return np.column_stack([u, v, r])[inside]


# --------------------------------------------------------------------------------------------
# Layouts
# --------------------------------------------------------------------------------------------

#: The 4:3 view every resolution sees (the 16:9 one sees more on the sides), m.
VIEW_M = (0.0, 0.0, 1.74, 1.305)


def random_obstacles(
    rng, n: int, *, r_m=OBSTACLE_R_M, sizes=(0.9, 1.0), touching=0.3, keep_out=(), margin_m=0.02
) -> tuple:
    """``n`` obstacles of ``sizes`` x ``r_m`` in the 4:3 view, none overlapping another by
    more than 3 % of their radii, a fraction ``touching`` of them placed against another;
    none within ``keep_out`` ((x, y, radius) discs, m)."""
    gen = np.random.default_rng(rng)
    out: list[tuple] = []
    tries = 0
    while len(out) < n and tries < 20000:
        tries += 1
        r = r_m * gen.uniform(*sizes)
        if out and gen.random() < touching:
            x0, y0, r0 = out[gen.integers(len(out))]
            a = gen.uniform(0, 2 * np.pi)
            d = (r0 + r) * gen.uniform(0.97, 1.0)
            x, y = x0 + d * math.cos(a), y0 + d * math.sin(a)
        else:
            x = gen.uniform(VIEW_M[0] + r + margin_m, VIEW_M[2] - r - margin_m)
            y = gen.uniform(VIEW_M[1] + r + margin_m, VIEW_M[3] - r - margin_m)
        if not (
            VIEW_M[0] + r + margin_m <= x <= VIEW_M[2] - r - margin_m
            and VIEW_M[1] + r + margin_m <= y <= VIEW_M[3] - r - margin_m
        ):
            continue
        if any(math.hypot(x - a, y - b) < 0.97 * (r + c) for a, b, c in out):
            continue
        if any(math.hypot(x - a, y - b) < r + c for a, b, c in keep_out):
            continue
        out.append((float(x), float(y), float(r)))
    return tuple(out)


def with_conditions(cond: WebcamConditions, **kw) -> WebcamConditions:
    """``cond`` with some fields replaced (``dataclasses.replace``)."""
    return replace(cond, **kw)
