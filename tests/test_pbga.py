import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pbpf_lab.errors import SettingsError
from pbpf_lab.pbga import Encoding, Gene, PBGASettings, bacterial_mutation, crossover, evolve


def test_gene_levels_by_hand():
    lin = Gene("x", -1.0, 2.0, bits=2)
    np.testing.assert_allclose(lin.decode([0, 1, 2, 3]), [-1.0, 0.0, 1.0, 2.0])
    log = Gene("k", 1e-3, 1e3, bits=3, scale="log")
    np.testing.assert_allclose(log.decode([0, 7]), [1e-3, 1e3])
    np.testing.assert_allclose(
        log.decode(np.arange(8))[1:] / log.decode(np.arange(8))[:-1], 10 ** (6 / 7)
    )
    np.testing.assert_array_equal(lin.encode([-5.0, 0.1, 1.9]), [0, 1, 3])


def test_encoding_round_trip_and_bit_order():
    enc = Encoding((Gene("a", 0.0, 15.0, bits=4), Gene("b", 1.0, 1e4, bits=5, scale="log")))
    assert enc.n_bits == 9 and enc.segments == (slice(0, 4), slice(4, 9))
    bits = enc.encode([[5.0, 1e4]])
    np.testing.assert_array_equal(bits, [[0, 1, 0, 1, 1, 1, 1, 1, 1]])  # 5 = 0101, MSB first
    rng = np.random.default_rng(3)
    many = rng.integers(0, 2, (50, 9)).astype(np.uint8)
    np.testing.assert_array_equal(enc.encode(enc.decode(many)), many)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_genes=st.integers(1, 4),
    bits=st.integers(1, 10),
    clones=st.integers(2, 6),
    rate=st.floats(0, 1),
    m=st.integers(1, 8),
)
def test_bacterial_mutation_never_worsens_a_bacterium(seed, n_genes, bits, clones, rate, m):
    rng = np.random.default_rng(seed)
    enc = Encoding(tuple(Gene(f"g{i}", -1.0, 1.0, bits=bits) for i in range(n_genes)))
    # A rugged fitness: a random lookup on the gene values, so no structure helps.
    table = rng.normal(size=997)

    def fitness(genes):
        key = np.abs(np.round(genes * 1000).astype(np.int64)).sum(axis=1) % 997
        return table[key]

    bits0 = rng.integers(0, 2, (m, enc.n_bits)).astype(np.uint8)
    fit0 = fitness(enc.decode(bits0))
    new_bits, new_fit, n = bacterial_mutation(bits0, fit0, fitness, enc, clones, rate, rng)
    assert np.all(new_fit <= fit0)
    np.testing.assert_array_equal(new_fit, fitness(enc.decode(new_bits)))
    assert n == m * n_genes * (clones - 1)
    unchanged = new_fit == fit0
    # A bacterium whose fitness did not improve kept its own chromosome.
    np.testing.assert_array_equal(new_bits[unchanged], bits0[unchanged])


def test_bacterial_mutation_changes_one_segment_at_a_time():
    enc = Encoding(
        (Gene("a", 0.0, 1.0, bits=6), Gene("b", 0.0, 1.0, bits=6), Gene("c", 0.0, 1.0, bits=6))
    )
    seen = []

    def flat(genes):  # no clone is ever better: the parent (all zeros) stays as it is
        seen.append(genes.copy())
        return np.zeros(len(genes))

    bits = np.zeros((2, 18), dtype=np.uint8)
    out, fit, n = bacterial_mutation(bits, np.zeros(2), flat, enc, clones=5, rng=1)
    assert len(seen) == 3 and n == 2 * 3 * 4
    np.testing.assert_array_equal(out, bits)
    mutated = []
    for batch in seen:
        for b in range(2):  # the 4 clones of bacterium b: one gene changed, in all of them
            clones = batch[4 * b : 4 * b + 4]
            changed = np.flatnonzero((clones != 0).any(axis=0))
            assert len(changed) == 1 and np.all(clones[:, changed[0]] > 0)
            mutated.append((b, changed[0]))
    # Every segment is mutated exactly once per bacterium.
    for b in range(2):
        assert sorted(g for bb, g in mutated if bb == b) == [0, 1, 2]


def test_crossover_is_one_point_between_parents():
    rng = np.random.default_rng(0)
    parents = rng.integers(0, 2, (4, 16)).astype(np.uint8)
    kids = crossover(parents, 200, 1.0, rng)
    for k in kids:
        ok = any(
            np.array_equal(k[:c], a[:c]) and np.array_equal(k[c:], b[c:])
            for a in parents
            for b in parents
            for c in range(1, 16)
        )
        assert ok
    copies = crossover(parents, 50, 0.0, rng)
    assert all(any(np.array_equal(c, p) for p in parents) for c in copies)


def sphere(genes):
    return ((genes - [0.3, -0.7, 1.1]) ** 2).sum(axis=1)


ENC = Encoding(tuple(Gene(n, -2.0, 2.0, bits=12) for n in "xyz"))


