"""A fuzz test of the command line: valid commands mutated with hostile values and bad files
(hypothesis, derandomized in CI). Whatever the mutation, the command ends with exit code 0, 1
or 2, without a traceback, with exactly one line on stderr when it refuses (besides progress)
and none otherwise, and leaves nothing on disk beside the output it was asked for.

Commands run in this process through ``pbpf_lab.cli.main`` (``capfd`` sees what C libraries
write to file descriptor 2 too), with settings that keep each one fast; widen the search with
``HYPOTHESIS_PROFILE=explore``.
"""

import json
import os
import re
import shutil
import struct
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_cli_hostile import error_lines

from pbpf_lab.cli import main
from pbpf_lab.maps import data_path


def fuzz(examples: int):
    """Hypothesis settings of these tests: the profile's (derandomized in CI), five times the
    examples with ``HYPOTHESIS_PROFILE=explore``."""
    if os.environ.get("HYPOTHESIS_PROFILE") == "explore":
        examples *= 5
    return settings(
        deadline=None,
        max_examples=examples,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


FAST = ["--population", "4", "--generations", "1"]


@pytest.fixture(scope="module")
def garden(tmp_path_factory):
    """A folder of good and bad inputs, shared by every example."""
    d = tmp_path_factory.mktemp("garden")
    shutil.copy(data_path("map4.png"), d / "map.png")
    good = data_path("map4.png").read_bytes()
    jpg = bytearray(cv2.imencode(".jpg", np.zeros((48, 64), np.uint8))[1].tobytes())
    sof = jpg.index(b"\xff\xc0")
    jpg[sof + 5 : sof + 9] = struct.pack(">HH", 30000, 30000)
    files = {
        "bomb.jpg": bytes(jpg),
        "cut.png": good[: len(good) // 2],
        "empty.png": b"",
        "text.png": b"not an image",
        "deep.json": b"[" * 50_000 + b"]" * 50_000,
        "bigint.json": b"[[" + b"9" * 400 + b", 1, 1]]",
        "many.json": json.dumps({"obstacles_m": [[0.5, 0.5, 0.001]] * 1001}).encode(),
        "nan.json": b'{"obstacles_m": [[NaN, 0.5, 0.1]]}',
        "obstacles.json": json.dumps({"obstacles_m": [[0.9, 0.65, 0.05]]}).encode(),
        os.fsdecode(b"odd\xff.png"): good,
    }
    for name, data in files.items():
        (d / name).write_bytes(data)
    os.mkfifo(d / "fifo")
    (d / "folder").mkdir()
    return d


def hostile_values(garden: Path) -> list[str]:
    files = [
        "bomb.jpg",
        "cut.png",
        "empty.png",
        "text.png",
        "deep.json",
        "bigint.json",
        "many.json",
        "nan.json",
        "fifo",
        "folder",
        os.fsdecode(b"odd\xff.png"),
        "missing.png",
    ]
    return [
        "nan",
        "inf",
        "-inf",
        "-1",
        "0",
        "1e308",
        "-1e308",
        "1e-320",
        "99999999999999999999",
        "",
        " ",
        "abc",
        "²",
        "1,2,3",
        ",",
        "0.5,nan",
        "0.5,0.5",
        "3,3",
        "1:1e9",
        "5:6",
        "1999",
        "0,0,1,1",
        "/dev/zero",
        "/proc/x",
        "/sys/x",
        "-",
        *[str(garden / f) for f in files],
    ]


FLAGS = {  # the options each command takes a value for
    "detect": [
        "--metres-per-px",
        "--radius",
        "--template",
        "--background",
        "--camera",
        "--radius-range",
        "--obstacle-diameter-m",
        "--scale-points",
        "--scale-distance-m",
    ],
    "plan": [
        "--start",
        "--goal",
        "--runs",
        "--seed",
        "--robot-radius",
        "--step",
        "--max-steps",
        "--population",
        "--generations",
        "--escape",
        "--genes",
        "--figure",
        "--obstacles",
        "--workers",
    ],
    "run": [
        "--start",
        "--goal",
        "--runs",
        "--seed",
        "--heading",
        "--wheel-noise",
        "--metres-per-px",
        "--radius",
        "--background",
        "--out",
        "--workers",
        "--radius-range",
        "--obstacle-diameter-m",
    ],
}


def base_commands(garden: Path, out: Path) -> dict:
    img = str(garden / "map.png")
    return {
        "detect": ["detect", img],
        "detect-json": ["detect", img, "--json"],
        "plan": ["plan", "--map", "map4", *FAST],
        "plan-file": [
            "plan",
            "--obstacles",
            str(garden / "obstacles.json"),
            "--start",
            "0.3,0.65",
            "--goal",
            "1.5,0.65",
            *FAST,
            "--json",
        ],
        "run": [
            "run",
            img,
            "--start",
            "1.604,1.088",
            "--goal",
            "0.517,0.272",
            "--runs",
            "1",
            "--out",
            str(out),
        ],
    }


@st.composite
def mutated(draw, bases, values):
    name = draw(st.sampled_from(sorted(bases)))
    argv = list(bases[name])
    kind = name.split("-")[0]
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["replace", "flag", "drop"]))
        if action == "replace":
            k = draw(st.integers(1, len(argv) - 1))
            argv[k] = draw(st.sampled_from(values))
        elif action == "flag":
            argv += [draw(st.sampled_from(FLAGS[kind])), draw(st.sampled_from(values))]
        elif len(argv) > 2:
            del argv[draw(st.integers(1, len(argv) - 1))]
    return argv


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def check(capfd, argv, garden, allowed_new):
    before = _files(garden)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refuses a malformed command line
        code = exc.code
    out, err = capfd.readouterr()
    lines = error_lines(err)
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err and "Exception ignored" not in err, (argv, err)
    if code == 2 and not err.startswith("usage:"):
        assert len(lines) == 1, (argv, err)
    elif code in (0, 1):
        assert lines == [], (argv, err)
    new = _files(garden) - before
    hidden = [f for f in new if re.search(r"(^|/)\.[^/]*\.(partial|old|tmp)$", f)]
    assert not hidden, (argv, hidden)
    assert {f.split("/")[0] for f in new} <= allowed_new, (argv, new)
    for name in allowed_new:  # the output is whole: removed so the next example starts clean
        p = garden / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif os.path.lexists(p) and name != "folder":
            p.unlink()


