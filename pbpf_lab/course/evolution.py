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

from ..field import FieldParams
from ..maps import paper_map
from ..pbpf import PBPFSettings, fitness_function, path_of
from ..rollout import rollout
from .grading import Case, Report, case, close, run_check, show_value

# -------------------------------------------------------------------------------------------
# The fitness
# -------------------------------------------------------------------------------------------


def check_path_length(fn, hidden: bool = False) -> Report:
    """Check ``path_length(path_m)`` (eq. 11) on hand-made paths and the library's."""
    hint = "S = Σ ||q_{i+1} - q_i||: the sum of the segments' lengths, not start to end"
    cmp = close(atol=1e-12, rtol=1e-9)
    if not hidden:
        cases = [
            case(
                "a 3-4-5 triangle's two legs",
                (np.array([[0, 0], [3, 0], [3, 4]]),),
                7.0,
                cmp,
                hint=hint,
            ),
            case("one point: no length", (np.array([[0.5, 0.5]]),), 0.0, cmp, hint=hint),
            case(
                "there and back again", (np.array([[0, 0], [1, 0], [0, 0]]),), 2.0, cmp, hint=hint
            ),
        ]
    else:
        cases = []
        for name, p in (("map0", FieldParams(1.0, 1e-5, 0.2)), ("map3", FieldParams(1, 1e-6, 0.1))):
            m = paper_map(name)
            r = rollout(m.workspace(), m.start_m, m.goal_m, p)
            cases.append(
                case(
                    f"hidden: the library's {r.outcome.value} path on {name} ({r.n_steps} steps)",
                    (r.path_m,),
                    r.length_m,
                    cmp,
                    hint=hint,
                )
            )
        rng = np.random.default_rng(77)
        walk = np.cumsum(rng.normal(size=(50, 2)), axis=0)
        cases.append(
            case(
                "hidden: a random walk of 49 steps",
                (walk,),
                float(np.hypot(*np.diff(walk, axis=0).T).sum()),
                cmp,
                hint=hint,
            )
        )
    return run_check("path_length", fn, cases, hidden=hidden)


def _fitness_cases(hidden: bool):
    settings = PBPFSettings()
    specs = (
        [
            ("map4", [1.0, 1e-6, 0.1, 0.8, 0.9], "a field that reaches the goal"),
            ("map0", [1.0, 1e-5, 0.2, 0.6, 0.6], "a field stuck in map0's U"),
        ]
        if not hidden
        else [
            ("map3", [2.0, 1e-4, 0.3, 1.3, 0.7], "hidden: map3"),
            ("map5", [1.0, 1e-5, 0.2, 0.9, 0.65], "hidden: map5"),
            ("map0", [0.5, 1e-7, 0.05, 0.98, 0.37], "hidden: map0 round the U"),
            ("map1", [1.0, 0.05, 0.4, 1.0, 0.6], "hidden: map1, a strong repulsion"),
        ]
    )
    out = []
    for name, genes, what in specs:
        m = paper_map(name)
        ws = m.workspace()
        start, goal = m.start_m, m.goal_m
        g = np.array([genes], dtype=float)
        expected = float(fitness_function(ws, start, goal, settings)(g)[0])
        result = path_of(ws, start, goal, g[0], settings)
        out.append(
            case(
                f"{what} ({result.outcome.value})",
                (result, settings.rollout.max_length_m),
                expected,
                close(atol=1e-9, rtol=1e-9),
                hint="reached: the length; any other outcome: max_length_m plus the "
                "distance still left to the goal (result.remaining_m)",
            )
        )
    return out


def check_fitness(fn, hidden: bool = False) -> Report:
    """Check ``fitness(result, max_length_m)`` against the planner's fitness."""
    return run_check("fitness", fn, _fitness_cases(hidden), hidden=hidden)


# -------------------------------------------------------------------------------------------
# The operators, as the library's PBGA does them (references for the checks and the runs)
# -------------------------------------------------------------------------------------------


