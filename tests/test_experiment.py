import dataclasses
import json
import math

import numpy as np
import pytest
from _planning_helpers import ring

from pbpf_lab.errors import MissionError, SettingsError
from pbpf_lab.experiment import Mission, RunResult, Stats, run_experiment, run_experiments
from pbpf_lab.maps import paper_map
from pbpf_lab.pbga import PBGASettings
from pbpf_lab.pbpf import PBPFSettings, plan
from pbpf_lab.rollout import Outcome, RolloutSettings
from pbpf_lab.workspace import Workspace

QUICK = PBPFSettings(ga=PBGASettings(population=6, generations=3))


def fake_run(seed, length, outcome=Outcome.REACHED):
    return RunResult(
        seed=seed,
        genes={"ka": 1.0, "kr": 1e-4},
        length_m=length,
        outcome=outcome,
        reason="",
        path_m=np.zeros((1, 2)),
        remaining_m=0.0,
        n_evaluations=1,
        seconds=0.0,
    )


def test_stats_are_over_the_runs_that_reached_the_goal():
    runs = [
        fake_run(0, 1.2),
        fake_run(1, 9.0, Outcome.STUCK),
        fake_run(2, 1.4),
        fake_run(3, 1.3),
        fake_run(4, 0.4, Outcome.COLLIDED),
    ]
    s = Stats.of(runs)
    assert (s.best_m, s.worst_m) == (1.2, 1.4)
    assert s.mean_m == pytest.approx(1.3)
    assert s.std_m == pytest.approx(0.1)  # sample standard deviation (ddof=1)
    assert s.success_rate == pytest.approx(0.6) and (s.n_reached, s.n_runs) == (3, 5)
    none = Stats.of([fake_run(0, 2.0, Outcome.STUCK)])
    assert math.isnan(none.best_m) and none.success_rate == 0.0
    assert none.to_dict()["best_m"] is None
    assert math.isnan(Stats.of([fake_run(0, 1.0)]).std_m)


def test_run_i_is_seed_plus_i_and_replays_exactly():
    m = paper_map("map3")
    ws = m.workspace()
    seen = []
    ex = run_experiment(
        ws,
        m.start_m,
        m.goal_m,
        QUICK,
        runs=3,
        seed=10,
        workers=1,
        progress=lambda done, total, r: seen.append((done, total, r.seed)),
    )
    assert [r.seed for r in ex.runs] == [10, 11, 12]
    assert seen == [(1, 3, 10), (2, 3, 11), (3, 3, 12)]
    alone = plan(ws, m.start_m, m.goal_m, QUICK, rng=11, record=False)
    assert ex.runs[1].genes == alone.genes and ex.runs[1].length_m == alone.length_m
    replay = ex.replay(12)
    assert replay.genes == ex.runs[2].genes and len(replay.history) == 4
    assert ex.best_run.length_m == ex.stats.best_m
    assert ex.ratio_to_optimal("mean") == pytest.approx(ex.stats.mean_m / ex.optimal.length_m)


def test_a_process_pool_gives_the_same_runs_as_one_process():
    m = paper_map("map2")
    ws = m.workspace()
    missions = [
        (ws, m.start_m, m.goal_m, QUICK),
        (ws, m.start_m, m.goal_m, QUICK.with_(genes="paper")),
    ]
    pooled = run_experiments(missions, runs=3, seed=4, workers=2)
    serial = run_experiments(missions, runs=3, seed=4, workers=1)
    for a, b in zip(pooled, serial, strict=True):
        assert [r.genes for r in a.runs] == [r.genes for r in b.runs]
        assert [r.length_m for r in a.runs] == [r.length_m for r in b.runs]
        assert a.stats == b.stats
    assert set(pooled[1].runs[0].genes) == {"ka", "kr"}


def test_a_dask_executor_works_unchanged():
    distributed = pytest.importorskip("distributed")
    m = paper_map("map4")
    ws = m.workspace()
    serial = run_experiment(ws, m.start_m, m.goal_m, QUICK, runs=2, workers=1)
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        ex = run_experiment(ws, m.start_m, m.goal_m, QUICK, runs=2, executor=client.get_executor())
    assert [r.genes for r in ex.runs] == [r.genes for r in serial.runs]


def test_an_enclosed_goal_fails_in_every_run():
    ws = Workspace(ring((1.0, 0.6), 0.25))
    s = QUICK.with_(rollout=RolloutSettings(max_steps=1500))
    ex = run_experiment(ws, (0.3, 0.3), (1.0, 0.6), s, runs=2, workers=1)
    assert all(r.outcome is Outcome.UNREACHABLE for r in ex.runs)
    assert ex.stats.success_rate == 0 and math.isnan(ex.stats.mean_m)
    assert ex.best_run.outcome is Outcome.UNREACHABLE
    d = ex.to_dict()
    json.dumps(d, allow_nan=False)  # no NaN leaks into the JSON
    assert d["optimal_m"] is None and d["stats"]["best_m"] is None


def test_the_result_serialises_to_the_plan_json_shape():
    m = paper_map("map4")
    ex = run_experiment(m.workspace(), m.start_m, m.goal_m, QUICK, runs=2, workers=1)
    d = json.loads(json.dumps(ex.to_dict(), allow_nan=False))
    assert {
        "start_m",
        "goal_m",
        "robot_radius_m",
        "obstacles_m",
        "settings",
        "runs",
        "best",
        "stats",
        "optimal_m",
        "seconds",
    } <= set(d)
    assert {"seed", "ka", "kr", "length_m", "outcome"} <= set(d["runs"][0])
    assert {"ka", "kr", "length_m", "outcome", "path_m"} <= set(d["best"])
    assert d["best"]["path_m"][0] == list(m.start_m) and d["best"]["path_m"][-1] == list(m.goal_m)
    assert {"best_m", "mean_m", "worst_m", "std_m", "success_rate"} <= set(d["stats"])
    assert d["optimal_m"] == pytest.approx(ex.optimal.length_m)


def test_bad_experiment_input_is_refused_before_any_run():
    m = paper_map("map1")
    ws = m.workspace()
    with pytest.raises(SettingsError):
        run_experiment(ws, m.start_m, m.goal_m, QUICK, runs=0)
    with pytest.raises(SettingsError):
        run_experiment(ws, m.start_m, m.goal_m, QUICK, seed=-1)
    with pytest.raises(SettingsError):
        run_experiment(ws, m.start_m, m.goal_m, "fast")
    with pytest.raises(MissionError):
        run_experiment(ws, (5.0, 0.2), m.goal_m, QUICK, runs=2)


def test_a_mission_is_checked_when_made_and_tuples_still_work():
    m = paper_map("map4")
    mission = Mission(m.workspace().obstacles_m, [1.604, 1.088], np.array([0.517, 0.272]))
    assert isinstance(mission.workspace, Workspace)
    assert mission.start_m == (1.604, 1.088) and type(mission.goal_m[0]) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        mission.start_m = (0.0, 0.0)
    with pytest.raises(MissionError, match="inside an obstacle"):
        Mission(m.workspace(), m.start_m, tuple(m.workspace().obstacles_m[0, :2]))
    with pytest.raises(SettingsError, match="PBPFSettings"):
        Mission(m.workspace(), m.start_m, m.goal_m, settings={"genes": "via"})
    a, b = run_experiments(
        [mission, (m.workspace(), m.start_m, m.goal_m, QUICK)], runs=1, workers=1
    )
    assert a.start_m == b.start_m and a.goal_m == b.goal_m
