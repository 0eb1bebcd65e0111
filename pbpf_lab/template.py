"""The obstacle template, averaged over in-plane rotations (paper §3, the reference of eq. 3).

The filter of eq. (3) is built from a template ``t``: one obstacle centred at the origin, and
its support ``w``. The paper averages the template over rotations of 0°, 20°, ..., 340°
(18 angles; 0° and 360° are the same angle), so an obstacle is found whatever its marking's
orientation; the support is averaged the same way.

A template comes from an image of one obstacle (:func:`make_template`: its support is found by
thresholding against the floor around it, and its holes, e.g. the marking, are filled) or is
synthesized as a disk of a given radius (:func:`disk_template`). :func:`bundled_template` is
the one shipped with the package (``data/template.png``), photographed by the same synthetic
camera as the bundled maps.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING

import cv2
import numpy as np
from scipy import ndimage

from . import checks
from .errors import ImageError, TemplateError

if TYPE_CHECKING:
    from .colour import Projection

#: The paper's rotations: 0°, 20°, ..., 340° (18 angles).
ROTATIONS_DEG = tuple(range(0, 360, 20))


@dataclass(frozen=True, eq=False)
class Template:
    """A rotation-averaged obstacle template, centred on the middle pixel of odd-sized arrays.

    Attributes
    ----------
    image : ndarray, shape (s, s)
        The averaged obstacle ``t̄ = mean_θ rot_θ(t · w)``: intensities on the support, 0 off it.
    support : ndarray, shape (s, s)
        The averaged support ``w̄ = mean_θ rot_θ(w)``, in [0, 1].
    rotations : ndarray, shape (k, s, s)
        The rotated obstacles ``rot_θ(t · w)`` that were averaged, for display.
    angles_deg : tuple of float
        The rotation angles, degrees.
    floor_level : float
        The floor's intensity around the obstacle in its source image.
    obstacle_level : float
        The obstacle's typical (median) intensity on its support.
    source : str
        Where it came from (a path, ``"array"``, ``"disk r=..."``).
    metres_per_px : float or None
        The scale it was photographed at, m/px (the bundled template's from its
        ``template.json``): a frame of another scale gets a filter scaled to it. None: the
        template is in the frame's pixels (a crop of the same camera's frame, a disk of a
        radius in px).
    blur_cov_px2 : ndarray, shape (2, 2), or None
        The blur of the camera that photographed it (x then y, px²), measured on the photo
        along rays from the obstacle's centre as :mod:`pbpf_lab.probe` measures a frame's
        obstacles, so the two compare (a filter is designed for the blur a frame has beyond
        this). None: not measured (taken as none).
    projection : Projection or None
        For a template photographed in colour, the projection of RGB that best separates
        its obstacle from its floor (:mod:`pbpf_lab.colour`): its arrays are the photo seen
        through it, and so must a frame be. None: gray (luma).
    """

    image: np.ndarray
    support: np.ndarray
    rotations: np.ndarray
    angles_deg: tuple
    floor_level: float
    obstacle_level: float
    source: str = "array"
    metres_per_px: float | None = None
    blur_cov_px2: np.ndarray | None = None
    projection: Projection | None = None

    def __post_init__(self) -> None:
        """Keep the arrays read-only float32 and check the scale and the blur."""
        if self.blur_cov_px2 is not None:
            cov = np.array(self.blur_cov_px2, dtype=np.float64).reshape(2, 2)
            cov.setflags(write=False)
            object.__setattr__(self, "blur_cov_px2", cov)
        if self.metres_per_px is not None:
            object.__setattr__(
                self,
                "metres_per_px",
                checks.positive("template metres_per_px", self.metres_per_px, TemplateError),
            )
        for name in ("image", "support", "rotations"):
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float32)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def size_px(self) -> int:
        """Side of the (square, odd) template arrays, px."""
        return self.image.shape[0]

    @property
    def centre_px(self) -> int:
        """Index of the centre pixel along either axis (the obstacle's centre)."""
        return self.image.shape[0] // 2

    @property
    def area_px(self) -> float:
        """Area of the averaged support, px² (eq. 9)."""
        return float(self.support.sum(dtype=np.float64))

    @property
    def radius_px(self) -> float:
        """Equivalent radius ``sqrt(A / π)`` of the support (eq. 10 with the erratum), px."""
        return float(np.sqrt(self.area_px / np.pi))

    @property
    def contrast(self) -> float:
        """``obstacle_level - floor_level``: negative for dark obstacles on a light floor."""
        return self.obstacle_level - self.floor_level

    def scaled(self, factor: float) -> Template:
        """The same template magnified by ``factor`` about its centre (bilinear), for a bank
        of filters that tolerates obstacles a little smaller or larger than the template.
        """
        z = checks.positive("factor", factor, TemplateError)
        if z == 1.0:
            return self
        k0 = self.centre_px
        k = int(np.ceil(k0 * z)) + 1
        size = 2 * k + 1
        m = np.array([[z, 0, k - z * k0], [0, z, k - z * k0]], dtype=np.float64)

        def warp(a):
            return cv2.warpAffine(
                np.ascontiguousarray(a),
                m,
                (size, size),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )

        return Template(
            image=warp(self.image),
            support=np.clip(warp(self.support), 0, 1),
            rotations=np.stack([warp(r) for r in self.rotations]),
            angles_deg=self.angles_deg,
            floor_level=self.floor_level,
            obstacle_level=self.obstacle_level,
            source=f"{self.source} x{z:g}",
            metres_per_px=None if self.metres_per_px is None else self.metres_per_px / z,
            blur_cov_px2=None if self.blur_cov_px2 is None else self.blur_cov_px2 * z * z,
            projection=self.projection,
        )

    def blurred(self, sigma_px) -> Template:
        """The same template seen through extra optical blur, grown by a margin so the blur
        is not cut off: a Gaussian of ``sigma_px`` (px), or of a 2 x 2 covariance (px², an
        anisotropic blur such as a camera's motion during its exposure).
        """
        cov = None
        if np.ndim(sigma_px) == 0:
            sigma = checks.non_negative("sigma_px", sigma_px, TemplateError)
            if sigma == 0.0:
                return self
            reach, what = sigma, f"blur {sigma:g} px"
        else:
            cov = _blur_covariance(sigma_px)
            if not cov.any():
                return self
            reach = float(np.sqrt(np.linalg.eigvalsh(cov).max()))
            what = f"blur {cov[0, 0]:.3g}/{cov[0, 1]:.3g}/{cov[1, 1]:.3g} px²"
        pad = int(np.ceil(3 * reach))
        kernel = None if cov is None else _gaussian_kernel(cov, pad)

        def blur(a):
            a = np.pad(np.asarray(a, np.float32), pad)
            if kernel is None:
                return cv2.GaussianBlur(a, (0, 0), reach, borderType=cv2.BORDER_CONSTANT)
            return cv2.filter2D(a, -1, kernel, borderType=cv2.BORDER_CONSTANT)

        return Template(
            image=blur(self.image),
            support=np.clip(blur(self.support), 0, 1),
            rotations=np.stack([blur(r) for r in self.rotations]),
            angles_deg=self.angles_deg,
            floor_level=self.floor_level,
            obstacle_level=self.obstacle_level,
            source=f"{self.source} {what}",
            metres_per_px=self.metres_per_px,
            blur_cov_px2=self.blur_cov_px2,
            projection=self.projection,
        )

    def on_floor(self, floor_level: float, gain: float = 1.0, flip: bool = False) -> Template:
        """The template's contrast against its own floor, carried to a floor of
        ``floor_level`` seen at ``gain`` times the template's exposure (and turned round
        with ``flip``: dark obstacles become bright ones):
        ``t' = m_b w̄ + s (t̄ - f_t w̄)``, ``s = ±gain``, ``f_t`` the template's floor level.

        A filter designed from ``t'`` on a floor of mean ``m_b`` has the numerator
        ``t' - m_b w̄ = s (t̄ - f_t w̄)``: the obstacle's own contrast, not its absolute grey
        levels, so a darker or brighter room gives the same filter.

        Examples
        --------
        >>> t = disk_template(5.0, obstacle_level=0.25, floor_level=0.62)
        >>> d = t.on_floor(0.31, gain=0.5)
        >>> round(d.obstacle_level, 3), round(d.contrast / t.contrast, 3)
        (0.125, 0.5)
        """
        fl = checks.finite("floor_level", floor_level, TemplateError)
        g = checks.positive("gain", gain, TemplateError)
        if not flip and g == 1.0 and fl == self.floor_level:
            return self
        s = -g if flip else g

        def carry(a):
            return fl * self.support + s * (np.asarray(a) - self.floor_level * self.support)

        return Template(
            image=carry(self.image),
            support=self.support,
            rotations=np.stack([carry(r) for r in self.rotations]),
            angles_deg=self.angles_deg,
            floor_level=fl,
            obstacle_level=fl + s * (self.obstacle_level - self.floor_level),
            source=f"{self.source} on a floor of {fl:.3g} x{s:.3g}",
            metres_per_px=self.metres_per_px,
            blur_cov_px2=self.blur_cov_px2,
            projection=self.projection,
        )

    def plot(self, ax=None, **kwargs):
        """Draw the template, its support and its rotations; returns the matplotlib Figure."""
        from .figures import vision

        return vision.plot_template(self, ax=ax, **kwargs)


def _blur_covariance(cov) -> np.ndarray:
    c = np.asarray(cov, dtype=np.float64)
    if c.shape != (2, 2) or not np.all(np.isfinite(c)):
        raise TemplateError(f"a blur covariance must be a finite 2 x 2 matrix, got {cov!r}")
    c = 0.5 * (c + c.T)
    if np.linalg.eigvalsh(c).min() < -1e-9:
        raise TemplateError("a blur covariance must be positive semi-definite")
    return c


def _gaussian_kernel(cov: np.ndarray, reach: int) -> np.ndarray:
    """A Gaussian of covariance ``cov`` (px², x then y) sampled on ``[-reach, reach]²``,
    summing to 1; point-symmetric, so a point-symmetric template stays so.
    """
    k = np.arange(-reach, reach + 1, dtype=np.float64)
    x, y = np.meshgrid(k, k)
    inv = np.linalg.inv(cov + 1e-9 * np.eye(2))
    q = inv[0, 0] * x * x + 2 * inv[0, 1] * x * y + inv[1, 1] * y * y
    g = np.exp(-0.5 * q)
    return (g / g.sum()).astype(np.float32)


def rotation_average(
    image: np.ndarray,
    support: np.ndarray,
    centre_xy: tuple[float, float],
    angles_deg=ROTATIONS_DEG,
    *,
    floor_level: float,
    obstacle_level: float,
    source: str = "array",
    max_side_px: int | None = None,
) -> Template:
    """Average ``image · support`` and ``support`` over rotations about ``centre_xy``.

    The output arrays are square, odd-sized, with ``centre_xy`` moved to their middle pixel
    (one affine warp per angle: rotate about the centre, then translate; bilinear). Their
    side follows from the support's reach; over ``max_side_px`` it is a
    :class:`~pbpf_lab.errors.TemplateError`, before any warp.
    """
    img = np.asarray(image, dtype=np.float32)
    w = np.asarray(support, dtype=np.float32)
    cx, cy = centre_xy
    ys, xs = np.nonzero(w > 0)
    reach = np.sqrt(((xs - cx) ** 2 + (ys - cy) ** 2).max()) if len(xs) else 1.0
    k = int(np.ceil(reach)) + 2
    size = 2 * k + 1
    if max_side_px is not None and size > max_side_px:
        raise TemplateError(
            f"template ({size} x {size} px, rotated) is larger than the image allows "
            f"(at most {max_side_px} px)"
        )
    masked = img * w
    rots, sups = [], []
    for a in angles_deg:
        m = cv2.getRotationMatrix2D((float(cx), float(cy)), float(a), 1.0)
        m[:, 2] += np.array([k - cx, k - cy])
        rots.append(
            cv2.warpAffine(
                masked,
                m,
                (size, size),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
        )
        sups.append(
            cv2.warpAffine(
                w,
                m,
                (size, size),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
        )
    stack = np.stack(rots)
    return Template(
        image=stack.mean(axis=0),
        support=np.clip(np.stack(sups).mean(axis=0), 0, 1),
        rotations=stack,
        angles_deg=tuple(float(a) for a in angles_deg),
        floor_level=float(floor_level),
        obstacle_level=float(obstacle_level),
        source=source,
    )


def _support_of_one_obstacle(img: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Binary support of the obstacle nearest the centre, its floor and obstacle levels."""
    h, w = img.shape
    if h < 5 or w < 5:
        raise TemplateError(
            f"template is too small ({w} x {h} px); it needs floor around the obstacle"
        )
    border = np.concatenate(
        [img[:2].ravel(), img[-2:].ravel(), img[:, :2].ravel(), img[:, -2:].ravel()]
    )
    floor = float(np.median(border))
    sigma = 1.4826 * float(np.median(np.abs(border - floor)))
    dev = np.abs(img - floor)
    span = float(img.max() - img.min())
    if span <= 1e-6 or dev.max() <= max(4 * sigma, 0.05 * max(span, 1e-6), 1e-3):
        raise TemplateError("template has no contrast: nothing stands out from its floor")
    rough = ndimage.binary_fill_holes(dev > max(4 * sigma, 0.5 * dev.max()))
    lab, n = ndimage.label(rough)
    if n == 0:
        raise TemplateError("template has no contrast: nothing stands out from its floor")
    # The obstacle is the component nearest the image centre.
    cy, cx = (h - 1) / 2, (w - 1) / 2
    com = ndimage.center_of_mass(rough, lab, range(1, n + 1))
    pick = 1 + int(np.argmin([(y - cy) ** 2 + (x - cx) ** 2 for y, x in com]))
    core = ndimage.binary_erosion(lab == pick, iterations=2)
    body = float(np.median(img[core] if core.any() else img[lab == pick]))
    # Binarise at mid-contrast (sign-aware), fill holes (the marking), keep the one component.
    mask = (img - (floor + body) / 2) * np.sign(body - floor) > 0
    mask = ndimage.binary_fill_holes(mask)
    lab, n = ndimage.label(mask)
    com = ndimage.center_of_mass(mask, lab, range(1, n + 1))
    pick = 1 + int(np.argmin([(y - cy) ** 2 + (x - cx) ** 2 for y, x in com]))
    mask = lab == pick
    if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
        raise TemplateError(
            "the obstacle touches the template's border: crop it with floor around it"
        )
    return mask, floor, body


def make_template(
    image, angles_deg=ROTATIONS_DEG, *, metres_per_px=None, max_side_px: int | None = None
) -> Template:
    """Build a rotation-averaged template from an image of one obstacle on its floor.

    The floor level is the median of the image's 2-px border; the obstacle is what stands out
    from it, binarised at mid-contrast between floor and obstacle (either polarity), with its
    holes filled (a marking of another intensity is part of the obstacle). The template is
    centred on the support's centroid, then averaged over ``angles_deg``.

    Parameters
    ----------
    image : path or array_like
        One obstacle, roughly centred, with floor all around it; in colour, it is seen
        through the projection of RGB that best separates it from its floor, when that
        separates better than luma (:mod:`pbpf_lab.colour`).
    angles_deg : sequence of float
        Rotations to average over. Default: the paper's 0°, 20°, ..., 340°.
    metres_per_px : float, optional
        The scale the obstacle was photographed at, m/px (see :attr:`Template.metres_per_px`).
    max_side_px : int, optional
        Largest side of the rotated template, px, checked before any rotation is made.

    Raises
    ------
    TemplateError
        No contrast, too small, the obstacle touches the border, or the rotated template
        would be wider than ``max_side_px``.
    ImageError
        The file or array cannot be read as an image.

    Examples
    --------
    >>> from pbpf_lab.scene import synthesize_scene
    >>> t = make_template(synthesize_scene([(32, 32, 12)], shape=(64, 64), rng=0).image)
    >>> len(t.angles_deg), round(t.radius_px)
    (18, 12)
    """
    from .scene import load_image

    source = os.fspath(image) if isinstance(image, (str, os.PathLike)) else "array"
    try:
        img = load_image(image, colour=True).astype(np.float64)
    except ImageError as exc:
        raise TemplateError(f"template: {exc}") from None
    projection = None
    if img.ndim == 3:  # a colour photo: seen through the projection that separates best
        from .colour import LUMA, separating_projection

        projection = separating_projection(img)
        img = projection.apply(img).astype(np.float64) if projection else img @ LUMA
    if len(angles_deg) == 0:
        raise TemplateError("angles_deg must hold at least one angle")
    mask, floor, body = _support_of_one_obstacle(img)
    cy, cx = ndimage.center_of_mass(mask)
    t = rotation_average(
        img,
        mask.astype(np.float32),
        (cx, cy),
        angles_deg,
        floor_level=floor,
        obstacle_level=body,
        source=source,
        max_side_px=max_side_px,
    )
    blur = _photo_blur(img, cx, cy, t)
    return replace(t, metres_per_px=metres_per_px, blur_cov_px2=blur, projection=projection)


def _photo_blur(img: np.ndarray, cx: float, cy: float, t: Template) -> np.ndarray | None:
    """The blur across the obstacle's edge in the photo (:func:`pbpf_lab.probe.edge_blur`)."""
    from .probe import edge_blur

    return edge_blur(img, (cx, cy, t.radius_px), dark=t.contrast < 0)


def disk_template(
    radius_px: float,
    *,
    obstacle_level: float = 0.25,
    floor_level: float = 0.62,
    angles_deg=ROTATIONS_DEG,
    supersample: int = 4,
) -> Template:
    """A uniform disk of ``radius_px`` and ``obstacle_level`` (edges anti-aliased).

    A disk is rotation invariant, so the average equals the disk; it is still computed the
    paper's way so the result has its rotations. Only the sign and size of
    ``obstacle_level - floor_level`` matter to the filter (its numerator is the contrast).

    Examples
    --------
    >>> t = disk_template(10.0)
    >>> abs(t.radius_px - 10.0) < 0.05
    True
    """
    r = checks.positive("radius_px", radius_px, TemplateError)
    if r > 2000:
        raise TemplateError(f"radius_px must be at most 2000 px, got {r:g}")
    # Intensities are in [0, 1]; far beyond, a float32 template would overflow.
    obstacle_level = checks.in_range("obstacle_level", obstacle_level, -1e3, 1e3, TemplateError)
    floor_level = checks.in_range("floor_level", floor_level, -1e3, 1e3, TemplateError)
    supersample = checks.integer("supersample", supersample, lo=1, hi=16, error=TemplateError)
    if abs(obstacle_level - floor_level) < 1e-6:
        raise TemplateError("a disk template needs obstacle_level != floor_level (no contrast)")
    k = int(np.ceil(r)) + 2
    size = 2 * k + 1
    sub = (np.arange(size * supersample) + 0.5) / supersample - 0.5 - k
    inside = (sub[None, :] ** 2 + sub[:, None] ** 2) <= r * r
    cov = inside.reshape(size, supersample, size, supersample).mean(axis=(1, 3))
    t = rotation_average(
        np.full((size, size), obstacle_level, np.float32),
        cov,
        (k, k),
        angles_deg,
        floor_level=floor_level,
        obstacle_level=obstacle_level,
        source=f"disk r={r:g} px",
    )
    photo = t.image + floor_level * (1.0 - t.support)
    return replace(t, blur_cov_px2=_photo_blur(photo, k, k, t))


@lru_cache(maxsize=1)
def bundled_template() -> Template:
    """The template shipped with the package: ``data/template.png``, one obstacle of the
    bundled maps photographed by the same synthetic camera (same floor and lighting).
    """
    import json

    from .maps import data_path

    scale = float(json.loads(data_path("template.json").read_text())["metres_per_px"])
    t = make_template(data_path("template.png"), metres_per_px=scale)
    return replace(t, source="bundled template.png")
