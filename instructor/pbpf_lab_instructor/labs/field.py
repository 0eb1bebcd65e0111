"""Lab 2 (the potential field), the instructor's side: the reference forces and trap test,
the mistakes the cases name, and the hidden cases.
"""

from __future__ import annotations

import math

import numpy as np

from pbpf_lab.course import field as lab
from pbpf_lab.course.grading import Spec, close, equal
from pbpf_lab.field import FieldParams, force_terms
from pbpf_lab.maps import paper_map
from pbpf_lab.rollout import rollout

from ._values import Lab

# -------------------------------------------------------------------------------------------
# The forces
# -------------------------------------------------------------------------------------------


def reference_attractive(q_m, goal_m, ka) -> np.ndarray:
    """The library's attraction (eq. 5) at ``q_m``."""
    return force_terms(np.asarray(q_m), [], np.asarray(goal_m), FieldParams(ka=ka, kr=0.0))[0]


def reference_repulsive(q_m, obstacles_m, kr, rho0_m, robot_radius_m) -> np.ndarray:
    """The library's repulsion (eq. 5, summed over obstacles) at ``q_m``."""
    params = FieldParams(ka=1.0, kr=kr, rho0_m=rho0_m)
    return force_terms(np.asarray(q_m), obstacles_m, np.zeros(2), params, robot_radius_m)[1]


#: Each mistake of :data:`pbpf_lab.course.field.ATTRACTIVE_MISTAKES`.
ATTRACTIVE_MISTAKES = {
    "pushes": lambda q, g, ka: ka * (np.asarray(q, float) - np.asarray(g, float)),
    "half": lambda q, g, ka: -0.5 * ka * (np.asarray(q, float) - np.asarray(g, float)),
    "unit": lambda q, g, ka: (
        -ka * (np.asarray(q, float) - g) / np.hypot(*(np.asarray(q, float) - g))
    ),
}


def repulsive_variant(
    q_m,
    obstacles_m,
    kr,
    rho0_m,
    robot_radius_m,
    *,
    sign: float = 1.0,
    inflate: float = 1.0,
    edge: bool = True,
    unit: bool = True,
    power: int = 2,
    nearest: bool = False,
) -> np.ndarray:
    """The repulsion written as a student does, with one of the usual mistakes."""
    q = np.asarray(q_m, dtype=float)
    terms = []
    for cx, cy, r in np.asarray(obstacles_m, dtype=float).reshape(-1, 3):
        d = q - (cx, cy)
        dist = math.hypot(*d)
        rho = dist - ((r + inflate * robot_radius_m) if edge else 0.0)
        if rho <= rho0_m:
            direction = d / dist if unit else d
            terms.append((rho, kr * (1 / rho - 1 / rho0_m) / rho**power * direction))
    if not terms:
        return np.zeros(2)
    if nearest:
        terms = [min(terms, key=lambda t: t[0])]
    return sign * np.sum([f for _, f in terms], axis=0)


#: Each mistake of :data:`pbpf_lab.course.field.REPULSIVE_MISTAKES`.
REPULSIVE_MISTAKES = {
    "attracts": lambda *a: repulsive_variant(*a, sign=-1.0),
    "no_robot": lambda *a: repulsive_variant(*a, inflate=0.0),
    "centre": lambda *a: repulsive_variant(*a, edge=False),
    "not_unit": lambda *a: repulsive_variant(*a, unit=False),
    "one_over_rho": lambda *a: repulsive_variant(*a, power=1),
    "nearest": lambda *a: repulsive_variant(*a, nearest=True),
}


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


def attractive_hidden() -> list[Spec]:
    """Random points, goals and gains."""
    rng = np.random.default_rng(42)
    return [
        Spec(
            f"attractive/hidden/{i}",
            f"hidden: random point {i}",
            (rng.uniform(0, 1.7, 2), rng.uniform(0, 1.3, 2), float(10 ** rng.uniform(-1, 1))),
            close(atol=1e-12, rtol=1e-9),
            lab.HINT_ATTRACTIVE,
            lab.ATTRACTIVE_MISTAKES,
        )
        for i in range(5)
    ]


def repulsive_hidden() -> list[Spec]:
    """Random points near map0's and map3's obstacles and in free space, random gains."""
    rng = np.random.default_rng(1234)
    m0 = paper_map("map0").workspace().obstacles_m
    specs = []
    for i, q in enumerate(_near_points(m0, 0.03, rng, 4) + _free_points(m0, 0.03, rng, 2)):
        kr, rho0 = float(10 ** rng.uniform(-7, -2)), float(rng.uniform(0.05, 0.4))
        specs.append((f"hidden: map0, point {i}", q, m0, kr, rho0, 0.03))
    m3 = paper_map("map3").workspace().obstacles_m
    for i, q in enumerate(_near_points(m3, 0.05, rng, 2)):
        specs.append((f"hidden: map3, robot radius 5 cm, point {i}", q, m3, 1e-4, 0.15, 0.05))
    return [
        Spec(
            f"repulsive/hidden/{k}",
            name,
            (np.array(q), np.array(obs), kr, rho0, rr),
            close(atol=1e-12, rtol=1e-7),
            lab.HINT_REPULSIVE,
            lab.REPULSIVE_MISTAKES,
        )
        for k, (name, q, obs, kr, rho0, rr) in enumerate(specs)
    ]


