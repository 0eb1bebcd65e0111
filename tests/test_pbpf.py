import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _planning_helpers import ring, segment_clearance

from pbpf_lab.errors import MissionError, SettingsError
from pbpf_lab.maps import MAP_NAMES, paper_map
from pbpf_lab.pbga import PBGASettings
from pbpf_lab.pbpf import PBPFSettings, fitness_function, path_of, plan
from pbpf_lab.rollout import Outcome, RolloutSettings
from pbpf_lab.workspace import Workspace

FAST = PBGASettings(population=6, generations=4)


@pytest.mark.parametrize("name", MAP_NAMES)
def test_default_settings_reach_the_goal_on_every_map(name):
    m = paper_map(name)
    ws = m.workspace()
    p = plan(ws, m.start_m, m.goal_m, rng=0, record=False)
    assert p.outcome is Outcome.REACHED, p.reason
    assert segment_clearance(p.path_m, ws.obstacles_m, p.settings.robot_radius_m) >= -1e-12
    np.testing.assert_array_equal(p.path_m[0], m.start_m)
    np.testing.assert_array_equal(p.path_m[-1], m.goal_m)
    assert p.optimal.reached and p.ratio_to_optimal >= 1.0
    assert f"{p.ratio_to_optimal:.3f} x the optimum" in p.reason
    assert set(p.genes) == {"ka", "kr", "rho0_m", "via1_x_m", "via1_y_m"}
    assert p.params.ka == p.genes["ka"] and p.params.rho0_m == p.genes["rho0_m"]


def test_the_papers_gene_set_is_trapped_on_map0_and_escape_gets_out():
    m = paper_map("map0")
    ws = m.workspace()
    s = PBPFSettings(genes="paper", ga=FAST)
    p = plan(ws, m.start_m, m.goal_m, s, rng=1, record=False)
    assert p.outcome is Outcome.STUCK and "local minimum" in p.reason
    assert "a collision-free path of" in p.reason
    assert math.isnan(p.ratio_to_optimal)
    esc = plan(
        ws,
        m.start_m,
        m.goal_m,
        s.with_(rollout=RolloutSettings(max_virtual=30)),
        rng=1,
        record=False,
    )
    assert esc.reached and len(esc.path.virtual_obstacles_m) > 0
    assert esc.length_m > 1.3 * esc.optimal.length_m  # escaping from inside costs length


def test_same_seed_same_plan_other_seed_other_plan():
    m = paper_map("map3")
    ws = m.workspace()
    s = PBPFSettings(ga=FAST)
    a = plan(ws, m.start_m, m.goal_m, s, rng=7)
    b = plan(ws, m.start_m, m.goal_m, s, rng=np.random.default_rng(7))
    assert a.genes == b.genes
    np.testing.assert_array_equal(a.path_m, b.path_m)
    np.testing.assert_array_equal(a.history[-1].genes, b.history[-1].genes)
    c = plan(ws, m.start_m, m.goal_m, s, rng=8)
    assert c.genes != a.genes


def test_history_replays_evolution_with_each_best_path():
    m = paper_map("map2")
    ws = m.workspace()
    s = PBPFSettings(genes="rho", ga=PBGASettings(population=6, generations=5))
    p = plan(ws, m.start_m, m.goal_m, s, rng=2)
    assert len(p.history) == 6
    penalty = s.rollout.max_length_m
    for gen in p.history:
        assert gen.genes.shape == (6, 3)
        path = gen.detail
        if path.reached:
            assert path.length_m == pytest.approx(gen.best_fitness)
        else:
            assert gen.best_fitness == pytest.approx(penalty + path.remaining_m)
    assert p.history[-1].best_fitness == pytest.approx(p.length_m)
    np.testing.assert_array_equal(p.fitness_per_generation, [g.best_fitness for g in p.history])
    assert p.n_evaluations == s.ga.evaluations(3)


def test_fitness_ranks_every_failure_below_every_success_and_ignores_gain_scale():
    m = paper_map("map1")
    ws = m.workspace()
    s = PBPFSettings(genes="paper")
    f = fitness_function(ws, m.start_m, m.goal_m, s)
    genes = np.array([[1.0, 3e-5], [1.0, 1e-8], [4.0, 1.2e-4], [0.1, 3e-6]])
    v = f(genes)
    assert v[0] == pytest.approx(v[2]) == pytest.approx(v[3])  # only kr/ka matters
    ok = path_of(ws, m.start_m, m.goal_m, genes[0], s)
    bad = path_of(ws, m.start_m, m.goal_m, genes[1], s)
    assert ok.reached and not bad.reached
    assert v[0] == pytest.approx(ok.length_m) and v[1] > s.rollout.max_length_m > v[0]


