"""`pbpf-lab calibrate`, and `detect` / `run` with a camera file, floor points or markers."""

import json

import cv2
import numpy as np
import pytest
from test_camera import board_photos, lens
from test_floor import corner_points, tilted

from pbpf_lab.camera import load_camera_model
from pbpf_lab.cli import main
from pbpf_lab.markers import MarkerLayout, paint_marker
from pbpf_lab.scene import SceneSettings, synthesize_scene
from pbpf_lab.workspace import Workspace

OBSTACLES_M = np.array([[0.22, 0.18, 0.04], [0.55, 0.22, 0.04], [0.42, 0.45, 0.04]])


def png(path, image):
    cv2.imwrite(str(path), np.rint(np.clip(image, 0, 1) * 255).astype(np.uint8))
    return str(path)


def tilted_frame(tmp_path, markers=None):
    """A 320 x 240 frame of three obstacles on a floor, seen by a camera pitched 15°."""
    truth = tilted(15)
    s = 0.001
    flat = SceneSettings(gradient=0.0, noise_sigma=0.0, blur_sigma_px=0.0)
    drawing = synthesize_scene(OBSTACLES_M / s + [100, 100, 0], (800, 900), rng=1, settings=flat)
    refl = np.array(drawing.image)
    if markers is not None:
        for i in markers.centres_m:
            paint_marker(refl, markers, i, s, (-0.1, -0.1))
    frame = truth.render_floor(refl, s, origin_m=(-0.1, -0.1), fill=0.62)
    return png(tmp_path / "frame.png", frame), truth


def floor_points(tmp_path, truth, points=None):
    p = tmp_path / "points.json"
    p.write_text(json.dumps((corner_points(truth) if points is None else points).tolist()))
    return str(p)


def assert_on_the_floor(obstacles, tol_m=0.003):
    got = np.array(sorted((o["x_m"], o["y_m"], o["r_m"]) for o in obstacles))
    assert np.abs(got - OBSTACLES_M[np.argsort(OBSTACLES_M[:, 0])]).max() < tol_m


def test_calibrate_writes_a_camera_file_and_names_the_photos_left_out(tmp_path, capsys):
    photos = [
        png(tmp_path / f"board{k}.png", p)
        for k, p in enumerate(board_photos(lens(-0.2), 5, np.random.default_rng(0)))
    ]
    blank = png(tmp_path / "blank.png", np.full((240, 320), 0.5))
    out = tmp_path / "camera.json"
    code = main(
        ["calibrate", *photos, blank, "--pattern", "9x6", "--square-m", "0.02", "--out", str(out)]
    )
    text = capsys.readouterr().out
    assert code == 0
    assert f"left out {blank}: no 9x6 board found" in text and "5 of 6 photos used" in text
    cam = load_camera_model(out)
    assert cam.image_size == (320, 240) and cam.dist_coeffs[0] == pytest.approx(-0.2, abs=0.04)
    assert cam.calibration["photos_used"] == photos


