"""A lab camera over a lab floor, for the calibration benchmark: the geometry of the frame.

The floor is drawn top-down in metres (obstacles of the bundled size with their markings, the
bundled carpet's texture, the light's gradient, printed markers, tape crosses), then seen
through :class:`pbpf_lab.camera.CameraModel` at a pose over the floor
(:meth:`pbpf_lab.floor.FloorMap.render_floor`: each frame pixel supersampled 2 x 2 from the
drawing), then blurred and corrupted by sensor noise as the paper's camera is (0.7 px, 0.02).

The camera: 640 x 480 px, 60° across (f = 554 px), 1.5 m from the workspace's centre along
its axis, pitched by ``tilt_deg`` about its x axis (its top edge sees farther), the lens's
barrel ``k1`` on normalised coordinates. At no tilt and no barrel it sees 1.74 m across, the
paper's 2.72 mm/px.

Checkerboard photos for the lens (:func:`board_photos`): a 9 x 6 board of 3 cm squares, held
0.45-0.75 m from the camera, turned up to 35° about random axes, anywhere in the frame, with
the same blur and noise.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from pbpf_lab.camera import CameraModel, board_points_m
from pbpf_lab.floor import FloorMap
from pbpf_lab.markers import MarkerLayout, paint_marker
from pbpf_lab.scene import SceneSettings, _paint_obstacle, floor_texture, illumination

SIZE = (640, 480)
HFOV_DEG = 56.0
#: Along the axis to the workspace's centre: 1.74 m across at no tilt, as the paper's camera.
DISTANCE_M = 1.74 / 2 / np.tan(np.deg2rad(HFOV_DEG) / 2)
#: The bundled obstacle: 19.78 px at 1.74 m / 640 px.
RADIUS_M = 19.779 * 1.74 / 640
#: The workspace: the rectangle the floor points mark and the markers sit in, m.
WORKSPACE_M = (1.5, 1.05)
#: The floor's drawing, m/px (half the frame's pixel).
FLOOR_M_PER_PX = 0.00136
#: The floor drawn around the workspace, m each side.
FLOOR_MARGIN_M = 0.7
#: A careful click on a tape cross, and a tape measure's reading on the floor (of the points
#: and of the markers' centres alike), 1 sigma.
CLICK_SIGMA_PX = 0.5
TAPE_SIGMA_M = 0.001
CAMERA = SceneSettings()


def focal_px(size=SIZE) -> float:
    return size[0] / 2 / np.tan(np.deg2rad(HFOV_DEG) / 2)


def lab_camera(k1: float = 0.0, size=SIZE) -> CameraModel:
    """The camera's intrinsics: principal point at the centre, square pixels, barrel ``k1``."""
    f = focal_px(size)
    k = [[f, 0, (size[0] - 1) / 2], [0, f, (size[1] - 1) / 2], [0, 0, 1]]
    return CameraModel(k, [k1, 0, 0, 0, 0], size)


def pose(tilt_deg: float, target_m=None, distance_m: float = DISTANCE_M):
    """``(rvec, tvec)`` of a camera ``distance_m`` from ``target_m`` along its axis, pitched by
    ``tilt_deg``. The floor frame: x right, y down as the camera sees it, z into the floor.
    """
    target = np.array([*(target_m or (WORKSPACE_M[0] / 2, WORKSPACE_M[1] / 2)), 0.0])
    r, _ = cv2.Rodrigues(np.array([np.deg2rad(tilt_deg), 0.0, 0.0]))
    axis = r.T @ np.array([0.0, 0.0, 1.0])  # the optical axis in the floor frame
    centre = target - distance_m * axis
    return cv2.Rodrigues(r)[0].ravel(), -r @ centre


def true_floor(tilt_deg: float = 0.0, k1: float = 0.0) -> FloorMap:
    return FloorMap.from_pose(lab_camera(k1), *pose(tilt_deg))


@dataclasses.dataclass(frozen=True)
class Frame:
    image: np.ndarray
    obstacles_m: np.ndarray  # the truth on the floor
    truth_px: np.ndarray  # the centres' images, and the footprint's area-equivalent radius
    floor: FloorMap  # the true map
    points: np.ndarray  # the workspace's corners as a user measures them [u, v, x, y]
    layout: MarkerLayout  # the markers' centres as a user measures them (taped)


def layout() -> MarkerLayout:
    return MarkerLayout.at_corners(*WORKSPACE_M, side_m=0.08, inset_m=0.04)


def place_obstacles(rng, n: int = 10) -> np.ndarray:
    """``n`` obstacles of the bundled size in the workspace, clear of the markers and of each
    other (a tenth of a radius apart at least).
    """
    w, h = WORKSPACE_M
    out = []
    while len(out) < n:
        x, y = rng.uniform(0.12, w - 0.12), rng.uniform(0.12, h - 0.12)
        if all(np.hypot(x - a, y - b) > 2.1 * RADIUS_M for a, b, _ in out):
            out.append((x, y, RADIUS_M))
    return np.array(out)


