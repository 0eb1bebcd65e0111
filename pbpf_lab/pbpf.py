"""The pseudo-bacterial potential field (PBPF) planner: APF (eq. 4-5) tuned by the PBGA (eq. 6).

Each bacterium encodes a field; its fitness is the length ``S`` (eq. 11) of the path the
field generates from the start (:mod:`pbpf_lab.rollout`). A path that fails (collides,
leaves the workspace, gets stuck or runs out of steps) scores
``max_length_m + remaining distance to the goal``: worse than any feasible path (no path of
the step budget is longer than ``max_length_m``), yet failures still rank by how close they
came, which gives evolution a slope to climb.

Gene sets (:attr:`PBPFSettings.genes`):

- ``"paper"``: ``(ka, kr)`` with ``rho0`` fixed, as in the paper. With a normalised step only
  ``kr/ka`` matters (docs/method.md §6); the pair is evolved anyway, faithfully.
- ``"rho"``: ``(ka, kr, rho0)``.
- ``"via"`` (default): ``(ka, kr, rho0)`` and ``n_via`` via-points anywhere in the workspace,
  which the field attracts to in turn before the goal. Evolution can then steer the path
  around a trap instead of falling into it: on map0 (a U open toward the start) and map5
  (an L-shaped corner) no gains of the plain field reach the goal at all.

Trap escape by virtual obstacles is a rollout option (``RolloutSettings.max_virtual``),
usable with every gene set.

The optimal reference path (:mod:`pbpf_lab.optimal`) comes with every plan (computed once
per mission), so each result states its ratio to the optimum. The evolution runs in one
compiled call (:mod:`pbpf_lab._pbpf_evolution`): :func:`pbpf_lab.pbga.evolve` with
:func:`fitness_function`, to the bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from . import _pbpf_evolution, checks
from .errors import SettingsError
from .field import FieldParams
from .optimal import OptimalPath, optimal_path
from .pbga import Encoding, Gene, Generation, PBGASettings, evolve
from .rollout import (
    CODE_ABOVE_BOUND,
    CODE_REACHED,
    Outcome,
    PathResult,
    RolloutSettings,
    batch_function,
    rollout,
)
from .rollout import warm_up as _warm_up_rollout
from .workspace import Workspace, check_mission

#: The gene sets :class:`PBPFSettings` accepts.
GENE_SETS = ("paper", "rho", "via")


def _range(name: str, pair, positive: bool = True) -> tuple[float, float]:
    try:
        lo, hi = pair
    except (TypeError, ValueError):
        raise SettingsError(
            f"{name} must be a pair (lo, hi), got {checks.describe(pair)}"
        ) from None
    f = checks.positive if positive else checks.finite
    lo, hi = f(f"{name} lower bound", lo), f(f"{name} upper bound", hi)
    if not lo < hi:
        raise SettingsError(f"{name} must have lo < hi, got ({lo:g}, {hi:g})")
    return (lo, hi)


@dataclass(frozen=True)
class PBPFSettings:
    """Everything the PBPF planner needs besides the mission.

    Parameters
    ----------
    genes : {"via", "rho", "paper"}
        The gene set (module docstring). Default ``"via"``: the only one that reaches the
        goal on all six of the paper's maps without escaping from inside a trap.
    n_via : int
        Via-points of the ``"via"`` set. Default 1.
    ka_range : (float, float)
        Range of ``ka``, log-scaled. Default (0.1, 10).
    kr_range : (float, float)
        Range of ``kr``, log-scaled. Default (1e-8, 0.1): with ``ka`` in its range this
        covers ``kr/ka`` from 1e-9 to 1 (useful values lie between 1e-7 and 1e-3).
    rho0_range_m : (float, float)
        Range of ``rho0``, m, linear. Default (0.02, 0.40).
    rho0_m : float
        The fixed ``rho0`` of the ``"paper"`` set, m. Default 0.20 (the best single value
        over maps 1-4 in a dense search; the paper gives none).
    bits : int
        Bits per gene. Default 12.
    rollout : RolloutSettings
        Step, robot radius, step budget, trap detection, virtual obstacles.
    ga : PBGASettings
        Population, generations, clones and rates of the PBGA.

    Examples
    --------
    >>> s = PBPFSettings(genes="paper")
    >>> s.encoding().names
    ('ka', 'kr')
    >>> PBPFSettings().encoding().names
    ('ka', 'kr', 'rho0_m', 'via1_x_m', 'via1_y_m')
    """

    genes: str = "via"
    n_via: int = 1
    ka_range: tuple[float, float] = (0.1, 10.0)
    kr_range: tuple[float, float] = (1e-8, 0.1)
    rho0_range_m: tuple[float, float] = (0.02, 0.40)
    rho0_m: float = 0.20
    bits: int = 12
    rollout: RolloutSettings = field(default_factory=RolloutSettings)
    ga: PBGASettings = field(default_factory=PBGASettings)

    def __post_init__(self) -> None:
        checks.setting(self, "genes", checks.one_of, GENE_SETS)
        checks.setting(self, "n_via", checks.integer, 1, 8)
        for name in ("ka_range", "kr_range", "rho0_range_m"):
            checks.setting(self, name, _range)
        checks.setting(self, "rho0_m", checks.positive)
        checks.setting(self, "bits", checks.integer, 2, 30)
        if not isinstance(self.rollout, RolloutSettings):
            raise SettingsError("rollout must be a RolloutSettings")
        if not isinstance(self.ga, PBGASettings):
            raise SettingsError("ga must be a PBGASettings")

    @property
    def robot_radius_m(self) -> float:
        """The robot's radius, m (``rollout.robot_radius_m``)."""
        return self.rollout.robot_radius_m

    def encoding(self, workspace: Workspace | None = None) -> Encoding:
        """The chromosome layout; via-points span ``workspace``'s bounds (default the paper's)."""
        ws = workspace if workspace is not None else Workspace(np.zeros((0, 3)))
        genes = [
            Gene("ka", *self.ka_range, bits=self.bits, scale="log"),
            Gene("kr", *self.kr_range, bits=self.bits, scale="log"),
        ]
        if self.genes in ("rho", "via"):
            genes.append(Gene("rho0_m", *self.rho0_range_m, bits=self.bits))
        if self.genes == "via":
            for i in range(1, self.n_via + 1):
                genes += [
                    Gene(f"via{i}_x_m", 0.0, ws.width_m, bits=self.bits),
                    Gene(f"via{i}_y_m", 0.0, ws.height_m, bits=self.bits),
                ]
        return Encoding(tuple(genes))

    def to_dict(self) -> dict:
        """JSON-ready form (every field, nested settings included)."""
        from dataclasses import asdict

        return asdict(self)

    def with_(self, **changes) -> PBPFSettings:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)


