"""Lab 3, evolution: the fitness (eq. 11), bacterial mutation and gene transfer (the
operators of Nawa and Furuhashi's bacterial evolutionary algorithm), run on a map.

The student writes:

- ``path_length(path_m)``: eq. 11, against the length the library's rollout reports.
- ``fitness(result, max_length_m)``: the planner's penalised fitness, against
  :func:`pbpf_lab.pbpf.fitness_function`.
- ``mutate_segment(bits, segment, rate, rng)``, ``bacterial_mutation(bits, fit, fitness_fn,
  segments, rng, clones, rate, mutate)`` and ``gene_transfer(population, fit, fitness_fn,
  segments, rng, infections)``: operators on bit chromosomes, random by nature, so their
  checks are properties every right answer has and the usual wrong ones lack (a mutation
  never worsens a bacterium; a tie keeps the bacterium's own segment; gene transfer writes
  whole segments of the better half into the worse half only; ...), on toy fitness functions
  whose optimum is known.

:func:`run_bea` then evolves the planner's genes (:class:`~pbpf_lab.pbpf.PBPFSettings`'s
``via`` set) on a map with the student's operators and fitness, run after run, for comparison
with the library's PBGA (:func:`pbpf_lab.experiment.run_experiment`), the paper's Table 2 and
the optimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..maps import paper_map
from ..pbpf import PBPFSettings, path_of
from . import shown_values
from .grading import Call, Case, Report, Spec, close, run_check, show_value
from .limits import Limits, guarded

#: The planner's settings the lab's runs use unless told.
DEFAULT_SETTINGS = PBPFSettings()

#: Time and memory of the student's code within one run of :func:`run_bea`.
EXPERIMENT_LIMITS = Limits(seconds=300.0, memory_mb=2048)

# -------------------------------------------------------------------------------------------
# The fitness
# -------------------------------------------------------------------------------------------

HINT_LENGTH = "S = Σ ||q_{i+1} - q_i||: the sum of the segments' lengths, not start to end"

#: The mistakes a path length is checked for.
LENGTH_MISTAKES = (
    ("chord", "that is the straight line from start to end: sum the segments' lengths"),
    (
        "squared",
        "the segments' squared lengths were summed: take each one's square root "
        "(np.hypot) before summing",
    ),
    ("mean", "that is the mean segment: the length is their sum"),
)


def path_length_specs() -> list[Spec]:
    """The shown cases of ``path_length``: hand-made paths."""
    cmp = close(atol=1e-12, rtol=1e-9)
    paths = [
        ("a 3-4-5 triangle's two legs", [[0, 0], [3, 0], [3, 4]]),
        ("one point: no length", [[0.5, 0.5]]),
        ("there and back again", [[0, 0], [1, 0], [0, 0]]),
    ]
    return [
        Spec(
            f"path_length/{k}", name, (np.array(p, dtype=float),), cmp, HINT_LENGTH, LENGTH_MISTAKES
        )
        for k, (name, p) in enumerate(paths)
    ]


def check_path_length(fn) -> Report:
    """Check ``path_length(path_m)`` (eq. 11) on hand-made paths."""
    values = shown_values()
    return run_check("path_length", fn, [s.case(values) for s in path_length_specs()])


HINT_FITNESS = (
    "reached: the length; any other outcome (stuck, collided, left the workspace, out of "
    "steps): max_length_m plus the distance still left to the goal (result.remaining_m)"
)

#: The mistakes a fitness is checked for.
FITNESS_MISTAKES = (
    (
        "stuck_only",
        "only a stuck path is penalised: every outcome but reached (collided, "
        "left the workspace, out of steps) scores max_length_m + remaining_m",
    ),
    (
        "no_penalty",
        "no penalty: a short path that fails beats every path that reaches the "
        "goal; any outcome but reached scores max_length_m + remaining_m",
    ),
    (
        "no_remaining",
        "every failure scores the same: add the distance still left to the "
        "goal (result.remaining_m), so failures rank by how close they got",
    ),
    (
        "plus_length",
        "a failure scores max_length_m plus what is left to the goal "
        "(result.remaining_m), not plus the length it travelled",
    ),
)

#: Genes (ka, kr, rho0, via x, via y) of the fitness cases, by what they show.
FITNESS_GENES = (
    ("map4", [1.0, 1e-6, 0.1, 0.8, 0.9], "a field that reaches the goal"),
    ("map0", [1.0, 1e-5, 0.2, 0.6, 0.6], "a field stuck in map0's U"),
    (
        "map0",
        [4.282596012, 1e-09, 0.345813625, 0.247019805, 0.902620991],
        "a field that runs into an obstacle",
    ),
    (
        "map4",
        [0.23019208, 0.007938544, 0.3839255, 0.394322589, 0.819967532],
        "a field that pushes the robot out of the workspace",
    ),
)


def fitness_specs(genes=FITNESS_GENES, prefix: str = "fitness") -> list[Spec]:
    """Cases of ``fitness``: the library's paths for ``genes``, one per outcome."""
    settings = PBPFSettings()
    out = []
    for k, (name, g, what) in enumerate(genes):
        m = paper_map(name)
        result = path_of(m.workspace(), m.start_m, m.goal_m, np.array(g, dtype=float), settings)
        out.append(
            Spec(
                f"{prefix}/{k}",
                f"{what} ({result.outcome.value})",
                (result, settings.rollout.max_length_m),
                close(atol=1e-9, rtol=1e-9),
                HINT_FITNESS,
                FITNESS_MISTAKES,
            )
        )
    return out


