import json

import numpy as np
import pytest

from pbpf_lab.cli import main
from pbpf_lab.maps import data_path
from pbpf_lab.workspace import Workspace

MAP0 = str(data_path("map0.png"))


def test_json_shape_and_round_trip(capsys, tmp_path):
    assert main(["detect", MAP0, "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)
    assert data["image"] == {"path": MAP0, "width": 640, "height": 480}
    assert isinstance(data["metres_per_px"], float) and isinstance(data["seconds"], float)
    assert len(data["obstacles"]) == 9 and data["dc"] > 0.9
    for o in data["obstacles"]:
        assert {"x_px", "y_px", "r_px", "x_m", "y_m", "r_m", "dc"} <= set(o)
        assert o["x_m"] == pytest.approx(o["x_px"] * data["metres_per_px"])
    p = tmp_path / "obs.json"
    p.write_text(out)
    assert Workspace.from_json(p).n_obstacles == 9


def test_table_and_options(capsys):
    assert (
        main(
            [
                "detect",
                MAP0,
                "--radius",
                "19.8",
                "--metres-per-px",
                "0.01",
                "--background",
                str(data_path("floor.png")),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "9 obstacle(s)" in out and "image DC" in out and "0.01 m/px" in out


def test_scale_from_the_picture_and_a_radius_range(capsys):
    assert (
        main(
            ["detect", MAP0, "--json", "--scale-points", "0,0,300,400", "--scale-distance-m", "1.5"]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["metres_per_px"] == pytest.approx(1.5 / 500)
    assert data["scale"]["source"] == "two points"
    assert main(["detect", MAP0, "--json", "--obstacle-diameter-m", "0.1"]) == 0
    data = json.loads(capsys.readouterr().out)
    radii = [o["r_px"] for o in data["obstacles"]]
    assert data["metres_per_px"] == pytest.approx(0.1 / (2 * np.median(radii)))
    assert data["scale"]["source"] == "obstacle diameter"
    assert all(o["r_m"] == pytest.approx(0.05, rel=0.02) for o in data["obstacles"])
    assert main(["detect", MAP0, "--radius-range", "15:32"]) == 0
    out = capsys.readouterr().out
    assert "9 obstacle(s)" in out and "the default: the paper's camera" in out


def test_radius_method_area_is_the_papers_and_edges_the_default(capsys):
    from pbpf_lab.detection import RADIUS_METHODS, DetectionSettings, detect

    got = {}
    for method in RADIUS_METHODS:  # the command's choices, written out there
        args = ["detect", MAP0, "--json"] + (
            ["--radius-method", method] if method == "area" else []
        )
        assert main(args) == 0
        got[method] = [o["r_px"] for o in json.loads(capsys.readouterr().out)["obstacles"]]
        lib = detect(MAP0, settings=DetectionSettings(radius_method=method))
        np.testing.assert_allclose(got[method], lib.obstacles_px[:, 2])
    assert got["edges"] != got["area"]
    with pytest.raises(SystemExit) as exc:
        main(["detect", MAP0, "--radius-method", "rays"])
    assert exc.value.code == 2 and "invalid choice" in capsys.readouterr().err


def _write(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    return str(p)


@pytest.mark.parametrize(
    "case",
    [
        "missing",
        "empty",
        "text",
        "truncated",
        "huge",
        "tpl_large",
        "tpl_flat",
        "radius",
        "scale",
        "range_empty",
        "range_inverted",
        "range_text",
        "range_one",
        "range_huge",
        "points_same",
        "points_three",
        "distance_zero",
        "distance_alone",
        "diameter_zero",
        "diameter_no_obstacle",
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    import cv2

    good = data_path("map0.png").read_bytes()
    args = {
        "missing": [str(tmp_path / "nope.png")],
        "empty": [_write(tmp_path, "e.png", b"")],
        "text": [_write(tmp_path, "t.png", b"hello")],
        "truncated": [_write(tmp_path, "c.png", good[:5000])],
        "huge": [_write(tmp_path, "h.png", good[:16] + (10**5).to_bytes(4, "big") * 2 + good[24:])],
        "tpl_large": [
            MAP0,
            "--template",
            _write(
                tmp_path,
                "big.png",
                cv2.imencode(
                    ".png", np.pad(np.zeros((600, 700), np.uint8), 40, constant_values=200)
                )[1].tobytes(),
            ),
        ],
        "tpl_flat": [
            MAP0,
            "--template",
            _write(
                tmp_path,
                "flat.png",
                cv2.imencode(".png", np.full((40, 40), 128, np.uint8))[1].tobytes(),
            ),
        ],
        "radius": [MAP0, "--radius", "-3"],
        "scale": [MAP0, "--metres-per-px", "nan"],
        "range_empty": [MAP0, "--radius-range", "20:20"],
        "range_inverted": [MAP0, "--radius-range", "30:15"],
        "range_text": [MAP0, "--radius-range", "small:large"],
        "range_one": [MAP0, "--radius-range", "20"],
        "range_huge": [MAP0, "--radius-range", "100:300"],
        "points_same": [MAP0, "--scale-points", "5,5,5,5", "--scale-distance-m", "1"],
        "points_three": [MAP0, "--scale-points", "5,5,5", "--scale-distance-m", "1"],
        "distance_zero": [MAP0, "--scale-points", "0,0,9,9", "--scale-distance-m", "0"],
        "distance_alone": [MAP0, "--scale-distance-m", "2"],
        "diameter_zero": [MAP0, "--obstacle-diameter-m", "0"],
        "diameter_no_obstacle": [str(data_path("floor.png")), "--obstacle-diameter-m", "0.1"],
    }[case]
    assert main(["detect", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pbpf-lab detect: error: ") and err.count("\n") == 1
    assert "Traceback" not in err


def test_template_and_radius_are_exclusive(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["detect", MAP0, "--radius", "5", "--template", MAP0])
    assert exc.value.code == 2


def test_camera_frame_from_a_video_source(tmp_path, capsys):
    # OpenCV's VideoCapture takes a video file as it takes a camera: a clip of map0 stands
    # in for a camera looking at the workspace.
    import cv2

    frame = cv2.imread(MAP0)
    clip = str(tmp_path / "cam.avi")
    writer = cv2.VideoWriter(clip, cv2.VideoWriter_fourcc(*"MJPG"), 5, (640, 480))
    for _ in range(3):
        writer.write(frame)
    writer.release()
    assert main(["detect", "--camera", clip, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["image"]["path"] is None and data["image"]["width"] == 640
    assert len(data["obstacles"]) == 9


@pytest.mark.parametrize(
    "args, message",
    [
        (["--camera", "97"], "no camera at 97"),
        ([MAP0, "--camera", "0"], "one of the two"),
        ([], "one of the two"),
    ],
)
def test_camera_mistakes_are_one_line_and_exit_2(capsys, args, message):
    assert main(["detect", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