def test_an_enclosed_goal_is_unreachable_within_the_budget():
    ws = Workspace(ring((1.0, 0.6), 0.25))
    s = PBPFSettings(ga=FAST, rollout=RolloutSettings(max_virtual=20, max_steps=2000))
    p = plan(ws, (0.3, 0.3), (1.0, 0.6), s, rng=0)
    assert p.outcome is Outcome.UNREACHABLE and not p.reached
    assert "enclosed" in p.reason
    assert p.path.n_steps <= 2000 and not p.path.reached
    assert all(not g.detail.reached for g in p.history)


def test_no_obstacles_plans_the_straight_line():
    p = plan(Workspace([]), (0.2, 0.3), (1.5, 1.0), PBPFSettings(ga=FAST), rng=0, record=False)
    assert p.reached
    assert p.length_m == pytest.approx(math.hypot(1.3, 0.7), rel=2e-3)
    assert p.ratio_to_optimal == pytest.approx(1.0, abs=2e-3)


def test_bad_missions_and_settings():
    ws = paper_map("map0").workspace()
    with pytest.raises(MissionError):
        plan(ws, (0.712, 0.585), (0.3, 0.6))  # start on an obstacle's centre
    with pytest.raises(MissionError):
        plan(ws, (1.3, 0.65), (3.0, 0.6))
    for bad in (
        dict(genes="magic"),
        dict(ka_range=(0, 1)),
        dict(kr_range=(1.0, 0.1)),
        dict(rho0_range_m=(math.nan, 0.2)),
        dict(rho0_m=-0.1),
        dict(n_via=0),
        dict(bits=1),
        dict(ka_range=3.0),
        dict(rollout=None),
    ):
        with pytest.raises(SettingsError):
            PBPFSettings(**bad)


def test_settings_serialise_whole():
    d = PBPFSettings().to_dict()
    assert d["genes"] == "via" and d["rollout"]["robot_radius_m"] == 0.03
    assert d["ga"]["population"] == PBGASettings().population


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(rng="x"), "rng must be None, a seed"),
        (dict(rng=-1), "rng must be a seed >= 0"),
        (dict(rng=1.5), "rng must be None, a seed"),
        (dict(settings=None), "PBPFSettings"),
    ],
)
def test_plan_refuses_bad_arguments_with_typed_errors(kw, message):
    m = paper_map("map4")
    with pytest.raises(SettingsError, match=message):
        plan(m.workspace(), m.start_m, m.goal_m, **kw)


def test_start_equal_to_goal_is_refused_not_divided_by():
    from pbpf_lab.experiment import run_experiment

    m = paper_map("map4")
    for f in (plan, run_experiment):
        with pytest.raises(MissionError, match="same point"):
            f(m.workspace(), m.start_m, m.start_m)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: PBGASettings(population=10**9), "population"),
        (lambda: PBGASettings(generations=10**9), "generations"),
        (lambda: RolloutSettings(max_steps=10**12), "max_steps"),
        (lambda: RolloutSettings(max_virtual=10**12), "max_virtual"),
    ],
)
def test_sizes_that_would_exhaust_memory_are_refused(make, message):
    with pytest.raises(SettingsError, match=message):
        make()


@pytest.mark.parametrize("name, genes", [("map0", "via"), ("map5", "via"), ("map1", "paper")])
def test_cutting_off_paths_at_the_bacteriums_length_changes_no_plan(name, genes):
    # The planner's fitness stops a clone's path once it cannot beat its bacterium: the
    # evolution is the one of the full paths, to the bit, with fewer steps.
    from pbpf_lab.pbga import evolve

    m = paper_map(name)
    ws = m.workspace()
    s = PBPFSettings(genes=genes)
    start, goal = np.array(m.start_m), np.array(m.goal_m)
    f = fitness_function(ws, start, goal, s)
    enc = s.encoding(ws)
    for seed in range(3):
        full = evolve(f, enc, s.ga, rng=seed, record=False)
        cut = evolve(f, enc, s.ga, rng=seed, record=False, bounded=True)
        np.testing.assert_array_equal(full.best_bits, cut.best_bits)
        np.testing.assert_array_equal(
            full.best_fitness_per_generation, cut.best_fitness_per_generation
        )


