"""Scenes: what the overhead camera sees (paper eq. 1-2).

The scene model of the paper (eq. 2) is a *disjoint* (non-overlapping) background model::

    f(x, y) = sum_j t_j(x - x_j, y - y_j) + b(x, y) [1 - sum_j w_j(x - x_j, y - y_j)] + n(x, y)

obstacle images ``t_j`` with supports ``w_j`` hide the floor ``b``; ``n`` is sensor noise.
This module renders such scenes (:func:`synthesize_scene`) and keeps an image together with its
scale and, when known, its true obstacles (:class:`Scene`). Real ones are read from files,
bytes or arrays, or grabbed from a camera, by :mod:`pbpf_lab.image_input`; its
:func:`load_image`, :func:`decode_image` and :func:`capture_frame` are importable from here
too.

Conventions: images are float gray, intensities in [0, 1]; the frame is the image's, origin at
the upper-left corner, x to the right, y down, **pixel centres at integer coordinates** (the
table's obstacle at x = 262 px is centred on column 262); square pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from . import checks
from .errors import ImageError, SettingsError

# Image and camera input lives in its own module; these names stay importable from here.
from .image_input import (  # noqa: F401
    MAX_IMAGE_PIXELS,
    as_gray,
    capture_frame,
    decode_image,
    load_image,
    quiet_opencv,
)
from .workspace import METRES_PER_PX, SCALE_RANGE_M_PER_PX, Workspace

# --------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Scene:
    """A gray image of the workspace with its scale and, when known, its true obstacles.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        Float gray intensities (nominally in [0, 1]); stored read-only as float32.
    metres_per_px : float
        Scale, m per pixel (square pixels). Default: the paper's 1.74 m / 640 px.
    obstacles_px : ndarray, shape (n, 3), optional
        True obstacles as rows ``(x_px, y_px, r_px)``, when known (synthetic scenes).
    settings : SceneSettings, optional
        The generator settings of a synthetic scene.
    seed : int, optional
        The seed a synthetic scene was rendered with.

    Examples
    --------
    >>> s = synthesize_scene([(50, 40, 10)], shape=(80, 100), rng=1)
    >>> s.shape, s.truth_px.tolist()
    ((80, 100), [[50.0, 40.0, 10.0]])
    """

    image: np.ndarray
    metres_per_px: float = METRES_PER_PX
    obstacles_px: np.ndarray | None = None
    settings: SceneSettings | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        """Keep the image as a read-only float32 gray array and check the truth."""
        img = as_gray(self.image)
        img.setflags(write=False)
        object.__setattr__(self, "image", img)
        checks.setting(self, "metres_per_px", checks.in_range, *SCALE_RANGE_M_PER_PX)
        if self.obstacles_px is not None:
            obs = np.array(self.obstacles_px, dtype=float).reshape(-1, 3)
            obs.setflags(write=False)
            object.__setattr__(self, "obstacles_px", obs)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` in px."""
        return self.image.shape

    @property
    def truth_px(self) -> np.ndarray | None:
        """The true obstacles ``(x_px, y_px, r_px)``, or None when unknown."""
        return self.obstacles_px

    def workspace(self) -> Workspace:
        """The true obstacles as a :class:`~pbpf_lab.workspace.Workspace` in metres."""
        if self.obstacles_px is None:
            raise ImageError("this scene has no known obstacles; detect them first")
        h, w = self.shape
        return Workspace.from_px(self.obstacles_px, self.metres_per_px, (w, h))

    def to_uint8(self) -> np.ndarray:
        """The image as 8-bit gray (clipped to [0, 1], rounded), as a camera would store it."""
        return to_uint8(self.image)

    def plot(self, ax=None, **kwargs):
        """Draw the scene with its true obstacles; returns the matplotlib Figure."""
        from .figures import vision

        return vision.plot_scene(self, ax=ax, **kwargs)