def check_fitness(fn) -> Report:
    """Check ``fitness(result, max_length_m)`` against the planner's fitness."""
    values = shown_values()
    return run_check("fitness", fn, [s.case(values) for s in fitness_specs()])


# -------------------------------------------------------------------------------------------
# The operators: properties every right answer has, on toy fitness functions
# -------------------------------------------------------------------------------------------


def random_bits(rows, n_bits, rng, p=0.5):
    """``rows`` chromosomes of ``n_bits`` random bits (each 1 with probability ``p``)."""
    return (rng.random((rows, n_bits)) < p).astype(np.uint8)


def segments_of(sizes) -> list[slice]:
    """Consecutive segments of the given sizes."""
    out, start = [], 0
    for s in sizes:
        out.append(slice(start, start + s))
        start += s
    return out


def ones(chromosomes) -> np.ndarray:
    """A toy fitness: the number of ones of each chromosome (minimised: all zeros is best)."""
    return np.asarray(chromosomes).reshape(len(chromosomes), -1).sum(axis=1).astype(float)


def first_segment_ones(chromosomes) -> np.ndarray:
    """A toy fitness that only the first 8 bits decide."""
    return np.asarray(chromosomes)[:, :8].sum(axis=1).astype(float)


#: The toy fitness functions the checks pass, by name (a probe names them: data).
TOY_FITNESS = {"ones": ones, "first_segment_ones": first_segment_ones}


def flip_one(bits, segment: slice, rate: float, rng) -> np.ndarray:
    """The mutation the checks of ``bacterial_mutation`` pass in: a copy with exactly one
    bit of ``segment`` flipped (``rate`` unused). A mutation, but not the lab's.
    """
    out = np.array(bits, dtype=np.uint8)
    out[segment.start + int(rng.integers(segment.stop - segment.start))] ^= 1
    return out


def probe_mutate(fn, bits, segment, rate, seeds) -> list:
    """``(the input after the call, the answer)`` of ``fn`` on a copy of ``bits``, per seed."""
    out = []
    for seed in seeds:
        b = np.array(bits, dtype=np.uint8)
        got = np.asarray(fn(b, segment, rate, np.random.default_rng(seed)))
        out.append((b, got))
    return out


def probe_flip_fraction(fn, bits, segment, rate, calls, seed) -> float:
    """The fraction of ``segment``'s bits that ``fn`` flips, over ``calls`` calls, each on a
    fresh copy of ``bits`` (so that a mutation in place is judged by its own case only).
    """
    g = np.random.default_rng(seed)
    b0 = np.array(bits, dtype=np.uint8)
    flipped = [
        np.mean(np.asarray(fn(b0.copy(), segment, rate, g))[segment] != b0[segment])
        for _ in range(int(calls))
    ]
    return float(np.mean(flipped))