@pytest.mark.parametrize(
    "name, settings",
    [
        ("map0", PBPFSettings()),
        ("map5", PBPFSettings(n_via=2, bits=9)),
        ("map1", PBPFSettings(genes="paper")),
        ("map3", PBPFSettings(genes="rho", ga=PBGASettings(population=7, clones=3, elite=2))),
        ("map2", PBPFSettings(ga=PBGASettings(population=5, generations=3, elite=0))),
    ],
)
def test_the_compiled_evolution_is_pbga_evolve_to_the_bit(name, settings):
    # A plan evolves in one compiled call (pbpf_lab._pbpf_evolution); pbga.evolve with the
    # planner's fitness is the algorithm as written: every generation the same, to the bit.
    from pbpf_lab import _pbpf_evolution
    from pbpf_lab.pbga import evolve

    m = paper_map(name)
    ws = m.workspace()
    start, goal = np.array(m.start_m), np.array(m.goal_m)
    enc = settings.encoding(ws)
    rho0 = settings.rho0_m if settings.genes == "paper" else None
    assert _pbpf_evolution.compiled(enc)
    for seed in range(3):
        f = fitness_function(ws, start, goal, settings)
        ref = evolve(f, enc, settings.ga, rng=seed, record=True, bounded=True)
        got = _pbpf_evolution.evolve_paths(
            ws, start, goal, enc, rho0, settings.rollout, settings.ga,
            np.random.default_rng(seed), record=True,
        )  # fmt: skip
        np.testing.assert_array_equal(ref.best_bits, got.best_bits)
        assert ref.best_fitness == got.best_fitness
        assert ref.n_evaluations == got.n_evaluations
        np.testing.assert_array_equal(
            ref.best_fitness_per_generation, got.best_fitness_per_generation
        )
        for a, b in zip(ref.history, got.history, strict=True):
            np.testing.assert_array_equal(a.genes, b.genes)
            np.testing.assert_array_equal(a.fitness, b.fitness)


def test_a_genes_wider_than_the_tables_evolve_in_python_the_same_way():
    # 17-bit genes are not tabled: the plan runs pbga.evolve itself, with the same result.
    from pbpf_lab import _pbpf_evolution
    from pbpf_lab.pbga import evolve

    m = paper_map("map3")
    ws = m.workspace()
    s = PBPFSettings(bits=17, ga=PBGASettings(population=4, generations=2))
    assert not _pbpf_evolution.compiled(s.encoding(ws))
    p = plan(ws, m.start_m, m.goal_m, s, rng=4, record=False)
    f = fitness_function(ws, np.array(m.start_m), np.array(m.goal_m), s)
    ref = evolve(f, s.encoding(ws), s.ga, rng=4, record=False, bounded=True)
    np.testing.assert_array_equal(p.fitness_per_generation, ref.best_fitness_per_generation)


def test_the_optimum_is_computed_once_per_mission():
    # Plans of one mission share its optimum (the value, whatever the Workspace object).
    from pbpf_lab.optimal import optimal_path

    m = paper_map("map2")
    a = plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False)
    b = plan(m.workspace(), m.start_m, m.goal_m, rng=1, record=False)
    assert a.optimal is b.optimal
    fresh = optimal_path(m.workspace(), m.start_m, m.goal_m, 0.03)
    assert fresh.length_m == a.optimal.length_m
    np.testing.assert_array_equal(fresh.path_m, a.optimal.path_m)
    assert not a.optimal.path_m.flags.writeable
    other = plan(m.workspace(), m.start_m, (m.goal_m[0], m.goal_m[1] + 0.01), rng=0)
    assert other.optimal is not a.optimal


def test_warm_up_loads_every_kernel_a_plan_runs():
    # Binder's postBuild warms the planner with pbpf.warm_up: after it, a plan (recorded or
    # not, on a bundled map) compiles nothing new, so a fresh container only loads caches.
    code = """
import sys
from numba.core.registry import CPUDispatcher
from pbpf_lab.maps import paper_map
from pbpf_lab.pbpf import plan, warm_up
import pbpf_lab.experiment  # every module a plan may touch, imported before counting
def kernels():
    return {f"{name}.{k}": len(v.signatures) for name, mod in list(sys.modules.items())
            if name.startswith("pbpf_lab") for k, v in vars(mod).items()
            if isinstance(v, CPUDispatcher)}
warm_up()
before = kernels()
m = paper_map("map5")
plan(m.workspace(), m.start_m, m.goal_m, rng=1, record=True)
plan(m.workspace(), m.start_m, m.goal_m, rng=2, record=False)
after = kernels()
grew = sorted(k for k in after if after[k] > before.get(k, 0))
print("grew:", grew)
used = sorted(k for k in before if before[k])
print("warmed:", used)
"""
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=900,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    assert out.returncode == 0, out.stderr
    assert "grew: []" in out.stdout, out.stdout
    assert "pbpf_lab.rollout._rollout_batch" in out.stdout
    assert "pbpf_lab.optimal._segments_free_kernel" in out.stdout