def to_uint8(image: np.ndarray) -> np.ndarray:
    """Float gray in [0, 1] to 8-bit (clipped, rounded half to even)."""
    return np.rint(np.clip(np.asarray(image, dtype=np.float64), 0.0, 1.0) * 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# Synthesis (eq. 2)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneSettings:
    """Knobs of the synthetic camera (:func:`synthesize_scene`). Intensities are fractions of
    the full range [0, 1]; lengths in px.

    Attributes
    ----------
    floor_level : float
        Mean reflectance of the floor ``b``. Default 0.62 (a light carpet).
    texture_amplitude : float
        Standard deviation of the floor texture. Default 0.04.
    texture_length_px : float
        Correlation length of the texture: the sigma of the Gaussian that band-limits white
        noise into it, px. Default 2.5.
    floor_seed : int
        Seed of the floor texture. The floor is the workspace's carpet, not a per-frame random
        draw: scenes with the same ``floor_seed`` and shape share it exactly, so an empty-floor
        frame serves as ``background`` for them. Default 20240.
    gradient : float
        Illumination gradient: the light runs from ``1 - gradient`` to ``1 + gradient`` times
        its mean across the image (linearly along ``gradient_angle_deg``); it multiplies floor
        and obstacles alike (illumination times reflectance). Default 0.10 (+-10 %).
    gradient_angle_deg : float
        Direction in which the light grows, degrees from the x axis (y down). Default 30.
    obstacle_level : float
        Reflectance of the obstacles' top. Default 0.25 (dark obstacles on a light floor).
    marking_level : float
        Reflectance of the off-centre marking on each obstacle. Default 0.85.
    marking_radius_frac : float
        Radius of the marking disk as a fraction of the obstacle's radius. Default 0.30.
    marking_offset_frac : float
        Distance of the marking's centre from the obstacle's centre, as a fraction of the
        obstacle's radius; with the radius fraction it must stay below 0.9 so the marking does
        not touch the edge. Default 0.45.
    noise_sigma : float
        Standard deviation of the additive white sensor noise ``n``, fraction of the range.
        Default 0.02.
    blur_sigma_px : float
        Optical blur (Gaussian sigma, px) applied before the noise; 0 for none. Default 0.7.
    supersample : int
        Sub-pixels per pixel side used to render obstacle edges, so edge pixels carry their
        partial coverage (anti-aliasing). Default 4.
    """

    floor_level: float = 0.62
    texture_amplitude: float = 0.04
    texture_length_px: float = 2.5
    floor_seed: int = 20240
    gradient: float = 0.10
    gradient_angle_deg: float = 30.0
    obstacle_level: float = 0.25
    marking_level: float = 0.85
    marking_radius_frac: float = 0.30
    marking_offset_frac: float = 0.45
    noise_sigma: float = 0.02
    blur_sigma_px: float = 0.7
    supersample: int = 4

    def __post_init__(self) -> None:
        """Check every setting (:class:`~pbpf_lab.errors.SettingsError`)."""
        for name in ("floor_level", "obstacle_level", "marking_level"):
            checks.setting(self, name, checks.in_range, 0, 1)
        checks.setting(self, "texture_amplitude", checks.non_negative)
        checks.setting(self, "texture_length_px", checks.positive)
        checks.setting(self, "floor_seed", checks.integer, lo=0)
        checks.setting(self, "gradient", checks.in_range, 0, 0.95)
        checks.setting(self, "gradient_angle_deg", checks.finite)
        checks.setting(self, "marking_radius_frac", checks.in_range, 0, 0.9)
        checks.setting(self, "marking_offset_frac", checks.in_range, 0, 0.9)
        if self.marking_radius_frac + self.marking_offset_frac > 0.9:
            raise SettingsError(
                "marking_radius_frac + marking_offset_frac must be <= 0.9 so the marking "
                "stays inside the obstacle, "
                f"got {self.marking_radius_frac + self.marking_offset_frac:g}"
            )
        checks.setting(self, "noise_sigma", checks.non_negative)
        checks.setting(self, "blur_sigma_px", checks.non_negative)
        checks.setting(self, "supersample", checks.integer, lo=1, hi=16)

    def to_dict(self) -> dict:
        """JSON-ready form (``SceneSettings(**d)`` reads it back)."""
        return asdict(self)


def floor_texture(shape: tuple[int, int], settings: SceneSettings = SceneSettings()) -> np.ndarray:
    """The floor's reflectance ``b`` before lighting: band-limited Gaussian noise around
    ``floor_level`` (white noise from ``floor_seed`` smoothed by a Gaussian of
    ``texture_length_px``, rescaled to ``texture_amplitude`` standard deviation).
    """
    rng = np.random.default_rng(settings.floor_seed)
    white = rng.standard_normal(shape).astype(np.float32)
    if settings.texture_amplitude == 0:
        return np.full(shape, settings.floor_level, dtype=np.float64)
    smooth = cv2.GaussianBlur(
        white, (0, 0), settings.texture_length_px, borderType=cv2.BORDER_REFLECT
    ).astype(np.float64)
    smooth /= smooth.std() or 1.0
    return settings.floor_level + settings.texture_amplitude * smooth


def illumination(shape: tuple[int, int], settings: SceneSettings = SceneSettings()) -> np.ndarray:
    """The light falling on the workspace: a linear ramp from ``1 - gradient`` to
    ``1 + gradient`` across the image along ``gradient_angle_deg``.
    """
    h, w = shape
    a = np.deg2rad(settings.gradient_angle_deg)
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    s = x * np.cos(a) + y * np.sin(a)
    span = s.max() - s.min()
    ramp = (s - s.min()) / span * 2 - 1 if span > 0 else np.zeros(shape)
    return 1.0 + settings.gradient * ramp


def _paint_obstacle(
    refl: np.ndarray, x: float, y: float, r: float, angle: float, st: SceneSettings
) -> None:
    """Composite one obstacle (top and marking) over ``refl`` in place, with partial
    coverage at its edge from ``st.supersample``-fold supersampling.
    """
    h, w = refl.shape
    x0, x1 = max(int(np.floor(x - r - 1)), 0), min(int(np.ceil(x + r + 1)) + 1, w)
    y0, y1 = max(int(np.floor(y - r - 1)), 0), min(int(np.ceil(y + r + 1)) + 1, h)
    if x0 >= x1 or y0 >= y1:
        return
    k = st.supersample
    sub = (np.arange(k) + 0.5) / k - 0.5  # sub-pixel centres inside a pixel centred at 0
    xs = (np.arange(x0, x1)[:, None] + sub[None, :]).ravel()
    ys = (np.arange(y0, y1)[:, None] + sub[None, :]).ravel()
    dx = xs[None, :] - x
    dy = ys[:, None] - y
    inside = dx * dx + dy * dy <= r * r
    mx, my = st.marking_offset_frac * r * np.cos(angle), st.marking_offset_frac * r * np.sin(angle)
    mr = st.marking_radius_frac * r
    mark = (dx - mx) ** 2 + (dy - my) ** 2 <= mr * mr
    value = np.where(mark, st.marking_level, st.obstacle_level) * inside
    shp = (y1 - y0, k, x1 - x0, k)
    cov = inside.reshape(shp).mean(axis=(1, 3))
    val = value.reshape(shp).mean(axis=(1, 3))
    patch = refl[y0:y1, x0:x1]
    patch *= 1.0 - cov
    patch += val


def synthesize_scene(
    obstacles_px: Sequence[Sequence[float]] | np.ndarray,
    shape: tuple[int, int] = (480, 640),
    *,
    settings: SceneSettings = SceneSettings(),
    rng: int | np.random.Generator | None = None,
    metres_per_px: float = METRES_PER_PX,
    floor: np.ndarray | None = None,
) -> Scene:
    """Render a synthetic overhead view of circular obstacles on a textured floor (eq. 2).

    The floor ``b`` (:func:`floor_texture`, fixed by ``settings.floor_seed``) is hidden by
    each obstacle ``t_j``: a disk of ``obstacle_level`` with an off-centre disk marking of
    ``marking_level`` at a random rotation, so the obstacles are not rotation invariant.
    Edges carry partial coverage (supersampling). The reflectance is then lit by the
    illumination ramp, blurred by the optics and corrupted by additive white noise ``n``;
    the result is clipped to [0, 1] like a sensor.

    Parameters
    ----------
    obstacles_px : array_like, shape (n, 3)
        Rows ``(x_px, y_px, r_px)``; may be empty (the empty floor). Later obstacles are
        drawn over earlier ones where they overlap.
    shape : (int, int)
        ``(height, width)`` in px. Default (480, 640), the paper's camera.
    settings : SceneSettings
        Every knob of the generator.
    rng : int or numpy.random.Generator, optional
        Randomness of this frame: the markings' rotations, then the sensor noise.
    metres_per_px : float
        Scale recorded in the returned scene.
    floor : ndarray, shape ``shape``, optional
        The floor's reflectance ``b`` to use instead of :func:`floor_texture` (a photographed
        floor, say); lit, blurred and corrupted like the carpet. ``settings.floor_level`` and
        the texture settings are then unused.

    Returns
    -------
    Scene
        The image with its true obstacles, settings and (when ``rng`` is an int) seed.

    Examples
    --------
    >>> s = synthesize_scene([(32, 32, 12)], shape=(64, 64), rng=0)
    >>> bool(s.image[32, 32] < s.image[2, 2])  # a dark obstacle on a light floor
    True
    """
    try:
        h, w = (int(shape[0]), int(shape[1]))
    except (TypeError, ValueError, IndexError):
        raise SettingsError(
            f"shape must be (height, width), got {checks.describe(shape)}"
        ) from None
    if h < 1 or w < 1 or h * w > MAX_IMAGE_PIXELS:
        raise SettingsError(
            f"shape must be positive and at most {MAX_IMAGE_PIXELS} px, got {shape}"
        )
    obs = (
        np.asarray(obstacles_px, dtype=float).reshape(-1, 3)
        if len(obstacles_px)
        else np.zeros((0, 3))
    )
    if not np.all(np.isfinite(obs)) or np.any(obs[:, 2] <= 0):
        raise SettingsError("obstacles must be finite (x, y, r) rows with r > 0")
    seed = int(rng) if isinstance(rng, (int, np.integer)) else None
    gen = checks.generator(rng)
    angles = gen.uniform(0, 2 * np.pi, len(obs))
    if floor is None:
        refl = floor_texture((h, w), settings)
    else:
        refl = np.array(as_gray(floor, "floor"), dtype=np.float64)
        if refl.shape != (h, w):
            raise SettingsError(f"floor must have the scene's shape {(h, w)}, got {refl.shape}")
    for (x, y, r), a in zip(obs, angles, strict=True):
        _paint_obstacle(refl, x, y, r, a, settings)
    img = (refl * illumination((h, w), settings)).astype(np.float32)
    if settings.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), settings.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
    if settings.noise_sigma > 0:
        img = img + (settings.noise_sigma * gen.standard_normal((h, w))).astype(np.float32)
    np.clip(img, 0.0, 1.0, out=img)
    return Scene(img, metres_per_px=metres_per_px, obstacles_px=obs, settings=settings, seed=seed)
