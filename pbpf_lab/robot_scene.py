"""What the overhead camera sees while the robot drives: the workspace (eq. 2) with the robot
and its ArUco marker drawn at its true pose, then the camera's light, blur and noise.

The scene model of :mod:`pbpf_lab.scene` composites obstacles over the floor's reflectance
and lights, blurs and corrupts the result. Here the robot is one more thing on the floor: a
disk (its top, ``chassis_radius_m``) carrying the marker on white paper (a one-cell rim
round it is the quiet zone the decoder needs): black-bordered cells of the ``DICT_4X4_50``
dictionary, ``marker_side_m`` wide, centred on the robot and mounted with its top edge as
printed toward the robot's heading. Edges carry their partial coverage (supersampled), so a
pose between pixels shows as one.

:class:`FrameRenderer` renders the static part (floor and obstacles, unlit) once; each frame
then costs one robot patch, the light, a blur and the noise (a few ms at 640 x 480).

Positions in metres, image frame (origin top-left, x right, y down); headings as seen from
the camera, 0 deg along +x, counter-clockwise (:mod:`pbpf_lab.commands`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

from . import checks
from .errors import SettingsError
from .scene import Scene, SceneSettings, illumination, synthesize_scene
from .workspace import METRES_PER_PX

#: The ArUco dictionary of the robot's marker (4 x 4 bits, 50 markers, ids 0-49).
ARUCO_DICTIONARY = "DICT_4X4_50"
#: Marker ids the dictionary holds.
MARKER_IDS = range(50)
#: Cells across a marker, its black border included (4 bits + 2).
MARKER_CELLS = 6


@lru_cache(maxsize=64)
def marker_cells(marker_id: int) -> np.ndarray:
    """The marker's cells, ``MARKER_CELLS`` square, 1.0 white and 0.0 black, top row first
    as printed (read-only).

    Examples
    --------
    >>> c = marker_cells(0)
    >>> c.shape, float(c[0].max()), float(c[:, 0].max())   # the border is black
    ((6, 6), 0.0, 0.0)
    """
    marker_id = checks.integer("marker_id", marker_id, lo=0, hi=len(MARKER_IDS) - 1)
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTIONARY))
    cells = cv2.aruco.generateImageMarker(d, marker_id, MARKER_CELLS).astype(np.float64) / 255
    cells.setflags(write=False)
    return cells


@dataclass(frozen=True)
class RobotLook:
    """How the robot looks from above. Lengths in metres, levels as reflectances in [0, 1].

    Attributes
    ----------
    marker_id : int
        Id of its marker in ``DICT_4X4_50`` (0-49). Default 0.
    chassis_radius_m : float
        Radius of the robot's top, a light disk round the marker, m. Default 0.03: the
        planner's robot radius (an e-puck-sized robot).
    marker_side_m : float
        Side of the marker's black square, m. Default 0.036: the largest that leaves the
        marker a light rim on a 3 cm disk (at 1.74 m / 640 px, 13 px: 2.2 px per cell).
    chassis_level : float
        Reflectance of the robot's top round the marker's paper. Default 0.92 (white
        plastic).
    paper_level : float
        Reflectance of the paper the marker is printed on: its white cells and a rim of one
        cell round it (within the top). Default 0.92.
    marker_level : float
        Reflectance of the marker's black cells. Default 0.06 (printed black).
    """

    marker_id: int = 0
    chassis_radius_m: float = 0.03
    marker_side_m: float = 0.036
    chassis_level: float = 0.92
    paper_level: float = 0.92
    marker_level: float = 0.06

    def __post_init__(self) -> None:
        """Check every setting's range, and that the marker fits on the robot."""
        checks.setting(self, "marker_id", checks.integer, lo=0, hi=len(MARKER_IDS) - 1)
        checks.setting(self, "chassis_radius_m", checks.in_range, 0.005, 1.0)
        checks.setting(self, "marker_side_m", checks.in_range, 0.005, 1.0)
        checks.setting(self, "chassis_level", checks.in_range, 0.0, 1.0)
        checks.setting(self, "paper_level", checks.in_range, 0.0, 1.0)
        checks.setting(self, "marker_level", checks.in_range, 0.0, 1.0)
        if self.marker_side_m / math.sqrt(2) > self.chassis_radius_m:
            raise SettingsError(
                "the marker must fit on the robot's top: marker_side_m / sqrt(2) <= "
                f"chassis_radius_m, got {self.marker_side_m:g} and {self.chassis_radius_m:g}"
            )