def reference_mutate_segment(bits, segment: slice, rate: float, rng) -> np.ndarray:
    """Flip each bit of ``segment`` with probability ``rate``, and at least one."""
    out = np.array(bits, dtype=np.uint8)
    n = segment.stop - segment.start
    flips = rng.random(n) < rate
    if not flips.any():
        flips[rng.integers(n)] = True
    out[segment] ^= flips.astype(np.uint8)
    return out


def _bits(rows, n_bits, rng, p=0.5):
    return (rng.random((rows, n_bits)) < p).astype(np.uint8)


def _segments(sizes):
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


def check_mutate_segment(fn, hidden: bool = False) -> Report:
    """Properties of ``mutate_segment(bits, segment, rate, rng)``."""
    rng0 = np.random.default_rng(2024 + hidden)
    cases = []

    def prop(name, call, judge, hint):
        cases.append(Case(name, call, judge, hint))

    bits = _bits(1, 24, rng0)[0]
    seg = slice(8, 20) if not hidden else slice(3, 9)

    def call_once(f, rate=0.3, seed=0, b=bits, s=seg):
        before = b.copy()
        out = np.asarray(f(b, s, rate, np.random.default_rng(seed)))
        return before, b, out

    prop(
        "leaves the bits it was given unchanged (returns a new array)",
        lambda f: call_once(f),
        lambda r: None if np.array_equal(r[0], r[1]) else "the input array was modified",
        "work on a copy: np.array(bits)",
    )
    prop(
        f"changes only bits inside the segment {seg.start}:{seg.stop}",
        lambda f: [call_once(f, seed=k) for k in range(20)],
        lambda rs: next(
            (
                f"bit {int(np.flatnonzero((o != b0))[0])} changed"
                for b0, _, o in rs
                if np.any(np.delete(o != b0, np.arange(seg.start, seg.stop)))
            ),
            None,
        ),
        "flip bits only in bits[segment]",
    )
    prop(
        "flips at least one bit, even with rate 0",
        lambda f: [call_once(f, rate=0.0, seed=k) for k in range(10)],
        lambda rs: next(
            (
                "no bit changed: a clone identical to its parent is a wasted test"
                for b0, _, o in rs
                if np.array_equal(b0, o)
            ),
            None,
        ),
        "if no bit came up for flipping, flip one bit of the segment chosen at random",
    )
    prop(
        "rate 1 flips every bit of the segment",
        lambda f: call_once(f, rate=1.0),
        lambda r: (
            None
            if np.array_equal(r[2][seg], 1 - r[0][seg])
            else f"expected {(1 - r[0][seg]).tolist()}, got {r[2][seg].tolist()}"
        ),
        "each bit flips with probability rate: rng.random(n) < rate",
    )
    rate = 0.3 if not hidden else 0.15
    n = seg.stop - seg.start
    expected = rate + (1 - rate) ** n / n  # the forced flip adds a little

    def frac(f):
        g = np.random.default_rng(5)
        return float(
            np.mean(
                [np.mean(np.asarray(f(bits, seg, rate, g))[seg] != bits[seg]) for _ in range(2000)]
            )
        )

    prop(
        f"over 2000 calls, about {rate:.0%} of the segment's bits flip",
        frac,
        lambda got: (
            None
            if abs(got - expected) < 0.02
            else f"expected a fraction of {expected:.3f}, got {got:.3f}"
        ),
        "flip each bit independently with probability rate (not exactly one bit, not all)",
    )
    return run_check("mutate_segment", fn, cases, hidden=hidden)


def _untouched_and_consistent(before, after_input, out, f_new, f_true, what: str):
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


