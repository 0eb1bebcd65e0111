"""The artificial potential field (APF) of the paper, eq. 4-5, vectorised with numpy.

Attractive and repulsive potentials (paper eq. 4, Khatib 1986)::

    U(q) = 1/2 ka ||q - q_f||^2  +  sum_j 1/2 kr (1/rho_j - 1/rho0)^2   for rho_j <= rho0
                                                                   (0 for rho_j > rho0)
    rho_j = ||q - c_j|| - (r_j + r_robot)

``rho_j`` is the distance from the robot's disk to obstacle ``j``'s boundary: the obstacle
is inflated by the robot's radius and the robot becomes a point. The force is the analytic
negative gradient (eq. 5)::

    F(q) = -ka (q - q_f)  +  sum_j kr (1/rho_j - 1/rho0) / rho_j^2 * (q - c_j) / ||q - c_j||

Frame: the image's, in metres, origin top-left, x right, y down (``pbpf_lab.workspace``).

Inside an inflated obstacle (``rho_j <= 0``) the potential is ``+inf`` and the force is
undefined (``NaN``); :meth:`FieldGrid.clipped` caps the potential for display.

These functions serve display and teaching (a 200 x 150 grid takes a few ms). The path
rollout, the hot loop of the planner, re-implements the same force in compiled loops in
:mod:`pbpf_lab.rollout`; the tests check the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import checks
from .errors import WorkspaceError
from .workspace import MAX_EXTENT_M, Workspace


@dataclass(frozen=True)
class FieldParams:
    """The field's parameters: the gains of eq. 4 and the range of influence.

    Parameters
    ----------
    ka : float
        Attractive gain, > 0. Units of ``U`` per m^2 (``U`` itself has arbitrary units).
        Default 1.
    kr : float
        Repulsive gain, >= 0. Units of ``U`` times m^2. Default 1e-3. Because ``rho`` is in
        metres, the repulsive term is large where ``rho`` is a few cm: useful ratios ``kr/ka``
        lie between about 1e-6 and 1e-1, not the paper's 1.8-9.6 (the paper does not give its
        units).
    rho0_m : float
        Range of influence ``rho0`` of each obstacle, m, > 0. Default 0.10 m.

    Notes
    -----
    With a fixed-length step along ``F/|F|`` (:mod:`pbpf_lab.rollout`), multiplying ``ka``
    and ``kr`` by the same factor leaves every path unchanged: only ``kr/ka`` and ``rho0``
    shape it (docs/method.md §6).
    """

    ka: float = 1.0
    kr: float = 1e-3
    rho0_m: float = 0.10

    def __post_init__(self) -> None:
        checks.setting(self, "ka", checks.positive)
        checks.setting(self, "kr", checks.non_negative)
        checks.setting(self, "rho0_m", checks.positive)


def obstacle_array(obstacles: Workspace | np.ndarray | list) -> np.ndarray:
    """Obstacles as a float array of rows ``(x_m, y_m, r_m)``, from a workspace or array-like."""
    if isinstance(obstacles, Workspace):
        return obstacles.obstacles_m
    arr = np.asarray(obstacles, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise WorkspaceError(f"obstacles must be rows (x, y, r), got shape {arr.shape}")
    return arr


def _terms(q_m, obstacles, goal_m, params: FieldParams, robot_radius_m: float, want_force: bool):
    # One pass for both U and F. The loop runs over the obstacles (a dozen), each step on
    # whole contiguous arrays of points: several times faster than broadcasting to
    # (points, obstacles) arrays and reducing over the short trailing axis.
    q = np.asarray(q_m, dtype=float)
    obs = obstacle_array(obstacles)
    gx, gy = checks.point("goal_m", goal_m, WorkspaceError, MAX_EXTENT_M)
    qx, qy = q[..., 0], q[..., 1]
    ex, ey = qx - gx, qy - gy
    u_att = 0.5 * params.ka * (ex * ex + ey * ey)
    u_rep = np.zeros_like(u_att)
    inside = np.zeros(u_att.shape, dtype=bool)
    fx, fy = np.zeros_like(u_att), np.zeros_like(u_att)
    tiny = 1e-12  # keeps 1/rho finite inside obstacles, whose values are replaced below
    for cx, cy, r in obs:
        dx, dy = qx - cx, qy - cy
        d = np.sqrt(dx * dx + dy * dy)
        rho = d - (r + robot_radius_m)
        inside |= rho <= 0.0
        rho = np.maximum(rho, tiny)
        # (1/rho - 1/rho0) clipped at 0 is the range cut-off: it is negative beyond rho0.
        a = np.maximum(1.0 / rho - 1.0 / params.rho0_m, 0.0)
        u_rep += a * a
        if want_force:
            # -dU/drho = kr (1/rho - 1/rho0) / rho^2, along the unit vector (q - c)/d
            mag = a / (rho * rho * np.maximum(d, tiny))
            fx += mag * dx
            fy += mag * dy
    u_rep *= 0.5 * params.kr
    fx *= params.kr
    fy *= params.kr
    u_rep[inside] = np.inf
    if not want_force:
        return u_att, u_rep, None, None
    f_att = np.stack([-params.ka * ex, -params.ka * ey], axis=-1)
    f_rep = np.stack([fx, fy], axis=-1)
    f_rep[inside] = np.nan
    return u_att, u_rep, f_att, f_rep


def potential_terms(
    q_m, obstacles, goal_m, params: FieldParams = FieldParams(), robot_radius_m: float = 0.03
) -> tuple[np.ndarray, np.ndarray]:
    """Attractive and repulsive parts of ``U`` (eq. 4) at points ``q_m``.

    Parameters
    ----------
    q_m : array_like, shape (..., 2)
        Points, m.
    obstacles : Workspace or array_like, shape (n, 3)
        Obstacles ``(x_m, y_m, r_m)``.
    goal_m : array_like, shape (2,)
        The attracting point ``q_f``, m.
    params : FieldParams
        Gains and range of influence.
    robot_radius_m : float
        The robot's radius, m; every obstacle is inflated by it.

    Returns
    -------
    u_att, u_rep : ndarray, shape (...)
        ``u_rep`` is ``+inf`` inside an inflated obstacle.

    Examples
    --------
    >>> ua, ur = potential_terms([0.0, 0.0], [], (3.0, 4.0), FieldParams(ka=2.0))
    >>> float(ua), float(ur)
    (25.0, 0.0)
    """
    u_att, u_rep, _, _ = _terms(q_m, obstacles, goal_m, params, robot_radius_m, False)
    return u_att, u_rep


def potential(
    q_m, obstacles, goal_m, params: FieldParams = FieldParams(), robot_radius_m: float = 0.03
) -> np.ndarray:
    """Total potential ``U`` (eq. 4) at points ``q_m`` (shape ``(..., 2)``); ``+inf`` inside.

    References
    ----------
    .. [1] The paper, eq. 4; docs/method.md §6.
    .. [2] O. Khatib, Int. J. Robotics Research 5(1), 1986.

    Examples
    --------
    >>> float(potential([0.0, 0.0], [(0.2, 0.0, 0.05)], (1.0, 0.0),
    ...                 FieldParams(ka=1.0, kr=0.0, rho0_m=0.1)))
    0.5
    """
    u_att, u_rep = potential_terms(q_m, obstacles, goal_m, params, robot_radius_m)
    return u_att + u_rep


def force_terms(
    q_m, obstacles, goal_m, params: FieldParams = FieldParams(), robot_radius_m: float = 0.03
) -> tuple[np.ndarray, np.ndarray]:
    """Attractive and repulsive forces ``-grad U`` (eq. 5) at points ``q_m``, shape ``(..., 2)``.

    The repulsive force is ``NaN`` inside an inflated obstacle, where ``U`` is infinite.
    """
    _, _, f_att, f_rep = _terms(q_m, obstacles, goal_m, params, robot_radius_m, True)
    return f_att, f_rep


def force(
    q_m, obstacles, goal_m, params: FieldParams = FieldParams(), robot_radius_m: float = 0.03
) -> np.ndarray:
    """Total force ``F = -grad U`` (eq. 5) at points ``q_m``, shape ``(..., 2)``.

    References
    ----------
    .. [1] The paper, eq. 5; docs/method.md §6.

    Examples
    --------
    >>> force([0.0, 0.0], [], (1.0, 2.0), FieldParams(ka=0.5)).tolist()
    [0.5, 1.0]
    """
    f_att, f_rep = force_terms(q_m, obstacles, goal_m, params, robot_radius_m)
    return f_att + f_rep


@dataclass(frozen=True, eq=False)
class FieldGrid:
    """The field sampled on a regular grid of cell centres, for display.

    Arrays are indexed ``[row, column]`` = ``[y, x]``, like an image.

    Attributes
    ----------
    x_m, y_m : ndarray
        Cell-centre coordinates, m, shapes ``(nx,)`` and ``(ny,)``.
    attractive, repulsive, potential : ndarray, shape (ny, nx)
        ``U_att``, ``U_rep`` and ``U`` (``+inf`` inside inflated obstacles).
    force : ndarray, shape (ny, nx, 2)
        ``F = -grad U`` (``NaN`` inside inflated obstacles).
    free : ndarray of bool, shape (ny, nx)
        Cells outside every inflated obstacle.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    attractive: np.ndarray
    repulsive: np.ndarray
    potential: np.ndarray
    force: np.ndarray
    free: np.ndarray

    def clipped(self, cap: float | None = None) -> np.ndarray:
        """The potential capped at ``cap`` for display (no ``inf``).

        The default cap is the largest attractive potential on the grid, so the goal's bowl
        spans the colour range and the repulsive walls (and the obstacles' insides) saturate.
        """
        if cap is None:
            cap = float(self.attractive.max())
        return np.minimum(self.potential, cap)