def _split(genes: np.ndarray, settings: PBPFSettings):
    # Gene matrix (m, n) -> ka, kr, rho0 (m,), via (m, k, 2).
    g = np.atleast_2d(genes)
    ka, kr = g[:, 0], g[:, 1]
    if settings.genes == "paper":
        rho0 = np.full(len(g), settings.rho0_m)
    else:
        rho0 = g[:, 2]
    via = g[:, 3:].reshape(len(g), -1, 2) if settings.genes == "via" else np.zeros((len(g), 0, 2))
    return ka, kr, rho0, via


@dataclass(frozen=True, eq=False)
class Plan:
    """The PBPF planner's answer: the best field found, its path, and how it went.

    Attributes
    ----------
    outcome : Outcome
        The best path's outcome, or ``Outcome.UNREACHABLE`` when no collision-free path
        exists at all; only ``Outcome.REACHED`` is a success.
    reason : str
        What happened, with the ratio to the optimum.
    genes : dict
        The best bacterium's genes by name (``ka``, ``kr``, possibly ``rho0_m``, via-points).
    params : FieldParams
        The best field (``rho0_m`` from the genes or the fixed setting).
    via_points_m : ndarray, shape (k, 2)
    path : PathResult
        The best field's path in full (``path_m``, ``length_m`` are shortcuts to it).
    optimal : OptimalPath
        The shortest collision-free path, for comparison.
    history : tuple of Generation
        Every generation when recorded (each ``detail`` is that generation's best path),
        else empty.
    fitness_per_generation : ndarray
        The best fitness after each generation (recorded or not).
    n_evaluations : int
        Paths rolled out.
    seconds : float
        Wall time of the plan.
    """

    outcome: Outcome
    reason: str
    genes: dict
    params: FieldParams
    via_points_m: np.ndarray
    path: PathResult
    optimal: OptimalPath
    history: tuple[Generation, ...]
    fitness_per_generation: np.ndarray
    n_evaluations: int
    seconds: float
    settings: PBPFSettings
    workspace: Workspace
    start_m: tuple[float, float]
    goal_m: tuple[float, float]

    @property
    def path_m(self) -> np.ndarray:
        """The best path's points, m, shape ``(n, 2)``."""
        return self.path.path_m

    @property
    def length_m(self) -> float:
        """The best path's length ``S`` (eq. 11), m."""
        return self.path.length_m

    @property
    def reached(self) -> bool:
        """Whether the best path reached the goal."""
        return self.outcome is Outcome.REACHED

    @property
    def ratio_to_optimal(self) -> float:
        """Path length over the optimal length (``nan`` unless both reached)."""
        if not (self.reached and self.optimal.reached) or self.optimal.length_m <= 0:
            return float("nan")
        return self.length_m / self.optimal.length_m

    def plot(self, ax=None, **kwargs):
        """Draw the plan; see :func:`pbpf_lab.figures.planning.plot_plan`."""
        from .figures import planning

        return planning.plot_plan(self, ax=ax, **kwargs)

    def plot_history(self, **kwargs):
        """Draw the evolution; see :func:`pbpf_lab.figures.planning.plot_history`."""
        from .figures import planning

        return planning.plot_history(self, **kwargs)