def check_bacterial_mutation(fn, hidden: bool = False) -> Report:
    """Properties of ``bacterial_mutation(bits, fit, fitness_fn, segments, rng, clones, rate,
    mutate)``; the check passes the reference ``mutate``, so only the operator is judged.
    """
    sizes = (8, 8, 8) if not hidden else (8, 5, 7, 4)
    segs = _segments(sizes)
    nb = sum(sizes)
    cases = []

    def run(f, bits, fitness_fn, seed=0, clones=4, rate=0.3, mutate=reference_mutate_segment):
        b = np.array(bits, dtype=np.uint8)
        before = b.copy()
        fit = float(fitness_fn(b[None])[0])
        nb2, nf = f(
            b,
            fit,
            fitness_fn,
            segs,
            np.random.default_rng(seed),
            clones=clones,
            rate=rate,
            mutate=mutate,
        )
        return before, b, np.asarray(nb2), float(nf), fit

    def consistent(r, fitness_fn):
        before, after_input, out, f_new, _ = r
        return _untouched_and_consistent(
            before, after_input, out, f_new, fitness_fn(out[None]), "bits"
        )

    rng = np.random.default_rng(11 + hidden)
    start = _bits(1, nb, rng)[0]
    cases.append(
        Case(
            "never worse, and the fitness returned is the bits' own",
            lambda f: [run(f, start, ones, seed=k) for k in range(10)],
            lambda rs: next(
                (
                    m
                    for r in rs
                    for m in [
                        consistent(r, ones),
                        None if r[3] <= r[4] else f"the fitness rose from {r[4]:g} to {r[3]:g}",
                    ]
                    if m
                ),
                None,
            ),
            "the unmutated clone competes too: a segment changes only when a mutated "
            "clone is strictly better",
        )
    )
    cases.append(
        Case(
            "a bacterium already at the optimum stays there",
            lambda f: run(f, np.zeros(nb, np.uint8), ones),
            lambda r: None if r[3] == 0 else f"expected fitness 0 (all zeros), got {r[3]:g}",
            "keep the unmutated clone's segment unless a mutated clone beats it",
        )
    )
    cases.append(
        Case(
            "from all ones, every segment improves (each clone flips a bit)",
            lambda f: run(f, np.ones(nb, np.uint8), ones),
            lambda r: (
                None
                if r[3] <= nb - len(sizes)
                else f"expected a fitness of at most {nb - len(sizes)}, got {r[3]:g}"
            ),
            "mutate every segment in turn, in all clones but one",
        )
    )
    cases.append(
        Case(
            "a fitness only the first segment decides: the others stay as they were",
            lambda f: [run(f, _bits(1, nb, rng)[0], first_segment_ones, seed=k) for k in range(5)],
            lambda rs: next(
                (
                    f"bits {segs[1].start}-{nb - 1} changed though no clone was better there"
                    for b0, _, o, _, _ in rs
                    if not np.array_equal(b0[8:], o[8:])
                ),
                None,
            ),
            "on a tie the bacterium keeps its own segment",
        )
    )

    def counted(f, clones):
        calls = []

        def mutate(bits, segment, rate, rng):
            calls.append((segment.start, segment.stop))
            return reference_mutate_segment(bits, segment, rate, rng)

        run(f, start, ones, clones=clones, mutate=mutate)
        return sorted(calls)

    clones = 4 if not hidden else 6
    expected_calls = sorted((s.start, s.stop) for s in segs for _ in range(clones - 1))
    cases.append(
        Case(
            f"with {clones} clones: {clones - 1} mutated clones per segment, each segment once",
            lambda f: counted(f, clones),
            lambda got: (
                None
                if got == expected_calls
                else f"expected mutate called {len(expected_calls)} times (segments "
                f"{sorted(set(expected_calls))}), got {len(got)} calls"
            ),
            "for each segment, mutate clones 1 .. clones-1 (clone 0 stays as it is), "
            "using the mutate function passed in",
        )
    )
    return run_check("bacterial_mutation", fn, cases, hidden=hidden)


