"""Lab 2, the potential field: the forces of eq. 4-5, the trap test, the trap of map0, gains
that reach the goal on map3.

The student writes:

- ``attractive_force(q_m, goal_m, ka)`` and ``repulsive_force(q_m, obstacles_m, kr, rho0_m,
  robot_radius_m)`` at one point: the expected forces are :func:`pbpf_lab.field.force_terms`'s
  (stored, :class:`~pbpf_lab.course.grading.Spec`).
- ``is_stuck(path_m, window, min_progress, step_m)``: the planner's trap test (net progress
  over the last ``window`` steps); checked on hand-made paths, every prefix of a path that
  slows down included (an off-by-one window fails there), and (hidden) against where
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

from ..field import FieldParams
from ..maps import paper_map
from ..rollout import Outcome, RolloutSettings, rollout
from . import shown_values
from .grading import Call, Case, Report, Spec, close, equal, run_check
from .limits import Limits, guarded

#: Time and memory of the student's code within one of the lab's experiments.
EXPERIMENT_LIMITS = Limits(seconds=120.0, memory_mb=2048)

#: The rollout settings of :func:`walk` unless told.
DEFAULT_ROLLOUT = RolloutSettings()

#: The planner's trap test: 20 steps, 25 % of their length, 5 mm steps.
TRAP = dict(window=20, min_progress=0.25, step_m=0.005)


HINT_ATTRACTIVE = (
    "F_att = -ka (q - q_f): it points from the robot to the goal and grows with distance"
)

#: The mistakes an attractive force is checked for (answers stored with each case's).
ATTRACTIVE_MISTAKES = (
    ("pushes", "the force points away from the goal: F_att = -ka (q - q_f), towards it"),
    ("half", "half the force: the gradient of ½ ka |q - q_f|² is ka (q - q_f), the ½ goes"),
    ("unit", "a unit direction: the attraction grows with the distance, -ka (q - q_f)"),
)


def attractive_specs() -> list[Spec]:
    """The shown cases of ``attractive_force``: single points."""
    cmp = close(atol=1e-12, rtol=1e-9)
    specs = [
        ("at (0, 0), goal (3, 4), ka = 2", (0.0, 0.0), (3.0, 4.0), 2.0),
        ("at the goal itself", (0.5, 0.5), (0.5, 0.5), 1.0),
        ("map0's start, its goal, ka = 1.765", (1.305, 0.653), (0.326, 0.653), 1.765),
    ]
    return [
        Spec(
            f"attractive/{k}",
            name,
            (np.array(q), np.array(goal), ka),
            cmp,
            HINT_ATTRACTIVE,
            ATTRACTIVE_MISTAKES,
        )
        for k, (name, q, goal, ka) in enumerate(specs)
    ]


def check_attractive_force(fn) -> Report:
    """Check ``attractive_force(q_m, goal_m, ka)`` (eq. 5's attraction) at single points."""
    values = shown_values()
    return run_check("attractive_force", fn, [s.case(values) for s in attractive_specs()])


HINT_REPULSIVE = (
    "F_rep = kr (1/ρ - 1/ρ0) / ρ² · (q - c)/|q - c| for ρ <= ρ0, else 0, with "
    "ρ = |q - c| - (r + robot radius): it pushes the robot away from the obstacle"
)

#: The mistakes a repulsive force is checked for.
REPULSIVE_MISTAKES = (
    ("attracts", "the force pulls towards the obstacle: it pushes away, along (q - c)/|q - c|"),
    ("no_robot", "ρ left out the robot's radius: ρ = |q - c| - (r + robot_radius_m)"),
    ("centre", "ρ measured to the obstacle's centre: to its inflated edge, |q - c| - (r + robot)"),
    ("not_unit", "the direction is not a unit vector: divide (q - c) by |q - c|"),
    ("one_over_rho", "1/ρ where eq. 5 has 1/ρ²: kr (1/ρ - 1/ρ0) / ρ²"),
    ("nearest", "only the nearest obstacle pushes: sum over every obstacle within ρ0"),
)


def repulsive_specs() -> list[Spec]:
    """The shown cases of ``repulsive_force``: points near one obstacle and in front of
    map0's U.
    """
    m0 = paper_map("map0").workspace().obstacles_m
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
        ("one obstacle, diagonally, robot radius 0", (0.87, 0.67), one, 1e-4, 0.2, 0.0),
        ("map0's nine obstacles, in front of the U", (1.0, 0.62), m0, 1e-5, 0.2, 0.03),
    ]
    return [
        Spec(
            f"repulsive/{k}",
            name,
            (np.array(q), np.array(obs), kr, rho0, rr),
            close(atol=1e-12, rtol=1e-7),
            HINT_REPULSIVE,
            REPULSIVE_MISTAKES,
        )
        for k, (name, q, obs, kr, rho0, rr) in enumerate(specs)
    ]