def _outputs(argv, garden):
    names = {"r", "pbpf-report", "pbpf-demo"}  # asked for, or the commands' defaults
    for flag in ("--out", "--figure"):
        if flag in argv[:-1]:
            target = Path(argv[argv.index(flag) + 1])
            if (garden / target).parent == garden:  # relative paths are the garden's
                names.add(target.name)
    return names


@fuzz(60)
@given(data=st.data())
def test_mutated_commands_end_cleanly(capfd, garden, data, monkeypatch):
    # In the garden, so that an output left at its default name (the mutation dropped
    # --out) is seen, and removed, like any other.
    monkeypatch.chdir(garden)
    out = garden / "r"
    argv = data.draw(mutated(base_commands(garden, out), hostile_values(garden)))
    check(capfd, argv, garden, _outputs(argv, garden))


SIGNATURES = [
    b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR",
    b"BM",
    b"\xff\xd8\xff\xe0",
    b"\xff\xd8\xff\xc0",
    b"II*\x00",
    b"MM\x00*",
    b"II+\x00",
    b"RIFF\x00\x00\x00\x00WEBPVP8 ",
    b"GIF89a",
    b"P5\n",
    b"P7\n",
    b"PF\n",
    b"\x59\xa6\x6a\x95",
    b"#?RADIANCE\n",
    b"\x76\x2f\x31\x01",
    b"qoif",
    b"\x00\x00\x00\x0cjP  \r\n\x87\n",
    b"\xff\x4f\xff\x51",
    b"\x00\x00\x00\x1cftypavif",
    b"",
]


@fuzz(80)
@given(head=st.sampled_from(SIGNATURES), body=st.binary(max_size=300))
def test_generated_image_files_end_cleanly(capfd, garden, head, body):
    f = garden / "gen.img"
    f.write_bytes(head + body)
    check(capfd, ["detect", str(f), "--json"], garden, {"r"})
    check(capfd, ["detect", str(garden / "map.png"), "--background", str(f)], garden, {"r"})


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.sampled_from(
                [
                    "obstacles",
                    "obstacles_m",
                    "width_m",
                    "height_m",
                    "image",
                    "width",
                    "height",
                    "metres_per_px",
                    "x_m",
                    "y_m",
                    "r_m",
                ]
            ),
            inner,
            max_size=4,
        )
    ),
    max_leaves=12,
)


@fuzz(60)
@given(doc=json_values)
def test_generated_obstacle_files_end_cleanly(capfd, garden, doc):
    f = garden / "gen.json"
    f.write_text(json.dumps(doc))
    check(
        capfd,
        ["plan", "--obstacles", str(f), "--start", "0.1,0.1", "--goal", "1.6,1.2", *FAST],
        garden,
        {"r"},
    )