# -------------------------------------------------------------------------------------------
# The trap test
# -------------------------------------------------------------------------------------------


def trap_variant(path_m, window=20, min_progress=0.25, step_m=0.005, *, back=0, late=False):
    """The trap test looking ``window + back`` steps back (``back`` -1: one short), or
    starting one step late (``late``: only once more than ``window`` steps were taken).
    """
    p = np.asarray(path_m, dtype=float)
    n = len(p) - 1
    if n < window or (late and n == window):
        return False
    return math.hypot(*(p[-1] - p[-1 - window - back])) < min_progress * window * step_m


def reference_is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005) -> bool:
    """The planner's trap test (:mod:`pbpf_lab.rollout`)."""
    return trap_variant(path_m, window, min_progress, step_m)


def _from_start(path_m, window=20, min_progress=0.25, step_m=0.005):
    p = np.asarray(path_m, dtype=float)
    if len(p) - 1 < window:
        return False
    return math.hypot(*(p[-1] - p[0])) < min_progress * window * step_m


def _short_window(path_m, window=20, min_progress=0.25, step_m=0.005):
    p = np.asarray(path_m, dtype=float)
    if len(p) < window:
        return False
    return math.hypot(*(p[-1] - p[-window])) < min_progress * window * step_m


#: Each mistake of :data:`pbpf_lab.course.field.TRAP_MISTAKES`.
TRAP_MISTAKES = {
    "short_window": _short_window,
    "long_window": lambda p, **kw: len(p) - 2 >= kw["window"] and trap_variant(p, back=1, **kw),
    "late": lambda p, **kw: trap_variant(p, late=True, **kw),
    "from_start": _from_start,
}


def library_paths() -> list[tuple[str, np.ndarray, bool]]:
    """The library's paths on map0 (stuck in the U) and map3 (reached): ``(name, the
    stepped points, whether the planner declared it stuck at its last point)``.
    """
    out = []
    for name in ("map0", "map3"):
        m = paper_map(name)
        p = rollout(m.workspace(), m.start_m, m.goal_m, FieldParams(1.0, 1e-5, 0.2))
        path = p.path_m[:-1] if p.reached else p.path_m  # the goal is appended, not stepped
        label = f"the library's path on {name} ({p.outcome.value} after {p.n_steps} steps)"
        out.append((label, path, p.outcome.value == "stuck"))
    return out


def trap_hidden() -> list[Spec]:
    """Circling, stalling after progress, another window, and every prefix of the library's
    own paths (each judged as the planner judged it).
    """
    kw = dict(lab.TRAP)
    stall = np.vstack(
        [lab.straight_path(30), lab.straight_path(30)[-1] + lab.zigzag_path(25)[1:] - [0.5, 0.5]]
    )
    plain = [
        ("hidden: circling 1 cm round a point: stuck", lab.spiral_path(60), kw),
        ("hidden: straight, then back and forth for 25 steps: stuck", stall, kw),
        (
            "hidden: window 10, half progress, 12 straight steps: not stuck",
            lab.straight_path(12),
            dict(window=10, min_progress=0.5, step_m=0.005),
        ),
    ]
    out = [
        Spec(
            f"trap/hidden/{k}",
            name,
            (p,),
            equal,
            lab.HINT_TRAP,
            lab.TRAP_MISTAKES,
            kwargs,
            errors=lab.TRAP_ERRORS,
        )
        for k, (name, p, kwargs) in enumerate(plain)
    ]
    for k, (name, path, _) in enumerate(library_paths()):
        out.append(
            Spec(
                f"trap/hidden/library/{k}",
                f"hidden: {name}, every prefix",
                (path,),
                lab.first_disagreement,
                lab.HINT_TRAP,
                lab.TRAP_MISTAKES,
                kw,
                errors=lab.TRAP_ERRORS,
                probe=lab.probe_prefixes,
            )
        )
    return out


LAB = Lab(
    "03_lab_field",
    {
        "attractive": (
            lab.attractive_specs,
            attractive_hidden,
            reference_attractive,
            ATTRACTIVE_MISTAKES,
        ),
        "repulsive": (
            lab.repulsive_specs,
            repulsive_hidden,
            reference_repulsive,
            REPULSIVE_MISTAKES,
        ),
        "trap": (lab.trap_specs, trap_hidden, reference_is_stuck, TRAP_MISTAKES),
    },
)
