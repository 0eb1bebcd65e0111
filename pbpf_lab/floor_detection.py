"""Obstacles found in the camera's pixels and placed on the floor: what a lab knows of its
camera and floor before a frame (:class:`FloorCalibration`: a lens, floor points or printed
markers, the workspace's bounds), applied to a frame (:func:`detect_on_floor`), and a
detection placed on the floor (:func:`locate`: each circle's centre mapped by the floor's
homography, its radius the disk of the same floor area as the circle's footprint, the
planner's :class:`~pbpf_lab.workspace.Workspace` in floor metres).

The floor's geometry itself, the homography and its fits, is :mod:`pbpf_lab.floor`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from . import checks
from .camera import CameraModel
from .errors import CalibrationError, WorkspaceError
from .floor import FloorMap, parse_bounds, parse_floor_points
from .workspace import Workspace

if TYPE_CHECKING:
    from .detection import Detection
    from .markers import MarkerLayout
    from .pose import Sighting


# --------------------------------------------------------------------------------------------
# What the user knows about the floor, and obstacles placed on it
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FloorCalibration:
    """What a lab knows about its camera and floor before a frame is seen.

    Attributes
    ----------
    camera : CameraModel or None
        The lens (``--camera-model``).
    points : ndarray, shape (n, 4) or None
        Floor points ``[u_px, v_px, x_m, y_m]`` (``--floor-points``).
    markers : pbpf_lab.markers.MarkerLayout or None
        Printed ArUco markers at known floor positions, found in each frame
        (``--floor-markers``).
    bounds_m : (float, float) or None
        The workspace ``[0, W] x [0, H]``, m; None: the largest the camera sees.
    obstacle_radius_m : float or None
        The obstacles' radius on the floor, m, for the radius range the detector searches
        (None: the bundled obstacle's, when the bundled template is used).
    points_source : str
        What the points are called: ``"floor points"`` (measured) or ``"clicked points"``.
    """

    camera: CameraModel | None = None
    points: np.ndarray | None = None
    markers: MarkerLayout | None = None
    bounds_m: tuple[float, float] | None = None
    obstacle_radius_m: float | None = None
    points_source: str = "floor points"

    def __post_init__(self) -> None:
        """Check what was given."""
        if self.points is not None and self.markers is not None:
            raise CalibrationError("give floor points or floor markers, not both")
        if self.points is not None:
            object.__setattr__(self, "points", parse_floor_points(self.points))
        if self.bounds_m is not None:
            object.__setattr__(self, "bounds_m", parse_bounds(self.bounds_m))
        if self.obstacle_radius_m is not None:
            checks.setting(self, "obstacle_radius_m", checks.positive, CalibrationError)

    @property
    def calibrates_floor(self) -> bool:
        """Whether the floor's plane is known (points or markers), not only the lens."""
        return self.points is not None or self.markers is not None

    def check_robot_marker(self, marker_id) -> None:
        """Refuse a robot marker that is one of the floor's markers (the robot would be
        taken for the floor, or the floor for the robot).

        Raises
        ------
        CalibrationError
            ``marker_id`` is in the marker layout.
        """
        if (
            isinstance(marker_id, (int, np.integer))
            and self.markers is not None
            and int(marker_id) in self.markers.centres_m
        ):
            ids = ", ".join(map(str, self.markers.centres_m))
            raise CalibrationError(
                f"the robot's marker {marker_id} is also a floor marker (the layout has ids "
                f"{ids}): give the robot another id"
            )

    def floor_map(self, frame: np.ndarray, metres_per_px: float | None = None) -> FloorMap:
        """The floor map for ``frame`` (a gray array): from the points, from the markers
        found in it, or one scale (``metres_per_px``) over the lens.
        """
        h, w = np.asarray(frame).shape[:2]
        if self.points is not None:
            return FloorMap.from_points(self.points, (w, h), self.camera, source=self.points_source)
        if self.markers is not None:
            from .markers import floor_from_markers

            return floor_from_markers(frame, self.markers, self.camera)
        if metres_per_px is None:
            raise CalibrationError("a floor map needs floor points, markers or a scale")
        return FloorMap.from_scale(metres_per_px, (w, h), self.camera)


@dataclass(frozen=True, eq=False)
class FloorDetection:
    """A detection placed on the floor: what the planner plans around.

    Attributes
    ----------
    detection : Detection
        What was found, in pixels of the frame.
    floor : FloorMap
        The calibration used.
    obstacles_m : ndarray, shape (n, 3)
        ``(x_m, y_m, r_m)`` on the floor, the detection's order, those on a printed marker
        left out.
    kept : ndarray of bool, shape (len(detection.obstacles_px),)
        Which detections are obstacles (not on a marker).
    bounds_m : (float, float)
        The workspace's ``(width_m, height_m)``.
    bounds_source : str
        ``"given"``, ``"camera's view"`` or ``"frame"`` (one scale).
    beyond_view_m : float
        How far the bounds reach beyond what the camera sees, m.
    robot : pbpf_lab.pose.Sighting or None
        The robot found by its marker, its pose on this floor (when one was asked for).
    """

    detection: Detection
    floor: FloorMap
    obstacles_m: np.ndarray
    kept: np.ndarray
    bounds_m: tuple[float, float]
    bounds_source: str
    beyond_view_m: float = 0.0
    robot: Sighting | None = None

    @property
    def n_obstacles(self) -> int:
        """Obstacles on the floor."""
        return len(self.obstacles_m)

    @property
    def obstacles_px(self) -> np.ndarray:
        """The kept detections, ``(x_px, y_px, r_px)``."""
        return np.asarray(self.detection.obstacles_px)[self.kept]

    @property
    def calibrated(self) -> bool:
        """Whether more than one scale was used (a floor calibration or a lens)."""
        return self.floor.source != "scale" or self.floor.camera is not None

    def workspace(self) -> Workspace:
        """The obstacles on the floor as a :class:`~pbpf_lab.workspace.Workspace`, m."""
        return Workspace(self.obstacles_m, *self.bounds_m)

    def describe(self) -> str:
        """One line: the calibration and the workspace's bounds."""
        beyond = (
            f", reaching {100 * self.beyond_view_m:.1f} cm beyond the camera's view"
            if self.beyond_view_m > 0.005
            else ""
        )
        return (
            f"{self.floor.describe()}; workspace {self.bounds_m[0]:.3f} x "
            f"{self.bounds_m[1]:.3f} m ({self.bounds_source}{beyond})"
        )

    def to_dict(self) -> dict:
        """The ``pbpf-lab detect --json`` shape with every obstacle on the floor, the
        calibration under ``"calibration"`` and the bounds under ``"workspace_m"``
        (:meth:`Workspace.from_mapping <pbpf_lab.workspace.Workspace.from_mapping>` reads it).
        """
        d = self.detection.to_dict()
        obs = [o for o, keep in zip(d["obstacles"], self.kept, strict=True) if keep]
        for o, (x, y, r) in zip(obs, self.obstacles_m, strict=True):
            o.update(x_m=float(x), y_m=float(y), r_m=float(r))
        d["obstacles"] = obs
        d["workspace_m"] = {
            "width_m": self.bounds_m[0],
            "height_m": self.bounds_m[1],
            "bounds": self.bounds_source,
        }
        if self.robot is not None:
            d["robot"], d["robot_reason"] = self.robot.to_dict(), self.robot.reason
        d["calibration"] = {
            **self.floor.to_dict(),
            "summary": self.describe(),
            "dropped_on_markers": int((~self.kept).sum()),
            "beyond_view_m": self.beyond_view_m,
        }
        return d

    def plot(self, ax=None, **kwargs):
        """The rectified floor with the obstacles in metres; returns the Figure."""
        from .figures import vision

        return vision.plot_floor(self, ax=ax, **kwargs)


def locate(
    detection, floor: FloorMap, bounds_m: tuple[float, float] | None = None
) -> FloorDetection:
    """Place a detection's circles on the floor, and the workspace's bounds with them.

    Parameters
    ----------
    detection : Detection
        From :func:`~pbpf_lab.detection.detect` on a frame of ``floor``'s size.
    floor : FloorMap
        The calibration.
    bounds_m : (float, float), optional
        The workspace ``(W, H)``; default: :meth:`FloorMap.bounds_m`.

    Returns
    -------
    FloorDetection

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.detection import detect
    >>> d = detect(paper_map("map4").image_path)
    >>> f = locate(d, FloorMap.from_scale(d.metres_per_px, (640, 480)))
    >>> bool(np.allclose(f.obstacles_m, d.obstacles_m)), np.round(f.bounds_m, 6).tolist()
    (True, [1.74, 1.305])
    """
    h, w = detection.image_shape
    if (w, h) != floor.image_size:
        raise CalibrationError(
            f"the frame is {w} x {h} px and the floor calibration is for "
            f"{floor.image_size[0]} x {floor.image_size[1]} px frames"
        )
    px = np.asarray(detection.obstacles_px, dtype=np.float64).reshape(-1, 3)
    kept = np.ones(len(px), bool)
    for quad in floor.marker_quads_px:
        q = quad.astype(np.float32).reshape(-1, 1, 2)
        kept &= [cv2.pointPolygonTest(q, (float(x), float(y)), False) < 0 for x, y, _ in px]
    obstacles = floor.circles_to_floor(px[kept])
    if bounds_m is not None:
        bounds, how = parse_bounds(bounds_m), "given"
    else:
        bounds = floor.bounds_m()
        how = "frame" if floor.fixed_bounds is not None else "camera's view"
    beyond = 0.0 if floor.fixed_bounds is not None else floor.bounds_outside_view_m(bounds)
    try:
        Workspace(obstacles, *bounds)
    except WorkspaceError as exc:
        raise CalibrationError(f"the obstacles on the floor: {exc}") from None
    return FloorDetection(detection, floor, obstacles, kept, bounds, how, beyond)


def bundled_obstacle_radius_m() -> float:
    """The bundled obstacle's radius on the floor, m: its template's radius in px times the
    scale it was taken at (``data/template.json``).
    """
    from .maps import data_path

    meta = json.loads(data_path("template.json").read_text())
    return float(meta["obstacles_m"][0][2])


def detect_on_floor(
    image,
    calibration: FloorCalibration,
    template=None,
    *,
    radius_px: float | None = None,
    background=None,
    metres_per_px=None,
    obstacle_diameter_m: float | None = None,
    settings=None,
    gmf=None,
    robot_marker: int | None = None,
    pose_settings=None,
) -> FloorDetection:
    """Find the obstacles in a frame and place them on the floor the calibration describes.

    With floor points or markers, the floor map is made first (the markers are found in the
    frame) and, unless ``settings`` has a radius range, the detector searches the radii at
    which the camera sees the obstacles over the workspace
    (:meth:`FloorMap.radius_range_px`; their radius on the floor is half
    ``obstacle_diameter_m``, else the calibration's, else the bundled obstacle's when the
    bundled template is used). A lens with distortion is undone in the frame first
    (:meth:`~pbpf_lab.camera.CameraModel.undistort_image`): the detector then sees circles
    (ellipses, under a tilt) and not the squashed shapes a barrel makes of obstacles near the
    corners, and the radii it must search are those of the tilt alone. The detector runs
    (:func:`~pbpf_lab.detection.detect`), and its circles go to the floor (:func:`locate`);
    their pixels are then those of the frame with the lens undone. With a lens model alone,
    the floor is one scale (``metres_per_px`` or the obstacles' diameter, as
    :func:`~pbpf_lab.detection.detect` measures it) over the undistorted pixels.

    Parameters
    ----------
    image : path or array
        The frame.
    calibration : FloorCalibration
        The lens, the floor points or markers, the bounds.
    template, radius_px, background, metres_per_px, obstacle_diameter_m, gmf
        As for :func:`~pbpf_lab.detection.detect`.
    settings : DetectionSettings, optional
        The detector's settings (default: its defaults).
    robot_marker : int, optional
        The robot's ArUco marker (:mod:`pbpf_lab.pose`): found in the frame as taken, its
        chassis filled from the floor before detection, its pose measured on the calibrated
        floor (:attr:`FloorDetection.robot`).
    pose_settings : pbpf_lab.pose.PoseSettings, optional
        How the robot's marker is found.

    Returns
    -------
    FloorDetection

    Raises
    ------
    CalibrationError
        The markers are not found, the points do not fit the frame, a scale was given as
        well as a floor calibration.
    ImageError, TemplateError, SettingsError
        As :func:`~pbpf_lab.detection.detect`.
    """
    import dataclasses

    from .detection import DetectionSettings
    from .image_input import load_image

    settings = DetectionSettings() if settings is None else settings
    path = os.fspath(image) if isinstance(image, (str, os.PathLike)) else None
    frame = load_image(image, copy=False)
    sight = None
    calibration.check_robot_marker(robot_marker)
    if robot_marker is not None:  # found in the frame as taken; its chassis is no obstacle
        from .pose import PoseSettings, find_robot, without_robot

        ps = PoseSettings() if pose_settings is None else pose_settings
        sight = find_robot(frame, robot_marker, to_floor=1.0, settings=ps)
        frame = without_robot(frame, sight.pose, ps)
    kw = dict(
        template=template, radius_px=radius_px, background=background, gmf=gmf, settings=settings
    )
    if calibration.calibrates_floor:
        d, taken = _detect_on_plane(frame, calibration, metres_per_px, obstacle_diameter_m, kw)
    else:
        d, taken = _detect_at_one_scale(frame, calibration, metres_per_px, obstacle_diameter_m, kw)
    if path is not None:
        d = dataclasses.replace(d, image_path=path)
    located = locate(d, taken.undistorted(), calibration.bounds_m)
    if sight is not None and sight.pose is not None:
        sight = _robot_on_floor(sight, taken)
    return dataclasses.replace(located, robot=sight)


def _lens_to_undo(calibration: FloorCalibration, frame: np.ndarray) -> CameraModel | None:
    """The calibration's lens at the frame's size, when it has distortion to undo."""
    if calibration.camera is None:
        return None
    h, w = frame.shape[:2]
    lens = calibration.camera.for_image_size((w, h))
    return lens if lens.has_distortion else None


def _detect_at_one_scale(frame, calibration, metres_per_px, obstacle_diameter_m, kw):
    """A lens alone: detect on the frame with the lens undone, then one scale over it."""
    from .detection import detect

    lens = _lens_to_undo(calibration, frame)
    scale = metres_per_px if metres_per_px is not None else _default_scale()
    seen = frame if lens is None else lens.undistort_image(frame)
    d = detect(seen, metres_per_px=scale, obstacle_diameter_m=obstacle_diameter_m, **kw)
    return d, calibration.floor_map(frame, d.metres_per_px)


def _detect_on_plane(frame, calibration, metres_per_px, obstacle_diameter_m, kw):
    """Floor points or markers: the floor map of the frame as taken, the radii it implies,
    the lens undone, the detection.
    """
    from .detection import detect

    if metres_per_px is not None:
        raise CalibrationError(
            "the floor calibration gives the scale everywhere in the frame: give no "
            "metres per pixel or scale points with it"
        )
    taken = calibration.floor_map(frame)  # the markers are found in the frame as taken
    radius_m = (
        obstacle_diameter_m / 2
        if obstacle_diameter_m is not None
        else calibration.obstacle_radius_m
    )
    if radius_m is None and kw["template"] is None and kw["radius_px"] is None:
        radius_m = bundled_obstacle_radius_m()
    lens = _lens_to_undo(calibration, frame)
    seen, fm = (
        (frame, taken) if lens is None else (lens.undistort_image(frame), taken.undistorted())
    )
    if kw["gmf"] is None:  # a filter given has its radii
        bounds = calibration.bounds_m or fm.bounds_m()
        kw = {**kw, "settings": settings_for_floor(fm, kw["settings"], radius_m, bounds)}
    return detect(seen, metres_per_px=floor_scale(fm), **kw), taken


def _robot_on_floor(sight, floor: FloorMap):
    """The robot's sighting with its pose measured on the calibrated floor (the marker's
    corners, pixels of the frame as taken, through ``floor``).
    """
    import dataclasses

    from .pose import pose_from_corners

    p = sight.pose
    pose = pose_from_corners(
        p.corners_px, p.marker_id, floor.to_floor, p.raw_corners_px, p.refined, p.source
    )
    return dataclasses.replace(
        sight,
        pose=pose,
        reason=f"robot (marker {pose.marker_id}) at ({pose.x_m:.3f}, {pose.y_m:.3f}) m on the "
        f"calibrated floor, heading {pose.heading_deg:.1f} deg",
    )


def settings_for_floor(floor: FloorMap, settings, radius_m: float | None, bounds_m=None):
    """``settings`` (a :class:`~pbpf_lab.detection.DetectionSettings`) searching the radii at
    which ``floor``'s camera sees obstacles of ``radius_m`` over the workspace
    (:meth:`FloorMap.radius_range_px`), unless they already name a range or the radius is
    not known.
    """
    import dataclasses

    if radius_m is None or settings.radius_range_px is not None:
        return settings
    return dataclasses.replace(settings, radius_range_px=floor.radius_range_px(radius_m, bounds_m))


def floor_scale(floor: FloorMap):
    """The floor's scale at the frame's centre as an :class:`~pbpf_lab.scale.ImageScale`: the
    single scale a detection records beside its floor positions.
    """
    from .scale import ImageScale

    return ImageScale(
        floor.median_metres_per_px(),
        "floor calibration",
        f"the floor calibration's scale at the frame's centre ({floor.source})",
    )


def _default_scale():
    from .scale import default_scale

    return default_scale()