def check_repulsive_force(fn) -> Report:
    """Check ``repulsive_force(q_m, obstacles_m, kr, rho0_m, robot_radius_m)`` (eq. 5's
    repulsion, summed over obstacles) at single points in free space.
    """
    values = shown_values()
    return run_check("repulsive_force", fn, [s.case(values) for s in repulsive_specs()])


# -------------------------------------------------------------------------------------------
# The trap test
# -------------------------------------------------------------------------------------------


def straight_path(n, step=0.005, heading=0.0, start=(0.3, 0.3)):
    """``n`` steps of ``step`` m along ``heading`` (rad) from ``start``."""
    d = step * np.array([math.cos(heading), math.sin(heading)])
    return np.cumsum(np.vstack([start, np.tile(d, (n, 1))]), axis=0)


def zigzag_path(n, step=0.005):
    """Back and forth between two points one step apart: the two-step oscillation of a
    local minimum (``n`` steps).
    """
    pts = [np.array([0.5, 0.5]) + (k % 2) * np.array([step, 0.0]) for k in range(n + 1)]
    return np.array(pts)


def arc_path(n, radius=0.09, step=0.005):
    """Round an (inflated) obstacle: a tight turn that must not count as a trap."""
    a = step / radius
    return np.array(
        [[0.8 + radius * math.cos(a * k), 0.6 + radius * math.sin(a * k)] for k in range(n + 1)]
    )


def spiral_path(n, step=0.005):
    """Slow wandering in a shallow trap: circles of 1 cm radius."""
    a = step / 0.01
    return np.array(
        [[0.5 + 0.01 * math.cos(a * k), 0.5 + 0.01 * math.sin(a * k)] for k in range(n + 1)]
    )


def slowing_path(n_fast=25, n_slow=30, step=0.005, factor=0.9):
    """Full steps, then steps each ``factor`` times the last: the progress over the window
    falls through the trap's threshold at one step, which an off-by-one test misses.
    """
    steps = [step] * n_fast + [step * factor**k for k in range(1, n_slow + 1)]
    x = 0.3 + np.concatenate([[0.0], np.cumsum(steps)])
    return np.column_stack([x, np.full(len(x), 0.4)])


def probe_prefixes(fn, path, **kwargs) -> list[bool]:
    """The student's verdict on every prefix of ``path`` (one step, two steps, ...)."""
    return [bool(fn(path[: j + 1], **kwargs)) for j in range(len(path))]


HINT_TRAP = (
    "compare the displacement between the last point and the point `window` steps before "
    "it, p[-1] - p[-1 - window], with min_progress · window · step_m; fewer than `window` "
    "steps (len(p) - 1 < window): not stuck"
)

#: The mistakes a trap test is checked for.
TRAP_MISTAKES = (
    (
        "short_window",
        "the window is one step short: p[-window] is window - 1 steps back; "
        "compare p[-1] with p[-1 - window]",
    ),
    (
        "late",
        "with exactly `window` steps the test must already run: not stuck only while "
        "len(p) - 1 < window",
    ),
    ("long_window", "the window is one step long: compare p[-1] with p[-1 - window]"),
    ("from_start", "progress measured from the start: only the last `window` steps count"),
)

TRAP_ERRORS = (
    (
        "IndexError",
        "with fewer than `window` steps there is no p[-1 - window]: return False "
        "first, while len(p) - 1 < window",
    ),
)


def trap_specs() -> list[Spec]:
    """The shown cases of ``is_stuck``: hand-made paths, and every prefix of one that slows
    to a halt.
    """
    kw = dict(TRAP)
    paths = [
        ("a straight path of 40 steps: not stuck", straight_path(40)),
        ("40 steps back and forth between two points: stuck", zigzag_path(40)),
        ("a turn round an obstacle (9 cm radius): not stuck", arc_path(30)),
        ("only 10 steps so far (shorter than the window): not stuck", zigzag_path(10)),
        ("exactly 20 steps back and forth (the window): stuck", zigzag_path(20)),
        ("19 steps back and forth (one short of the window): not stuck", zigzag_path(19)),
    ]
    out = [
        Spec(f"trap/{k}", name, (p,), equal, HINT_TRAP, TRAP_MISTAKES, kw, errors=TRAP_ERRORS)
        for k, (name, p) in enumerate(paths)
    ]
    out.append(
        Spec(
            f"trap/{len(paths)}",
            "every step of a path that slows to a halt: stuck from the step the planner says",
            (slowing_path(),),
            first_disagreement,
            HINT_TRAP,
            TRAP_MISTAKES,
            kw,
            errors=TRAP_ERRORS,
            probe=probe_prefixes,
        )
    )
    return out


