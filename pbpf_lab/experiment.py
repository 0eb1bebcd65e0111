"""N-run experiments of the PBPF planner: the paper's Table 2 protocol.

The paper reports, per map, the best gains and the best, mean, worst and standard
deviation of the path length over 30 independent runs. Here run ``i`` of an experiment
with seed ``S`` is ``plan(..., rng=S + i)``, so ``pbpf-lab plan --runs 1 --seed S+i``
replays it exactly, and the statistics are taken **over the runs that reached the goal**
(the success rate says how many did; the standard deviation is the sample one, ``ddof=1``,
as MATLAB's ``std``, and ``nan`` below two successes).

Runs go through any :class:`concurrent.futures.Executor`: by default a local process pool
(one worker per core); a Dask cluster's ``client.get_executor()`` works unchanged. Runs do
not record the GA history (it is large); :meth:`ExperimentResult.replay` re-runs one seed
with recording on.

Process start: the pool forks when that is safe (POSIX and a single-threaded parent), so
workers inherit the compiled kernels; otherwise it uses ``forkserver`` or ``spawn``, and
each worker loads the kernels from numba's cache once (about 0.5 s) in its initializer.

Process lifetime: the workers die with the process that started them, however it ends. On
Linux each asks the kernel for SIGKILL when its parent dies (``PR_SET_PDEATHSIG``);
elsewhere a thread in each watches for its parent to change. Workers ignore Ctrl-C (it
reaches the terminal's whole process group; the parent decides) and take SIGTERM's default,
and an experiment that ends early (an error, Ctrl-C, SIGTERM) terminates its own pool's
workers rather than leaving them to finish runs nobody waits for.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from . import checks
from .errors import SettingsError
from .optimal import OptimalPath, optimal_path
from .pbpf import PBPFSettings, Plan, plan, warm_up
from .rollout import Outcome
from .workspace import Workspace, check_mission


@dataclass(frozen=True, eq=False)
class RunResult:
    """One run of an experiment: its seed, best genes, and its best path."""

    seed: int
    genes: dict
    length_m: float
    outcome: Outcome
    reason: str
    path_m: np.ndarray
    remaining_m: float
    n_evaluations: int
    seconds: float

    @property
    def ka(self) -> float:
        """The attractive gain of the run's best field."""
        return self.genes["ka"]

    @property
    def kr(self) -> float:
        """The repulsive gain of the run's best field."""
        return self.genes["kr"]

    @property
    def reached(self) -> bool:
        """Whether the run's best path reached the goal."""
        return self.outcome is Outcome.REACHED

    def to_dict(self) -> dict:
        """JSON-ready summary (no path)."""
        return {
            "seed": self.seed,
            "ka": self.ka,
            "kr": self.kr,
            "length_m": self.length_m,
            "outcome": self.outcome.value,
            "genes": dict(self.genes),
            "reason": self.reason,
            "seconds": self.seconds,
        }


@dataclass(frozen=True)
class Stats:
    """Path-length statistics over the runs that reached the goal (``nan`` if none did)."""

    best_m: float
    mean_m: float
    worst_m: float
    std_m: float
    success_rate: float
    n_reached: int
    n_runs: int

    @classmethod
    def of(cls, runs: Sequence[RunResult]) -> Stats:
        """The statistics of ``runs``' reached lengths (``nan`` when none reached)."""
        ok = np.array([r.length_m for r in runs if r.reached])
        nan = float("nan")
        return cls(
            best_m=float(ok.min()) if len(ok) else nan,
            mean_m=float(ok.mean()) if len(ok) else nan,
            worst_m=float(ok.max()) if len(ok) else nan,
            std_m=float(ok.std(ddof=1)) if len(ok) > 1 else nan,
            success_rate=len(ok) / len(runs) if runs else nan,
            n_reached=len(ok),
            n_runs=len(runs),
        )

    def to_dict(self) -> dict:
        """JSON-ready (``nan`` becomes ``None``)."""
        return {k: _json_number(v) for k, v in self.__dict__.items()}


