"""The PBPF's evolution in one compiled call: :func:`pbpf_lab.pbga.evolve` (eq. 6) with the
path rollout (:mod:`pbpf_lab.rollout`, eq. 4-5 and 11) as its fitness.

:func:`pbpf_lab.pbga.evolve` is the readable algorithm, generic over its fitness; a plan calls
it with a batch of rollouts some 70 times, and the Python between those calls (decoding,
crossover, the mutation's clones, ranking) took about a third of a plan. Here the same
generations run inside one numba function. Its randomness is drawn first, in ``evolve``'s
own order (:func:`pbpf_lab.pbga._draw_run`: the draws never depend on fitness), and genes
are decoded through tables made by :meth:`Encoding.decode` itself, so the result is that of
``evolve(fitness_function(...), bounded=True)`` to the bit (tests/test_pbpf.py checks it):
same seed, same plan.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from . import _jit
from .pbga import (
    Encoding,
    Evolution,
    PBGASettings,
    _draw_run,
    _generation,
    _keep_best_clones,
)
from .rollout import (
    CODE_ABOVE_BOUND,
    CODE_REACHED,
    RolloutSettings,
    _batch_arguments,
    _rollout_batch,
)
from .workspace import Workspace

#: Genes of at most this many bits are decoded through a table of their levels.
MAX_TABLE_BITS = 16


@lru_cache(maxsize=16)
def _level_tables(encoding: Encoding) -> np.ndarray:
    # Row j: gene j's value at each of its levels, as Encoding.decode gives it (numpy's power
    # differs from the C library's in the last bit for some levels: the table keeps numpy's).
    lay = encoding._layout
    width = int(lay.levels.max()) + 1
    tables = np.zeros((len(encoding.genes), width))
    for j, (a, size) in enumerate(zip(lay.starts, lay.sizes, strict=True)):
        k = np.arange(2**size)
        bits = np.zeros((len(k), lay.n_bits), dtype=np.uint8)
        bits[:, a : a + size] = (k[:, None] >> np.arange(size - 1, -1, -1)) & 1
        tables[j, : len(k)] = encoding.decode(bits)[:, j]
    tables.setflags(write=False)
    return tables


def compiled(encoding: Encoding) -> bool:
    """Whether :func:`evolve_paths` can run this encoding (every gene small enough to table)."""
    return int(encoding._layout.sizes.max()) <= MAX_TABLE_BITS


def evolve_paths(
    workspace: Workspace,
    start_m,
    goal_m,
    encoding: Encoding,
    rho0_m: float | None,
    rollout: RolloutSettings,
    ga: PBGASettings,
    rng: np.random.Generator,
    record: bool = False,
    describe=None,
) -> Evolution:
    """``pbga.evolve(pbpf.fitness_function(...), encoding, ga, rng, record, describe,
    bounded=True)``, in one compiled call.

    The genes are ``ka, kr`` then ``rho0_m`` (unless ``rho0_m`` is given, fixed) then the
    via-points' ``x, y``, as :meth:`pbpf_lab.pbpf.PBPFSettings.encoding` lays them out.
    """
    draws = _draw_run(encoding, ga, rng)
    lay = encoding._layout
    geometry, stepping = _batch_arguments(workspace, start_m, goal_m, rollout)
    n_gen = ga.generations + 1
    hist_bits = np.empty((n_gen, ga.population, lay.n_bits), dtype=np.uint8)
    hist_fit = np.empty((n_gen, ga.population))
    _evolve(
        draws.initial,
        draws.a,
        draws.b,
        draws.take_b,
        draws.masks,
        max(1, math.ceil(ga.selection * ga.population)),
        ga.elite,
        ga.clones,
        lay.starts,
        lay.sizes,
        _level_tables(encoding),
        -1.0 if rho0_m is None else float(rho0_m),
        rollout.max_length_m,
        geometry,
        stepping,
        hist_bits,
        hist_fit,
    )
    return _evolution(encoding, ga, hist_bits, hist_fit, record, describe)


def _evolution(encoding, ga, hist_bits, hist_fit, record, describe) -> Evolution:
    # The Evolution pbga.evolve returns, from every generation's population and fitness.
    history = []
    if record:
        for index, (bits, fit) in enumerate(zip(hist_bits, hist_fit, strict=True)):
            history.append(_generation(index, encoding, bits, fit, describe))
    bits, fit = hist_bits[-1], hist_fit[-1]
    b = int(np.argmin(fit))
    return Evolution(
        best_genes=encoding.decode(bits[b : b + 1])[0],
        best_fitness=float(fit[b]),
        best_bits=bits[b].copy(),
        names=encoding.names,
        history=tuple(history),
        n_evaluations=ga.evaluations(len(encoding.segments)),
        best_fitness_per_generation=np.array([float(f.min()) for f in hist_fit]),
    )


@_jit.njit
def _fitness(bits, starts, sizes, tables, rho0_fixed, penalty, geometry, stepping, bound, group):
    # pbpf.fitness_function of chromosomes `bits`: decode (through the level tables), roll
    # out (rows in groups of `group`, bounded as rollout_batch bounds them), penalise.
    m = bits.shape[0]
    n_genes = starts.shape[0]
    genes = np.empty((m, n_genes))
    for i in range(m):
        for j in range(n_genes):
            level = 0
            for t in range(starts[j], starts[j] + sizes[j]):
                # int(): in plain Python (NUMBA_DISABLE_JIT) a uint8 sum wraps at 256
                level = 2 * level + int(bits[i, t])
            genes[i, j] = tables[j, level]
    first_via = 2 if rho0_fixed >= 0.0 else 3
    rho0 = np.full(m, rho0_fixed) if rho0_fixed >= 0.0 else genes[:, 2].copy()
    via = np.empty((m, (n_genes - first_via) // 2, 2))
    for i in range(m):
        for v in range(via.shape[1]):
            via[i, v, 0] = genes[i, first_via + 2 * v]
            via[i, v, 1] = genes[i, first_via + 2 * v + 1]
    ox, oy, orad, sx, sy, gx, gy = geometry
    step, max_steps, width, height, window, min_progress, capture, max_virtual, vrho0 = stepping
    lengths = np.empty(m)
    codes = np.empty(m, dtype=np.int64)
    remaining = np.empty(m)
    _rollout_batch(
        ox,
        oy,
        orad,
        sx,
        sy,
        gx,
        gy,
        genes[:, 0].copy(),
        genes[:, 1].copy(),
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
        codes,
        remaining,
    )
    values = np.empty(m)
    for i in range(m):
        if codes[i] == CODE_REACHED:
            values[i] = lengths[i]
        elif codes[i] == CODE_ABOVE_BOUND:
            values[i] = math.inf
        else:
            values[i] = penalty + remaining[i]
    return values


@_jit.njit
def _evolve(
    initial,
    a,
    b,
    take_b,
    masks,
    n_parents,
    elite,
    clones,
    starts,
    sizes,
    tables,
    rho0_fixed,
    penalty,
    geometry,
    stepping,
    hist_bits,
    hist_fit,
):
    # pbga.evolve's loop with its draws given: writes each generation's population and
    # fitness into hist_bits, hist_fit (index 0: the initial population).
    pop, n_bits = initial.shape
    per = clones - 1
    n_children = pop - elite
    args = (starts, sizes, tables, rho0_fixed, penalty, geometry, stepping)
    bits = initial.copy()
    fit = _fitness(bits, *args, np.full(pop, math.inf), 1)
    hist_bits[0] = bits
    hist_fit[0] = fit
    for g in range(a.shape[0]):
        # Selection and crossover; the elite pass unchanged.
        rank = np.argsort(fit, kind="mergesort")  # stable, as evolve's
        new_bits = np.empty_like(bits)
        new_fit = np.empty(pop)
        for e in range(elite):
            new_bits[e] = bits[rank[e]]
            new_fit[e] = fit[rank[e]]
        for c in range(n_children):
            pa = rank[a[g, c]]
            pb = rank[b[g, c]]
            for t in range(n_bits):
                new_bits[elite + c, t] = bits[pb, t] if take_b[g, c, t] else bits[pa, t]
        if n_children:
            new_fit[elite:] = _fitness(new_bits[elite:], *args, np.full(n_children, math.inf), 1)
        bits = new_bits
        fit = new_fit
        # Bacterial mutation, one segment step at a time (pbga.bacterial_mutation).
        for step in range(masks.shape[1]):
            trial = np.empty((pop * per, n_bits), dtype=np.uint8)
            bound = np.empty(pop * per)
            for r in range(pop * per):
                i = r // per
                for t in range(n_bits):
                    trial[r, t] = bits[i, t] ^ masks[g, step, r, t]
                # Only a reached length bounds a clone (fitness_function).
                bound[r] = fit[i] if fit[i] < penalty else math.inf
            values = _fitness(trial, *args, bound, per)
            _keep_best_clones(bits, fit, trial, values, per)
        hist_bits[g + 1] = bits
        hist_fit[g + 1] = fit
    return 0
