"""One outcome type: every result says what happened with a string enum, whose members equal
their values (student code comparing with strings keeps working) and print as them."""

import json
from enum import Enum

import numpy as np
import pytest

from pbpf_lab.course.field import walk
from pbpf_lab.detection import DetectionOutcome, detect
from pbpf_lab.experiment import run_experiment
from pbpf_lab.field import FieldParams
from pbpf_lab.maps import paper_map
from pbpf_lab.optimal import OptimalOutcome, optimal_path
from pbpf_lab.pbga import PBGASettings
from pbpf_lab.pbpf import PBPFSettings, plan
from pbpf_lab.pipeline import PipelineSettings, run_pipeline
from pbpf_lab.rollout import Outcome, rollout

M = paper_map("map4")
FAST = PBPFSettings(ga=PBGASettings(population=4, generations=1))


def _outcomes():
    ws = M.workspace()
    p = plan(ws, M.start_m, M.goal_m, FAST, rng=0, record=False)
    yield "detection", detect(M.render(rng=1).image).outcome, DetectionOutcome
    yield "empty detection", detect(np.full((120, 160), 0.5, np.float32)).outcome, DetectionOutcome
    yield "path", rollout(ws, M.start_m, M.goal_m, FieldParams()).outcome, Outcome
    yield "plan", p.outcome, Outcome
    yield "optimum", optimal_path(ws, M.start_m, M.goal_m).outcome, OptimalOutcome
    runs = run_experiment(ws, M.start_m, M.goal_m, FAST, runs=1, workers=1).runs
    yield "run", runs[0].outcome, Outcome
    r = run_pipeline(
        M.image_path, M.start_m, M.goal_m, settings=PipelineSettings(runs=1, planner=FAST)
    )
    yield "pipeline", r.outcome, Outcome
    yield "pipeline's json", json.loads(json.dumps(r.to_dict()))["outcome"], str


@pytest.mark.parametrize("what, outcome, kind", list(_outcomes()), ids=lambda v: str(v)[:20])
def test_every_outcome_is_a_string_enum_equal_to_its_value(what, outcome, kind):
    assert isinstance(outcome, kind)
    if kind is str:  # the JSON form: the plain value
        assert type(outcome) is str and outcome in {o.value for o in Outcome}
        return
    assert isinstance(outcome, Enum) and isinstance(outcome, str)
    assert outcome == outcome.value and str(outcome) == outcome.value
    assert f"{outcome}" == outcome.value  # as a student's print or f-string shows it


def test_the_students_walk_says_how_it_ended_with_the_same_enum():
    # Pure attraction on map0 runs straight into the U between start and goal: "collided".
    w = walk(
        lambda q, g, ka: ka * (g - q),
        lambda q, obs, kr, rho0, r: np.zeros(2),
        lambda path, window, min_progress, step_m: False,
        (m0 := paper_map("map0")).workspace(),
        m0.start_m,
        m0.goal_m,
        FieldParams(),
    )
    assert isinstance(w.outcome, Outcome) and w.outcome == "collided"