def _json_number(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """An N-run experiment on one mission with one settings.

    Attributes
    ----------
    runs : tuple of RunResult
        In seed order.
    stats : Stats
        Over the runs that reached the goal.
    optimal : OptimalPath
        The mission's optimum.
    seconds : float
        Wall time of the experiment.
    """

    runs: tuple[RunResult, ...]
    stats: Stats
    optimal: OptimalPath
    settings: PBPFSettings
    workspace: Workspace
    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    seed: int
    seconds: float

    @property
    def best_run(self) -> RunResult:
        """The shortest run that reached the goal; if none did, the one that came closest."""
        ok = [r for r in self.runs if r.reached]
        if ok:
            return min(ok, key=lambda r: (r.length_m, r.seed))
        return min(self.runs, key=lambda r: (r.remaining_m, r.seed))

    def ratio_to_optimal(self, which: str = "best") -> float:
        """``best``, ``mean`` or ``worst`` length over the optimal length (``nan`` if undefined)."""
        value = {"best": self.stats.best_m, "mean": self.stats.mean_m, "worst": self.stats.worst_m}[
            which
        ]
        if not self.optimal.reached or not math.isfinite(value):
            return float("nan")
        return value / self.optimal.length_m

    def replay(self, seed: int | None = None, record: bool = True) -> Plan:
        """Re-run one seed (default: the best run's) in this process, recording its history."""
        seed = self.best_run.seed if seed is None else seed
        return plan(
            self.workspace,
            self.start_m,
            self.goal_m,
            self.settings,
            rng=seed,
            record=record,
            optimal=self.optimal,
        )

    def to_dict(self) -> dict:
        """The ``pbpf-lab plan --json`` shape, without ``map``."""
        best = self.best_run
        return {
            "start_m": list(self.start_m),
            "goal_m": list(self.goal_m),
            "robot_radius_m": self.settings.robot_radius_m,
            "obstacles_m": self.workspace.obstacles_m.tolist(),
            "width_m": self.workspace.width_m,
            "height_m": self.workspace.height_m,
            "settings": self.settings.to_dict(),
            "runs": [r.to_dict() for r in self.runs],
            "best": {
                "seed": best.seed,
                "ka": best.ka,
                "kr": best.kr,
                "length_m": best.length_m,
                "outcome": best.outcome.value,
                "genes": dict(best.genes),
                "reason": best.reason,
                "ratio_to_optimal": _json_number(
                    best.length_m / self.optimal.length_m
                    if best.reached and self.optimal.reached
                    else float("nan")
                ),
                "path_m": best.path_m.tolist(),
            },
            "stats": self.stats.to_dict(),
            "optimal_m": _json_number(self.optimal.length_m),
            "optimal_in_bounds": self.optimal.in_bounds,
            "seconds": self.seconds,
        }

    def plot(self, ax=None, **kwargs):
        """Draw every run's path; see :func:`pbpf_lab.figures.planning.plot_experiment`."""
        from .figures import planning

        return planning.plot_experiment(self, ax=ax, **kwargs)


def _one_run(
    workspace: Workspace, start, goal, settings: PBPFSettings, seed: int, optimal: OptimalPath
) -> RunResult:
    # Module level so process pools and Dask can pickle it by reference.
    p = plan(workspace, start, goal, settings, rng=seed, record=False, optimal=optimal)
    return RunResult(
        seed=seed,
        genes=p.genes,
        length_m=p.length_m,
        outcome=p.outcome,
        reason=p.reason,
        path_m=p.path_m,
        remaining_m=p.path.remaining_m,
        n_evaluations=p.n_evaluations,
        seconds=p.seconds,
    )


#: Most runs one experiment makes (``plan --runs 1e12`` queued every run at once).
MAX_RUNS = 10_000


def max_workers() -> int:
    """The most processes a local pool may have: four per core (at least 4). Beyond that
    runs only wait for a core, and each process costs its own memory.
    """
    return max(4, 4 * (os.cpu_count() or 1))


def _pool_context():
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _die_with_parent(parent_pid: int | None) -> None:
    # In a worker: SIGKILL when the parent dies (Linux), else a thread that watches for it.
    parent = os.getppid()
    if sys.platform == "linux":
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    else:

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="pbpf-lab parent watch").start()
    if parent_pid is not None and parent != parent_pid:  # it died before the request
        os._exit(1)


