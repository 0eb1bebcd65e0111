"""The robot's workspace in metres: its bounds, the circular obstacles and the mission.

Units cross the boundary between the vision stage (pixels) and the planning stage (metres)
here, once. The frame is the image's (paper §4): origin at the upper-left corner, x to the
right, y down, one scale for both axes (square pixels), by default 1.74 m / 640 px.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import checks
from .errors import MissionError, WorkspaceError
from .output import printable

#: Default scale of the paper's camera: 1.74 m across 640 px (paper §4), in m/px.
METRES_PER_PX = 1.74 / 640
#: Default image size of the paper's camera, (width, height) in px.
IMAGE_SIZE_PX = (640, 480)
#: Most obstacles a workspace holds. The optimum (``pbpf_lab.optimal``) tests about 2 n²
#: tangent segments and every rollout step visits every obstacle: with 1000 obstacles on a
#: cluttered floor one plan takes 3.5 s and its optimum 1.4 s (``benchmarks/bench_limits.py``).
MAX_OBSTACLES = 1000
#: Largest coordinate, radius or side accepted, m: far beyond any workspace, and small
#: enough that squares of distances stay finite.
MAX_EXTENT_M = 1e8
#: The range of scales accepted, m/px: from a micron to a metre per pixel.
SCALE_RANGE_M_PER_PX = (1e-6, 1.0)
#: Largest image side an obstacles file may give, px (a C int, as OpenCV's).
MAX_IMAGE_SIDE_PX = 2**31 - 1
#: Start and goal closer than this are one point, m.
MIN_MISSION_M = 1e-6
#: Largest obstacles file read, bytes (1000 obstacles as ``detect --json`` prints them take
#: about 200 kB).
MAX_OBSTACLES_FILE_BYTES = 16 << 20


def check_scale(value: float, error: type = WorkspaceError) -> float:
    """A scale in m/px, as a float within :data:`SCALE_RANGE_M_PER_PX`, or ``error``."""
    return checks.in_range("metres_per_px", value, *SCALE_RANGE_M_PER_PX, error=error)


def _obstacle_array(obstacles: Iterable[Sequence[float]], what: str) -> np.ndarray:
    try:
        arr = np.asarray(list(obstacles), dtype=float)
    except (TypeError, ValueError, OverflowError):  # a 400-digit integer overflows a float
        raise WorkspaceError(f"{what} must be a list of [x, y, r] numbers") from None
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise WorkspaceError(f"{what} must be a list of [x, y, r] triples, got shape {arr.shape}")
    if len(arr) > MAX_OBSTACLES:
        raise WorkspaceError(
            f"{what}: {len(arr)} obstacles are over the limit of "
            f"{MAX_OBSTACLES} (pbpf_lab.workspace.MAX_OBSTACLES)"
        )
    if not np.all(np.isfinite(arr)):
        raise WorkspaceError(f"{what} contain NaN or infinite values")
    if np.any(arr[:, 2] <= 0):
        raise WorkspaceError(f"{what}: every radius must be > 0")
    if np.abs(arr).max() > MAX_EXTENT_M:
        raise WorkspaceError(f"{what}: coordinates and radii must be within {MAX_EXTENT_M:g} m")
    return arr


@dataclass(frozen=True, eq=False)
class Workspace:
    """A rectangle ``[0, width_m] x [0, height_m]`` with circular obstacles, in metres.

    Parameters
    ----------
    obstacles_m : array_like, shape (n, 3)
        Obstacles as rows ``(x_m, y_m, r_m)``; may be empty.
    width_m, height_m : float
        Size of the workspace, m. Defaults: the paper's 640 x 480 px at 1.74 m / 640 px,
        that is 1.74 x 1.305 m.

    Examples
    --------
    >>> ws = Workspace([(0.5, 0.5, 0.05)])
    >>> ws.n_obstacles
    1
    >>> round(ws.clearance_m((0.5, 0.6)), 3)
    0.05
    """

    obstacles_m: np.ndarray
    width_m: float = IMAGE_SIZE_PX[0] * METRES_PER_PX
    height_m: float = IMAGE_SIZE_PX[1] * METRES_PER_PX

    def __post_init__(self) -> None:
        """Check the obstacles and the bounds; store the obstacles read-only."""
        arr = _obstacle_array(self.obstacles_m, "obstacles")
        arr.setflags(write=False)
        object.__setattr__(self, "obstacles_m", arr)
        for name in ("width_m", "height_m"):
            checks.setting(self, name, checks.in_range, 0.0, MAX_EXTENT_M, WorkspaceError)
            if getattr(self, name) == 0:
                raise WorkspaceError(f"{name} must be > 0, got 0")

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles."""
        return len(self.obstacles_m)

    @classmethod
    def from_px(
        cls,
        obstacles_px: Iterable[Sequence[float]],
        metres_per_px: float = METRES_PER_PX,
        image_size_px: tuple[int, int] = IMAGE_SIZE_PX,
    ) -> Workspace:
        """Build a workspace from obstacles ``(x_px, y_px, r_px)`` seen in an image.

        ``image_size_px`` is ``(width, height)``; the workspace is the image's footprint.
        """
        s = check_scale(metres_per_px)
        arr = _obstacle_array(obstacles_px, "obstacles") * s
        return cls(arr, image_size_px[0] * s, image_size_px[1] * s)

    @classmethod
    def from_json(cls, path: str | Path) -> Workspace:
        """Read obstacles from a JSON file.

        Accepts what ``pbpf-lab detect --json`` prints (obstacles in metres, with the
        workspace's bounds, or the image size and scale), or
        ``{"obstacles_m": [[x, y, r], ...]}`` optionally with ``"width_m"`` and
        ``"height_m"``, or a bare list of ``[x, y, r]`` in metres.
        """
        raw = checks.read_regular_file(
            path, MAX_OBSTACLES_FILE_BYTES, WorkspaceError, "obstacles file"
        )
        shown = printable(path)
        try:
            data = json.loads(raw.decode("utf-8"))
        except ValueError as exc:  # not UTF-8, not JSON, an integer of over 4300 digits
            raise WorkspaceError(f"cannot read obstacles file {shown}: {exc}") from None
        except RecursionError:  # [[[[...]]]] nested 100000 deep
            raise WorkspaceError(f"cannot read obstacles file {shown}: nested too deep") from None
        return cls.from_mapping(data, source=shown)

    @classmethod
    def from_mapping(cls, data: object, source: str = "obstacles") -> Workspace:
        """Build a workspace from decoded JSON (see :meth:`from_json` for the shapes)."""
        if isinstance(data, list):
            return cls(_obstacle_array(data, f"{source}: obstacles"))
        if not isinstance(data, dict):
            raise WorkspaceError(f"{source}: expected a JSON object or list")
        try:
            if "obstacles_m" in data:
                obs = _obstacle_array(data["obstacles_m"], f"{source}: obstacles_m")
                kw = {k: data[k] for k in ("width_m", "height_m") if k in data}
                return cls(obs, **kw)
            if "obstacles" in data:  # the shape `pbpf-lab detect --json` prints
                rows = [(o["x_m"], o["y_m"], o["r_m"]) for o in data["obstacles"]]
                obs = _obstacle_array(rows, f"{source}: obstacles")
                kw = {}
                if "workspace_m" in data:  # placed on a calibrated floor
                    kw = {
                        k: checks.finite(
                            f"{source}: workspace {k}", data["workspace_m"][k], WorkspaceError
                        )
                        for k in ("width_m", "height_m")
                    }
                elif "image" in data and "metres_per_px" in data:
                    s = check_scale(data["metres_per_px"])
                    kw = {
                        k: checks.integer(
                            f"{source}: image {side}",
                            data["image"][side],
                            lo=1,
                            hi=MAX_IMAGE_SIDE_PX,
                            error=WorkspaceError,
                        )
                        * s
                        for k, side in (("width_m", "width"), ("height_m", "height"))
                    }
                return cls(obs, **kw)
        except (KeyError, TypeError) as exc:
            raise WorkspaceError(f"{source}: malformed obstacle entry ({exc})") from None
        raise WorkspaceError(f"{source}: no 'obstacles' or 'obstacles_m' key")

    def to_dict(self) -> dict:
        """JSON-ready form, readable back by :meth:`from_mapping`."""
        return {
            "obstacles_m": self.obstacles_m.tolist(),
            "width_m": self.width_m,
            "height_m": self.height_m,
        }

    def contains(self, point_m: Sequence[float], margin_m: float = 0.0) -> bool:
        """Whether ``point_m`` lies inside the bounds, at least ``margin_m`` from every edge."""
        x, y = point_m
        return (
            margin_m <= x <= self.width_m - margin_m and margin_m <= y <= self.height_m - margin_m
        )

    def clearance_m(self, point_m: Sequence[float], robot_radius_m: float = 0.0) -> float:
        """Distance from a disk robot at ``point_m`` to the nearest obstacle's boundary.

        Negative inside an obstacle inflated by ``robot_radius_m``; ``inf`` with no obstacles.
        """
        return float(self.clearances_m([point_m], robot_radius_m)[0])

    def clearances_m(self, points_m, robot_radius_m: float = 0.0) -> np.ndarray:
        """:meth:`clearance_m` of each of ``points_m`` (shape ``(n, 2)``), as an array."""
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        o = self.obstacles_m
        if len(o) == 0:
            return np.full(len(p), np.inf)
        return (
            np.hypot(p[:, None, 0] - o[None, :, 0], p[:, None, 1] - o[None, :, 1])
            - o[None, :, 2]
            - robot_radius_m
        ).min(axis=1)

    def segment_clearances_m(self, a_m, b_m, robot_radius_m: float = 0.0) -> np.ndarray:
        """Smallest distance from each segment ``a_m[k] -> b_m[k]`` (shapes ``(n, 2)``) to the
        boundary of any obstacle inflated by ``robot_radius_m``: negative where the segment
        cuts into one, ``inf`` without obstacles. The whole segment is measured.
        """
        a = np.asarray(a_m, dtype=float).reshape(-1, 2)
        d = np.asarray(b_m, dtype=float).reshape(-1, 2) - a
        o = self.obstacles_m
        if len(o) == 0:
            return np.full(len(a), np.inf)
        dd = np.maximum((d * d).sum(1), 1e-300)
        c = o[None, :, :2] - a[:, None, :]  # (segments, obstacles, 2)
        t = np.clip((c * d[:, None, :]).sum(-1) / dd[:, None], 0.0, 1.0)
        closest = c - t[..., None] * d[:, None, :]
        dist = np.hypot(closest[..., 0], closest[..., 1]) - o[None, :, 2] - robot_radius_m
        return dist.min(axis=1)

    def path_clearance_m(self, path_m, robot_radius_m: float = 0.0) -> float:
        """Smallest distance from a polyline to the boundary of any obstacle inflated by
        ``robot_radius_m``: negative when some segment cuts into one; ``inf`` without
        obstacles. Every *segment* is measured, not only its vertices.

        Examples
        --------
        >>> ws = Workspace([(0.5, 0.5, 0.1)])
        >>> round(ws.path_clearance_m([(0.0, 0.7), (1.0, 0.7)], robot_radius_m=0.05), 3)
        0.05
        >>> round(ws.path_clearance_m([(0.0, 0.5), (1.0, 0.5)]), 3)  # through the middle
        -0.1
        """
        p = np.asarray(path_m, dtype=float).reshape(-1, 2)
        if self.n_obstacles == 0 or len(p) == 0:
            return float("inf")
        if len(p) == 1:
            return self.clearance_m(p[0], robot_radius_m)
        return float(self.segment_clearances_m(p[:-1], p[1:], robot_radius_m).min())


