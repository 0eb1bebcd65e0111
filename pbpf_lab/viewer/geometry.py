"""The 3D scene's numbers: the potential surface ``U`` (paper eq. 4), paths draped on it and
the robot's poses (§3.3) as plain numpy arrays, with no meshcat in sight.

Frame
-----
The core works in the image frame (metres, origin top-left, x right, y **down**). The scene is
right-handed with z up::

    X = x,    Y = -y,    Z = height

so seen from above (looking down -Z, X to the right) the scene is the camera's image and the
2D figures. A heading ``h`` (degrees, counter-clockwise as seen from the camera,
:mod:`pbpf_lab.commands`) points along ``(cos h, -sin h)`` in the image and along
``(cos h, sin h)`` in the scene: it is a rotation by ``+h`` about +Z, with no sign change.

Heights
-------
The surface is the capped potential ``min(U, cap)`` (:meth:`pbpf_lab.field.FieldGrid.clipped`;
the default cap is the largest attractive potential on the grid), scaled so that ``cap`` stands
``height_fraction * max(width, height)`` above the floor: a bowl whose depth is readable
whatever the gains' units. Inside an inflated obstacle ``U`` is infinite and the surface sits
at the cap. The surface can show one term of ``U`` instead (``ViewerSettings.component``:
``"attractive"`` or ``"repulsive"``, the 2D figures' components), capped the same way, with the
paths draped on that term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import checks
from ..errors import InputError, SettingsError
from ..field import FieldGrid, FieldParams, field_grid, potential_terms
from ..workspace import Workspace


def to_scene(points_m, z=0.0) -> np.ndarray:
    """Image-frame points ``(x, y)`` (m) as scene points ``(x, -y, z)``, float64, shape (n, 3).

    Examples
    --------
    >>> to_scene([(0.5, 0.25)], z=0.1).tolist()
    [[0.5, -0.25, 0.1]]
    """
    p = np.asarray(points_m, dtype=float).reshape(-1, 2)
    out = np.empty((len(p), 3))
    out[:, 0] = p[:, 0]
    out[:, 1] = -p[:, 1]
    out[:, 2] = z
    return out


def height_scale(workspace: Workspace, cap: float, height_fraction: float) -> float:
    """Metres of scene height per unit of ``U``: ``cap`` maps to
    ``height_fraction * max(width_m, height_m)``.

    Examples
    --------
    >>> height_scale(Workspace([], 2.0, 1.0), cap=4.0, height_fraction=0.25)
    0.125
    """
    if not cap > 0 or not np.isfinite(cap):
        raise SettingsError(f"the surface's cap must be finite and > 0, got {cap!r}")
    return height_fraction * max(workspace.width_m, workspace.height_m) / cap


@dataclass(frozen=True, eq=False)
class SurfaceMesh:
    """The capped potential on the display grid as a triangle mesh, in scene coordinates.

    Attributes
    ----------
    vertices : ndarray, shape (rows * cols, 3)
        One vertex per grid cell centre, row-major (vertex ``i * cols + j`` is cell
        ``[i, j]``): ``(x_j, -y_i, scale * min(U_ij, cap))``.
    faces : ndarray of int, shape (2 (rows-1) (cols-1), 3)
        Two triangles per grid square, counter-clockwise seen from above (normals up).
    colors : ndarray, shape (rows * cols, 3)
        RGB in [0, 1]: the colormap of ``min(U, cap)`` over ``[min, cap]``.
    cap : float
        The cap on ``U``.
    scale : float
        Scene metres per unit of ``U`` (:func:`height_scale`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    cap: float
    scale: float

    @property
    def top_m(self) -> float:
        """Height of the cap, m: where the repulsive walls and obstacles saturate."""
        return self.scale * self.cap


def grid_faces(rows: int, cols: int) -> np.ndarray:
    """Triangles of a ``rows x cols`` grid of vertices numbered row-major, shape (m, 3).

    Row ``i + 1`` lies at a larger image ``y``, so at a smaller scene ``Y``: the triangles
    ``(a, b, c)`` and ``(c, b, d)`` of each square (``a`` top-left, ``b`` below it, ``c`` to its
    right, ``d`` diagonal) turn counter-clockwise seen from +Z.

    Examples
    --------
    >>> grid_faces(2, 2).tolist()
    [[0, 2, 1], [1, 2, 3]]
    """
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (i * cols + j).ravel()
    b, c = a + cols, a + 1
    d = b + 1
    # (squares, 2 triangles, 3 corners): each square's two triangles side by side
    return np.stack([np.stack([a, b, c], axis=1), np.stack([c, b, d], axis=1)], axis=1).reshape(
        -1, 3
    )


def ribbon(points, width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat strip ``width_m`` wide along a scene polyline, for paths: WebGL draws lines
    1 px wide whatever their width, too thin to follow over the surface.

    Returns ``(vertices, faces)``: vertices ``(2n, 3)`` in pairs to the left and right of each
    point (across the local direction, in the horizontal plane, at the point's height), faces
    ``(2 (n-1), 3)`` counter-clockwise seen from above. Fewer than two points give none.

    Examples
    --------
    >>> v, f = ribbon([(0, 0, 0), (1, 0, 0)], 0.2)
    >>> v.round(3).tolist(), f.tolist()
    ([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0], [1.0, 0.1, 0.0], [1.0, -0.1, 0.0]], [[0, 1, 2], [2, 1, 3]])
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = len(p)
    if n < 2:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    d = np.gradient(p[:, :2], axis=0)  # a tangent at every point, central inside
    length = np.hypot(d[:, 0], d[:, 1])
    length[length == 0] = 1.0  # a repeated point: a zero-width joint, harmless
    side = np.column_stack([-d[:, 1], d[:, 0], np.zeros(n)]) * (0.5 * width_m / length)[:, None]
    vertices = np.empty((2 * n, 3))
    vertices[0::2], vertices[1::2] = p + side, p - side
    a = 2 * np.arange(n - 1)
    faces = np.stack(
        [np.column_stack([a, a + 1, a + 2]), np.column_stack([a + 2, a + 1, a + 3])], axis=1
    ).reshape(-1, 3)
    return vertices, faces


#: What the surface can show: ``U`` (eq. 4) or one of its two terms.
COMPONENTS = ("potential", "attractive", "repulsive")


def _component(component: str) -> str:
    if component not in COMPONENTS:
        raise SettingsError(f"component must be one of {', '.join(COMPONENTS)}, got {component!r}")
    return component


def component_values(grid: FieldGrid, component: str = "potential") -> np.ndarray:
    """``U`` (``"potential"``) or one of its terms on ``grid``, uncapped (``+inf`` inside an
    inflated obstacle for ``U`` and the repulsive term).

    Examples
    --------
    >>> from pbpf_lab.field import field_grid
    >>> g = field_grid(Workspace([(0.8, 0.6, 0.05)]), (1.5, 0.6), shape=(6, 8))
    >>> bool(np.all(component_values(g, "attractive") == g.attractive))
    True
    """
    return {
        "potential": grid.potential,
        "attractive": grid.attractive,
        "repulsive": grid.repulsive,
    }[_component(component)]


def colormap_rgb(values: np.ndarray, lo: float, hi: float, colormap: str) -> np.ndarray:
    """RGB in [0, 1] of ``values`` through a matplotlib colormap over ``[lo, hi]``."""
    import matplotlib

    t = np.zeros_like(values, dtype=float) if hi <= lo else (values - lo) / (hi - lo)
    return np.asarray(matplotlib.colormaps[colormap](np.clip(t, 0.0, 1.0)))[..., :3]


def surface_mesh(
    grid: FieldGrid,
    workspace: Workspace,
    height_fraction: float = 0.25,
    cap: float | None = None,
    colormap: str = "viridis",
    component: str = "potential",
) -> SurfaceMesh:
    """The capped potential of ``grid`` (or one of its terms) as a coloured triangle mesh
    (module docstring).

    Parameters
    ----------
    grid : FieldGrid
        The field on the display grid (:func:`pbpf_lab.field.field_grid`).
    workspace : Workspace
        Gives the size the heights are scaled to.
    height_fraction : float
        The cap's height over ``max(width, height)`` of the workspace.
    cap : float, optional
        Cap on ``U``; default :meth:`FieldGrid.clipped`'s (the largest attractive potential).
    colormap : str
        A matplotlib colormap name.
    component : str
        ``"potential"`` (``U``), ``"attractive"`` or ``"repulsive"`` (:data:`COMPONENTS`).

    Examples
    --------
    >>> from pbpf_lab.field import field_grid
    >>> ws = Workspace([(0.8, 0.6, 0.05)])
    >>> s = surface_mesh(field_grid(ws, (1.5, 0.6), shape=(6, 8)), ws)
    >>> s.vertices.shape, s.faces.shape, round(float(s.vertices[:, 2].max()), 3)
    ((48, 3), (70, 3), 0.435)
    """
    cap = float(grid.attractive.max()) if cap is None else float(cap)
    u = np.minimum(component_values(grid, component), cap)
    scale = height_scale(workspace, cap, height_fraction)
    rows, cols = u.shape
    xx, yy = np.meshgrid(grid.x_m, grid.y_m)
    vertices = np.column_stack([xx.ravel(), -yy.ravel(), scale * u.ravel()])
    colors = colormap_rgb(u.ravel(), float(u.min()), cap, colormap)
    return SurfaceMesh(
        vertices=vertices, faces=grid_faces(rows, cols), colors=colors, cap=cap, scale=scale
    )


def draped_heights(
    points_m,
    workspace: Workspace,
    goal_m,
    params: FieldParams,
    robot_radius_m: float,
    cap: float,
    scale: float,
    component: str = "potential",
) -> np.ndarray:
    """Scene heights ``scale * min(U, cap)`` at image-frame points ``(n, 2)``, m (or of one
    term of ``U``: ``component``, as :func:`surface_mesh`).

    ``U`` is evaluated at the points themselves (eq. 4, :func:`pbpf_lab.field.potential_terms`),
    not interpolated from the display grid.
    """
    p = np.asarray(points_m, dtype=float).reshape(-1, 2)
    u_att, u_rep = potential_terms(p, workspace, goal_m, params, robot_radius_m)
    u = {"potential": u_att + u_rep, "attractive": u_att, "repulsive": u_rep}[_component(component)]
    return scale * np.minimum(u, cap)


def pose_matrices(poses, z) -> np.ndarray:
    """Homogeneous transforms of robot poses ``(x_m, y_m, heading_deg)`` in the scene.

    Translation ``(x, -y, z)``; rotation by ``+heading`` about +Z (module docstring).
    Float64, shape (k, 4, 4), as ``meshcat.transformations`` needs under NumPy 2.

    Examples
    --------
    >>> m = pose_matrices([(1.0, 0.5, 90.0)], z=[0.2])[0]
    >>> m[:3, 3].tolist(), m[:2, 0].round(12).tolist()   # position; the robot's +x axis
    ([1.0, -0.5, 0.2], [0.0, 1.0])
    """
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    h = np.radians(p[:, 2])
    c, s = np.cos(h), np.sin(h)
    m = np.zeros((len(p), 4, 4))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    m[:, 2, 2] = m[:, 3, 3] = 1.0
    m[:, 0, 3], m[:, 1, 3] = p[:, 0], -p[:, 1]
    m[:, 2, 3] = np.broadcast_to(np.asarray(z, dtype=float), len(p))
    return m


def keyframe_indices(t_s, max_keyframes: int) -> np.ndarray:
    """Indices of the trajectory samples that become keyframes.

    Every sample when there are at most ``max_keyframes``, else about that many evenly spaced
    by index; always the first and the last; never two at the same time (an animation's key
    times must increase).

    Examples
    --------
    >>> keyframe_indices([0.0, 0.1, 0.2, 0.3, 0.4], 3).tolist()
    [0, 2, 4]
    """
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or len(t) < 1:
        raise InputError(f"sample times must have shape (k,) with k >= 1, got {t.shape}")
    n = len(t)
    idx = (
        np.arange(n)
        if n <= max_keyframes
        else np.unique(np.round(np.linspace(0, n - 1, max_keyframes)).astype(int))
    )
    keep = np.concatenate([[True], np.diff(t[idx]) > 0])
    return idx[keep]


@dataclass(frozen=True)
class ViewerSettings:
    """How the 3D view is built. Lengths in metres, in the scene.

    Parameters
    ----------
    shape : (int, int)
        Display grid ``(rows, columns)``, each in [4, 300]. Default (60, 80): 4 800 vertices,
        about 0.3 MB of the static page beside meshcat's 0.85 MB of JavaScript.
    height_fraction : float
        Height of the cap over the workspace's larger side, in (0, 2]. Default 0.25.
    cap : float, optional
        Cap on ``U`` (its units), > 0. Default: the largest attractive potential on the grid.
    colormap : str
        A matplotlib colormap name. Default ``"viridis"``, as the 2D figures.
    component : str
        What the surface shows: ``"potential"`` (``U``, the default), ``"attractive"`` or
        ``"repulsive"`` (:data:`COMPONENTS`), as the 2D figure's component buttons.
    lift_m : float
        Paths are drawn this far above the surface, so that the mesh between grid points does
        not hide them, >= 0. Default 0.004.
    robot_height_m : float
        Height of the robot's cylinder, > 0. Default 0.03 (its radius is the plan's robot
        radius).
    speed : float
        Playback speed of the animation, > 0: 1 is real time. Default 1.
    max_keyframes : int
        At most this many trajectory samples become keyframes (>= 2). Default 1000.
    height_px : int
        Height of the view in a notebook, px, >= 100. Default 480.

    Examples
    --------
    >>> ViewerSettings(shape=(30, 40)).shape
    (30, 40)
    """

    shape: tuple[int, int] = (60, 80)
    height_fraction: float = 0.25
    cap: float | None = None
    colormap: str = "viridis"
    component: str = "potential"
    lift_m: float = 0.004
    robot_height_m: float = 0.03
    speed: float = 1.0
    max_keyframes: int = 1000
    height_px: int = 480

    def __post_init__(self) -> None:
        """Check every field (:class:`~pbpf_lab.errors.SettingsError`), normalised."""
        try:
            rows, cols = self.shape
        except (TypeError, ValueError):
            raise SettingsError(f"shape must be (rows, columns), got {self.shape!r}") from None
        shape = (
            checks.integer("grid rows", rows, 4, 300),
            checks.integer("grid columns", cols, 4, 300),
        )
        object.__setattr__(self, "shape", shape)
        object.__setattr__(
            self,
            "height_fraction",
            checks.in_range("height_fraction", self.height_fraction, 0.0, 2.0),
        )
        if self.height_fraction == 0:
            raise SettingsError("height_fraction must be > 0, got 0")
        if self.cap is not None:
            object.__setattr__(self, "cap", checks.positive("cap", self.cap))
        import matplotlib

        if not isinstance(self.colormap, str) or self.colormap not in matplotlib.colormaps:
            raise SettingsError(
                f"colormap must be a matplotlib colormap name, got {self.colormap!r}"
            )
        _component(self.component)
        object.__setattr__(self, "lift_m", checks.non_negative("lift_m", self.lift_m))
        object.__setattr__(
            self, "robot_height_m", checks.positive("robot_height_m", self.robot_height_m)
        )
        object.__setattr__(self, "speed", checks.positive("speed", self.speed))
        object.__setattr__(
            self, "max_keyframes", checks.integer("max_keyframes", self.max_keyframes, 2)
        )
        object.__setattr__(self, "height_px", checks.integer("height_px", self.height_px, 100))


@dataclass(frozen=True, eq=False)
class SceneData:
    """Everything the 3D view draws, in scene coordinates (m), computed from a plan.

    Attributes
    ----------
    surface : SurfaceMesh
        The capped potential of the plan's field (its gains, toward the goal).
    path : ndarray, shape (n, 3)
        The planned path draped on the surface: ``Z = scale * min(U, cap) + lift_m``.
    optimal : ndarray, shape (m, 3)
        The shortest collision-free path, draped the same way; empty when there is none.
    executed : ndarray, shape (k, 3)
        The robot's trajectory draped the same way; empty without a trajectory.
    key_times_s : ndarray, shape (f,)
        Times of the animation's keyframes (trajectory time over ``speed``), s.
    key_poses : ndarray, shape (f, 4, 4)
        The robot's transform at each keyframe: position ``(x, -y, Z)`` with ``Z`` the
        surface height there, rotation by the heading about +Z. Without a trajectory one
        pose: at the start, facing the path's first step.
    key_indices : ndarray of int, shape (f,)
        The trajectory samples the keyframes are (empty without a trajectory).
    start, goal : ndarray, shape (3,)
        On the surface.
    via_points : ndarray, shape (v, 3)
        The plan's via-points, on the surface.
    obstacles : ndarray, shape (o, 3)
        ``(X, Y, r)``; the inflated radius is ``r + robot_radius_m``.
    robot_radius_m, robot_height_m : float
        The robot's cylinder, m.
    width_m, height_m : float
        The workspace's size, m.
    reached : bool
        Whether the planned path reached the goal (else it ends in its trap).
    """

    surface: SurfaceMesh
    path: np.ndarray
    optimal: np.ndarray
    executed: np.ndarray
    key_times_s: np.ndarray
    key_poses: np.ndarray
    key_indices: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    via_points: np.ndarray
    obstacles: np.ndarray
    robot_radius_m: float
    robot_height_m: float
    width_m: float
    height_m: float
    reached: bool


def build_scene(
    plan,
    trajectory=None,
    settings: ViewerSettings = ViewerSettings(),
    params: FieldParams | None = None,
) -> SceneData:
    """The numbers of the 3D view of ``plan`` (and of ``trajectory``, if given).

    Parameters
    ----------
    plan : pbpf_lab.pbpf.Plan
        Its workspace, mission, best field and path, and the optimal path.
    trajectory : pbpf_lab.robot.Trajectory, optional
        What the robot did; animated.
    settings : ViewerSettings
    params : FieldParams, optional
        Show this field instead of the plan's (the path stays the plan's).

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.pbpf import plan
    >>> m = paper_map("map2")
    >>> s = build_scene(plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False),
    ...                 settings=ViewerSettings(shape=(12, 16)))
    >>> s.surface.vertices.shape, s.reached, len(s.key_poses)
    ((192, 3), True, 1)
    """
    from ..pbpf import Plan
    from ..robot import Trajectory

    if not isinstance(plan, Plan):
        raise InputError(f"expected a Plan (pbpf_lab.pbpf.plan), got {type(plan).__name__}")
    if trajectory is not None and not isinstance(trajectory, Trajectory):
        raise InputError(
            "trajectory must be a Trajectory (pbpf_lab.robot.simulate), "
            f"got {type(trajectory).__name__}"
        )
    if not isinstance(settings, ViewerSettings):
        raise SettingsError(f"settings must be a ViewerSettings, got {type(settings).__name__}")
    params = plan.params if params is None else params
    return field_scene(
        plan.workspace,
        plan.start_m,
        plan.goal_m,
        params,
        plan.settings.robot_radius_m,
        plan.path_m,
        reached=plan.reached,
        optimal_m=plan.optimal.path_m if plan.optimal.reached else None,
        via_points_m=plan.via_points_m,
        trajectory=trajectory,
        settings=settings,
    )


def field_scene(
    workspace: Workspace,
    start_m,
    goal_m,
    params: FieldParams,
    robot_radius_m: float,
    path_m,
    *,
    reached: bool,
    optimal_m=None,
    via_points_m=(),
    trajectory=None,
    settings: ViewerSettings = ViewerSettings(),
) -> SceneData:
    """The numbers of the 3D view of a field and a path, without a plan: what a field's
    sliders show (:class:`pbpf_lab.viewer.SceneView`); :func:`build_scene` for a plan.

    Parameters
    ----------
    workspace : Workspace
    start_m, goal_m : (float, float)
        The mission; the surface is the field toward the goal.
    params : FieldParams
        The field's gains.
    robot_radius_m : float
    path_m : array-like, shape (n, 2)
        The path to drape (a rollout's, a plan's).
    reached : bool
        Whether the path reached the goal (else its end is marked as a trap).
    optimal_m : array-like, shape (m, 2), optional
        The shortest path, draped the same way.
    via_points_m : array-like, shape (v, 2)
    trajectory : pbpf_lab.robot.Trajectory, optional
        What the robot did; animated. Without it the robot stands at the start.
    settings : ViewerSettings

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.rollout import rollout
    >>> m = paper_map("map2")
    >>> p = FieldParams(ka=1.0, kr=1e-5, rho0_m=0.2)
    >>> path = rollout(m.workspace(), m.start_m, m.goal_m, p)
    >>> s = field_scene(m.workspace(), m.start_m, m.goal_m, p, 0.03, path.path_m,
    ...                 reached=path.reached, settings=ViewerSettings(shape=(12, 16)))
    >>> s.surface.vertices.shape, len(s.path) == len(path.path_m)
    ((192, 3), True)
    """
    if not isinstance(params, FieldParams):
        raise InputError(f"params must be a FieldParams, got {type(params).__name__}")
    ws, goal, radius = workspace, np.asarray(goal_m, dtype=float), float(robot_radius_m)
    grid = field_grid(ws, goal, params, radius, shape=settings.shape)
    surface = surface_mesh(
        grid, ws, settings.height_fraction, settings.cap, settings.colormap, settings.component
    )

    def drape(points_m, lift=settings.lift_m):
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        z = draped_heights(
            p, ws, goal, params, radius, surface.cap, surface.scale, settings.component
        )
        return to_scene(p, z + lift)

    path = drape(path_m)
    optimal = drape(optimal_m) if optimal_m is not None else np.zeros((0, 3))
    via = np.asarray(via_points_m, dtype=float).reshape(-1, 2)
    if trajectory is not None:
        poses = trajectory.poses
        idx = keyframe_indices(trajectory.t_s, settings.max_keyframes)
        executed = drape(poses[:, :2])
        z = drape(poses[idx, :2], 0.0)[:, 2]
        key_poses = pose_matrices(poses[idx], z)
        key_times = trajectory.t_s[idx] / settings.speed
    else:
        p = np.asarray(path_m, dtype=float).reshape(-1, 2)
        step = p[-1] - p[0] if len(p) > 1 else np.array([1.0, 0.0])
        first = p[1] - p[0] if len(p) > 1 and np.any(p[1] != p[0]) else step
        heading = np.degrees(np.arctan2(-first[1], first[0]))  # CCW as seen from the camera
        z = drape([start_m], 0.0)[:, 2]
        key_poses = pose_matrices([(*start_m, heading)], z)
        idx, executed, key_times = np.zeros(0, int), np.zeros((0, 3)), np.zeros(1)
    obstacles = ws.obstacles_m.copy()
    obstacles[:, 1] *= -1.0
    return SceneData(
        surface=surface,
        path=path,
        optimal=optimal,
        executed=executed,
        key_times_s=key_times,
        key_poses=key_poses,
        key_indices=idx,
        start=drape([start_m])[0],
        goal=drape([goal])[0],
        via_points=drape(via) if len(via) else np.zeros((0, 3)),
        obstacles=obstacles,
        robot_radius_m=radius,
        robot_height_m=settings.robot_height_m,
        width_m=ws.width_m,
        height_m=ws.height_m,
        reached=bool(reached),
    )