def _worker_init(parent_pid: int | None) -> None:
    # Ctrl-C reaches the whole process group: the parent handles it and ends the pool. The
    # command's own SIGTERM handler, inherited through fork, is not the worker's.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    _die_with_parent(parent_pid)
    warm_up()


def terminate_workers(executor: Executor) -> None:
    """Stop a local process pool at once: cancel what has not started, terminate its
    workers (what they run is abandoned) and reap them. Other executors are shut down
    without waiting.
    """
    processes = list((getattr(executor, "_processes", None) or {}).values())  # shutdown drops it
    executor.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.terminate()
    for p in processes:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.join(5)


def local_executor(workers: int | None = None) -> ProcessPoolExecutor:
    """A process pool set up for experiments (``workers`` default: one per core).

    Reuse it across several :func:`run_experiments` calls to pay the start-up once.
    """
    workers = (
        (os.cpu_count() or 1)
        if workers is None
        else checks.integer("workers", workers, lo=1, hi=max_workers())
    )
    ctx = _pool_context()
    if ctx.get_start_method() == "fork":
        warm_up()  # compile once here; the forked workers inherit it
    # A forkserver's workers are its children, not this process's: they go with it, and it
    # goes when this process does.
    parent = None if ctx.get_start_method() == "forkserver" else os.getpid()
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(parent,)
    )


@dataclass(frozen=True, eq=False)
class Mission:
    """One experiment's task: the workspace, start and goal, and the planner's settings.

    Checked when made: the settings must be :class:`PBPFSettings`, a bare obstacle array
    becomes a :class:`Workspace`, and start and goal must lie in free space for the robot's
    radius (:func:`~pbpf_lab.workspace.check_mission`); they are stored as float pairs.

    Examples
    --------
    >>> m = Mission(Workspace([(0.5, 0.5, 0.05)]), (0.1, 0.5), (0.9, 0.5))
    >>> m.start_m, m.settings.genes
    ((0.1, 0.5), 'via')
    """

    workspace: Workspace
    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    settings: PBPFSettings = PBPFSettings()

    def __post_init__(self) -> None:
        if not isinstance(self.settings, PBPFSettings):
            raise SettingsError("settings must be a PBPFSettings")
        if not isinstance(self.workspace, Workspace):
            object.__setattr__(self, "workspace", Workspace(self.workspace))
        start, goal = check_mission(
            self.workspace, self.start_m, self.goal_m, self.settings.robot_radius_m
        )
        object.__setattr__(self, "start_m", start)
        object.__setattr__(self, "goal_m", goal)


Progress = Callable[[int, int, RunResult], None]


def run_experiments(
    missions: Sequence[Mission | tuple],
    runs: int = 30,
    seed: int = 0,
    executor: Executor | None = None,
    progress: Progress | None = None,
    workers: int | None = None,
) -> list[ExperimentResult]:
    """Run several experiments at once (all their runs share the executor's queue).

    ``missions`` is a sequence of :class:`Mission` (or of ``(workspace, start_m, goal_m,
    settings)`` tuples, made into missions); every mission uses the seeds
    ``seed .. seed + runs - 1``. See :func:`run_experiment`.
    """
    runs = checks.integer("runs", runs, lo=1, hi=MAX_RUNS)
    seed = checks.integer("seed", seed, lo=0)
    if workers is not None:
        workers = checks.integer("workers", workers, lo=1, hi=max_workers())
    prepared = [_prepared(m if isinstance(m, Mission) else Mission(*m)) for m in missions]
    t0 = time.perf_counter()
    jobs = [(k, i, p) for k, p in enumerate(prepared) for i in range(runs)]
    if executor is None and (len(jobs) == 1 or workers == 1):
        results = _run_here(jobs, seed, progress)
    else:
        results = _run_pooled(jobs, seed, progress, executor, workers)
    seconds = time.perf_counter() - t0
    out = []
    for k, (ws, start, goal, settings, opt) in enumerate(prepared):
        rs = tuple(results[(k, i)] for i in range(runs))
        out.append(
            ExperimentResult(
                runs=rs,
                stats=Stats.of(rs),
                optimal=opt,
                settings=settings,
                workspace=ws,
                start_m=start,
                goal_m=goal,
                seed=seed,
                seconds=seconds,
            )
        )
    return out


