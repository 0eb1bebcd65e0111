"""The end-to-end pipeline and its report (issue 4)."""

import json
import sys

import numpy as np
import pytest

from pbpf_lab import report as report_mod
from pbpf_lab.cli import main
from pbpf_lab.commands import replay
from pbpf_lab.errors import ImageError, MissionError, OutputExistsError
from pbpf_lab.maps import data_path, paper_map
from pbpf_lab.pipeline import PipelineSettings, run_pipeline
from pbpf_lab.report import read_report, write_pipeline_report
from pbpf_lab.robot import distance_to_polyline

M0 = paper_map("map0")
FIGURES = {
    "detection.png",
    "template.png",
    "correlation.png",
    "field_path.png",
    "evolution.png",
    "runs.png",
    "trajectory.png",
}


@pytest.fixture(scope="module")
def result():
    return run_pipeline(
        M0.image_path,
        M0.start_m,
        M0.goal_m,
        truth_px=M0.truth_px,
        settings=PipelineSettings(runs=3),
        workers=1,
    )


def test_pipeline_reaches_the_goal_and_its_commands_replay_the_path(result):
    assert result.reached and result.detection.n_obstacles == 9
    assert result.score.missed == 0 and result.score.le_px < 0.5
    path = result.plan.path_m
    cmds = result.commands
    stops = replay(cmds)
    # the commands drive through their vertices, and end exactly on the goal
    assert distance_to_polyline(cmds.vertices_m, stops).max() <= 1e-9
    np.testing.assert_allclose(stops[-1], M0.goal_m, atol=1e-9)
    assert result.trajectory.final_error_m < 1e-9  # no wheel noise: ends on the goal
    # the planned path is kept beside the commands, which are few and keep the margin
    np.testing.assert_array_equal(cmds.path_m, path)
    assert cmds.path_length_m == pytest.approx(result.plan.length_m)
    assert len(cmds) <= 20 and cmds.distance_m <= cmds.path_length_m
    ws = result.experiment.workspace
    assert (
        result.commanded_clearance_m
        >= min(cmds.settings.margin_m, ws.path_clearance_m(path, 0.03)) - 1e-9
    )
    assert result.touched is False and result.executed_clearance_m >= 0
    # the best run replayed with its history is the experiment's best run
    assert result.plan.length_m == pytest.approx(result.experiment.best_run.length_m)
    assert len(result.plan.history) > 1


def test_report_has_every_figure_and_parses_back(result, tmp_path):
    out = write_pipeline_report(result, tmp_path / "r", paper=M0.paper)
    names = {p.name for p in out.iterdir()}
    assert FIGURES | {"report.html", "report.json", "commands.csv", "commands.json"} == names
    for f in FIGURES:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rep = read_report(out)
    assert set(rep["figures"]) == FIGURES
    assert rep["outcome"] == "reached" and rep["paper"]["best_m"] == M0.paper.best_m
    assert rep["detect"]["obstacles"] and rep["plan"]["best"]["outcome"] == "reached"
    assert rep["detect"]["scale"]["source"] == "default"
    assert rep["plan"]["runs"][0]["seed"] == 0 and len(rep["plan"]["runs"]) == 3
    assert (
        rep["commands"]["commands"] == json.loads((out / "commands.json").read_text())["commands"]
    )
    assert (out / "commands.csv").read_text().startswith("step,op,value,unit\n")
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(FIGURES)
    assert "src='http" not in html and 'src="http' not in html  # nothing fetched: offline