def mutate_cases_for(bits, seg, rate) -> list[Case]:
    """The properties of ``mutate_segment`` on ``bits`` and segment ``seg``."""
    inside = np.zeros(len(bits), bool)
    inside[seg] = True
    n = seg.stop - seg.start
    expected = rate + (1 - rate) ** n / n  # the forced flip adds a little

    def only_inside(rs):
        for _, o in rs:
            changed = np.flatnonzero((o != bits) & ~inside) if o.shape == bits.shape else [0]
            if len(changed):
                return f"bit {int(changed[0])} changed, outside the segment"
        return None

    def fraction_hint(attempt) -> str | None:
        if attempt.kind != "answer":
            return None
        got = float(attempt.value)
        if abs(got - (1 - rate)) < 0.02:
            return "bits flip with probability 1 - rate: flip where rng.random(n) < rate"
        if abs(got - 1 / n) < 0.01:
            return "exactly one bit flips: flip each bit with probability rate (at least one)"
        if abs(got - 1.0) < 0.01:
            return "every bit flips: flip each with probability rate"
        return None

    return [
        Case(
            "leaves the bits it was given unchanged (returns a new array)",
            Call(probe_mutate, (bits, seg, rate, (0,))),
            lambda rs: None if np.array_equal(rs[0][0], bits) else "the input array was modified",
            "work on a copy: out = np.array(bits), then flip bits of out",
        ),
        Case(
            f"changes only bits inside the segment {seg.start}:{seg.stop}",
            Call(probe_mutate, (bits, seg, rate, tuple(range(20)))),
            only_inside,
            "flip bits only in bits[segment]",
        ),
        Case(
            "flips at least one bit, even with rate 0",
            Call(probe_mutate, (bits, seg, 0.0, tuple(range(10)))),
            lambda rs: next(
                (
                    "no bit changed: a clone identical to its parent is a wasted test"
                    for _, o in rs
                    if np.array_equal(o, bits)
                ),
                None,
            ),
            "if no bit came up for flipping, flip one bit of the segment chosen at random",
        ),
        Case(
            "rate 1 flips every bit of the segment",
            Call(probe_mutate, (bits, seg, 1.0, (0,))),
            lambda rs: (
                None
                if np.array_equal(rs[0][1][seg], 1 - bits[seg])
                else f"expected {(1 - bits[seg]).tolist()}, got {rs[0][1][seg].tolist()}"
            ),
            "each bit flips with probability rate: rng.random(n) < rate",
        ),
        Case(
            f"over 2000 calls, about {rate:.0%} of the segment's bits flip",
            Call(probe_flip_fraction, (bits, seg, rate, 2000, 5)),
            lambda got: (
                None
                if abs(got - expected) < 0.02
                else f"expected a fraction of {expected:.3f}, got {got:.3f}"
            ),
            "flip each bit independently with probability rate (not exactly one bit, not all)",
            fraction_hint,
        ),
    ]


def mutate_cases() -> list[Case]:
    """The shown cases of ``mutate_segment``: properties on a 24-bit chromosome."""
    bits = random_bits(1, 24, np.random.default_rng(2024))[0]
    return mutate_cases_for(bits, slice(8, 20), 0.3)


def check_mutate_segment(fn) -> Report:
    """Properties of ``mutate_segment(bits, segment, rate, rng)``."""
    return run_check("mutate_segment", fn, mutate_cases())


def probe_bacterial(fn, bits, fitness, segments, seeds, clones=4, rate=0.3) -> list:
    """``(the input after the call, the bits returned, the fitness returned)`` of ``fn``
    per seed, with the toy fitness named ``fitness`` and the checks' mutation
    (:func:`flip_one`).
    """
    f = TOY_FITNESS[fitness]
    out = []
    for seed in seeds:
        b = np.array(bits, dtype=np.uint8)
        fit = float(f(b[None])[0])
        nb, nf = fn(
            b,
            fit,
            f,
            segments,
            np.random.default_rng(seed),
            clones=clones,
            rate=rate,
            mutate=flip_one,
        )
        out.append((b, np.asarray(nb), float(nf)))
    return out