def field_grid(
    obstacles,
    goal_m,
    params: FieldParams = FieldParams(),
    robot_radius_m: float = 0.03,
    shape: tuple[int, int] = (150, 200),
    width_m: float | None = None,
    height_m: float | None = None,
) -> FieldGrid:
    """Sample ``U`` and ``F`` on a ``shape = (ny, nx)`` grid covering the workspace.

    The bounds are the workspace's when ``obstacles`` is a :class:`Workspace`, else
    ``width_m`` x ``height_m`` (default: the paper's 1.74 x 1.305 m). Each obstacle is
    evaluated only on the block of cells within its range of influence, which is what makes
    a 200 x 150 grid take a few milliseconds.

    Examples
    --------
    >>> g = field_grid(Workspace([(0.8, 0.6, 0.05)]), (1.5, 0.6), shape=(15, 20))
    >>> g.potential.shape, g.force.shape, bool(g.free.all())
    ((15, 20), (15, 20, 2), False)
    """
    if isinstance(obstacles, Workspace):
        width_m = obstacles.width_m if width_m is None else width_m
        height_m = obstacles.height_m if height_m is None else height_m
    ref = Workspace(np.zeros((0, 3)))
    width_m = ref.width_m if width_m is None else checks.positive("width_m", width_m)
    height_m = ref.height_m if height_m is None else checks.positive("height_m", height_m)
    if max(width_m, height_m) > MAX_EXTENT_M:
        raise WorkspaceError(f"the grid's sides must be within {MAX_EXTENT_M:g} m")
    robot_radius_m = checks.in_range("robot_radius_m", robot_radius_m, 0.0, MAX_EXTENT_M)
    ny = checks.integer("grid rows", shape[0], lo=1)
    nx = checks.integer("grid columns", shape[1], lo=1)
    obs = obstacle_array(obstacles)
    gx, gy = checks.point("goal_m", goal_m, WorkspaceError, MAX_EXTENT_M)
    x = (np.arange(nx) + 0.5) * (width_m / nx)
    y = (np.arange(ny) + 0.5) * (height_m / ny)
    ex, ey = x[None, :] - gx, y[:, None] - gy
    u_att = 0.5 * params.ka * (ex * ex + ey * ey)
    f_att = np.stack(np.broadcast_arrays(-params.ka * ex, -params.ka * ey), axis=-1)
    u_rep = np.zeros((ny, nx))
    fx, fy = np.zeros((ny, nx)), np.zeros((ny, nx))
    inside = np.zeros((ny, nx), dtype=bool)
    tiny = 1e-12
    for cx, cy, r in obs:
        reach = r + robot_radius_m + params.rho0_m
        c0, c1 = np.searchsorted(x, [cx - reach, cx + reach])
        r0, r1 = np.searchsorted(y, [cy - reach, cy + reach])
        if c0 >= c1 or r0 >= r1:
            continue
        dx = x[None, c0:c1] - cx
        dy = y[r0:r1, None] - cy
        d = np.sqrt(dx * dx + dy * dy)
        rho = d - (r + robot_radius_m)
        inside[r0:r1, c0:c1] |= rho <= 0.0
        rho = np.maximum(rho, tiny)
        a = np.maximum(1.0 / rho - 1.0 / params.rho0_m, 0.0)
        u_rep[r0:r1, c0:c1] += a * a
        mag = a / (rho * rho * np.maximum(d, tiny))
        fx[r0:r1, c0:c1] += mag * dx
        fy[r0:r1, c0:c1] += mag * dy
    u_rep *= 0.5 * params.kr
    u_rep[inside] = np.inf
    f_rep = np.stack([fx, fy], axis=-1) * params.kr
    f_rep[inside] = np.nan
    return FieldGrid(
        x_m=x,
        y_m=y,
        attractive=u_att,
        repulsive=u_rep,
        potential=u_att + u_rep,
        force=f_att + f_rep,
        free=~inside,
    )