def _prepared(m: Mission) -> tuple:
    opt = optimal_path(m.workspace, m.start_m, m.goal_m, m.settings.robot_radius_m)
    return (m.workspace, m.start_m, m.goal_m, m.settings, opt)


def _run_here(jobs, seed: int, progress: Progress | None) -> dict[tuple[int, int], RunResult]:
    results = {}
    for done, (k, i, (ws, start, goal, settings, opt)) in enumerate(jobs, start=1):
        r = results[(k, i)] = _one_run(ws, start, goal, settings, seed + i, opt)
        if progress is not None:
            progress(done, len(jobs), r)
    return results


def _run_pooled(
    jobs, seed: int, progress: Progress | None, executor: Executor | None, workers: int | None
) -> dict[tuple[int, int], RunResult]:
    own = None
    if executor is None:
        own = executor = local_executor(min(workers or os.cpu_count() or 1, len(jobs)))
    results = {}
    try:
        futures = {
            executor.submit(_one_run, ws, start, goal, settings, seed + i, opt): (k, i)
            for k, i, (ws, start, goal, settings, opt) in jobs
        }
        for done, f in enumerate(as_completed(futures), start=1):
            r = results[futures[f]] = f.result()
            if progress is not None:
                progress(done, len(jobs), r)
    except BaseException:
        if own is not None:  # Ctrl-C, SIGTERM or an error: nobody waits for the rest
            terminate_workers(own)
            own = None
        raise
    finally:
        if own is not None:
            own.shutdown()
    return results


def run_experiment(
    workspace: Workspace,
    start_m,
    goal_m,
    settings: PBPFSettings = PBPFSettings(),
    runs: int = 30,
    seed: int = 0,
    executor: Executor | None = None,
    progress: Progress | None = None,
    workers: int | None = None,
) -> ExperimentResult:
    """Run the planner ``runs`` times with seeds ``seed, seed + 1, ...``.

    Parameters
    ----------
    workspace : Workspace
    start_m, goal_m : (float, float)
        The mission, m (checked once, before any run starts).
    settings : PBPFSettings
    runs : int
        Independent runs, at most :data:`MAX_RUNS`. Default 30, as in the paper.
    seed : int
        Seed of run 0; run ``i`` uses ``seed + i``.
    executor : concurrent.futures.Executor, optional
        Where runs execute, e.g. ``distributed.Client(...).get_executor()``. Default: a
        local process pool of ``workers`` processes, created and shut down here (a single
        run, or ``workers=1``, runs in this process).
    progress : callable, optional
        ``progress(done, total, run)`` after each run finishes (in completion order).
    workers : int, optional
        Size of the default pool. Default: one per core.

    Returns
    -------
    ExperimentResult

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> m = paper_map("map4")
    >>> ex = run_experiment(m.workspace(), m.start_m, m.goal_m, runs=2, workers=1)
    >>> [r.seed for r in ex.runs], ex.stats.success_rate
    ([0, 1], 1.0)
    """
    return run_experiments(
        [Mission(workspace, start_m, goal_m, settings)], runs, seed, executor, progress, workers
    )[0]