class Scripted:
    """A mutation that writes the next of the given patterns into the segment: the checks
    then know every clone, so they know what the bacterium must become.
    """

    def __init__(self, patterns: dict):
        self.patterns = {
            int(k): [np.asarray(p, dtype=np.uint8) for p in v] for k, v in patterns.items()
        }
        self.calls: dict[int, int] = {}

    def __call__(self, bits, segment, rate, rng):
        """The bits with the segment's next pattern written in."""
        k = self.calls.get(segment.start, 0)
        self.calls[segment.start] = k + 1
        out = np.array(bits, dtype=np.uint8)
        todo = self.patterns[segment.start]
        out[segment] = todo[k % len(todo)]
        return out


def probe_scripted(fn, bits, segments, patterns, clones) -> tuple:
    """``(the input after the call, the bits returned, the fitness returned, the mutate
    calls per segment)`` of ``fn`` with the :class:`Scripted` mutation and the fitness
    :func:`ones`.
    """
    b = np.array(bits, dtype=np.uint8)
    mutate = Scripted(patterns)
    nb, nf = fn(
        b,
        float(ones(b[None])[0]),
        ones,
        segments,
        np.random.default_rng(0),
        clones=clones,
        rate=0.3,
        mutate=mutate,
    )
    return b, np.asarray(nb), float(nf), sorted(mutate.calls.items())


def same_outcome(got, expected) -> str | None:
    """Compare two :func:`probe_scripted` results."""
    (b, out, f, calls), (b0, out0, f0, calls0) = got, expected
    if not np.array_equal(b, b0):
        return "the bits passed in were modified: work on a copy"
    if [tuple(c) for c in calls] != [tuple(c) for c in calls0]:
        return (
            f"mutate called {sum(n for _, n in calls)} times, expected {sum(n for _, n in calls0)}"
        )
    if np.shape(out) != np.shape(out0) or not np.array_equal(out, out0):
        return f"expected the bacterium {np.asarray(out0).tolist()}, got {np.asarray(out).tolist()}"
    if f != f0:
        return f"expected its fitness {f0:g}, got {f:g}"
    return None


HINT_BACTERIAL = (
    "for each segment: mutate clones-1 copies of the bacterium as it is now, evaluate them "
    "together, and keep the best clone only if it is strictly better"
)

#: The mistakes a bacterial mutation is checked for.
BACTERIAL_MISTAKES = (
    (
        "worst",
        "the worst clone (argmax) was kept when it was better: keep the best clone "
        "(np.argmin of the fitness, which is minimised)",
    ),
    (
        "worse",
        "a clone replaced the bacterium though it was worse: keep it only if it is strictly better",
    ),
    (
        "tie",
        "a clone as good as the bacterium replaced it: on a tie keep the bacterium's own "
        "segment (strictly better only)",
    ),
    (
        "from_original",
        "each segment's clones were made from the bacterium passed in, so the "
        "segments improved before were lost: mutate the current best",
    ),
)


def bacterial_scripted_specs() -> list[Spec]:
    """Shown deterministic cases of ``bacterial_mutation``: scripted clones per segment."""
    bits = np.array(
        [1, 1, 1, 1, 0, 0, 0, 0] + [1, 1, 0, 0, 0, 0, 0, 0] + [0, 1, 0, 0, 0, 0, 0, 0],
        dtype=np.uint8,
    )
    patterns = {
        # segment 0 (4 ones): one clone better (1 one), two worse: keep the better one.
        0: [[1, 0, 0, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 1, 1, 0]],
        # segment 1 (2 ones): a clone as good (2 ones, other bits), two worse: keep its own.
        8: [[0, 0, 0, 0, 0, 0, 1, 1], [1, 1, 1, 0, 0, 0, 0, 0], [1, 1, 1, 1, 0, 0, 0, 0]],
        # segment 2 (1 one): every clone better (0 ones) or the same: keep a better one.
        16: [[0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 0]],
    }
    return [
        Spec(
            "bacterial/scripted/0",
            "3 segments, 4 clones whose mutations are known: the best clone wins, only if better",
            (bits, segments_of((8, 8, 8)), patterns, 4),
            same_outcome,
            HINT_BACTERIAL,
            BACTERIAL_MISTAKES,
            probe=probe_scripted,
        )
    ]


