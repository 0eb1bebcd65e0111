"""A fuzz test of the command line: valid commands mutated with hostile values and bad files
(hypothesis, derandomized in CI). Whatever the mutation, the command ends with exit code 0, 1
or 2, without a traceback, with exactly one line on stderr when it refuses (besides progress)
and none otherwise, and leaves nothing on disk beside the output it was asked for.

Commands run in this process through ``pbpf_lab.cli.main`` (``capfd`` sees what C libraries
write to file descriptor 2 too), with settings that keep each one fast; widen the search with
``HYPOTHESIS_PROFILE=explore``. The options come from argparse's own parser (an option added
to ``detect``, ``plan`` or ``run`` is fuzzed as soon as it exists), their hostile values from
the option's type. The library is fuzzed the same way (issue 21, class 10): every frozen
settings dataclass of the package and every numeric argument of its public functions, given
huge integers, bools, NaN, infinities, text, numpy scalars, None, arrays and objects, either
works or raises a :class:`~pbpf_lab.errors.PbpfLabError`.
"""

import argparse
import dataclasses
import json
import os
import re
import shutil
import struct
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from _library_calls import call_with, odd_pairs, odd_values, public_calls, settings_classes
from hypothesis import given
from hypothesis import strategies as st
from test_cli_hostile import error_lines
from test_cli_hostile import hypo as fuzz

from pbpf_lab.cli import build_parser, main
from pbpf_lab.course.limits import time_limit  # a fuzzed command must never hang
from pbpf_lab.errors import PbpfLabError
from pbpf_lab.maps import data_path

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
        "9" * 5000,
        "1" + "0" * 400 + ",1",
        "a\nb\x1b[31m\u202e",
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


def subparsers() -> dict[str, argparse.ArgumentParser]:
    """Each subcommand's parser, as ``pbpf-lab`` builds it."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def options(command: str) -> tuple[list[argparse.Action], list[str]]:
    """The options of ``pbpf-lab command`` that take a value, and the switches, read from
    argparse's own parser: an option added to a command is fuzzed as soon as it exists."""
    valued, switches = [], []
    for action in subparsers()[command]._actions:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        (switches if action.nargs == 0 else valued).append(action)
    return valued, [a.option_strings[-1] for a in switches]


#: Hostile values by the option's type: an integer option gets no "1999" (1999 runs would
#: be work, not a mistake), a number option no file.
INTS = ["-1", "0", "2", "1.5", "abc", "", "99999999999999999999", "9" * 5000, "²", "0x10"]
FLOATS = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "1e-320", "abc", "", "9" * 400]


def option_values(action: argparse.Action, hostile: list[str]) -> list[str]:
    """What the fuzz gives an option: by its type, or its choices and one that is not."""
    if action.choices:
        return [*map(str, action.choices), "nope", ""]
    if action.type is int:
        return INTS
    if action.type is float:
        return FLOATS
    return hostile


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
    valued, switches = options(kind)
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["replace", "flag", "switch", "drop"]))
        if action == "replace":
            k = draw(st.integers(1, len(argv) - 1))
            argv[k] = draw(st.sampled_from(values))
        elif action == "flag":
            option = draw(st.sampled_from(valued))
            argv += [
                option.option_strings[-1],
                draw(st.sampled_from(option_values(option, values))),
            ]
        elif action == "switch" and switches:
            argv.append(draw(st.sampled_from(switches)))
        elif len(argv) > 2:
            del argv[draw(st.integers(1, len(argv) - 1))]
    return argv


