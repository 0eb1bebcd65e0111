import csv
import io
import json

import numpy as np
import pytest

from pbpf_lab.cli import main
from pbpf_lab.maps import paper_map
from pbpf_lab.optimal import optimal_path

FAST = ["--population", "6", "--generations", "3"]


def run_json(capsys, *argv):
    code = main(["plan", *argv, "--json", *FAST])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_plan_json_shape_for_a_bundled_map(capsys):
    code, d = run_json(capsys, "--map", "map2")
    assert code == 0
    m = paper_map("map2")
    assert d["map"] == "map2"
    assert d["start_m"] == list(m.start_m) and d["goal_m"] == list(m.goal_m)
    assert d["robot_radius_m"] == 0.03
    np.testing.assert_allclose(d["obstacles_m"], m.workspace().obstacles_m)
    assert d["settings"]["genes"] == "via" and d["settings"]["ga"]["generations"] == 3
    assert len(d["runs"]) == 1
    assert set(d["runs"][0]) >= {"seed", "ka", "kr", "length_m", "outcome"}
    best = d["best"]
    assert set(best) >= {"ka", "kr", "length_m", "outcome", "path_m"}
    assert best["outcome"] == "reached"
    assert best["path_m"][0] == list(m.start_m) and best["path_m"][-1] == list(m.goal_m)
    seg = np.hypot(*np.diff(np.array(best["path_m"]), axis=0).T).sum()
    assert best["length_m"] == pytest.approx(seg)
    assert set(d["stats"]) >= {"best_m", "mean_m", "worst_m", "std_m", "success_rate"}
    assert d["stats"]["best_m"] == best["length_m"] and d["stats"]["success_rate"] == 1.0
    assert d["stats"]["std_m"] is None  # one run: no sample standard deviation
    opt = optimal_path(m.workspace(), m.start_m, m.goal_m, 0.03).length_m
    assert d["optimal_m"] == pytest.approx(opt) and best["length_m"] >= opt
    assert d["seconds"] > 0
    assert d["paper"]["best_m"] == m.paper.best_m


def test_runs_use_consecutive_seeds_and_one_run_replays(capsys):
    _, d = run_json(capsys, "--map", "map3", "--runs", "2", "--seed", "5", "--workers", "1")
    assert [r["seed"] for r in d["runs"]] == [5, 6]
    _, one = run_json(capsys, "--map", "map3", "--runs", "1", "--seed", "6")
    assert one["runs"][0]["ka"] == d["runs"][1]["ka"]
    assert one["runs"][0]["length_m"] == d["runs"][1]["length_m"]


def test_obstacles_file_from_detect(tmp_path, capsys):
    detect = {
        "image": {"path": "x.png", "width": 640, "height": 480},
        "metres_per_px": 1.74 / 640,
        "obstacles": [
            {
                "x_px": 320,
                "y_px": 240,
                "r_px": 20,
                "x_m": 0.87,
                "y_m": 0.6525,
                "r_m": 0.054,
                "dc": 0.9,
            }
        ],
    }
    f = tmp_path / "obstacles.json"
    f.write_text(json.dumps(detect))
    code, d = run_json(
        capsys,
        "--obstacles",
        str(f),
        "--start",
        "0.3,0.65",
        "--goal",
        "1.4,0.65",
        "--genes",
        "rho",
        "--robot-radius",
        "0.04",
    )
    assert code == 0 and d["map"] is None and d["robot_radius_m"] == 0.04
    assert d["obstacles_m"] == [[0.87, 0.6525, 0.054]]
    assert d["best"]["outcome"] == "reached"
    assert set(d["best"]["genes"]) == {"ka", "kr", "rho0_m"}


def test_readable_summary_and_figure(tmp_path, capsys):
    png = tmp_path / "plan.png"
    assert main(["plan", "--map", "map4", "--figure", str(png), *FAST]) == 0
    out = capsys.readouterr().out
    assert "map4" in out and "reached" in out and "optimal" in out and "paper" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_plan_that_fails_exits_1_and_says_why(capsys):
    code = main(["plan", "--map", "map0", "--genes", "paper", *FAST])
    out = capsys.readouterr().out
    assert code == 1 and "stuck" in out and "local minimum" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--map", "map0", "--robot-radius", "nan"], "robot_radius_m"),
        (["--map", "map0", "--robot-radius", "-0.01"], "robot_radius_m"),
        (["--map", "map0", "--step", "0"], "step_m"),
        (["--map", "map0", "--step", "inf"], "step_m"),
        (["--map", "map0", "--runs", "0"], "runs"),
        (["--map", "map0", "--escape", "-1"], "max_virtual"),
        (["--map", "map0", "--max-steps", "0"], "max_steps"),
        (["--map", "map0", "--runs", "2", "--workers", "0"], "workers"),
        (["--map", "map0", "--population", "1"], "population"),
        (["--map", "map0", "--seed", "-3"], "seed"),
        (["--map", "map0", "--start", "2.5,0.5"], "outside"),
        (["--map", "map0", "--goal", "0.712,0.585"], "inside an obstacle"),
        (["--map", "map0", "--start", "1,2,3"], "X,Y"),
        (["--obstacles", "missing.json", "--start", "0.1,0.1", "--goal", "1,1"], "not found"),
        (["--obstacles", "BAD", "--start", "0.1,0.1", "--goal", "1,1"], "malformed"),
        (["--obstacles", "BAD", "--goal", "1,1"], "--start"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    bad = tmp_path / "bad.json"
    bad.write_text('{"obstacles": [{"x_m": 1}]}')
    argv = [str(bad) if a == "BAD" else a for a in argv]
    assert main(["plan", *FAST, *argv]) == 2  # argv last: its values win
    err = capsys.readouterr().err.strip()
    assert err.startswith("pbpf-lab plan: error:") and message in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("argv", [["--map", "map9"], ["--map", "map0", "--genes", "magic"], []])
def test_usage_errors_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(["plan", *argv])
    assert exc.value.code == 2


def test_reproduce_writes_markdown_and_csv(tmp_path, capsys):
    out = tmp_path / "table2"
    assert main(["reproduce", "--runs", "1", "--variants", "paper,via", "--out", str(out)]) == 0
    md = (out / "table2.md").read_text()
    assert md == capsys.readouterr().out
    assert "| map0 | 0% (stuck) |" in md  # the paper's gene set is trapped on map0
    rows = list(csv.DictReader(io.StringIO((out / "table2.csv").read_text())))
    assert len(rows) == 12 and {r["variant"] for r in rows} == {"paper", "via"}
    via = [r for r in rows if r["variant"] == "via"]
    assert all(r["success_rate"] == "1" for r in via)
    for r in via:
        assert float(r["best_m"]) >= float(r["optimal_m"])
        assert float(r["best_over_paper"]) == pytest.approx(
            float(r["best_m"]) / float(r["paper_best_m"]), rel=1e-5
        )
    # An existing folder is refused (before any computing) unless --force.
    assert main(["reproduce", "--runs", "1", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["reproduce", "--runs", "1", "--variants", "nope"]) == 2
    assert "unknown variant" in capsys.readouterr().err