def draw_floor(obstacles_m, rng, markers: MarkerLayout | None = None):
    """The floor top-down: ``(drawing, origin_m)``, float reflectance lit by the gradient."""
    s = FLOOR_M_PER_PX
    x0 = y0 = -FLOOR_MARGIN_M
    nx = int(np.ceil((WORKSPACE_M[0] + 2 * FLOOR_MARGIN_M) / s))
    ny = int(np.ceil((WORKSPACE_M[1] + 2 * FLOOR_MARGIN_M) / s))
    scale = (1.74 / 640) / s  # frame pixels → drawing pixels
    st = dataclasses.replace(CAMERA, texture_length_px=CAMERA.texture_length_px * scale)
    refl = floor_texture((ny, nx), st)
    if markers is not None:  # printed black on white paper
        for i in markers.centres_m:
            paint_marker(refl, markers, i, s, (x0, y0))
    angles = rng.uniform(0, 2 * np.pi, len(obstacles_m))
    for (x, y, r), a in zip(obstacles_m, angles, strict=True):
        _paint_obstacle(refl, (x - x0) / s, (y - y0) / s, r / s, a, st)
    return (refl * illumination((ny, nx), st)).astype(np.float32), (x0, y0)


def expose(img: np.ndarray, rng) -> np.ndarray:
    """The sensor: the paper's blur and noise, clipped."""
    img = cv2.GaussianBlur(img, (0, 0), CAMERA.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
    img = img + (CAMERA.noise_sigma * rng.standard_normal(img.shape)).astype(np.float32)
    return np.clip(img, 0, 1)


def truth_in_pixels(floor: FloorMap, obstacles_m) -> np.ndarray:
    """Each obstacle's centre in the frame and the radius of the circle of its footprint's
    area (the circle a detector would draw), px.
    """
    a = 2 * np.pi * np.arange(64) / 64
    rows = []
    for x, y, r in obstacles_m:
        c = floor.to_pixels([[x, y]])[0]
        e = floor.to_pixels(np.column_stack([x + r * np.cos(a), y + r * np.sin(a)]))
        ex, ey = e[:, 0], e[:, 1]
        area = 0.5 * abs(np.sum(ex * np.roll(ey, -1) - np.roll(ex, -1) * ey))
        rows.append((c[0], c[1], np.sqrt(area / np.pi)))
    return np.array(rows)


def frame(tilt_deg: float, k1: float, seed: int, n: int = 10, markers: bool = True) -> Frame:
    rng = np.random.default_rng(seed)
    floor = true_floor(tilt_deg, k1)
    obstacles = place_obstacles(rng, n)
    lay = layout()
    drawing, origin = draw_floor(obstacles, rng, lay if markers else None)
    img = expose(floor.render_floor(drawing, FLOOR_M_PER_PX, origin, fill=0.5), rng)
    w, h = WORKSPACE_M
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    clicked = floor.to_pixels(corners) + rng.normal(0, CLICK_SIGMA_PX, (4, 2))
    taped = corners + rng.normal(0, TAPE_SIGMA_M, (4, 2))
    points = np.column_stack([clicked, taped])
    measured = MarkerLayout(
        {i: tuple(np.add(xy, rng.normal(0, TAPE_SIGMA_M, 2))) for i, xy in lay.centres_m.items()},
        lay.side_m,
    )
    return Frame(img, obstacles, truth_in_pixels(floor, obstacles), floor, points, measured)


def board_photos(k1: float, n: int = 10, seed: int = 0, pattern=(9, 6), square_m=0.03):
    """``n`` photos of a checkerboard through the lab camera's lens, each with the board
    wholly in view.
    """
    rng = np.random.default_rng(seed)
    cam = lab_camera(k1)
    cols, rows = pattern
    s = square_m / 10  # the board drawn at 10 px a square
    squares = (np.indices((rows + 1, cols + 1)).sum(0) % 2 == 1).astype(np.float32)
    board = np.kron(1.0 - squares, np.ones((10, 10), np.float32)) * 0.85 + 0.05
    board = np.pad(board, 10, constant_values=0.9)  # the white paper around the squares
    inner = board_points_m(pattern, square_m)[:, :2] + 2 * square_m  # from the drawing's corner
    photos = []
    while len(photos) < n:
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        rvec = axis / np.linalg.norm(axis) * np.deg2rad(rng.uniform(10, 35))
        dist = rng.uniform(0.45, 0.75)
        centre = np.array([(cols + 1) * square_m / 2, (rows + 1) * square_m / 2, 0.0])
        r, _ = cv2.Rodrigues(rvec)
        ray = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), 1.0])
        tvec = dist * ray / np.linalg.norm(ray) - r @ (centre + [square_m, square_m, 0])
        fm = FloorMap.from_pose(cam, rvec, tvec)
        seen = fm.to_pixels(inner)
        if not (np.all(seen > 15) and np.all(seen < np.array(SIZE) - 15)):
            continue
        img = fm.render_floor(board, s, (0.0, 0.0), fill=0.55)
        photos.append(expose(img, rng))
    return photos