def check_gene_transfer(fn, hidden: bool = False) -> Report:
    """Properties of ``gene_transfer(population, fit, fitness_fn, segments, rng, infections)``."""
    sizes = (6, 6, 6) if not hidden else (4, 7, 5, 4)
    segs = _segments(sizes)
    nb = sum(sizes)
    m = 8 if not hidden else 10
    rng = np.random.default_rng(99 + hidden)

    def run(f, pop, infections, seed=0):
        p = np.array(pop, dtype=np.uint8)
        before = p.copy()
        fit = ones(p)
        newp, newf = f(p, fit.copy(), ones, segs, np.random.default_rng(seed), infections)
        return before, p, np.asarray(newp), np.asarray(newf, dtype=float), fit

    # The better half: mostly zeros; the worse half: mostly ones, every segment different.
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
        before, after_input, out, f_new, _ = r
        wrong = _untouched_and_consistent(before, after_input, out, f_new, ones(out), "population")
        if wrong:
            return wrong
        for i in better:
            if not np.array_equal(out[i], before[i]):
                return (
                    f"bacterium {i}, of the better half, changed: only the worse half is infected"
                )
        changed = 0
        for i in worse:
            for s in segs:
                if np.array_equal(out[i][s], before[i][s]):
                    continue
                if not any(np.array_equal(out[i][s], before[j][s]) for j in better):
                    return (
                        f"bacterium {i}'s bits {s.start}-{s.stop - 1} are not a segment of "
                        "any bacterium of the better half"
                    )
                changed += 1
        if changed == 0:
            return "no bacterium of the worse half received a segment"
        return None

    infections = 4 if not hidden else 7
    cases = [
        Case(
            f"{m} bacteria, {infections} infections: whole segments of the better half, "
            "into the worse half only",
            lambda f: run(f, pop, infections),
            judge,
            "rank by fitness; copy one whole segment of a random bacterium of the better "
            "half into a random bacterium of the worse half; re-evaluate it",
        ),
        Case(
            "the same with other random numbers",
            lambda f: [run(f, pop, infections, k) for k in range(1, 6)],
            lambda rs: next((m for r in rs for m in [judge(r)] if m), None),
            "the better half is decided once, before any infection",
        ),
        Case(
            "one infection changes at most one segment of one bacterium",
            lambda f: run(f, pop, 1),
            lambda r: (
                None
                if int(
                    sum(not np.array_equal(r[2][i][s], r[0][i][s]) for i in range(m) for s in segs)
                )
                == 1
                else "expected exactly one changed segment"
            ),
            "each infection transfers one segment",
        ),
    ]
    return run_check("gene_transfer", fn, cases, hidden=hidden)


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
        return np.array([r.best_fitness for r in self.runs if r.reached])

    @property
    def success_rate(self) -> float:
        return float(np.mean([r.reached for r in self.runs]))

    @property
    def best_m(self) -> float:
        x = self.lengths()
        return float(x.min()) if len(x) else float("nan")

    @property
    def mean_m(self) -> float:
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
    mutate=None,
    settings: PBPFSettings = PBPFSettings(),
) -> BEAExperiment:
    """Evolve the planner's genes on ``map_name`` with the student's operators and fitness,
    ``runs`` times (seeds ``seed + i``): each generation mutates every bacterium
    (``bacterial_mutation``), then ``gene_transfer`` infects the worse half (``population //
    2`` infections). The budget matches the library's PBGA (:class:`~pbpf_lab.pbga.PBGASettings`
    defaults: 10 bacteria, 12 generations, 4 clones, rate 0.3).
    """
    m = paper_map(map_name)
    ws, start, goal = m.workspace(), m.start_m, m.goal_m
    enc = settings.encoding(ws)
    limit = settings.rollout.max_length_m
    mutate = mutate or reference_mutate_segment
    segments = list(enc.segments)

    def fitness_fn(chromosomes):
        genes = enc.decode(np.asarray(chromosomes))
        return np.array(
            [float(fitness(path_of(ws, start, goal, g, settings), limit)) for g in genes]
        )

    out = []
    from ..optimal import optimal_path

    opt = optimal_path(ws, start, goal, settings.robot_radius_m)
    for i in range(runs):
        rng = np.random.default_rng(seed + i)
        pop = rng.integers(0, 2, (population, enc.n_bits)).astype(np.uint8)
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
                dict(zip(enc.names, genes)),
                path.path_m,
                np.array(trace),
            )
        )
    return BEAExperiment(map_name, tuple(out), opt.length_m, m.paper.best_m, m.paper.mean_m)
