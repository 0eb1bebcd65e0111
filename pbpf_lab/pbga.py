"""The pseudo-bacterial genetic algorithm (PBGA), eq. 6: ``P(t+1) = s(v(P(t)))``.

A generic minimiser over bit chromosomes (Nawa, Hashiyama, Furuhashi and Uchikawa 1997;
Nawa and Furuhashi 1999), used by :mod:`pbpf_lab.pbpf` for the field's gains but unaware of
them: it takes an :class:`Encoding` and a batch fitness function.

Encoding
    Each gene is ``bits`` bits of plain binary, most significant first. Its integer
    ``k`` in ``[0, 2^bits - 1]`` maps onto ``[lo, hi]`` linearly,
    ``lo + (hi - lo) k / (2^bits - 1)``, or geometrically (``scale="log"``, for gains spanning
    decades), ``lo (hi/lo)^(k / (2^bits - 1))``. A gene is a *segment* of the chromosome.

One generation (docs/method.md §7, paper section 3.2)
    1. *Selection*: the population is ranked by fitness; the best ``selection`` fraction
       become parents.
    2. *Crossover*: offspring of random parent pairs (one-point crossover on the bit string,
       with probability ``crossover_rate``; otherwise a copy of the first parent) replace
       everything but the ``elite`` best, which pass unchanged (elitism).
    3. *Bacterial mutation*, on every bacterium: make ``clones`` copies; for each segment in
       turn (in a random order), flip each bit of that segment with probability
       ``mutation_rate`` in every clone but one (at least one bit per mutated clone); keep
       the best clone's segment in all of them. After the last segment the best clone
       replaces the bacterium. The unmutated clone keeps the bacterium's own segment, so
       bacterial mutation never makes a bacterium worse.

The run lasts a fixed number of generations, as in the paper. Every generation is recorded
(population genes, fitness, the best) so evolution can be replayed.

The mutation's bit flips and the choice of each bacterium's best clone are small loops
compiled by numba (:mod:`pbpf_lab._jit`); the rest is numpy. The planner runs this same
evolution in one compiled call (:mod:`pbpf_lab._pbpf_evolution`, the same result to the bit).

Fitness functions work on batches: ``fitness(genes) -> values`` with ``genes`` of shape
``(m, n_genes)`` (decoded values) and values of shape ``(m,)``; lower is better.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import _jit, checks
from .errors import SettingsError

#: A batch fitness: ``fitness(genes)``, or ``fitness(genes, bound=b)`` when bounded.
Fitness = Callable[..., np.ndarray]

#: Largest population, generation count and clone count :class:`PBGASettings` accepts.
MAX_POPULATION, MAX_GENERATIONS, MAX_CLONES = 10_000, 10_000, 100


@dataclass(frozen=True)
class Gene:
    """One gene: a named real value encoded on ``bits`` bits over ``[lo, hi]``.

    Parameters
    ----------
    name : str
    lo, hi : float
        Range, ``lo < hi``; ``lo > 0`` for ``scale="log"``.
    bits : int
        Bits of the gene, 1-30. Default 12 (4096 levels).
    scale : {"linear", "log"}
        Spacing of the levels. Default ``"linear"``.
    """

    name: str
    lo: float
    hi: float
    bits: int = 12
    scale: str = "linear"

    def __post_init__(self) -> None:
        lo = checks.finite(f"{self.name} lower bound", self.lo)
        hi = checks.finite(f"{self.name} upper bound", self.hi)
        if not lo < hi:
            raise SettingsError(f"gene {self.name}: need lo < hi, got [{lo:g}, {hi:g}]")
        if self.scale not in ("linear", "log"):
            raise SettingsError(
                f"gene {self.name}: scale must be 'linear' or 'log', "
                f"got {checks.describe(self.scale)}"
            )
        if self.scale == "log" and lo <= 0:
            raise SettingsError(f"gene {self.name}: a log-scaled range needs lo > 0")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "bits", checks.integer(f"{self.name} bits", self.bits, 1, 30))

    def decode(self, k: np.ndarray) -> np.ndarray:
        """Values of integer levels ``k`` (``0 .. 2^bits - 1``)."""
        u = np.asarray(k, dtype=float) / (2**self.bits - 1)
        if self.scale == "log":
            return self.lo * (self.hi / self.lo) ** u
        return self.lo + (self.hi - self.lo) * u

    def encode(self, value: np.ndarray) -> np.ndarray:
        """Nearest integer levels of ``value`` (clipped to the range)."""
        v = np.clip(np.asarray(value, dtype=float), self.lo, self.hi)
        u = (
            np.log(v / self.lo) / math.log(self.hi / self.lo)
            if self.scale == "log"
            else (v - self.lo) / (self.hi - self.lo)
        )
        return np.rint(u * (2**self.bits - 1)).astype(np.int64)


@dataclass(frozen=True, eq=False)
class _Layout:
    # An encoding's arrays: each gene's bit weights (a column per gene), ranges and slices.
    names: tuple[str, ...]
    n_bits: int
    segments: tuple[slice, ...]
    starts: np.ndarray  # first bit of each segment
    sizes: np.ndarray  # bits of each segment
    weights: np.ndarray  # (n_bits, n_genes), float: bits @ weights is each gene's level (exact)
    levels: np.ndarray  # 2^bits - 1 per gene
    lo: np.ndarray
    span: np.ndarray  # hi - lo
    ratio: np.ndarray  # hi / lo (log genes; 1 for linear ones)
    linear: np.ndarray  # indices of the linear genes
    log: np.ndarray  # indices of the log-scaled genes

    @classmethod
    def of(cls, genes: tuple[Gene, ...]) -> _Layout:
        sizes = [g.bits for g in genes]
        starts = [sum(sizes[:j]) for j in range(len(genes))]
        # Powers of two below 2^30 in float64: the product with 0/1 bits is exact, and a float
        # product is a BLAS call where an integer one is a slow loop.
        weights = np.zeros((sum(sizes), len(genes)))
        for j, (a, b) in enumerate(zip(starts, sizes, strict=True)):
            weights[a : a + b, j] = [2.0 ** (b - 1 - i) for i in range(b)]
        is_log = [g.scale == "log" for g in genes]
        return cls(
            names=tuple(g.name for g in genes),
            n_bits=sum(sizes),
            segments=tuple(slice(a, a + b) for a, b in zip(starts, sizes, strict=True)),
            starts=np.array(starts),
            sizes=np.array(sizes),
            weights=weights,
            levels=np.array([2.0**g.bits - 1 for g in genes]),
            lo=np.array([g.lo for g in genes]),
            span=np.array([g.hi - g.lo for g in genes]),
            ratio=np.array(
                [g.hi / g.lo if log else 1.0 for g, log in zip(genes, is_log, strict=True)]
            ),
            linear=np.array([j for j, log in enumerate(is_log) if not log], dtype=int),
            log=np.array([j for j, log in enumerate(is_log) if log], dtype=int),
        )


@dataclass(frozen=True)
class Encoding:
    """A chromosome: genes laid end to end, each one segment.

    Examples
    --------
    >>> enc = Encoding((Gene("a", 0.0, 1.0, bits=2), Gene("b", 1.0, 100.0, bits=3, scale="log")))
    >>> enc.n_bits, enc.names
    (5, ('a', 'b'))
    >>> enc.decode(np.array([[1, 1, 0, 0, 0]])).tolist()
    [[1.0, 1.0]]
    """

    genes: tuple[Gene, ...]

    def __post_init__(self) -> None:
        genes = tuple(self.genes)
        if not genes:
            raise SettingsError("an encoding needs at least one gene")
        if len({g.name for g in genes}) != len(genes):
            raise SettingsError("gene names must be unique")
        object.__setattr__(self, "genes", genes)

    @property
    def names(self) -> tuple[str, ...]:
        """The genes' names, in chromosome order."""
        return self._layout.names

    @property
    def n_bits(self) -> int:
        """The chromosome's length in bits."""
        return self._layout.n_bits

    @property
    def segments(self) -> tuple[slice, ...]:
        """The bit slice of each gene."""
        return self._layout.segments

    @cached_property
    def _layout(self) -> _Layout:
        # Computed once per encoding: the planner decodes and mutates thousands of times per
        # run. (A frozen dataclass still has a __dict__, which cached_property writes.)
        return _Layout.of(self.genes)

    def decode(self, bits: np.ndarray) -> np.ndarray:
        """Gene values of chromosomes ``bits`` (shape ``(m, n_bits)``): shape ``(m, n_genes)``."""
        bits = np.atleast_2d(np.asarray(bits, dtype=float))
        lay = self._layout
        u = (bits @ lay.weights) / lay.levels  # each gene's level, as a fraction of its range
        # Gene.decode's formulas, one column per gene, the linear and log genes apart.
        u[:, lay.linear] = lay.lo[lay.linear] + lay.span[lay.linear] * u[:, lay.linear]
        u[:, lay.log] = lay.lo[lay.log] * lay.ratio[lay.log] ** u[:, lay.log]
        return u

    def encode(self, values: np.ndarray) -> np.ndarray:
        """Chromosomes (uint8 bits) nearest to gene values of shape ``(m, n_genes)``."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        parts = []
        for j, g in enumerate(self.genes):
            k = g.encode(values[:, j])
            shifts = np.arange(g.bits - 1, -1, -1)
            parts.append(((k[:, None] >> shifts) & 1).astype(np.uint8))
        return np.concatenate(parts, axis=1)


@dataclass(frozen=True)
class PBGASettings:
    """Population and operators of the PBGA. The paper gives none of these numbers.

    Parameters
    ----------
    population : int
        Bacteria per generation, 2 to :data:`MAX_POPULATION`. Default 10.
    generations : int
        Generations after the initial population (the run's fixed length), up to
        :data:`MAX_GENERATIONS`. Default 12.
    clones : int
        Clones per bacterium in bacterial mutation, the unmutated one included (2 to
        :data:`MAX_CLONES`). Default 4.
    mutation_rate : float
        Probability that each bit of the segment flips in a mutated clone. Default 0.3.
    crossover_rate : float
        Probability that an offspring is a one-point crossover of its parents rather than
        a copy. Default 0.8.
    selection : float
        Fraction of the ranked population that breeds. Default 0.5.
    elite : int
        Best bacteria carried into the next generation before crossover. Default 1.
    """

    population: int = 10
    generations: int = 12
    clones: int = 4
    mutation_rate: float = 0.3
    crossover_rate: float = 0.8
    selection: float = 0.5
    elite: int = 1

    def __post_init__(self) -> None:
        # The upper bounds keep one run's arrays small (a population of 1e9 asked for 60 GB);
        # they are far beyond what converges in seconds.
        checks.setting(self, "population", checks.integer, lo=2, hi=MAX_POPULATION)
        checks.setting(self, "generations", checks.integer, lo=0, hi=MAX_GENERATIONS)
        checks.setting(self, "clones", checks.integer, lo=2, hi=MAX_CLONES)
        for name in ("mutation_rate", "crossover_rate", "selection"):
            checks.setting(self, name, checks.in_range, 0, 1)
        if self.selection <= 0:
            raise SettingsError("selection must be > 0")
        checks.setting(self, "elite", checks.integer, 0, self.population)

    def evaluations(self, n_segments: int) -> int:
        """Fitness evaluations one run costs with ``n_segments`` segments."""
        per_gen = self.population - self.elite + self.population * n_segments * (self.clones - 1)
        return self.population + self.generations * per_gen


@dataclass(frozen=True, eq=False)
class Generation:
    """One recorded generation: the whole population after it, and its best.

    Attributes
    ----------
    index : int
        0 is the initial population.
    genes : ndarray, shape (population, n_genes)
        Decoded gene values of every bacterium.
    fitness : ndarray, shape (population,)
    best_genes : ndarray, shape (n_genes,)
    best_fitness : float
    detail : object
        What the caller's ``describe(best_genes)`` returned (e.g. the best path), or None.
    """

    index: int
    genes: np.ndarray
    fitness: np.ndarray
    best_genes: np.ndarray
    best_fitness: float
    detail: object = None


@dataclass(frozen=True, eq=False)
class Evolution:
    """The result of :func:`evolve`."""

    best_genes: np.ndarray
    best_fitness: float
    best_bits: np.ndarray
    names: tuple[str, ...]
    history: tuple[Generation, ...]
    n_evaluations: int
    best_fitness_per_generation: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def best_dict(self) -> dict[str, float]:
        """The best bacterium's genes by name."""
        return {n: float(v) for n, v in zip(self.names, self.best_genes, strict=True)}


def _generation(index: int, encoding: Encoding, bits, fit, describe) -> Generation:
    # A recorded generation of population `bits` with fitness `fit`.
    genes = encoding.decode(bits)
    b = int(np.argmin(fit))
    return Generation(
        index=index,
        genes=genes,
        fitness=fit.copy(),
        best_genes=genes[b].copy(),
        best_fitness=float(fit[b]),
        detail=None if describe is None else describe(genes[b].copy()),
    )


def _mutation_masks(
    m: int, encoding: Encoding, clones: int, rate: float, rng: np.random.Generator
) -> np.ndarray:
    # The random part of one bacterial mutation of m bacteria, drawn in its order: the bits
    # each segment step's clones flip, shape (n_segments, m * (clones - 1), n_bits), 1 where
    # clone row r flips. Each clone flips each bit of its segment with probability `rate`,
    # and at least one (a clone identical to its parent would be a wasted test). The draws
    # never depend on fitness, so a whole run's can be drawn before it (_draw_run).
    lay = encoding._layout
    order = np.argsort(rng.random((m, len(lay.segments))), axis=1)
    masks = np.zeros((len(lay.segments), m * (clones - 1), lay.n_bits), dtype=np.uint8)
    unflipped = np.empty(m * (clones - 1), dtype=np.int64)
    for step, mask in enumerate(masks):
        seg_of = np.repeat(order[:, step], clones - 1)
        u = rng.random(mask.shape)
        k = _flip_segments(mask, seg_of, lay.starts, lay.sizes, rate, u, unflipped)
        if k:
            rows = unflipped[:k]
            pick = lay.starts[seg_of[rows]] + (rng.random(k) * lay.sizes[seg_of[rows]]).astype(int)
            mask[rows, pick] ^= 1
    return masks


@_jit.njit
def _flip_segments(bits, seg_of, starts, sizes, rate, u, unflipped):
    # Flip bit j of row i's segment where u[i, j] < rate (u is drawn for every bit, so the
    # random stream does not depend on the layout); list the rows left unflipped in
    # `unflipped`, return how many. A loop: a dozen numpy calls per mutation step otherwise.
    k = 0
    for i in range(bits.shape[0]):
        a = starts[seg_of[i]]
        flipped = False
        for j in range(a, a + sizes[seg_of[i]]):
            if u[i, j] < rate:
                bits[i, j] ^= 1
                flipped = True
        if not flipped:
            unflipped[k] = i
            k += 1
    return k


def bacterial_mutation(
    bits: np.ndarray,
    fitness_values: np.ndarray,
    fitness: Fitness,
    encoding: Encoding,
    clones: int = 4,
    mutation_rate: float = 0.3,
    rng=None,
    bounded: bool = False,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Bacterial mutation (Nawa and Furuhashi) of every bacterium; returns new bits, fitness.

    For each bacterium: ``clones`` copies; for each segment in a random order, mutate it in
    all clones but the first, evaluate, and copy the best clone's segment into all clones.
    The best clone replaces the bacterium; ties keep the bacterium's own segment, so the
    returned fitness is never above the input's. All bacteria are mutated at once, one
    segment step at a time, so each step is a single batch call of ``fitness``.

    A clone matters only if it beats its bacterium and the clones before it. With
    ``bounded=True`` the fitness is called as ``fitness(genes, bound=b)``, ``b`` of shape
    ``(m, clones - 1)`` (row ``i * (clones - 1) + c`` of ``genes`` is bacterium ``i``'s
    clone ``c``, bounded by its bacterium's fitness), and may stop evaluating a clone as soon
    as it knows the value exceeds its bound or the value of an earlier clone of its
    bacterium, returning any value above it (``inf``): the result is the same as without
    bounds, for less work (the planner cuts a path off once it can no longer come in
    shorter).

    Returns
    -------
    bits : ndarray, shape (m, n_bits)
    fitness_values : ndarray, shape (m,)
    n_evaluations : int

    Examples
    --------
    >>> enc = Encoding((Gene("x", -1.0, 1.0, bits=8),))
    >>> f = lambda g: (g[:, 0] - 0.5) ** 2
    >>> rng = np.random.default_rng(0)
    >>> bits = rng.integers(0, 2, (5, 8)).astype(np.uint8)
    >>> fit = f(enc.decode(bits))
    >>> new_bits, new_fit, n = bacterial_mutation(bits, fit, f, enc, rng=rng)
    >>> bool(np.all(new_fit <= fit)), n
    (True, 15)
    """
    rng = checks.generator(rng)
    bits = np.array(bits, dtype=np.uint8)
    fit = np.array(fitness_values, dtype=float)
    m = bits.shape[0]
    segments = encoding.segments
    masks = _mutation_masks(m, encoding, clones, mutation_rate, rng)
    n_eval = 0
    for step in range(len(segments)):
        # clones-1 mutated copies of every bacterium, mutated on its step-th segment.
        trial = np.repeat(bits, clones - 1, axis=0) ^ masks[step]
        genes = encoding.decode(trial)
        if bounded:  # row i * (clones - 1) + c: bacterium i's clone c
            values = fitness(genes, bound=np.repeat(fit[:, None], clones - 1, axis=1))
        else:
            values = fitness(genes)
        values = np.asarray(values, dtype=float).reshape(m * (clones - 1))
        n_eval += len(values)
        _keep_best_clones(bits, fit, trial, values, clones - 1)
    return bits, fit, n_eval


@_jit.njit
def _keep_best_clones(bits, fit, trial, values, per):
    # Bacterium i's clones are trial rows i*per .. i*per + per - 1: its best clone (the first
    # of equals) replaces it if strictly better. A loop: a dozen numpy calls otherwise.
    for i in range(bits.shape[0]):
        best = i * per
        for r in range(i * per + 1, (i + 1) * per):
            if values[r] < values[best]:
                best = r
        if values[best] < fit[i]:
            bits[i, :] = trial[best, :]
            fit[i] = values[best]


def crossover(
    parents: np.ndarray, n_children: int, rate: float, rng: np.random.Generator
) -> np.ndarray:
    """One-point crossover of random parent pairs: ``n_children`` chromosomes."""
    p, n_bits = parents.shape
    a, b, take_b = _crossover_draws(p, n_bits, n_children, rate, rng)
    return np.where(take_b, parents[b], parents[a]).astype(np.uint8)


def _crossover_draws(
    p: int, n_bits: int, n_children: int, rate: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # The random part of a crossover of p parents: each child's parents a and b (indices)
    # and where it takes b's bits, shape (n_children, n_bits), bool.
    a = rng.integers(0, p, n_children)
    b = rng.integers(0, p, n_children)
    cut = rng.integers(1, n_bits, n_children) if n_bits > 1 else np.ones(n_children, int)
    cross = rng.random(n_children) < rate
    return a, b, (np.arange(n_bits)[None, :] >= cut[:, None]) & cross[:, None]


@dataclass(frozen=True, eq=False)
class _Draws:
    # Every random number one run of evolve() uses, drawn in evolve's order (the draws never
    # depend on fitness): the initial population, and per generation g the crossover's
    # parents (a[g], b[g]) and bits taken from b, and the mutation's flips
    # (_mutation_masks). A compiled evolution replays them (pbpf_lab._pbpf_evolution).
    initial: np.ndarray  # (population, n_bits), uint8
    a: np.ndarray  # (generations, population - elite), int64
    b: np.ndarray
    take_b: np.ndarray  # (generations, population - elite, n_bits), bool
    masks: np.ndarray  # (generations, n_segments, population * (clones - 1), n_bits), uint8


def _draw_run(
    encoding: Encoding, settings: PBGASettings, rng: np.random.Generator, initial=None
) -> _Draws:
    s = settings
    bits = _initial_bits(encoding, s, rng, initial)
    n_parents = max(1, math.ceil(s.selection * s.population))
    n_children = s.population - s.elite
    a, b, take_b, masks = [], [], [], []
    for _ in range(s.generations):
        ga, gb, gt = _crossover_draws(n_parents, encoding.n_bits, n_children, s.crossover_rate, rng)
        a.append(ga)
        b.append(gb)
        take_b.append(gt)
        masks.append(_mutation_masks(s.population, encoding, s.clones, s.mutation_rate, rng))
    n_seg, rows = len(encoding.segments), s.population * (s.clones - 1)
    return _Draws(
        initial=bits,
        a=np.array(a, dtype=np.int64).reshape(s.generations, n_children),
        b=np.array(b, dtype=np.int64).reshape(s.generations, n_children),
        take_b=np.array(take_b, dtype=bool).reshape(s.generations, n_children, encoding.n_bits),
        masks=np.array(masks, dtype=np.uint8).reshape(s.generations, n_seg, rows, encoding.n_bits),
    )


def _initial_bits(encoding: Encoding, s: PBGASettings, rng: np.random.Generator, initial=None):
    bits = rng.integers(0, 2, (s.population, encoding.n_bits)).astype(np.uint8)
    if initial is not None:
        seed = encoding.encode(np.asarray(initial, dtype=float))[: s.population]
        bits[: len(seed)] = seed
    return bits


def evolve(
    fitness: Fitness,
    encoding: Encoding,
    settings: PBGASettings = PBGASettings(),
    rng=None,
    record: bool = True,
    describe: Callable[[np.ndarray], object] | None = None,
    initial: Sequence[Sequence[float]] | None = None,
    bounded: bool = False,
) -> Evolution:
    """Minimise ``fitness`` over chromosomes of ``encoding`` with the PBGA.

    Parameters
    ----------
    fitness : callable
        Batch fitness, ``(m, n_genes)`` gene values -> ``(m,)``; lower is better.
    encoding : Encoding
    settings : PBGASettings
    rng : numpy.random.Generator, int or None
        Source of randomness; the same seed gives the same result.
    record : bool
        Keep every generation in ``history`` (else only the best is returned).
    describe : callable, optional
        Called with each recorded generation's best genes; its result is kept as
        :attr:`Generation.detail` (e.g. the best path). Only used when recording.
    initial : array_like, shape (k, n_genes), optional
        Gene values seeding the first ``k`` bacteria (the rest are random).
    bounded : bool
        ``fitness`` also takes ``bound=`` in bacterial mutation (:func:`bacterial_mutation`):
        the same result, sooner. Default False.

    Returns
    -------
    Evolution

    References
    ----------
    .. [1] The paper, eq. 6 and §3.2 (selection, crossover, bacterial mutation);
       docs/method.md §7.
    .. [2] N. E. Nawa and T. Furuhashi, IEEE Trans. Fuzzy Systems 7(5), 1999 (bacterial
       mutation).

    Examples
    --------
    >>> enc = Encoding((Gene("x", -2.0, 2.0, bits=10), Gene("y", -2.0, 2.0, bits=10)))
    >>> sphere = lambda g: ((g - [0.3, -0.7]) ** 2).sum(axis=1)
    >>> ev = evolve(sphere, enc, PBGASettings(population=8, generations=15), rng=1)
    >>> bool(ev.best_fitness < 1e-3), len(ev.history)
    (True, 16)
    """
    rng = checks.generator(rng)
    if not isinstance(settings, PBGASettings):
        raise SettingsError("settings must be a PBGASettings")
    s = settings
    bits = _initial_bits(encoding, s, rng, initial)
    fit = np.asarray(fitness(encoding.decode(bits)), dtype=float).reshape(-1)
    n_eval = len(fit)
    history: list[Generation] = []
    best_trace = []

    def keep(index: int) -> None:
        b = int(np.argmin(fit))
        best_trace.append(float(fit[b]))
        if record:
            history.append(_generation(index, encoding, bits, fit, describe))

    keep(0)
    n_parents = max(1, math.ceil(s.selection * s.population))
    for g in range(1, s.generations + 1):
        rank = np.argsort(fit, kind="stable")
        parents = bits[rank[:n_parents]]
        elite_bits, elite_fit = bits[rank[: s.elite]], fit[rank[: s.elite]]
        children = crossover(parents, s.population - s.elite, s.crossover_rate, rng)
        child_fit = np.asarray(fitness(encoding.decode(children)), dtype=float).reshape(-1)
        n_eval += len(child_fit)
        bits = np.concatenate([elite_bits, children])
        fit = np.concatenate([elite_fit, child_fit])
        bits, fit, k = bacterial_mutation(
            bits, fit, fitness, encoding, s.clones, s.mutation_rate, rng, bounded
        )
        n_eval += k
        keep(g)
    b = int(np.argmin(fit))
    return Evolution(
        best_genes=encoding.decode(bits[b : b + 1])[0],
        best_fitness=float(fit[b]),
        best_bits=bits[b].copy(),
        names=encoding.names,
        history=tuple(history),
        n_evaluations=n_eval,
        best_fitness_per_generation=np.array(best_trace),
    )