def paint_robot(
    refl: np.ndarray,
    pose_px: tuple[float, float, float],
    look: RobotLook,
    px_per_m: float,
    supersample: int = 4,
) -> None:
    """Composite the robot (its top and marker) over a reflectance image, in place.

    Parameters
    ----------
    refl : ndarray, shape (h, w), float
        The reflectance to paint on.
    pose_px : (float, float, float)
        The robot's centre in px (pixel centres at integers) and heading, deg (CCW as seen
        from the camera).
    look : RobotLook
    px_per_m : float
        The image's scale, px per metre.
    supersample : int
        Sub-pixels per pixel side, for the partial coverage of edges.
    """
    cx, cy, heading = pose_px
    r = look.chassis_radius_m * px_per_m
    side = look.marker_side_m * px_per_m
    h, w = refl.shape
    x0, x1 = max(int(math.floor(cx - r - 1)), 0), min(int(math.ceil(cx + r + 1)) + 1, w)
    y0, y1 = max(int(math.floor(cy - r - 1)), 0), min(int(math.ceil(cy + r + 1)) + 1, h)
    if x0 >= x1 or y0 >= y1:
        return
    k = supersample
    sub = (np.arange(k) + 0.5) / k - 0.5
    dx = (np.arange(x0, x1)[:, None] + sub).ravel()[None, :] - cx
    dy = (np.arange(y0, y1)[:, None] + sub).ravel()[:, None] - cy
    a = math.radians(heading)
    fx, fy = math.cos(a), -math.sin(a)  # forward, in image coordinates (y down)
    # The printed marker's column axis (its "right") is forward turned clockwise on screen.
    u = (dx * -fy + dy * fx) / side + 0.5  # 0..1 across the marker, left to right
    v = -(dx * fx + dy * fy) / side + 0.5  # 0..1 down the marker, top (forward) first
    n = MARKER_CELLS
    col, row = np.floor(u * n).astype(int), np.floor(v * n).astype(int)
    on_marker = (col >= 0) & (col < n) & (row >= 0) & (row < n)
    cells = marker_cells(look.marker_id)
    bit = cells[np.clip(row, 0, n - 1), np.clip(col, 0, n - 1)]
    level = look.marker_level + (look.paper_level - look.marker_level) * bit
    rim = 1.0 / n
    on_paper = (u >= -rim) & (u < 1 + rim) & (v >= -rim) & (v < 1 + rim)
    inside = dx * dx + dy * dy <= r * r
    top = np.where(on_paper, look.paper_level, look.chassis_level)
    value = np.where(on_marker, level, top) * inside
    shp = (y1 - y0, k, x1 - x0, k)
    cov = inside.reshape(shp).mean(axis=(1, 3))
    val = value.reshape(shp).mean(axis=(1, 3))
    patch = refl[y0:y1, x0:x1]
    patch *= 1.0 - cov
    patch += val


class FrameRenderer:
    """The overhead camera's frames of one workspace with the robot at a given pose.

    Parameters
    ----------
    obstacles_px : array_like, shape (n, 3)
        The workspace's obstacles ``(x_px, y_px, r_px)``.
    shape : (int, int)
        ``(height, width)`` of the frames, px. Default (480, 640).
    settings : SceneSettings, optional
        The camera and floor (:class:`~pbpf_lab.scene.SceneSettings`): its light, blur and
        noise apply to every frame, the robot included.
    look : RobotLook, optional
        The robot's top and marker (default :class:`RobotLook`).
    metres_per_px : float
        Scale, m/px. Default the paper's 1.74 m / 640 px.
    seed : int
        Seed of the obstacles' markings (the static scene). Default 0.

    Examples
    --------
    >>> cam = FrameRenderer([(100, 100, 18)], shape=(240, 320))
    >>> frame = cam.render((0.5, 0.3, 90.0), rng=0)
    >>> frame.shape, frame.dtype.name
    ((240, 320), 'float32')
    """

    def __init__(
        self,
        obstacles_px,
        shape: tuple[int, int] = (480, 640),
        *,
        settings: SceneSettings | None = None,
        look: RobotLook | None = None,
        metres_per_px: float = METRES_PER_PX,
        seed: int = 0,
    ):
        settings = SceneSettings() if settings is None else settings
        look = RobotLook() if look is None else look
        if not isinstance(settings, SceneSettings):
            raise SettingsError("settings must be a SceneSettings")
        if not isinstance(look, RobotLook):
            raise SettingsError("look must be a RobotLook")
        # The unlit, sharp, noiseless reflectance of floor and obstacles, once.
        flat = replace(settings, noise_sigma=0.0, blur_sigma_px=0.0, gradient=0.0)
        base = synthesize_scene(
            obstacles_px, shape, settings=flat, rng=seed, metres_per_px=metres_per_px
        )
        self.settings, self.look = settings, look
        self.metres_per_px = float(metres_per_px)
        self.obstacles_px = base.obstacles_px
        self._refl = np.asarray(base.image, dtype=np.float32)
        self._light = illumination(base.shape, settings).astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` of the frames, px."""
        return self._refl.shape

    def reflectance(self, pose_m: tuple[float, float, float] | None) -> np.ndarray:
        """The unlit, sharp reflectance with the robot at ``pose_m`` (None: no robot)."""
        refl = self._refl.copy()
        if pose_m is not None:
            x, y, h = pose_m
            s = self.metres_per_px
            paint_robot(refl, (x / s, y / s, h), self.look, 1.0 / s, self.settings.supersample)
        return refl

    def finish(self, refl: np.ndarray, rng=None) -> np.ndarray:
        """Light, blur and noise over a reflectance image, clipped to [0, 1] like a sensor."""
        gen = checks.generator(rng)
        st = self.settings
        img = refl * self._light
        if st.blur_sigma_px > 0:
            img = np.asarray(
                cv2.GaussianBlur(img, (0, 0), st.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
            )
        if st.noise_sigma > 0:
            img += st.noise_sigma * gen.standard_normal(img.shape, dtype=np.float32)
        np.clip(img, 0.0, 1.0, out=img)
        return img

    def render(self, pose_m: tuple[float, float, float] | None, rng=None) -> np.ndarray:
        """One frame (float32 gray in [0, 1]) with the robot at ``pose_m`` = ``(x_m, y_m,
        heading_deg)``, or the workspace alone for None.
        """
        return self.finish(self.reflectance(pose_m), rng)

    def scene(self, pose_m: tuple[float, float, float] | None, rng=None) -> Scene:
        """:meth:`render` as a :class:`~pbpf_lab.scene.Scene`, with the true obstacles."""
        return Scene(
            self.render(pose_m, rng),
            metres_per_px=self.metres_per_px,
            obstacles_px=self.obstacles_px,
            settings=self.settings,
        )
