"""Lab 3 (evolution), the instructor's side: the reference fitness and operators, the
mistakes the cases name, and the hidden cases.
"""

from __future__ import annotations

import numpy as np

from pbpf_lab.course import evolution as lab
from pbpf_lab.course.grading import Case, Spec, close
from pbpf_lab.field import FieldParams
from pbpf_lab.maps import paper_map
from pbpf_lab.rollout import rollout

from ._values import Lab

# -------------------------------------------------------------------------------------------
# path_length and fitness
# -------------------------------------------------------------------------------------------


def reference_path_length(path_m) -> float:
    """Eq. 11: the sum of the segments' lengths."""
    p = np.asarray(path_m, dtype=float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def _segments(path_m):
    p = np.asarray(path_m, dtype=float)
    return np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)


#: Each mistake of :data:`pbpf_lab.course.evolution.LENGTH_MISTAKES`.
LENGTH_MISTAKES = {
    "chord": lambda p: float(np.hypot(*(np.asarray(p, float)[-1] - np.asarray(p, float)[0]))),
    "squared": lambda p: float(np.sum(_segments(p) ** 2)),
    "mean": lambda p: float(np.mean(_segments(p))),
}


def reference_fitness(result, max_length_m) -> float:
    """The planner's penalised fitness (:func:`pbpf_lab.pbpf.fitness_function`)."""
    return result.length_m if result.reached else max_length_m + result.remaining_m


#: Each mistake of :data:`pbpf_lab.course.evolution.FITNESS_MISTAKES`.
FITNESS_MISTAKES = {
    "no_penalty": lambda r, m: r.length_m,
    "stuck_only": lambda r, m: m + r.remaining_m if r.outcome.value == "stuck" else r.length_m,
    "no_remaining": lambda r, m: r.length_m if r.reached else m,
    "plus_length": lambda r, m: r.length_m if r.reached else m + r.length_m,
}


def path_length_hidden() -> list[Spec]:
    """The library's stuck and reached paths, and a random walk."""
    cmp = close(atol=1e-12, rtol=1e-9)
    paths = []
    for name, p in (("map0", FieldParams(1.0, 1e-5, 0.2)), ("map3", FieldParams(1, 1e-6, 0.1))):
        m = paper_map(name)
        r = rollout(m.workspace(), m.start_m, m.goal_m, p)
        paths.append(
            (
                f"hidden: the library's {r.outcome.value} path on {name} ({r.n_steps} steps)",
                r.path_m,
            )
        )
    walk = np.cumsum(np.random.default_rng(77).normal(size=(50, 2)), axis=0)
    paths.append(("hidden: a random walk of 49 steps", walk))
    return [
        Spec(f"path_length/hidden/{k}", name, (p,), cmp, lab.HINT_LENGTH, lab.LENGTH_MISTAKES)
        for k, (name, p) in enumerate(paths)
    ]


#: The hidden fitness cases' genes: other maps, another collision and another exit.
FITNESS_HIDDEN_GENES = (
    ("map3", [2.0, 1e-4, 0.3, 1.3, 0.7], "hidden: map3"),
    ("map5", [1.0, 1e-5, 0.2, 0.9, 0.65], "hidden: map5"),
    ("map0", [0.5, 1e-7, 0.05, 0.98, 0.37], "hidden: map0 round the U"),
    ("map1", [1.0, 0.05, 0.4, 1.0, 0.6], "hidden: map1, a strong repulsion"),
    (
        "map0",
        [1.878985266, 7.7e-08, 0.035569939, 0.22313869, 0.994597263],
        "hidden: map0, short range",
    ),
)


def fitness_hidden() -> list[Spec]:
    """The library's paths on other maps and genes."""
    return lab.fitness_specs(FITNESS_HIDDEN_GENES, prefix="fitness/hidden")


# -------------------------------------------------------------------------------------------
# The operators
# -------------------------------------------------------------------------------------------