def _consistent(before, after_input, out, f_new, f_true, what: str):
    """What every operator must do: answer in the input's shape, leave the input as it was,
    and return the fitness of what it returns.
    """
    if out.shape != before.shape:
        return f"expected {what} of shape {before.shape}, got {out.shape}"
    if not np.array_equal(before, after_input):
        return f"the {what} passed in was modified: work on a copy"
    if not np.allclose(np.ravel(f_new), np.ravel(f_true)):
        return (
            f"the fitness returned ({show_value(np.ravel(f_new))}) is not that of the "
            f"{what} returned ({show_value(np.ravel(f_true))})"
        )
    return None


def bacterial_property_cases(sizes, clones, seed) -> list[Case]:
    """Properties of ``bacterial_mutation`` with random clones (the checks' mutation)."""
    segs = segments_of(sizes)
    nb = sum(sizes)
    rng = np.random.default_rng(seed)
    start = random_bits(1, nb, rng)[0]
    firsts = random_bits(5, nb, rng)

    def never_worse(rs):
        for after, out, f_new in rs:
            wrong = _consistent(
                start, after, out, f_new, ones(out[None]) if out.ndim == 1 else out, "bits"
            )
            if wrong:
                return wrong
            if f_new > ones(start[None])[0]:
                return f"the fitness rose from {ones(start[None])[0]:g} to {f_new:g}"
        return None

    return [
        Case(
            "never worse, and the fitness returned is the bits' own",
            Call(probe_bacterial, (start, "ones", segs, tuple(range(10)), clones)),
            never_worse,
            "the unmutated bacterium competes too: a segment changes only when a mutated "
            "clone is strictly better",
        ),
        Case(
            "a bacterium already at the optimum stays there",
            Call(probe_bacterial, (np.zeros(nb, np.uint8), "ones", segs, (0,), clones)),
            lambda rs: (
                None if rs[0][2] == 0 else f"expected fitness 0 (all zeros), got {rs[0][2]:g}"
            ),
            "keep the bacterium's own segment unless a mutated clone beats it",
        ),
        Case(
            "from all ones, every segment improves (each clone flips a bit)",
            Call(probe_bacterial, (np.ones(nb, np.uint8), "ones", segs, (0,), clones)),
            lambda rs: (
                None
                if rs[0][2] <= nb - len(sizes)
                else f"expected a fitness of at most {nb - len(sizes)}, got {rs[0][2]:g}"
            ),
            "mutate every segment in turn, in all clones but one",
        ),
        Case(
            "a fitness only the first segment decides: the others stay as they were",
            Call(probe_bacterial_each, (firsts, "first_segment_ones", segs, clones)),
            lambda rs: next(
                (
                    f"bits {segs[1].start}-{nb - 1} changed though no clone was better there"
                    for b0, (_, o, _) in zip(firsts, rs, strict=True)
                    if o.shape != b0.shape
                    or not np.array_equal(b0[segs[1].start :], o[segs[1].start :])
                ),
                None,
            ),
            "on a tie the bacterium keeps its own segment",
        ),
    ]


def probe_bacterial_each(fn, starts, fitness, segments, clones) -> list:
    """:func:`probe_bacterial` on each of ``starts`` (seed k for the k-th)."""
    return [
        probe_bacterial(fn, b, fitness, segments, (k,), clones)[0] for k, b in enumerate(starts)
    ]


def bacterial_cases() -> list[Case]:
    """The shown cases of ``bacterial_mutation``."""
    values = shown_values()
    return bacterial_property_cases((8, 8, 8), 4, 11) + [
        s.case(values) for s in bacterial_scripted_specs()
    ]


def check_bacterial_mutation(fn) -> Report:
    """Properties of ``bacterial_mutation(bits, fit, fitness_fn, segments, rng, clones, rate,
    mutate)``; the check passes its own mutation, so only the operator is judged.
    """
    return run_check("bacterial_mutation", fn, bacterial_cases())