def fitness_function(workspace: Workspace, start_m, goal_m, settings: PBPFSettings):
    """The planner's batch fitness: genes ``(m, n)`` -> penalised path lengths ``(m,)``.

    Reached: the length (eq. 11). Failed: ``rollout.max_length_m`` plus the distance left
    to the goal. With ``bound=`` (:func:`pbpf_lab.pbga.bacterial_mutation`), a row whose
    bound is a reached length gets ``inf`` as soon as its path is sure to end longer (than
    its bound, or than an earlier clone of its group: :func:`pbpf_lab.rollout.rollout_batch`).
    """
    penalty = settings.rollout.max_length_m
    paths = batch_function(workspace, start_m, goal_m, settings.rollout)

    def fitness(genes: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        ka, kr, rho0, via = _split(genes, settings)
        if bound is not None:
            # Only a reached length bounds a path: a failed path's penalty can come in under
            # a failed bound, so there the path is stepped to its end.
            bound = np.where(bound < penalty, bound, np.inf)
        length, code, remaining = paths(ka, kr, rho0, via, bound)
        value = np.where(code == CODE_REACHED, length, penalty + remaining)
        return np.where(code == CODE_ABOVE_BOUND, np.inf, value)

    return fitness


def _optimal(workspace: Workspace, start_m, goal_m, robot_radius_m: float) -> OptimalPath:
    # The optimum depends on the mission alone: a plan run after run on one mission (a
    # 30-run plan, the app's slider) computes it once. Keyed by the values, not the objects.
    obs = workspace.obstacles_m
    key = (
        obs.tobytes(),
        obs.shape,
        float(workspace.width_m),
        float(workspace.height_m),
        (float(start_m[0]), float(start_m[1])),
        (float(goal_m[0]), float(goal_m[1])),
        float(robot_radius_m),
    )
    return _optimal_of(key)


@lru_cache(maxsize=16)
def _optimal_of(key: tuple) -> OptimalPath:
    obs, shape, width_m, height_m, start_m, goal_m, robot_radius_m = key
    ws = Workspace(np.frombuffer(obs).reshape(shape), width_m, height_m)
    optimal = optimal_path(ws, start_m, goal_m, robot_radius_m)
    optimal.path_m.setflags(write=False)  # shared by every plan of the mission
    return optimal


def path_of(workspace: Workspace, start_m, goal_m, genes, settings: PBPFSettings) -> PathResult:
    """The full path of one gene vector (as decoded by ``settings.encoding()``)."""
    ka, kr, rho0, via = _split(np.asarray(genes, dtype=float), settings)
    return rollout(
        workspace, start_m, goal_m, FieldParams(ka[0], kr[0], rho0[0]), settings.rollout, via[0]
    )


def plan(
    workspace: Workspace,
    start_m,
    goal_m,
    settings: PBPFSettings = PBPFSettings(),
    rng=None,
    record: bool = True,
    optimal: OptimalPath | None = None,
) -> Plan:
    """Plan a path with the PBPF: evolve the field, return its best path.

    Parameters
    ----------
    workspace : Workspace
        Obstacles and bounds.
    start_m, goal_m : (float, float)
        The mission, m.
    settings : PBPFSettings
        Gene set, ranges, rollout and GA settings.
    rng : numpy.random.Generator, int or None
        Randomness of the GA; the same seed gives the same plan.
    record : bool
        Keep every generation, with its best path, in ``Plan.history``.
    optimal : OptimalPath, optional
        A precomputed optimum for this mission (saves recomputing it run after run).

    Returns
    -------
    Plan

    Raises
    ------
    MissionError
        Start or goal outside the workspace or inside an inflated obstacle.

    References
    ----------
    .. [1] The paper, §2.2 and §3.2: the PBPF, eq. 4-6 and 11; docs/method.md §6-7.

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> m = paper_map("map2")
    >>> p = plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False)
    >>> p.outcome.value, bool(p.length_m < m.paper.best_m), bool(p.ratio_to_optimal >= 1)
    ('reached', True, True)
    """
    t0 = time.perf_counter()
    if not isinstance(settings, PBPFSettings):
        raise SettingsError(f"settings must be a PBPFSettings, got {type(settings).__name__}")
    rng = checks.generator(rng)
    if not isinstance(workspace, Workspace):
        workspace = Workspace(workspace)
    start, goal = check_mission(workspace, start_m, goal_m, settings.robot_radius_m)
    if optimal is None:
        optimal = _optimal(workspace, start, goal, settings.robot_radius_m)
    encoding = settings.encoding(workspace)

    def describe(genes):
        return path_of(workspace, start, goal, genes, settings)

    if _pbpf_evolution.compiled(encoding):  # the same evolution, in one compiled call
        evo = _pbpf_evolution.evolve_paths(
            workspace,
            start,
            goal,
            encoding,
            settings.rho0_m if settings.genes == "paper" else None,
            settings.rollout,
            settings.ga,
            rng,
            record=record,
            describe=describe,
        )
    else:
        evo = evolve(
            fitness_function(workspace, start, goal, settings),
            encoding,
            settings.ga,
            rng=rng,
            record=record,
            describe=describe,
            bounded=True,
        )
    best = path_of(workspace, start, goal, evo.best_genes, settings)
    ka, kr, rho0, via = _split(evo.best_genes, settings)
    outcome = best.outcome
    if not optimal.reached:
        # Say first what no field can change; the best field's path still shows the trap.
        outcome = Outcome.UNREACHABLE
        reason = f"{optimal.reason}; the best field's path: {best.reason}"
    elif best.reached:
        reason = (
            f"{best.reason}; {best.length_m / optimal.length_m:.3f} x the optimum "
            f"{optimal.length_m:.3f} m"
        )  # start != goal (check_mission), so > 0
    else:
        reason = f"{best.reason}; a collision-free path of {optimal.length_m:.3f} m exists"
    return Plan(
        outcome=outcome,
        reason=reason,
        genes=evo.best_dict(),
        params=FieldParams(float(ka[0]), float(kr[0]), float(rho0[0])),
        via_points_m=via[0],
        path=best,
        optimal=optimal,
        history=evo.history,
        fitness_per_generation=evo.best_fitness_per_generation,
        n_evaluations=evo.n_evaluations,
        seconds=time.perf_counter() - t0,
        settings=settings,
        workspace=workspace,
        start_m=start,
        goal_m=goal,
    )


def warm_up() -> None:
    """Load (or compile) every kernel a plan runs now, not in the first plan: the rollout's,
    the PBGA's mutation and the optimum's segment test, by planning once on a tiny mission.

    ``binder/postBuild`` calls it, so that the first plan in a fresh container loads the
    kernels from the cache instead of compiling some of them; a process pool's workers
    call it as they start (:func:`pbpf_lab.experiment.local_executor`).
    """
    _warm_up_rollout()
    ws = Workspace(np.array([(0.5, 0.5, 0.1)]), 1.0, 1.0)
    tiny = PBPFSettings(ga=PBGASettings(population=2, generations=1, clones=2))
    plan(ws, (0.1, 0.5), (0.9, 0.5), tiny, rng=0, record=False)