#: Raw control characters (a newline inside a line, a terminal's escape sequence, the bidi
#: overrides): escaped in every line the command writes about its input.
RAW_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def test_every_option_of_the_fuzzed_commands_is_fuzzed():
    # From the parser itself: a new option needs no entry here to be fuzzed.
    for command in ("detect", "plan", "run"):
        valued, switches = options(command)
        names = {a.option_strings[-1] for a in valued}
        assert {"--metres-per-px", "--radius"} <= names or command == "plan", command
        for action in valued:
            assert option_values(action, ["x"]), action
    assert "--json" in options("detect")[1] and "--force" in options("run")[1]
    assert set(subparsers()) >= {"detect", "plan", "run", "demo", "reproduce"}


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def check(capfd, argv, garden, allowed_new, seconds=120):
    before = _files(garden)
    try:
        with time_limit(seconds):
            code = main(argv)
    except SystemExit as exc:  # argparse refuses a malformed command line
        code = exc.code
    out, err = capfd.readouterr()
    lines = error_lines(err)
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err and "Exception ignored" not in err, (argv, err)
    if code == 2:  # argparse's usage errors too: one line
        assert len(lines) == 1, (argv, err)
        assert not RAW_CONTROL.search(lines[0]), (argv, lines[0])
    elif code in (0, 1):
        assert lines == [], (argv, err)
    assert not RAW_CONTROL.search(out), (argv, out)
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


# --- the library: settings and public functions (issue 21, class 10) -----------------------

SETTINGS = settings_classes()
SETTING_FIELDS = [(cls, f.name) for cls in SETTINGS for f in dataclasses.fields(cls)]
CALLS = public_calls()


def test_the_fuzz_finds_every_settings_class_and_public_number():
    # Found by walking the package: a settings class or a function added later is fuzzed.
    names = {c.__name__ for c in SETTINGS}
    assert {"PBPFSettings", "RolloutSettings", "DetectionSettings", "RobotSettings"} <= names
    assert {"GMFSettings", "SceneSettings", "CommandSettings", "PipelineSettings"} <= names
    args = {(name, arg) for name, _, _, _, arg, _ in CALLS}
    assert {("plan", "start_m"), ("optimal_path", "sample_m"), ("detect", "radius_px")} <= args
    assert len(CALLS) >= 40


def typed_or_fine(call) -> None:
    """``call()`` works or raises a PbpfLabError; anything else fails the example."""
    try:
        with time_limit(60):
            call()
    except PbpfLabError:
        pass


@fuzz(150)
@given(
    field=st.sampled_from(SETTING_FIELDS),
    value=st.sampled_from(odd_values()),
)
def test_settings_take_odd_values_or_refuse_them_typed(field, value):
    cls, name = field
    typed_or_fine(lambda: cls(**{name: value}))


@fuzz(150)
@given(call=st.sampled_from(CALLS), data=st.data())
def test_public_functions_take_odd_numbers_or_refuse_them_typed(call, data):
    name, fn, args, kwargs, arg, kind = call
    value = data.draw(st.sampled_from(odd_values() if kind == "number" else odd_pairs()))
    typed_or_fine(lambda: call_with(fn, args, kwargs, arg, value))


@fuzz(40)
@given(
    value=st.one_of(
        st.integers(min_value=-(10**500), max_value=10**500),
        st.floats(),
        st.sampled_from(odd_values()),
    ),
    where=st.sampled_from(["x", "y", "r", "width_m", "height_m", "metres_per_px", "image"]),
)
def test_odd_numbers_anywhere_in_an_obstacle_file_are_one_line(capfd, garden, value, where):
    # A number a JSON file may hold (json.dumps writes big integers whole) wherever a
    # number goes: the file is read, or refused in one line.
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        value = 1
    doc = {
        "obstacles": [{"x_m": 0.9, "y_m": 0.65, "r_m": 0.05}],
        "image": {"width": 640, "height": 480},
        "metres_per_px": 0.0027,
    }
    if where in ("x", "y", "r"):
        doc["obstacles"][0][f"{where}_m"] = value
    elif where == "image":
        doc["image"]["width"] = value
    elif where == "metres_per_px":
        doc["metres_per_px"] = value
    else:
        doc = {"obstacles_m": [[0.9, 0.65, 0.05]], where: value}
    f = garden / "odd.json"
    limit = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)  # to write it: the reader keeps Python's own limit
    try:
        f.write_text(json.dumps(doc, allow_nan=True))
    finally:
        sys.set_int_max_str_digits(limit)
    argv = ["plan", "--obstacles", str(f), "--start", "0.1,0.1", "--goal", "1.6,1.2", *FAST]
    check(capfd, argv, garden, {"r"})
