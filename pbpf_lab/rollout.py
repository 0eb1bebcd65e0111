"""Path generation in the artificial potential field: the hot loop of the planner.

The method (paper section 2.2, docs/method.md §6): from the start, step a fixed length
along ``F/|F|``, ``F = -grad U`` of eq. 4-5, until the goal is within one step; the goal is
then appended. The path ``Q`` is scored by its length, eq. 11::

    S = sum_i ||q_{i+1} - q_i||

What the paper leaves open is decided here, and every path ends with an explicit
:class:`Outcome`:

- *reached*: the goal came within one step and the last segment to it is free.
- *collided*: the next step's **segment** would cross an obstacle inflated by the robot's
  radius (checked exactly, so a step can never jump over a boundary into an obstacle). The
  path ends at the last safe point.
- *left_workspace*: the next point would leave ``[0, width] x [0, height]`` (the camera's
  field of view; the robot's centre is tested).
- *stuck*: a local minimum. Detected by **net progress**: over the last ``trap_window``
  steps the robot moved less than ``trap_progress`` of their length. This catches the
  two-step oscillation at a minimum and the slow wandering of a shallow trap alike.
- *out_of_steps*: the step budget ran out.

Two documented additions, both off by default (the paper has neither):

- **Virtual obstacles** (``max_virtual > 0``): when a trap is detected, a virtual
  repulsive point is dropped at the centroid of the trapped steps, with the potential
  ``1/2 kr (1/d - 1/virtual_rho0)^2`` within ``virtual_rho0`` of it. It fills the local
  minimum so the robot can climb out; after ``max_virtual`` of them a trap is final.
  Virtual obstacles repel but never collide.
- **Via-points**: sub-goals attracting the robot in turn (eq. 4 with ``q_f`` the current
  sub-goal); the robot switches to the next when within ``capture_m`` of the current one.
  The final target is always the goal.

A batch (:func:`rollout_batch`) may give each path a bound: the path is cut off as soon as
it is sure to end longer than its bound (its length so far plus the straight way still to go,
through the via-points not yet passed, exceeds it), with the code :data:`CODE_ABOVE_BOUND`
rather than an outcome. The planner's bacterial mutation bounds each clone by its
bacterium's length and by the shortest of its earlier clones, which a longer clone cannot
replace: the plans are the same, for about 40 % fewer steps.

The loop is plain Python compiled by numba (:func:`pbpf_lab._jit.njit`): :data:`kernel`.
``kernel.py_func`` is the same code interpreted, kept for teaching and as the speed
baseline; it uses only indexing and ``math``, so it also runs on Python lists. It returns an
integer outcome code, one of the ``CODE_*`` constants (:func:`outcome_of` names it).

Numba caching (:mod:`pbpf_lab._jit`): compiled code is stored beside this file in
``__pycache__``, or, when the package is installed read-only, in the user's cache folder; if
neither is writable the kernels compile without a cache (:data:`JIT_CACHED` is ``False``):
everything works, and the first call in each process costs the full compilation (about 3 s
here) instead of a cache load (about 0.5 s). :func:`jit_cache_dir` says where the cache is;
:func:`warm_up` pays the cost up front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from . import _jit, checks
from .errors import MissionError
from .field import FieldParams, obstacle_array
from .workspace import Workspace, check_mission


class Outcome(str, Enum):
    """How a path (or a plan) ended. Only :attr:`REACHED` is a success.

    :attr:`UNREACHABLE` is a plan's outcome only: no collision-free path exists at all
    (the optimal planner proved it), whatever the field does.
    """

    REACHED = "reached"
    COLLIDED = "collided"
    LEFT_WORKSPACE = "left_workspace"
    STUCK = "stuck"
    OUT_OF_STEPS = "out_of_steps"
    UNREACHABLE = "unreachable"

    def __str__(self) -> str:
        return self.value


#: The kernel's integer outcome codes (plain ints: numba compiles them in as constants).
CODE_REACHED, CODE_COLLIDED, CODE_LEFT_WORKSPACE, CODE_STUCK, CODE_OUT_OF_STEPS = range(5)
#: Not an outcome: the path was cut off once it could no longer end shorter than the bound it
#: was given (only with a finite ``bound``; the planner's bacterial mutation gives one).
CODE_ABOVE_BOUND = 5
#: The :class:`Outcome` of each code, by index.
_CODES = (
    Outcome.REACHED,
    Outcome.COLLIDED,
    Outcome.LEFT_WORKSPACE,
    Outcome.STUCK,
    Outcome.OUT_OF_STEPS,
)


#: Largest step budget and virtual-obstacle count :class:`RolloutSettings` accepts.
MAX_STEPS, MAX_VIRTUAL = 1_000_000, 1000


@dataclass(frozen=True)
class RolloutSettings:
    """How a path is stepped through the field, and what the robot is.

    Parameters
    ----------
    step_m : float
        Fixed step length, m. Default 0.005 (5 mm: a tenth of an obstacle's radius, fine
        enough to follow a 3 cm gap, coarse enough for about 300 steps per map).
    robot_radius_m : float
        Radius of the disk robot, m; obstacles are inflated by it. Default 0.03: the paper
        gives none, and 3 cm closes the hairline gaps between touching obstacles (their
        centres are about 42 px = 11.4 cm apart, their radii 5.4 cm).
    max_steps : int
        Step budget, at most :data:`MAX_STEPS`. Default 4000 (20 m of travel, ten times the
        longest path on the paper's maps, so that only wandering runs out of it).
    trap_window : int
        Steps over which net progress is measured. Default 20 (10 cm of travel): short
        enough that an escaping robot wastes little length oscillating before each virtual
        obstacle, long enough to span the tightest turn round an obstacle.
    trap_progress : float
        A trap is declared when the robot's displacement over the window is below this
        fraction of the window's length (``trap_window * step_m``). Default 0.25. Going
        round an obstacle keeps well above it (a 10 cm arc round an inflated obstacle,
        radius about 9 cm, keeps 0.95 of its length as displacement).
    max_virtual : int
        Virtual obstacles that may be dropped to escape traps, at most :data:`MAX_VIRTUAL`.
        Default 0 (the paper's method).
    virtual_rho0_m : float
        Range of influence of a virtual obstacle, m. Default 0.30 (of 0.1-0.4 m tried on
        map0 and map5, the larger ranges fill a trap with fewer drops and shorter paths).
    capture_m : float
        A via-point counts as passed when the robot comes within this distance, m.
        Default 0.05.
    """

    step_m: float = 0.005
    robot_radius_m: float = 0.03
    max_steps: int = 4000
    trap_window: int = 20
    trap_progress: float = 0.25
    max_virtual: int = 0
    virtual_rho0_m: float = 0.30
    capture_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("step_m", "virtual_rho0_m", "capture_m"):
            checks.setting(self, name, checks.positive)
        checks.setting(self, "robot_radius_m", checks.non_negative)
        # Bounded: the path buffers are max_steps long (1e12 asked for 16 TB).
        checks.setting(self, "max_steps", checks.integer, lo=1, hi=MAX_STEPS)
        checks.setting(self, "trap_window", checks.integer, lo=2)
        checks.setting(self, "trap_progress", checks.in_range, 0.0, 1.0)
        checks.setting(self, "max_virtual", checks.integer, lo=0, hi=MAX_VIRTUAL)

    @property
    def max_length_m(self) -> float:
        """The longest path the step budget allows, m (every feasible length is below it)."""
        return (self.max_steps + 1) * self.step_m


# Complexity 30 (C901): the stepping loop of docs/method.md §6 in one compiled function, read
# top to bottom; split, each step's state would travel through a dozen arguments per call.
def _rollout_core(  # noqa: C901
    ox,
    oy,
    orad,
    n_obs,
    tx,
    ty,
    n_targets,
    sx,
    sy,
    ka,
    kr,
    rho0,
    step,
    max_steps,
    width,
    height,
    window,
    min_progress,
    capture,
    max_virtual,
    vrho0,
    bound,
    px,
    py,
    vx,
    vy,
    close,
    near2,
    reach2,
):
    """Step from (sx, sy) through the field; write the path into px, py.

    ox, oy, orad: obstacle centres and *inflated* radii. tx, ty: the targets, via-points
    first and the goal last. vx, vy: room for the virtual obstacles; close: for n_obs
    obstacle indices (integers); near2, reach2: for n_obs squared distances. bound: give up
    (:data:`CODE_ABOVE_BOUND`) as soon as the path's length is sure to exceed it (``inf``:
    never). Returns (n_points, outcome code, n_virtual, obstacle hit or -1, path length).
    """
    px[0] = sx
    py[0] = sy
    n = 1  # points written
    x = sx
    y = sy
    k = 0  # current target
    anchor = 0  # progress is measured from this point index on
    nv = 0  # virtual obstacles dropped
    length = 0.0
    steps = 0
    tail = -1.0  # the shortest way on from target k to the goal; < 0: not yet computed
    inv_rho0 = 1.0 / rho0
    inv_vrho0 = 1.0 / vrho0
    for j in range(n_obs):  # the squared reach of each obstacle's tests, once per path
        near = orad[j] + step
        near2[j] = near * near
        reach = orad[j] + rho0
        reach2[j] = reach * reach
    while True:
        gx = tx[k]
        gy = ty[k]
        ex = gx - x
        ey = gy - y
        dist = math.sqrt(ex * ex + ey * ey)
        final = k == n_targets - 1
        if not final and dist <= capture:
            k += 1  # via-point passed: attract to the next target
            anchor = n - 1
            tail = -1.0
            continue
        if tail < 0.0:
            # From a point within `capture` of target i to one within `capture` of target
            # i + 1 (exactly at the goal): at least their distance less the captures.
            tail = 0.0
            for i in range(k, n_targets - 1):
                hx = tx[i + 1] - tx[i]
                hy = ty[i + 1] - ty[i]
                gap = math.sqrt(hx * hx + hy * hy) - capture
                if i + 1 < n_targets - 1:
                    gap -= capture
                if gap > 0.0:
                    tail += gap
        # The path still to come is at least the way to the target (to within `capture` of
        # a via-point) and on from it: past the bound, the path cannot end under it. The
        # margin (1e-9 of the bound) is far above the rounding of a sum of 10^4 steps, so a
        # path that would end a hair under the bound is never cut off.
        if length + (dist if final else dist - capture) + tail > bound * (1.0 + 1e-9):
            return n, CODE_ABOVE_BOUND, nv, -1, length
        if steps >= max_steps:
            return n, CODE_OUT_OF_STEPS, nv, -1, length
        arriving = final and dist <= step
        nc = 0  # obstacles within a step of their boundary: the only ones a step can hit
        if arriving:
            nx = gx
            ny = gy
            for j in range(n_obs):
                cx = ox[j] - x
                cy = oy[j] - y
                if cx * cx + cy * cy < near2[j]:
                    close[nc] = j
                    nc += 1
        else:
            # F = -grad U, eq. 5: attraction to the current target ...
            fx = ka * ex
            fy = ka * ey
            # ... repulsion of each obstacle within rho0 of the robot's disk ...
            for j in range(n_obs):
                dx = x - ox[j]
                dy = y - oy[j]
                d2 = dx * dx + dy * dy
                if d2 < near2[j]:
                    close[nc] = j
                    nc += 1
                if d2 >= reach2[j]:
                    continue  # out of range: skip the square root
                d = math.sqrt(d2)
                rho = d - orad[j]
                if rho <= 0.0:
                    return n, CODE_COLLIDED, nv, j, length  # touching: no direction is defined
                a = 1.0 / rho - inv_rho0
                m = kr * a / (rho * rho * d)
                fx += m * dx
                fy += m * dy
            # ... and of each virtual obstacle (a point).
            for v in range(nv):
                dx = x - vx[v]
                dy = y - vy[v]
                d = math.sqrt(dx * dx + dy * dy)
                if 0.0 < d < vrho0:
                    a = 1.0 / d - inv_vrho0
                    m = kr * a / (d * d * d)
                    fx += m * dx
                    fy += m * dy
            fn = math.sqrt(fx * fx + fy * fy)
            if not 0.0 < fn < math.inf:
                return n, CODE_STUCK, nv, -1, length  # no direction at all: an exact minimum
            nx = x + step * fx / fn
            ny = y + step * fy / fn
            if nx < 0.0 or nx > width or ny < 0.0 or ny > height:
                return n, CODE_LEFT_WORKSPACE, nv, -1, length
        # The whole segment (x, y) -> (nx, ny) must stay outside every inflated obstacle
        # (those farther than one step from their boundary cannot be reached).
        sgx = nx - x
        sgy = ny - y
        seg2 = sgx * sgx + sgy * sgy
        for c in range(nc):
            j = close[c]
            cx = ox[j] - x
            cy = oy[j] - y
            t = 0.0
            if seg2 > 0.0:
                t = (cx * sgx + cy * sgy) / seg2
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
            qx = cx - t * sgx
            qy = cy - t * sgy
            if qx * qx + qy * qy < orad[j] * orad[j]:
                return n, CODE_COLLIDED, nv, j, length
        length += math.sqrt(seg2)
        x = nx
        y = ny
        px[n] = x
        py[n] = y
        n += 1
        steps += 1
        if arriving:
            return n, CODE_REACHED, nv, -1, length
        # Trap test: net displacement over the last `window` steps.
        if n - 1 - anchor >= window:
            i0 = n - 1 - window
            ddx = x - px[i0]
            ddy = y - py[i0]
            if math.sqrt(ddx * ddx + ddy * ddy) < min_progress * window * step:
                if nv >= max_virtual:
                    return n, CODE_STUCK, nv, -1, length
                cxs = 0.0
                cys = 0.0
                for i in range(i0 + 1, n):
                    cxs += px[i]
                    cys += py[i]
                vx[nv] = cxs / window
                vy[nv] = cys / window
                nv += 1
                anchor = n - 1


_rollout_core_jit = _jit.njit(_rollout_core)

#: The compiled rollout loop; ``kernel.py_func`` is the very same loop, interpreted.
kernel = _rollout_core_jit

#: Whether the compiled kernels are cached on disk (False: no writable cache folder).
JIT_CACHED = _jit.is_cached(_rollout_core_jit)


def jit_cache_dir() -> str | None:
    """Where numba keeps the compiled kernels (``None``: compiled in memory per process)."""
    return _jit.cache_dir(_rollout_core_jit)


@_jit.njit
def _rollout_batch(
    ox,
    oy,
    orad,
    sx,
    sy,
    gx,
    gy,
    ka,
    kr,
    rho0,
    via,
    step,
    max_steps,
    width,
    height,
    window,
    min_progress,
    capture,
    max_virtual,
    vrho0,
    bound,
    group,
    lengths,
    outcomes,
    remaining,
):
    # One call for a whole batch of gene vectors: the GA's fitness, without Python overhead
    # per path. via has shape (m, k, 2), bound (m,). Writes each path's length, outcome code
    # and distance left to the goal into the last three arrays (given, not returned: numba
    # boxes a returned array at a cost comparable to a short batch). Rows come in groups of
    # `group` (a bacterium's clones): a row is also bounded by the shortest reached length of
    # the earlier rows of its group, which only a shorter path could beat.
    m = ka.shape[0]
    k = via.shape[1]
    px = np.empty(max_steps + k + 2)
    py = np.empty(max_steps + k + 2)
    vx = np.empty(max(max_virtual, 1))
    vy = np.empty(max(max_virtual, 1))
    close = np.empty(ox.shape[0], dtype=np.int64)
    near2 = np.empty(ox.shape[0])
    reach2 = np.empty(ox.shape[0])
    tx = np.empty(k + 1)
    ty = np.empty(k + 1)
    tx[k] = gx
    ty[k] = gy
    shortest = math.inf  # the shortest reached length in the row's group so far
    for i in range(m):
        if i % group == 0:
            shortest = math.inf
        for j in range(k):
            tx[j] = via[i, j, 0]
            ty[j] = via[i, j, 1]
        n, code, nv, hit, length = _rollout_core_jit(
            ox,
            oy,
            orad,
            ox.shape[0],
            tx,
            ty,
            k + 1,
            sx,
            sy,
            ka[i],
            kr[i],
            rho0[i],
            step,
            max_steps,
            width,
            height,
            window,
            min_progress,
            capture,
            max_virtual,
            vrho0,
            min(bound[i], shortest),
            px,
            py,
            vx,
            vy,
            close,
            near2,
            reach2,
        )
        lengths[i] = length
        outcomes[i] = code
        if code == CODE_REACHED and length < shortest:
            shortest = length
        ex = px[n - 1] - gx
        ey = py[n - 1] - gy
        remaining[i] = math.sqrt(ex * ex + ey * ey)


@dataclass(frozen=True, eq=False)
class PathResult:
    """A path stepped through the field, and how it ended.

    Attributes
    ----------
    outcome : Outcome
        How the path ended; only ``Outcome.REACHED`` is a success.
    reason : str
        One sentence saying what happened, where.
    path_m : ndarray, shape (k, 2)
        The points from the start (m); ends at the goal only when reached.
    length_m : float
        Path length, eq. 11.
    n_steps : int
        Steps taken (``len(path_m) - 1``).
    virtual_obstacles_m : ndarray, shape (v, 2)
        Virtual obstacles dropped on the way, in order.
    via_points_m : ndarray, shape (k, 2)
        The via-points the path was attracted to, in order.
    hit_obstacle : int or None
        Index of the obstacle a collision would have entered.
    """

    outcome: Outcome
    reason: str
    path_m: np.ndarray
    length_m: float
    n_steps: int
    goal_m: tuple[float, float]
    params: FieldParams
    settings: RolloutSettings
    virtual_obstacles_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    via_points_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    hit_obstacle: int | None = None

    @property
    def reached(self) -> bool:
        """Whether the path reached the goal."""
        return self.outcome is Outcome.REACHED

    @property
    def remaining_m(self) -> float:
        """Distance from the path's last point to the goal, m (0 when reached)."""
        return float(np.hypot(*(self.path_m[-1] - np.asarray(self.goal_m))))

    def plot(self, workspace: Workspace | None = None, ax=None, **kwargs):
        """Draw the path (and ``workspace``, if given).

        See :func:`pbpf_lab.figures.planning.plot_path`.
        """
        from .figures import planning

        return planning.plot_path(self, workspace=workspace, ax=ax, **kwargs)


def _reason(
    outcome: Outcome,
    n: int,
    px,
    py,
    goal,
    settings: RolloutSettings,
    nv: int,
    hit: int,
    length: float,
) -> str:
    x, y = px[n - 1], py[n - 1]
    at = f"({x:.3f}, {y:.3f}) m"
    left = math.hypot(x - goal[0], y - goal[1])
    steps = n - 1
    virt = f", after dropping {nv} virtual obstacle{'s' * (nv != 1)}" if nv else ""
    if outcome is Outcome.REACHED:
        return f"reached the goal in {steps} steps, path length {length:.3f} m{virt}"
    if outcome is Outcome.COLLIDED:
        return (
            f"the step after {at} would enter obstacle {hit} (inflated by the robot's "
            f"radius {settings.robot_radius_m:g} m), after {steps} steps{virt}"
        )
    if outcome is Outcome.LEFT_WORKSPACE:
        return f"the step after {at} would leave the workspace, after {steps} steps{virt}"
    if outcome is Outcome.STUCK:
        return (
            f"stuck in a local minimum near {at}, {left:.3f} m from the goal: net "
            f"progress over the last {settings.trap_window} steps was below "
            f"{settings.trap_progress:.0%} of their length{virt}"
        )
    return (
        f"the step budget of {settings.max_steps} steps ran out at {at}, "
        f"{left:.3f} m from the goal{virt}"
    )


def rollout(
    workspace: Workspace | np.ndarray,
    start_m,
    goal_m,
    params: FieldParams = FieldParams(),
    settings: RolloutSettings = RolloutSettings(),
    via_points_m=None,
    compiled: bool = True,
) -> PathResult:
    """Step a path from ``start_m`` to ``goal_m`` along the field's force.

    Parameters
    ----------
    workspace : Workspace or array_like, shape (n, 3)
        Obstacles (and bounds). A bare array of obstacles gets the default bounds.
    start_m, goal_m : (float, float)
        The mission, m. Checked with :func:`pbpf_lab.workspace.check_mission`.
    params : FieldParams
        Gains and range of influence.
    settings : RolloutSettings
        Step, robot radius, budget, trap detection, escape options.
    via_points_m : array_like, shape (k, 2), optional
        Sub-goals visited in turn before the goal.
    compiled : bool
        False runs the same loop interpreted (``kernel.py_func``), for teaching.

    Returns
    -------
    PathResult

    Raises
    ------
    MissionError
        If the start or goal is outside the workspace or inside an inflated obstacle.

    References
    ----------
    .. [1] The paper, §2.2 and §3.2, eq. 4-5 (the field's force) and eq. 11 (the path's
       length ``S``); docs/method.md §6-7.

    Examples
    --------
    >>> ws = Workspace([(0.8, 0.6, 0.05)])
    >>> r = rollout(ws, (0.3, 0.62), (1.3, 0.6), FieldParams(ka=1.0, kr=1e-4, rho0_m=0.1))
    >>> r.outcome, r.length_m > 1.0
    (<Outcome.REACHED: 'reached'>, True)
    """
    ws = workspace if isinstance(workspace, Workspace) else Workspace(obstacle_array(workspace))
    start, goal = check_mission(ws, start_m, goal_m, settings.robot_radius_m)
    via = np.zeros((0, 2)) if via_points_m is None else np.asarray(via_points_m, dtype=float)
    via = via.reshape(-1, 2)
    if not np.all(np.isfinite(via)):
        raise MissionError("via-points must be finite (x, y) pairs in metres")
    obs = ws.obstacles_m
    ox = np.array(obs[:, 0], dtype=float)
    oy = np.array(obs[:, 1], dtype=float)
    orad = np.array(obs[:, 2] + settings.robot_radius_m, dtype=float)
    tx = np.append(via[:, 0], goal[0])
    ty = np.append(via[:, 1], goal[1])
    size = settings.max_steps + len(tx) + 2
    px, py = np.empty(size), np.empty(size)
    vx, vy = np.empty(max(settings.max_virtual, 1)), np.empty(max(settings.max_virtual, 1))
    core = _rollout_core_jit if compiled else _rollout_core
    n, code, nv, hit, length = core(
        ox,
        oy,
        orad,
        len(ox),
        tx,
        ty,
        len(tx),
        float(start[0]),
        float(start[1]),
        params.ka,
        params.kr,
        params.rho0_m,
        settings.step_m,
        settings.max_steps,
        float(ws.width_m),
        float(ws.height_m),
        settings.trap_window,
        settings.trap_progress,
        settings.capture_m,
        settings.max_virtual,
        settings.virtual_rho0_m,
        math.inf,
        px,
        py,
        vx,
        vy,
        np.empty(len(ox), dtype=np.int64),
        np.empty(len(ox)),
        np.empty(len(ox)),
    )
    outcome = _CODES[code]
    path = np.column_stack([px[:n], py[:n]])
    return PathResult(
        outcome=outcome,
        reason=_reason(outcome, n, px, py, goal, settings, nv, hit, length),
        path_m=path,
        length_m=float(length),
        n_steps=n - 1,
        goal_m=goal,
        params=params,
        settings=settings,
        virtual_obstacles_m=np.column_stack([vx[:nv], vy[:nv]]),
        via_points_m=via,
        hit_obstacle=None if hit < 0 else int(hit),
    )


def rollout_batch(
    workspace: Workspace,
    start_m,
    goal_m,
    ka,
    kr,
    rho0_m,
    via_points_m=None,
    settings: RolloutSettings = RolloutSettings(),
    bound_m=None,
):
    """Roll out many parameter sets at once; return ``(length_m, outcomes, remaining_m)``.

    The planner's fitness: one compiled call for a batch, no paths kept. The mission is
    not checked here (the caller does it once).

    Parameters
    ----------
    ka, kr, rho0_m : array_like, shape (m,)
        One field per row.
    via_points_m : array_like, shape (m, k, 2), optional
        Via-points of each row.
    bound_m : array_like, shape (m,) or (g, c) with g * c = m, optional
        Each row's bound, m: a path sure to end longer stops there, with the code
        :data:`CODE_ABOVE_BOUND` (no outcome). Default: no bound. Given as ``(g, c)``, the
        rows come in ``g`` groups of ``c`` (a bacterium's clones), of which only the first
        shortest path matters: a row is also bounded by the shortest reached length of the
        earlier rows of its group.

    Returns
    -------
    length_m : ndarray, shape (m,)
    outcomes : ndarray of int, shape (m,)
        ``CODE_*`` constants (:data:`CODE_REACHED` is success); :func:`outcome_of` names them,
        but for :data:`CODE_ABOVE_BOUND`.
    remaining_m : ndarray, shape (m,)
        Distance from each path's end to the goal.
    """
    return batch_function(workspace, start_m, goal_m, settings)(
        ka, kr, rho0_m, via_points_m, bound_m
    )


def batch_function(
    workspace: Workspace, start_m, goal_m, settings: RolloutSettings = RolloutSettings()
):
    """:func:`rollout_batch` on one mission, prepared once: ``f(ka, kr, rho0_m, via, bound)``.

    The planner's fitness calls it thousands of times per plan; the obstacles and the
    settings are laid out for the kernel once, here. Its arguments and results are those of
    :func:`rollout_batch` (``via`` and ``bound`` may be None).

    Examples
    --------
    >>> ws = Workspace([(0.8, 0.6, 0.05)])
    >>> f = batch_function(ws, (0.3, 0.62), (1.3, 0.6))
    >>> length, code, left = f([1.0, 1.0], [1e-4, 1e-4], [0.1, 0.1], None, [10.0, 0.5])
    >>> code.tolist() == [CODE_REACHED, CODE_ABOVE_BOUND], bool(length[0] > 1.0)
    (True, True)
    """
    geometry, stepping = _batch_arguments(workspace, start_m, goal_m, settings)

    def run(ka, kr, rho0_m, via_points_m=None, bound_m=None):
        ka = np.array(ka, dtype=float).reshape(-1)
        kr = np.array(kr, dtype=float).reshape(-1)
        rho0 = np.array(rho0_m, dtype=float).reshape(-1)
        m = ka.shape[0]
        via = (
            np.zeros((m, 0, 2))
            if via_points_m is None
            else np.array(via_points_m, dtype=float).reshape(m, -1, 2)
        )
        bound = np.full(m, math.inf) if bound_m is None else np.array(bound_m, dtype=float)
        group = bound.shape[1] if bound.ndim == 2 else 1
        out = np.empty(m), np.empty(m, dtype=np.int64), np.empty(m)
        _rollout_batch(*geometry, ka, kr, rho0, via, *stepping, bound.reshape(m), group, *out)
        return out

    return run


def _batch_arguments(workspace: Workspace, start_m, goal_m, settings: RolloutSettings):
    # The batch kernel's mission arguments: (ox, oy, inflated radii, start, goal) and the
    # stepping settings, in _rollout_batch's order. Fresh float64 arrays (writable,
    # contiguous): the kernel is compiled for that one type.
    obs = workspace.obstacles_m
    geometry = (
        np.array(obs[:, 0], dtype=float),
        np.array(obs[:, 1], dtype=float),
        np.array(obs[:, 2] + settings.robot_radius_m, dtype=float),
        float(start_m[0]),
        float(start_m[1]),
        float(goal_m[0]),
        float(goal_m[1]),
    )
    stepping = (
        settings.step_m,
        settings.max_steps,
        float(workspace.width_m),
        float(workspace.height_m),
        settings.trap_window,
        settings.trap_progress,
        settings.capture_m,
        settings.max_virtual,
        settings.virtual_rho0_m,
    )
    return geometry, stepping


def outcome_of(code: int) -> Outcome:
    """The :class:`Outcome` of a kernel code returned by :func:`rollout_batch`."""
    if int(code) == CODE_ABOVE_BOUND:
        raise ValueError("CODE_ABOVE_BOUND is no outcome: the path was cut off at its bound")
    return _CODES[int(code)]


def warm_up() -> None:
    """Compile (or load from the cache) the kernels now rather than on the first plan.

    Once both kernels are in the process (each dispatcher holds its compiled signature) this
    returns at once: the planner calls it before every plan.
    """
    if all(getattr(k, "signatures", None) for k in (_rollout_core_jit, _rollout_batch)):
        return
    ws = Workspace(np.array([(0.5, 0.5, 0.05)]), 1.0, 1.0)
    rollout(ws, (0.1, 0.1), (0.9, 0.9), settings=RolloutSettings(max_steps=10))
    rollout_batch(
        ws,
        (0.1, 0.1),
        (0.9, 0.9),
        [1.0],
        [1e-3],
        [0.1],
        np.full((1, 1, 2), 0.5),
        RolloutSettings(max_steps=10),
    )