def reference_bacterial_mutation(
    bits,
    fit,
    fitness_fn,
    segments,
    rng,
    clones=4,
    rate=0.3,
    mutate=None,
    *,
    pick=np.argmin,
    keep=lambda new, old: new < old,
    from_original=False,
):
    """Bacterial mutation (Nawa and Furuhashi); ``pick``, ``keep`` and ``from_original``
    make the usual mistakes.
    """
    original = np.array(bits, dtype=np.uint8)
    best, best_fit = original.copy(), float(fit)
    for k in rng.permutation(len(segments)):
        parent = original if from_original else best
        trial = np.array([mutate(parent, segments[k], rate, rng) for _ in range(clones - 1)])
        values = np.asarray(fitness_fn(trial), dtype=float)
        j = int(pick(values))
        if keep(values[j], best_fit):
            best, best_fit = trial[j], float(values[j])
    return best, best_fit


#: Each mistake of :data:`pbpf_lab.course.evolution.BACTERIAL_MISTAKES`.
BACTERIAL_MISTAKES = {
    "worst": lambda *a, **kw: reference_bacterial_mutation(*a, **kw, pick=np.argmax),
    "worse": lambda *a, **kw: reference_bacterial_mutation(*a, **kw, keep=lambda n, o: True),
    "tie": lambda *a, **kw: reference_bacterial_mutation(*a, **kw, keep=lambda n, o: n <= o),
    "from_original": lambda *a, **kw: reference_bacterial_mutation(*a, **kw, from_original=True),
}


def bacterial_scripted_hidden() -> list[Spec]:
    """Scripted clones on four segments of other sizes, five clones."""
    sizes = (6, 5, 7, 6)
    segs = lab.segments_of(sizes)
    bits = np.array(
        [1, 1, 1, 0, 0, 0] + [0, 1, 0, 1, 0] + [1, 1, 1, 1, 1, 0, 0] + [0, 0, 0, 0, 0, 1],
        dtype=np.uint8,
    )
    patterns = {
        0: [[1, 1, 1, 1, 1, 1], [0, 0, 1, 0, 0, 0], [1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 0]],
        6: [[0, 0, 0, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 0, 1], [0, 1, 1, 1, 0]],
        11: [
            [1, 1, 1, 1, 1, 1, 1],
            [0, 0, 0, 0, 0, 0, 1],
            [1, 1, 0, 0, 0, 0, 0],
            [1, 1, 1, 1, 1, 1, 0],
        ],
        18: [[1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1, 1], [1, 1, 1, 0, 0, 0], [0, 1, 0, 0, 0, 1]],
    }
    return [
        Spec(
            "bacterial/scripted/hidden/0",
            "hidden: 4 segments, 5 clones whose mutations are known",
            (bits, segs, patterns, 5),
            lab.same_outcome,
            lab.HINT_BACTERIAL,
            lab.BACTERIAL_MISTAKES,
            probe=lab.probe_scripted,
        )
    ]


def mutate_hidden() -> list[Case]:
    """The properties of ``mutate_segment`` on another segment and rate."""
    bits = lab.random_bits(1, 24, np.random.default_rng(2025))[0]
    return _hidden(lab.mutate_cases_for(bits, slice(3, 9), 0.15))


def _hidden(cases: list[Case]) -> list[Case]:
    return [Case(f"hidden: {c.name}", c.call, c.judge, c.hint, c.diagnose, c.limits) for c in cases]


def bacterial_hidden(lab_: Lab) -> list[Case]:
    """The properties of ``bacterial_mutation`` on other segments, six clones, and the
    scripted hidden case.
    """
    return _hidden(lab.bacterial_property_cases((8, 5, 7, 4), 6, 12)) + lab_.hidden_cases(
        "bacterial"
    )


def gene_transfer_hidden() -> list[Case]:
    """The properties of ``gene_transfer`` on ten bacteria, other segments, 7 infections."""
    return _hidden(lab.gene_transfer_cases_for((4, 7, 5, 4), 10, 7, 100))


LAB = Lab(
    "04_lab_evolution",
    {
        "path_length": (
            lab.path_length_specs,
            path_length_hidden,
            reference_path_length,
            LENGTH_MISTAKES,
        ),
        "fitness": (lab.fitness_specs, fitness_hidden, reference_fitness, FITNESS_MISTAKES),
        "bacterial": (
            lab.bacterial_scripted_specs,
            bacterial_scripted_hidden,
            reference_bacterial_mutation,
            BACTERIAL_MISTAKES,
        ),
    },
)