def test_an_interrupted_write_leaves_no_half_report(result, tmp_path, monkeypatch):
    def broken(*a, **k):  # Ctrl-C while the staged folder is being filled
        raise KeyboardInterrupt

    monkeypatch.setattr(report_mod, "write_json", broken)
    with pytest.raises(KeyboardInterrupt):
        write_pipeline_report(result, tmp_path / "r")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kwargs, error, stage",
    [
        (dict(image=data_path("missing.png")), ImageError, "detect:"),
        (dict(start_m=(0.72, 0.585)), MissionError, "plan:"),  # on obstacle 0 of map0
        (dict(goal_m=(5.0, 0.5)), MissionError, "plan:"),
    ],
)
def test_stage_refusals_name_the_stage(kwargs, error, stage):
    args = dict(image=M0.image_path, start_m=M0.start_m, goal_m=M0.goal_m)
    args.update(kwargs)
    with pytest.raises(error, match=f"^{stage}"):
        run_pipeline(
            args.pop("image"),
            args.pop("start_m"),
            args.pop("goal_m"),
            settings=PipelineSettings(runs=1),
        )


def test_demo_numbers_match_detect_and_plan_run_alone(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # as a person at a terminal
    assert (
        main(
            [
                "demo",
                "--runs",
                "3",
                "--workers",
                "1",
                "--wheel-noise",
                "0",
                "--out",
                str(tmp_path / "demo"),
            ]
        )
        == 0
    )
    out, err = capsys.readouterr()
    assert f"{tmp_path / 'demo'}/report.html" in out
    # The user is told what runs before each long step (stderr, so stdout stays clean).
    assert err.index("detecting obstacles") < err.index("drawing the report")
    rep = read_report(tmp_path / "demo")
    assert main(["detect", str(M0.image_path), "--json"]) == 0
    det = json.loads(capsys.readouterr().out)
    assert [o["x_px"] for o in det["obstacles"]] == [o["x_px"] for o in rep["detect"]["obstacles"]]
    obstacles = tmp_path / "obstacles.json"
    obstacles.write_text(json.dumps(det))
    start, goal = (",".join(map(str, p)) for p in (M0.start_m, M0.goal_m))
    assert (
        main(
            [
                "plan",
                "--obstacles",
                str(obstacles),
                "--start",
                start,
                "--goal",
                goal,
                "--runs",
                "3",
                "--workers",
                "1",
                "--json",
            ]
        )
        == 0
    )
    plan = json.loads(capsys.readouterr().out)

    def timeless(runs):
        return [{k: v for k, v in r.items() if k != "seconds"} for r in runs]

    assert timeless(plan["runs"]) == timeless(rep["plan"]["runs"])
    for key in ("stats", "optimal_m", "obstacles_m", "settings"):
        assert plan[key] == rep["plan"][key], key
    assert plan["best"]["path_m"] == rep["plan"]["best"]["path_m"]


def test_existing_output_is_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    assert main(["demo", "--runs", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "exists; pass --force" in err and len(err.strip().splitlines()) == 1
    assert [p.name for p in out.iterdir()] == ["mine.txt"]
    with pytest.raises(OutputExistsError):
        write_pipeline_report(None, out)


def test_run_measures_the_scale_from_the_obstacles_and_the_report_says_so(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(
        [
            "run",
            str(M0.image_path),
            "--start",
            "1.25,0.62",
            "--goal",
            "0.31,0.62",
            "--obstacle-diameter-m",
            "0.1",
            "--runs",
            "1",
            "--workers",
            "1",
            "--out",
            str(out),
        ]
    ) in (0, 1)
    rep = read_report(out)
    assert rep["detect"]["scale"]["source"] == "obstacle diameter"
    radii = [o["r_px"] for o in rep["detect"]["obstacles"]]
    assert rep["detect"]["metres_per_px"] == pytest.approx(0.1 / (2 * np.median(radii)))
    assert "the obstacles&#x27; known diameter, 0.1 m" in (out / "report.html").read_text()


def test_run_command_refuses_bad_input_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    assert (
        main(["run", str(bad), "--start", "0.1,0.1", "--goal", "1,1", "--out", str(tmp_path / "o")])
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith("pbpf-lab run: error: detect:") and "\n" not in err
    assert not (tmp_path / "o").exists()