def test_evolve_finds_the_minimum_and_records_every_generation():
    calls = []

    def f(g):
        calls.append(len(g))
        return sphere(g)

    s = PBGASettings(population=8, generations=20)
    ev = evolve(f, ENC, s, rng=5)
    assert ev.best_fitness < 1e-4
    np.testing.assert_allclose(ev.best_genes, [0.3, -0.7, 1.1], atol=0.01)
    assert len(ev.history) == 21 and [g.index for g in ev.history] == list(range(21))
    assert ev.n_evaluations == sum(calls) == s.evaluations(3)
    for gen in ev.history:
        assert gen.genes.shape == (8, 3) and gen.fitness.shape == (8,)
        np.testing.assert_allclose(gen.fitness, sphere(gen.genes))
        assert gen.best_fitness == gen.fitness.min()
    # Elitism and bacterial mutation: the best never gets worse from one generation on.
    trace = np.array([g.best_fitness for g in ev.history])
    assert np.all(np.diff(trace) <= 0)
    np.testing.assert_array_equal(trace, ev.best_fitness_per_generation)
    assert ev.best_dict() == {n: float(v) for n, v in zip("xyz", ev.best_genes, strict=True)}


def test_same_seed_same_result_and_describe_detail():
    a = evolve(sphere, ENC, PBGASettings(generations=4), rng=11, describe=lambda g: g.sum())
    b = evolve(sphere, ENC, PBGASettings(generations=4), rng=np.random.default_rng(11))
    np.testing.assert_array_equal(a.best_bits, b.best_bits)
    for ga, gb in zip(a.history, b.history, strict=True):
        np.testing.assert_array_equal(ga.genes, gb.genes)
    assert a.history[2].detail == pytest.approx(a.history[2].best_genes.sum())
    assert b.history[2].detail is None
    c = evolve(sphere, ENC, PBGASettings(generations=4), rng=12)
    assert not np.array_equal(a.history[0].genes, c.history[0].genes)
    quiet = evolve(sphere, ENC, PBGASettings(generations=4), rng=11, record=False)
    assert quiet.history == () and quiet.best_fitness == a.best_fitness


def test_initial_bacteria_seed_the_population():
    ev = evolve(sphere, ENC, PBGASettings(generations=0), rng=0, initial=[[0.3, -0.7, 1.1]])
    assert ev.best_fitness < 1e-6


@pytest.mark.parametrize(
    "bad",
    [
        dict(population=1),
        dict(generations=-1),
        dict(clones=1),
        dict(mutation_rate=1.5),
        dict(crossover_rate=math.nan),
        dict(selection=0),
        dict(elite=11),
        dict(population=3.5),
    ],
)
def test_bad_ga_settings(bad):
    with pytest.raises(SettingsError):
        PBGASettings(**bad)


@pytest.mark.parametrize(
    "bad",
    [
        dict(lo=1.0, hi=1.0),
        dict(lo=0.0, hi=1.0, scale="log"),
        dict(lo=0.0, hi=1.0, scale="cubic"),
        dict(lo=0, hi=1, bits=0),
        dict(lo=math.nan, hi=1.0),
    ],
)
def test_bad_genes(bad):
    with pytest.raises(SettingsError):
        Gene("g", **bad)
    with pytest.raises(SettingsError):
        Encoding(())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_genes=st.integers(1, 5), bits=st.integers(1, 30))
def test_the_chromosome_decodes_as_each_gene_decodes_its_own_bits(seed, n_genes, bits):
    rng = np.random.default_rng(seed)
    genes = tuple(
        Gene(f"g{i}", lo, lo * 10 ** rng.uniform(0.1, 6), bits=bits, scale=scale)
        for i, (lo, scale) in enumerate(
            (rng.uniform(1e-6, 1.0), rng.choice(["linear", "log"])) for _ in range(n_genes)
        )
    )
    enc = Encoding(genes)
    chromosomes = rng.integers(0, 2, (20, enc.n_bits)).astype(np.uint8)
    by_gene = [
        g.decode(chromosomes[:, sl].astype(np.int64) @ (1 << np.arange(g.bits - 1, -1, -1)))
        for g, sl in zip(genes, enc.segments, strict=True)
    ]
    np.testing.assert_array_equal(enc.decode(chromosomes), np.column_stack(by_gene))


def _bounded(f):
    # A fitness that honours a bound as the planner's does: past it, any larger value.
    def fitness(genes, bound=None):
        v = f(genes)
        return v if bound is None else np.where(v > bound.reshape(-1), np.inf, v)

    return fitness


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_bounded_fitness_evolves_exactly_as_the_plain_one(seed):
    # Bacterial mutation keeps a clone only if it beats its bacterium: a fitness told that
    # bound may give up on the others, and evolution is the same to the bit.
    rastrigin = lambda g: (g**2 - 3 * np.cos(2 * np.pi * g)).sum(axis=1)  # noqa: E731
    s = PBGASettings(population=6, generations=5)
    plain = evolve(rastrigin, ENC, s, rng=seed)
    bounded = evolve(_bounded(rastrigin), ENC, s, rng=seed, bounded=True)
    np.testing.assert_array_equal(plain.best_bits, bounded.best_bits)
    np.testing.assert_array_equal(
        plain.best_fitness_per_generation, bounded.best_fitness_per_generation
    )
    for a, b in zip(plain.history, bounded.history, strict=True):
        np.testing.assert_array_equal(a.genes, b.genes)
        np.testing.assert_array_equal(a.fitness, b.fitness)
    assert plain.n_evaluations == bounded.n_evaluations
