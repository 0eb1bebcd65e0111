"""Lab 2, the potential field: the forces of eq. 4-5, the trap test, the trap of map0, gains
that reach the goal on map3.

The student writes:

- ``attractive_force(q_m, goal_m, ka)`` and ``repulsive_force(q_m, obstacles_m, kr, rho0_m,
  robot_radius_m)`` at one point: checked against :func:`pbpf_lab.field.force_terms`.
- ``is_stuck(path_m, window, min_progress, step_m)``: the planner's trap test (net progress
  over the last ``window`` steps); checked on hand-made paths and against where
  :func:`pbpf_lab.rollout.rollout` declared a path stuck.
- ``gains_for_map3()``: a :class:`~pbpf_lab.field.FieldParams` with which the plain field
  (no via-point) reaches the goal on map3; checked by the library's rollout.

:func:`walk` steps a path with the student's forces and trap test (the loop of
:mod:`pbpf_lab.rollout`, in plain Python), to set beside the library's path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..field import FieldParams, force_terms
from ..maps import paper_map
from ..rollout import Outcome, RolloutSettings, rollout
from .grading import Case, Report, case, close, equal, run_check

#: The planner's trap test: 20 steps, 25 % of their length, 5 mm steps.
TRAP = dict(window=20, min_progress=0.25, step_m=0.005)


def _free_points(obstacles, robot_radius_m, rng, n, width=1.74, height=1.305):
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    out = []
    while len(out) < n:
        q = rng.uniform([0, 0], [width, height])
        if all(math.hypot(q[0] - x, q[1] - y) > r + robot_radius_m + 0.003 for x, y, r in obs):
            out.append(q)
    return out


def _near_points(obstacles, robot_radius_m, rng, n):
    # Points a few cm from an obstacle's inflated boundary: where the repulsion acts.
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    out = []
    while len(out) < n:
        x, y, r = obs[rng.integers(len(obs))]
        a, gap = rng.uniform(0, 2 * np.pi), rng.uniform(0.004, 0.12)
        q = np.array([x, y]) + (r + robot_radius_m + gap) * np.array([np.cos(a), np.sin(a)])
        if all(math.hypot(q[0] - u, q[1] - v) > s + robot_radius_m + 0.003 for u, v, s in obs):
            out.append(q)
    return out


def check_attractive_force(fn, hidden: bool = False) -> Report:
    """Check ``attractive_force(q_m, goal_m, ka)`` (eq. 5's attraction) at single points."""
    hint = "F_att = -ka (q - q_f): it points from the robot to the goal and grows with distance"
    if not hidden:
        specs = [
            ("at (0, 0), goal (3, 4), ka = 2", (0.0, 0.0), (3.0, 4.0), 2.0),
            ("at the goal itself", (0.5, 0.5), (0.5, 0.5), 1.0),
            ("map0's start, its goal, ka = 1.765", (1.305, 0.653), (0.326, 0.653), 1.765),
        ]
    else:
        rng = np.random.default_rng(42)
        specs = [
            (
                f"hidden: random point {i}",
                tuple(rng.uniform(0, 1.7, 2)),
                tuple(rng.uniform(0, 1.3, 2)),
                float(10 ** rng.uniform(-1, 1)),
            )
            for i in range(5)
        ]
    cases = []
    for name, q, goal, ka in specs:
        expected = force_terms(np.array(q), [], np.array(goal), FieldParams(ka=ka, kr=0.0))[0]
        cases.append(
            case(
                name,
                (np.array(q), np.array(goal), ka),
                expected,
                close(atol=1e-12, rtol=1e-9),
                hint=hint,
            )
        )
    return run_check("attractive_force", fn, cases, hidden=hidden)


def check_repulsive_force(fn, hidden: bool = False) -> Report:
    """Check ``repulsive_force(q_m, obstacles_m, kr, rho0_m, robot_radius_m)`` (eq. 5's
    repulsion, summed over obstacles) at single points in free space.
    """
    hint = (
        "F_rep = kr (1/ρ - 1/ρ0) / ρ² · (q - c)/|q - c| for ρ <= ρ0, else 0, with "
        "ρ = |q - c| - (r + robot radius): it pushes the robot away from the obstacle"
    )
    m0 = paper_map("map0").workspace().obstacles_m
    if not hidden:
        one = np.array([[0.8, 0.6, 0.05]])
        specs = [
            (
                "one obstacle, 5 cm beyond its inflated edge, to its right",
                (0.93, 0.6),
                one,
                1e-3,
                0.1,
                0.03,
            ),
            ("one obstacle, out of range (ρ > ρ0): no force", (1.2, 0.6), one, 1e-3, 0.1, 0.03),
            (
                "one obstacle, diagonally, robot radius 0",
                (0.8 + 0.07, 0.6 + 0.07),
                one,
                1e-4,
                0.2,
                0.0,
            ),
            ("map0's nine obstacles, in front of the U", (1.0, 0.62), m0, 1e-5, 0.2, 0.03),
        ]
    else:
        rng = np.random.default_rng(1234)
        specs = []
        for i, q in enumerate(_near_points(m0, 0.03, rng, 4) + _free_points(m0, 0.03, rng, 2)):
            specs.append(
                (
                    f"hidden: map0, point {i}",
                    tuple(q),
                    m0,
                    float(10 ** rng.uniform(-7, -2)),
                    float(rng.uniform(0.05, 0.4)),
                    0.03,
                )
            )
        ws3 = paper_map("map3").workspace().obstacles_m
        for i, q in enumerate(_near_points(ws3, 0.05, rng, 2)):
            specs.append(
                (f"hidden: map3, robot radius 5 cm, point {i}", tuple(q), ws3, 1e-4, 0.15, 0.05)
            )
    cases = []
    for name, q, obs, kr, rho0, rr in specs:
        expected = force_terms(
            np.array(q), obs, np.zeros(2), FieldParams(ka=1.0, kr=kr, rho0_m=rho0), rr
        )[1]
        cases.append(
            case(
                name,
                (np.array(q), np.array(obs), kr, rho0, rr),
                expected,
                close(atol=1e-12, rtol=1e-7),
                hint=hint,
            )
        )
    return run_check("repulsive_force", fn, cases, hidden=hidden)


# -------------------------------------------------------------------------------------------
# The trap test
# -------------------------------------------------------------------------------------------


def _straight(n, step=0.005, heading=0.0):
    return np.cumsum(
        np.vstack(
            [[0.3, 0.3], np.tile(step * np.array([math.cos(heading), math.sin(heading)]), (n, 1))]
        ),
        axis=0,
    )


def _zigzag(n, step=0.005):
    # Back and forth between two points one step apart: the two-step oscillation of a minimum.
    pts = [np.array([0.5, 0.5]) + (k % 2) * np.array([step, 0.0]) for k in range(n + 1)]
    return np.array(pts)


def _arc(n, radius=0.09, step=0.005):
    # Round an (inflated) obstacle: a tight turn that must not count as a trap.
    a = step / radius
    return np.array(
        [[0.8 + radius * math.cos(a * k), 0.6 + radius * math.sin(a * k)] for k in range(n + 1)]
    )


def _spiral_in(n, step=0.005):
    # Slow wandering in a shallow trap: circles of 1 cm radius.
    a = step / 0.01
    return np.array(
        [[0.5 + 0.01 * math.cos(a * k), 0.5 + 0.01 * math.sin(a * k)] for k in range(n + 1)]
    )


def trap_cases(hidden: bool = False) -> list[Case]:
    """Cases of ``is_stuck``: hand-made paths, and (hidden) the library's own stuck and
    reached paths, every prefix of which must be judged as the planner judged it.
    """
    hint = (
        "compare the displacement between the last point and the point `window` steps "
        "before it with min_progress · window · step; fewer than `window` steps: not stuck"
    )
    kw = dict(TRAP)
    if not hidden:
        return [
            case(
                "a straight path of 40 steps: not stuck",
                (_straight(40),),
                False,
                equal,
                kwargs=kw,
                hint=hint,
            ),
            case(
                "40 steps back and forth between two points: stuck",
                (_zigzag(40),),
                True,
                equal,
                kwargs=kw,
                hint=hint,
            ),
            case(
                "a turn round an obstacle (9 cm radius): not stuck",
                (_arc(30),),
                False,
                equal,
                kwargs=kw,
                hint=hint,
            ),
            case(
                "only 10 steps so far (shorter than the window): not stuck",
                (_zigzag(10),),
                False,
                equal,
                kwargs=kw,
                hint=hint,
            ),
        ]
    out = [
        case(
            "hidden: circling 1 cm round a point: stuck",
            (_spiral_in(60),),
            True,
            equal,
            kwargs=kw,
            hint=hint,
        ),
        case(
            "hidden: straight, then back and forth for 25 steps: stuck",
            (np.vstack([_straight(30), _straight(30)[-1] + _zigzag(25)[1:] - _zigzag(25)[0]]),),
            True,
            equal,
            kwargs=kw,
            hint=hint,
        ),
        case(
            "hidden: window 10, half progress, 12 straight steps: not stuck",
            (_straight(12),),
            False,
            equal,
            kwargs=dict(window=10, min_progress=0.5, step_m=0.005),
            hint=hint,
        ),
    ]
    for name in ("map0", "map3"):
        m = paper_map(name)
        p = rollout(m.workspace(), m.start_m, m.goal_m, FieldParams(1.0, 1e-5, 0.2))
        path = p.path_m[:-1] if p.reached else p.path_m  # the goal is appended, not stepped
        verdicts = [p.outcome is Outcome.STUCK and j == len(path) - 1 for j in range(len(path))]
        out.append(
            Case(
                f"hidden: the library's path on {name} ({p.outcome.value} after {p.n_steps} "
                f"steps), every prefix",
                lambda fn, path=path: [bool(fn(path[: j + 1], **kw)) for j in range(len(path))],
                lambda got, v=verdicts: _first_disagreement(got, v),
                hint,
            )
        )
    return out


def _first_disagreement(got, expected) -> str | None:
    if len(got) != len(expected):
        return f"expected {len(expected)} verdicts, got {len(got)}"
    for j, (g, e) in enumerate(zip(got, expected)):
        if g != e:
            return (
                f"after step {j} the planner says {'stuck' if e else 'not stuck'}, "
                f"yours says {'stuck' if g else 'not stuck'}"
            )
    return None


def check_is_stuck(fn, hidden: bool = False) -> Report:
    """Check ``is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005)``."""
    return run_check("is_stuck", fn, trap_cases(hidden), hidden=hidden)


# -------------------------------------------------------------------------------------------
# A path with the student's field
# -------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Walk:
    """A path stepped with the student's forces: its points and how it ended."""

    outcome: Outcome
    path_m: np.ndarray

    @property
    def length_m(self) -> float:
        return float(np.hypot(*np.diff(self.path_m, axis=0).T).sum())


def walk(
    attractive,
    repulsive,
    stuck,
    workspace,
    start_m,
    goal_m,
    params: FieldParams,
    settings: RolloutSettings = RolloutSettings(),
) -> Walk:
    """Step from the start along ``F/|F|`` with the student's forces until the goal is within
    one step ("reached"), ``stuck`` says so ("stuck"), the robot would enter an inflated
    obstacle ("collided") or the step budget runs out: :mod:`pbpf_lab.rollout`'s loop without
    its exact segment test, in plain Python.
    """
    obs = workspace.obstacles_m
    goal = np.asarray(goal_m, dtype=float)
    q = np.asarray(start_m, dtype=float)
    path = [q]
    step = settings.step_m
    for _ in range(settings.max_steps):
        if math.hypot(*(goal - q)) <= step:
            path.append(goal)
            return Walk(Outcome.REACHED, np.array(path))
        f = np.asarray(attractive(q, goal, params.ka), dtype=float) + np.asarray(
            repulsive(q, obs, params.kr, params.rho0_m, settings.robot_radius_m), dtype=float
        )
        n = math.hypot(*f)
        if not 0 < n < math.inf:
            return Walk(Outcome.STUCK, np.array(path))
        q = q + step * f / n
        if any(math.hypot(q[0] - x, q[1] - y) <= r + settings.robot_radius_m for x, y, r in obs):
            return Walk(Outcome.COLLIDED, np.array(path))
        path.append(q)
        if stuck(
            np.array(path),
            window=settings.trap_window,
            min_progress=settings.trap_progress,
            step_m=step,
        ):
            return Walk(Outcome.STUCK, np.array(path))
    return Walk(Outcome.OUT_OF_STEPS, np.array(path))


# -------------------------------------------------------------------------------------------
# Gains that reach the goal on map3
# -------------------------------------------------------------------------------------------


def map3_path(params: FieldParams):
    """The library's path on map3 (the paper's gene set: no via-point, no escape)."""
    m = paper_map("map3")
    return rollout(m.workspace(), m.start_m, m.goal_m, params)


def _reaching_path(p):
    """``(path, None)`` when gains ``p`` reach map3's goal, else ``(None, what is wrong)``."""
    if not isinstance(p, FieldParams):
        return None, f"expected a FieldParams(ka=..., kr=..., rho0_m=...), got {type(p).__name__}"
    r = map3_path(p)
    return (r, None) if r.reached else (None, f"the path ends {r.outcome.value}: {r.reason}")


def check_gains_reach(fn) -> Report:
    """``gains_for_map3()`` must return FieldParams with which map3's path reaches the goal."""

    def judge(p):
        return _reaching_path(p)[1]

    return run_check(
        "gains_for_map3 reaches the goal",
        fn,
        [
            Case(
                "map3, start to goal, no via-point",
                lambda f: f(),
                judge,
                "try FieldExplorer.for_map('map3'): keep kr/ka small enough that the gaps stay open "
                "and rho0 large enough that the robot turns before a wall",
            )
        ],
    )


def check_gains_beat_paper(fn) -> Report:
    """... and, for the last point, a path shorter than the paper's best on map3."""
    best = paper_map("map3").paper.best_m

    def judge(p):
        r, wrong = _reaching_path(p)
        if wrong:
            return wrong
        return (
            None
            if r.length_m < best
            else (f"expected shorter than the paper's {best} m, got {r.length_m:.3f} m")
        )

    return run_check(
        "gains_for_map3 beats the paper",
        fn,
        [
            Case(
                f"map3: a path shorter than the paper's best ({best} m)",
                lambda f: f(),
                judge,
                "only kr/ka and rho0 shape the path: lower kr/ka hugs the obstacles more tightly",
            )
        ],
    )