def first_disagreement(got, expected) -> str | None:
    """Compare two lists of verdicts, one per step: the first step where they differ."""
    if len(got) != len(expected):
        return f"expected {len(expected)} verdicts, got {len(got)}"
    for j, (g, e) in enumerate(zip(got, expected, strict=True)):
        if bool(g) != bool(e):
            return (
                f"after step {j} the planner says {'stuck' if e else 'not stuck'}, "
                f"yours says {'stuck' if g else 'not stuck'}"
            )
    return None


def check_is_stuck(fn) -> Report:
    """Check ``is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005)``."""
    values = shown_values()
    return run_check("is_stuck", fn, [s.case(values) for s in trap_specs()])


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
        """The path's length, m."""
        return float(np.hypot(*np.diff(self.path_m, axis=0).T).sum())


def walk(
    attractive,
    repulsive,
    stuck,
    workspace,
    start_m,
    goal_m,
    params: FieldParams,
    settings: RolloutSettings = DEFAULT_ROLLOUT,
) -> Walk:
    """Step from the start along ``F/|F|`` with the student's forces until the goal is within
    one step ("reached"), ``stuck`` says so ("stuck"), the robot would enter an inflated
    obstacle ("collided") or the step budget runs out: :mod:`pbpf_lab.rollout`'s loop without
    its exact segment test, in plain Python.
    """
    with guarded("forces or trap test", EXPERIMENT_LIMITS):
        return _walk(attractive, repulsive, stuck, workspace, start_m, goal_m, params, settings)


def _walk(attractive, repulsive, stuck, workspace, start_m, goal_m, params, settings) -> Walk:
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


def probe_gains(fn) -> dict:
    """What ``gains_for_map3()`` returned, as plain data: its gains, or its type."""
    p = fn()
    if not isinstance(p, FieldParams):
        return {"type": type(p).__name__}
    return {"type": "FieldParams", "ka": p.ka, "kr": p.kr, "rho0_m": p.rho0_m}


def _reaching_path(p):
    """``(path, None)`` when gains ``p`` (:func:`probe_gains`'s) reach map3's goal, else
    ``(None, what is wrong)``.
    """
    if not isinstance(p, dict) or p.get("type") != "FieldParams":
        what = p.get("type") if isinstance(p, dict) else type(p).__name__
        return None, f"expected a FieldParams(ka=..., kr=..., rho0_m=...), got {what}"
    try:
        params = FieldParams(float(p["ka"]), float(p["kr"]), float(p["rho0_m"]))
    except (KeyError, TypeError, ValueError) as exc:
        return None, f"the gains cannot be used: {exc}"
    r = map3_path(params)
    return (r, None) if r.reached else (None, f"the path ends {r.outcome.value}: {r.reason}")


def gains_reach_cases() -> list[Case]:
    """``gains_for_map3()`` must return FieldParams with which map3's path reaches the goal."""
    return [
        Case(
            "map3, start to goal, no via-point",
            Call(probe_gains),
            lambda p: _reaching_path(p)[1],
            "try FieldExplorer.for_map('map3'): keep kr/ka small enough that the gaps stay open "
            "and rho0 large enough that the robot turns before a wall",
        )
    ]


def check_gains_reach(fn) -> Report:
    """Check that ``gains_for_map3()`` reaches map3's goal."""
    return run_check("gains_for_map3 reaches the goal", fn, gains_reach_cases())


def gains_short_cases() -> list[Case]:
    """... and, for the last point, a path shorter than the paper's best on map3."""
    best = paper_map("map3").paper.best_m

    def judge(p):
        r, wrong = _reaching_path(p)
        if wrong:
            return wrong
        if r.length_m < best:
            return None
        return f"expected shorter than the paper's {best} m, got {r.length_m:.3f} m"

    return [
        Case(
            f"map3: a path shorter than the paper's best ({best} m)",
            Call(probe_gains),
            judge,
            "only kr/ka and rho0 shape the path: lower kr/ka hugs the obstacles more tightly",
        )
    ]


def check_gains_beat_paper(fn) -> Report:
    """Check that ``gains_for_map3()``'s path on map3 is shorter than the paper's best."""
    return run_check("gains_for_map3 beats the paper", fn, gains_short_cases())