@pytest.mark.parametrize(
    "args, message",
    [
        (["--pattern", "9x6", "--square-m", "0.02"], "give --out"),
        (["--pattern", "9x6", "--out", "x.json"], "give --square-m"),
        (["--pattern", "9x", "--square-m", "0.02", "--out", "x.json"], "COLSxROWS"),
        (["--pattern", "9x6", "--square-m", "-1", "--out", "x.json", "a.png"], "square size"),
        (["--pattern", "9x6", "--square-m", "0.02", "--out", "x.json"], "give the photos"),
        (
            ["--pattern", "9x6", "--square-m", "0.02", "--out", "x.json", "missing.png"],
            "photo missing.png",
        ),
    ],
)
def test_calibrate_refuses_bad_input_in_one_line(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["calibrate", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()


def test_too_few_boards_is_an_error_and_no_file(tmp_path, capsys):
    blanks = [png(tmp_path / f"b{k}.png", np.full((240, 320), 0.5)) for k in range(4)]
    out = tmp_path / "camera.json"
    assert (
        main(["calibrate", *blanks, "--pattern", "9x6", "--square-m", "0.02", "--out", str(out)])
        == 2
    )
    err = capsys.readouterr().err
    assert "0 of 4 photos show the 9x6 board" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_print_the_board_and_the_markers(tmp_path, capsys):
    board, sheet = tmp_path / "board.png", tmp_path / "markers.png"
    assert (
        main(
            [
                "calibrate",
                "--print-board",
                str(board),
                "--pattern",
                "9x6",
                "--square-m",
                "0.025",
                "--dpi",
                "100",
            ]
        )
        == 0
    )
    assert "print it at 100 %" in capsys.readouterr().out
    assert cv2.imread(str(board), cv2.IMREAD_GRAYSCALE).shape == (882, 1176)
    assert main(["calibrate", "--print-markers", str(sheet), "--marker-side-m", "0.05"]) == 0
    from pbpf_lab.markers import find_markers

    assert sorted(find_markers(cv2.imread(str(sheet), cv2.IMREAD_GRAYSCALE))) == [0, 1, 2, 3]


def test_detect_places_a_tilted_cameras_obstacles_on_the_floor(tmp_path, capsys):
    frame, truth = tilted_frame(tmp_path)
    pts = floor_points(tmp_path, truth)
    assert (
        main(["detect", frame, "--floor-points", pts, "--obstacle-diameter-m", "0.08", "--json"])
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert len(data["obstacles"]) == 3
    assert_on_the_floor(data["obstacles"])
    cal = data["calibration"]
    assert cal["source"] == "floor points" and "no lens model" in cal["summary"]
    assert data["workspace_m"]["bounds"] == "camera's view"
    p = tmp_path / "obstacles.json"
    p.write_text(json.dumps(data))
    ws = Workspace.from_json(p)
    assert (ws.width_m, ws.height_m) == (
        data["workspace_m"]["width_m"],
        data["workspace_m"]["height_m"],
    )
    # One scale for the whole frame (the frame centre's) finds them, and misplaces them.
    s = truth.median_metres_per_px()
    assert (
        main(["detect", frame, "--json", "--metres-per-px", str(s), "--radius", str(0.04 / s)]) == 0
    )
    one = json.loads(capsys.readouterr().out)
    assert one["calibration"]["source"] == "scale" and len(one["obstacles"]) == 3
    with pytest.raises(AssertionError):
        assert_on_the_floor(one["obstacles"], 0.02)


def test_detect_table_says_which_calibration(tmp_path, capsys):
    frame, truth = tilted_frame(tmp_path)
    pts = floor_points(tmp_path, truth)
    camera = tmp_path / "camera.json"
    lens().save(camera)
    assert (
        main(
            [
                "detect",
                frame,
                "--floor-points",
                pts,
                "--camera-model",
                str(camera),
                "--floor-bounds",
                "0.8,0.6",
                "--obstacle-diameter-m",
                "0.08",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "calibrated: floor points: homography from 4 points (lens without distortion)" in out
    assert "workspace 0.800 x 0.600 m (given)" in out and "3 obstacle(s)" in out


def test_detect_with_markers_leaves_them_out(tmp_path, capsys):
    layout = MarkerLayout.at_corners(0.8, 0.6, side_m=0.06)
    frame, truth = tilted_frame(tmp_path, layout)
    lay = tmp_path / "layout.json"
    lay.write_text(json.dumps(layout.to_dict()))
    assert (
        main(
            [
                "detect",
                frame,
                "--floor-markers",
                str(lay),
                "--obstacle-diameter-m",
                "0.08",
                "--json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["calibration"]["source"] == "markers" and data["calibration"]["markers_found"] == 4
    assert_on_the_floor(data["obstacles"])


@pytest.mark.parametrize(
    "extra, message",
    [
        (
            lambda t, tr: ["--floor-points", floor_points(t, tr, np.array([[1, 1, 0, 0]] * 3))],
            "3 points, and the floor's homography needs at least 4",
        ),
        (
            lambda t, tr: [
                "--floor-points",
                floor_points(
                    t,
                    tr,
                    np.array([[10, 10, 0, 0], [100, 10, 1, 0], [200, 10, 2, 0], [50, 200, 0, 1]]),
                ),
            ],
            "three of four lie on one line",
        ),
        (lambda t, tr: ["--floor-points", str(_write(t / "p.json", "[[1, 2, 3, NaN]] "))], "NaN"),
        (
            lambda t, tr: ["--camera-model", str(_write(t / "c.json", "{oops"))],
            "cannot read camera file",
        ),
        (lambda t, tr: ["--camera-model", str(t / "none.json")], "camera file not found"),
        (
            lambda t, tr: [
                "--floor-markers",
                str(_write(t / "m.json", json.dumps(MarkerLayout.at_corners(0.8, 0.6).to_dict()))),
            ],
            "0 of the layout's 4 markers found",
        ),
        (
            lambda t, tr: ["--floor-points", floor_points(t, tr), "--metres-per-px", "0.01"],
            "drop --metres-per-px",
        ),
        (lambda t, tr: ["--floor-bounds", "1,1"], "--floor-bounds needs"),
        (
            lambda t, tr: ["--floor-points", floor_points(t, tr), "--floor-bounds", "1"],
            "floor bounds must be W,H",
        ),
    ],
)
def test_bad_calibration_input_is_one_line_and_exit_2(tmp_path, capsys, extra, message):
    frame, truth = tilted_frame(tmp_path)
    assert main(["detect", frame, *extra(tmp_path, truth)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def _write(path, text):
    path.write_text(text)
    return path


def test_run_plans_on_the_floor_and_the_report_says_how(tmp_path, capsys):
    frame, truth = tilted_frame(tmp_path)
    pts = floor_points(tmp_path, truth)
    out = tmp_path / "report"
    code = main(
        [
            "run",
            frame,
            "--floor-points",
            pts,
            "--floor-bounds",
            "0.8,0.6",
            "--obstacle-diameter-m",
            "0.08",
            "--start",
            "0.05,0.05",
            "--goal",
            "0.75,0.55",
            "--runs",
            "2",
            "--workers",
            "1",
            "--out",
            str(out),
        ]
    )
    assert code in (0, 1)
    report = json.loads((out / "report.json").read_text())
    assert report["detect"]["calibration"]["source"] == "floor points"
    assert_on_the_floor(report["detect"]["obstacles"])
    assert report["plan"]["width_m"] == 0.8
    html = (out / "report.html").read_text()
    assert "calibration" in html and "floor points" in html
    assert (out / "floor.png").exists()