def probe_transfer(fn, population, segments, infections, seeds) -> list:
    """``(the input after the call, the population returned, its fitness returned)`` of
    ``fn`` per seed, with the toy fitness :func:`ones`.
    """
    out = []
    for seed in seeds:
        p = np.array(population, dtype=np.uint8)
        newp, newf = fn(p, ones(p), ones, segments, np.random.default_rng(seed), infections)
        out.append((p, np.asarray(newp), np.asarray(newf, dtype=float)))
    return out


def gene_transfer_cases_for(sizes, m, infections, seed) -> list[Case]:
    """Properties of ``gene_transfer`` on ``m`` bacteria: a better half of mostly zeros, a
    worse half of mostly ones (every segment different), not sorted.
    """
    segs = segments_of(sizes)
    nb = sum(sizes)
    rng = np.random.default_rng(seed)
    good = (rng.random((m // 2, nb)) < 0.2).astype(np.uint8)
    bad = (rng.random((m // 2, nb)) < 0.9).astype(np.uint8)
    for row in bad:
        for s in segs:
            if np.array_equal(row[s], good[0][s]):
                row[s.start] ^= 1
    pop = np.vstack([bad[: m // 4], good, bad[m // 4 :]])  # not sorted: the operator ranks
    order = np.argsort(ones(pop), kind="stable")
    better, worse = order[: m // 2], order[m // 2 :]

    def judge(r):
        after, out, f_new = r
        f_true = ones(out) if out.ndim == 2 else out
        wrong = _consistent(pop, after, out, f_new, f_true, "population")
        return wrong or _transferred(pop, out, segs, better, worse)

    return [
        Case(
            f"{m} bacteria, {infections} infections: whole segments of the better half, "
            "into the worse half only",
            Call(probe_transfer, (pop, segs, infections, (0,))),
            lambda rs: judge(rs[0]),
            "rank by fitness; copy one whole segment of a random bacterium of the better "
            "half into a random bacterium of the worse half; re-evaluate it",
        ),
        Case(
            "the same with other random numbers",
            Call(probe_transfer, (pop, segs, infections, (1, 2, 3, 4, 5))),
            lambda rs: next((msg for r in rs for msg in [judge(r)] if msg), None),
            "the better half is decided once, before any infection",
        ),
        Case(
            "one infection changes at most one segment of one bacterium",
            Call(probe_transfer, (pop, segs, 1, (0,))),
            lambda rs: (
                None
                if rs[0][1].shape == pop.shape
                and sum(
                    not np.array_equal(rs[0][1][i][s], pop[i][s]) for i in range(m) for s in segs
                )
                == 1
                else "expected exactly one changed segment"
            ),
            "each infection transfers one segment",
        ),
    ]


def _transferred(pop, out, segs, better, worse) -> str | None:
    """Whether ``out`` is ``pop`` with segments of the better half copied into the worse."""
    for i in better:
        if not np.array_equal(out[i], pop[i]):
            return f"bacterium {i}, of the better half, changed: only the worse half is infected"
    changed = 0
    for i in worse:
        for s in segs:
            if np.array_equal(out[i][s], pop[i][s]):
                continue
            if not any(np.array_equal(out[i][s], pop[j][s]) for j in better):
                return (
                    f"bacterium {i}'s bits {s.start}-{s.stop - 1} are not a segment of "
                    "any bacterium of the better half"
                )
            changed += 1
    return None if changed else "no bacterium of the worse half received a segment"


def check_gene_transfer(fn) -> Report:
    """Properties of ``gene_transfer(population, fit, fitness_fn, segments, rng, infections)``."""
    return run_check("gene_transfer", fn, gene_transfer_cases_for((6, 6, 6), 8, 4, 99))


# -------------------------------------------------------------------------------------------
# The bacterial evolutionary algorithm on a map
# -------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BEARun:
    """One run of the student's bacterial evolutionary algorithm."""

    seed: int
    best_fitness: float
    reached: bool
    genes: dict
    path_m: np.ndarray
    best_per_generation: np.ndarray


@dataclass(frozen=True, eq=False)
class BEAExperiment:
    """Runs of the student's algorithm on one map, with the numbers to compare."""

    map_name: str
    runs: tuple[BEARun, ...]
    optimal_m: float
    paper_best_m: float
    paper_mean_m: float

    def lengths(self) -> np.ndarray:
        """The path lengths of the runs that reached the goal, m."""
        return np.array([r.best_fitness for r in self.runs if r.reached])

    @property
    def success_rate(self) -> float:
        """The fraction of runs that reached the goal."""
        return float(np.mean([r.reached for r in self.runs]))

    @property
    def best_m(self) -> float:
        """The shortest length of a run that reached the goal, m (NaN: none did)."""
        x = self.lengths()
        return float(x.min()) if len(x) else float("nan")

    @property
    def mean_m(self) -> float:
        """The mean length of the runs that reached the goal, m (NaN: none did)."""
        x = self.lengths()
        return float(x.mean()) if len(x) else float("nan")


def run_bea(
    bacterial_mutation,
    gene_transfer,
    fitness,
    map_name: str = "map2",
    runs: int = 30,
    generations: int = 12,
    population: int = 10,
    clones: int = 4,
    rate: float = 0.3,
    seed: int = 0,
    *,
    mutate,
    settings: PBPFSettings = DEFAULT_SETTINGS,
    progress=None,
) -> BEAExperiment:
    """Evolve the planner's genes on ``map_name`` with the student's operators, mutation and
    fitness, ``runs`` times (seeds ``seed + i``): each generation mutates every bacterium
    (``bacterial_mutation`` with ``mutate``), then ``gene_transfer`` infects the worse half
    (``population // 2`` infections). The budget matches the library's PBGA
    (:class:`~pbpf_lab.pbga.PBGASettings` defaults: 10 bacteria, 12 generations, 4 clones,
    rate 0.3). ``progress(done, total)`` is called after each run. The student's code runs
    within :data:`EXPERIMENT_LIMITS` per run (:class:`~pbpf_lab.errors.LimitError` past it).
    """
    m = paper_map(map_name)
    ws, start, goal = m.workspace(), m.start_m, m.goal_m
    enc = settings.encoding(ws)
    limit = settings.rollout.max_length_m
    segments = list(enc.segments)

    def fitness_fn(chromosomes):
        genes = enc.decode(np.asarray(chromosomes))
        return np.array(
            [float(fitness(path_of(ws, start, goal, g, settings), limit)) for g in genes]
        )

    from ..optimal import optimal_path

    opt = optimal_path(ws, start, goal, settings.robot_radius_m)
    out = []
    for i in range(runs):
        rng = np.random.default_rng(seed + i)
        pop = rng.integers(0, 2, (population, enc.n_bits)).astype(np.uint8)
        with guarded("bacterial evolution (mutation, gene transfer, fitness)", EXPERIMENT_LIMITS):
            fit = fitness_fn(pop)
            trace = [float(fit.min())]
            for _ in range(generations):
                for b in range(population):
                    nb, nf = bacterial_mutation(
                        pop[b],
                        fit[b],
                        fitness_fn,
                        segments,
                        rng,
                        clones=clones,
                        rate=rate,
                        mutate=mutate,
                    )
                    pop[b], fit[b] = nb, nf
                pop, fit = gene_transfer(pop, fit, fitness_fn, segments, rng, population // 2)
                pop, fit = np.asarray(pop, dtype=np.uint8), np.asarray(fit, dtype=float)
                trace.append(float(fit.min()))
        b = int(np.argmin(fit))
        genes = enc.decode(pop[b : b + 1])[0]
        path = path_of(ws, start, goal, genes, settings)
        out.append(
            BEARun(
                seed + i,
                float(fit[b]),
                path.reached,
                dict(zip(enc.names, genes, strict=True)),
                path.path_m,
                np.array(trace),
            )
        )
        if progress is not None:
            progress(i + 1, runs)
    return BEAExperiment(map_name, tuple(out), opt.length_m, m.paper.best_m, m.paper.mean_m)