def parse_point(text: str, what: str = "point") -> tuple[float, float]:
    """Parse ``"X,Y"`` (metres) into a pair of finite floats, or raise :class:`MissionError`."""
    parts = str(text).split(",")
    if len(parts) != 2:
        raise MissionError(f"{what} must be X,Y in metres, got {text!r}")
    x = checks.finite(f"{what} x", parts[0], MissionError)
    y = checks.finite(f"{what} y", parts[1], MissionError)
    return (x, y)


def check_mission(
    workspace: Workspace, start_m: Sequence[float], goal_m: Sequence[float], robot_radius_m: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Validate a mission; return ``(start_m, goal_m)`` as float pairs.

    Raises
    ------
    MissionError
        If either point is not finite, lies outside the workspace, or lies inside an
        obstacle inflated by the robot's radius, or if they are the same point (closer than
        :data:`MIN_MISSION_M`).
    """
    robot_radius_m = checks.in_range(
        "robot_radius_m", robot_radius_m, 0.0, MAX_EXTENT_M, MissionError
    )
    out = []
    for what, p in (("start", start_m), ("goal", goal_m)):
        try:
            x, y = p
        except (TypeError, ValueError):
            raise MissionError(
                f"{what} must be a pair (x, y) in metres, got {checks.describe(p)}"
            ) from None
        x = checks.finite(f"{what} x", x, MissionError)
        y = checks.finite(f"{what} y", y, MissionError)
        if not workspace.contains((x, y)):
            raise MissionError(
                f"{what} ({x:.3f}, {y:.3f}) m is outside the workspace "
                f"[0, {workspace.width_m:.3f}] x [0, {workspace.height_m:.3f}] m"
            )
        c = workspace.clearance_m((x, y), robot_radius_m)
        if c <= 0:
            raise MissionError(
                f"{what} ({x:.3f}, {y:.3f}) m lies inside an obstacle inflated by the "
                f"robot radius {robot_radius_m:.3f} m (clearance {c:.3f} m)"
            )
        out.append((x, y))
    if np.hypot(out[0][0] - out[1][0], out[0][1] - out[1][1]) < MIN_MISSION_M:
        raise MissionError(
            f"start and goal are the same point ({out[0][0]:.3f}, "
            f"{out[0][1]:.3f}) m: there is no path to plan"
        )
    return out[0], out[1]
