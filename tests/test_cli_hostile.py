"""The command line against the hostile inputs of issue 12: each is refused in one line with
exit code 2 (1 where no path reaches the goal), without a traceback, and leaves nothing on
disk; a refusal that concerns the output comes before any work."""

import contextlib
import functools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbpf_lab import _child, image_input
from pbpf_lab.cli import main
from pbpf_lab.errors import CameraError, ImageError
from pbpf_lab.maps import data_path

ROOT = Path(__file__).resolve().parents[1]
MAP0 = str(data_path("map0.png"))
M = ["--start", "1.305,0.653", "--goal", "0.326,0.653"]
FAST = ["--population", "4", "--generations", "1"]
PROGRESS = {"drawing the report ...", "detecting obstacles ..."}


def error_lines(err: str) -> list[str]:
    """What stderr says besides progress (bars and the report's notice)."""
    lines = [t.strip() for t in err.replace("\r", "\n").splitlines()]
    return [t for t in lines if t and t not in PROGRESS and not re.search(r"\d+/\d+ \[", t)]


def cli(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, *argv, code=2, message=""):
    got, out, err = cli(capsys, *argv)
    lines = error_lines(err)
    assert got == code, (got, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert message in lines[0], lines[0]
    return out, lines[0]


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*") if re.search(r"\.(partial|old|tmp)$", p.name))


@pytest.fixture
def bomb(tmp_path):
    # A real JPEG whose frame header claims 30000 x 30000 px (issue item 1).
    import cv2

    data = bytearray(cv2.imencode(".jpg", np.zeros((48, 64), np.uint8))[1].tobytes())
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = (30000).to_bytes(2, "big") * 2
    p = tmp_path / "bomb.jpg"
    p.write_bytes(bytes(data))
    return str(p)


@pytest.fixture
def no_work(monkeypatch):
    """Fail if a command starts its work: refusals about the output must come first."""
    import pbpf_lab.experiment as experiment
    import pbpf_lab.pipeline as pipeline
    import pbpf_lab.table2 as table2

    def work(*a, **k):
        raise AssertionError("the work started before the output was checked")

    for mod, name in (
        (pipeline, "run_pipeline"),
        (experiment, "run_experiment"),
        (experiment, "run_experiments"),
        (table2, "reproduce_table2"),
    ):
        monkeypatch.setattr(mod, name, work)


# 1. decompression bombs, through the image and through --background
def test_a_bomb_is_refused_before_decoding(capsys, bomb, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # run's default output folder, pbpf-report, goes nowhere else
    refused(capsys, "detect", bomb, message="too large")
    refused(capsys, "detect", MAP0, "--background", bomb, message="too large")
    refused(capsys, "run", bomb, *M, "--runs", "1", message="detect: image")


# 2. obstacle files without bounds
@pytest.mark.parametrize(
    "content, message",
    [
        ("[[" + "1" * 400 + ", 1, 1]]", "numbers"),
        ("[" * 100_000 + "]" * 100_000, "nested too deep"),
        (
            '{"obstacles": [], "image": {"width": 640, "height": 480}, "metres_per_px": "abc"}',
            "metres_per_px must be a number",
        ),
        (
            json.dumps({"obstacles_m": [[0.5 + 0.001 * k, 0.3, 0.001] for k in range(1001)]}),
            "over the limit of 1000",
        ),
    ],
)
def test_obstacle_files_that_asked_for_too_much_are_refused(capsys, tmp_path, content, message):
    f = tmp_path / "o.json"
    f.write_text(content)
    refused(capsys, "plan", "--obstacles", str(f), *M, message=message)


def test_obstacle_files_that_never_end_or_block_are_refused(capsys, tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for f in ("/dev/zero", str(fifo)):
        refused(capsys, "plan", "--obstacles", f, *M, message="not a file")


def test_a_cluttered_floor_of_hundreds_of_obstacles_is_planned(capsys, tmp_path):
    rng = np.random.default_rng(3)
    xy = rng.uniform([0.4, 0.1], [1.1, 1.2], (400, 2))
    f = tmp_path / "clutter.json"
    f.write_text(json.dumps({"obstacles_m": np.column_stack([xy, np.full(400, 0.004)]).tolist()}))
    code, out, err = cli(
        capsys, "plan", "--obstacles", str(f), *M, "--robot-radius", "0.004", *FAST, "--json"
    )
    assert code in (0, 1) and "Traceback" not in err and not error_lines(err)
    assert json.loads(out)["optimal_m"] > 0.979  # the straight line is 0.979 m


# 3. start == goal
def test_start_equal_to_goal_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    refused(
        capsys,
        "plan",
        "--map",
        "map4",
        "--start",
        "0.5,0.5",
        "--goal",
        "0.5,0.5",
        message="same point",
    )
    refused(
        capsys,
        "run",
        MAP0,
        "--start",
        "0.2,0.2",
        "--goal",
        "0.2,0.2",
        "--runs",
        "1",
        message="plan: start and goal are the same point",
    )


# 4. a bad output destination, refused before any work
@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", MAP0, *M, "--out", "/proc/x"], "not writable"),
        (["run", MAP0, *M, "--out", "/sys/x"], "not writable"),
        (["run", MAP0, *M, "--out", "FILE/sub"], "is not a folder"),
        (["run", MAP0, *M, "--out", ".", "--force"], "refusing to replace"),
        (["run", MAP0, *M, "--out", "FILE", "--force"], "not a folder"),
        (["demo", "--out", "/proc/x"], "not writable"),
        (["plan", "--map", "map0", "--figure", "/proc/x.png"], "not writable"),
        (["plan", "--map", "map0", "--figure", "FILE/x.png"], "is not a folder"),
        (["plan", "--map", "map0", "--figure", "nowhere/x.png"], "does not exist"),
        (["reproduce", "--out", "/proc/t2"], "not writable"),
    ],
)
def test_bad_destinations_fail_before_the_work(
    capsys, tmp_path, monkeypatch, no_work, argv, message
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "report.json").write_text("{}")
    argv = [a.replace("FILE", "report.json") for a in argv]
    refused(capsys, *argv, message=message)
    assert sorted(os.listdir(tmp_path)) == ["report.json"]
    assert (tmp_path / "report.json").read_text() == "{}"


# 5 and 11. a file name that is not UTF-8, a scene without obstacles: strict JSON
def test_an_odd_file_name_and_an_empty_floor_make_a_whole_strict_report(capsys, tmp_path):
    odd = os.fsdecode(b"floor\xff.png")
    shutil.copy(data_path("floor.png"), tmp_path / odd)
    out = tmp_path / "r"
    code, stdout, err = cli(
        capsys,
        "run",
        str(tmp_path / odd),
        "--start",
        "0.2,0.2",
        "--goal",
        "1.5,1.1",
        "--runs",
        "1",
        "--out",
        str(out),
    )
    assert code == 0 and not error_lines(err), err
    rep = json.loads(
        (out / "report.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} is not JSON")
    )
    assert rep["detect"]["obstacles"] == [] and rep["commands"]["clearance_m"] is None
    assert rep["tracking"]["touched"] is False and rep["tracking"]["clearance_m"] is None
    assert "floor\\xff.png" in rep["detect"]["image"]["path"]
    assert "floor\\xff.png" in (out / "report.html").read_text()
    assert leftovers(tmp_path) == []


# 6. --metres-per-px 0 is not the default scale
def test_a_zero_scale_is_refused(capsys):
    refused(capsys, "detect", MAP0, "--metres-per-px", "0", message="metres_per_px")
    refused(
        capsys,
        "run",
        MAP0,
        *M,
        "--metres-per-px",
        "0",
        "--out",
        "/tmp/never",
        message="metres_per_px",
    )


# 7. a number of runs that would never end, a template that would fill memory
def test_absurd_sizes_are_refused_at_once(capsys):
    refused(capsys, "detect", MAP0, "--radius", "1999", message="larger than the 640 x 480")
    refused(capsys, "plan", "--map", "map0", "--runs", "1000000000000", message="runs")
    refused(capsys, "plan", "--map", "map0", "--population", "1000000000", message="population")
    refused(capsys, "plan", "--map", "map0", "--max-steps", "1000000000000", message="max_steps")
    refused(
        capsys, "plan", "--map", "map0", "--runs", "2", "--workers", "1000000", message="workers"
    )


# 8. a camera index OpenCV cannot take
def test_camera_indices_beyond_a_c_int_are_refused(capsys):
    refused(capsys, "detect", "--camera", "99999999999999999999", message="no camera at")
    refused(capsys, "detect", "--camera", "²", message="no camera at")  # a digit, not ASCII


# 9. --force over a file or a link leaves nothing behind
def test_force_over_a_link_leaves_no_hidden_sibling(capsys, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "t2").symlink_to(real)
    code, out, err = cli(
        capsys,
        "reproduce",
        "--runs",
        "1",
        "--variants",
        "paper",
        "--out",
        str(tmp_path / "t2"),
        "--force",
    )
    assert code == 0 and (tmp_path / "t2" / "table2.md").exists()
    assert sorted(os.listdir(tmp_path)) == ["real", "t2"] and leftovers(tmp_path) == []


# 10. stderr is one line, whatever the C libraries say
def _corrupt_png(tmp_path):
    data = bytearray(data_path("map0.png").read_bytes())
    idat = data.index(b"IDAT")
    data[idat + 10 : idat + 30] = bytes(20)
    # Corrupt where libpng checks: the IDAT's CRC no longer matches its bytes.
    n = int.from_bytes(data[idat - 4 : idat], "big")
    assert zlib.crc32(data[idat : idat + 4 + n]) != int.from_bytes(
        data[idat + 4 + n : idat + 8 + n], "big"
    )
    p = tmp_path / "corrupt.png"
    p.write_bytes(bytes(data))
    return p


def test_library_messages_do_not_reach_stderr(tmp_path):
    # Through a real process: libpng writes to file descriptor 2 directly.
    png = _corrupt_png(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for argv in (
        ["detect", str(png)],
        ["detect", MAP0, "--metres-per-px", "1e308"],
        ["detect", MAP0, "--json", "--metres-per-px", "1e308"],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "pbpf_lab", *argv],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
            timeout=120,
        )
        assert r.returncode == 2 and r.stdout == "", r
        assert len(r.stderr.splitlines()) == 1 and r.stderr.startswith("pbpf-lab detect: error"), (
            r.stderr
        )


# 12. Ctrl-C while the report is drawn, even one Python swallows in a finalizer
def test_ctrl_c_in_a_finalizer_while_drawing_is_not_swallowed(capsys, tmp_path, monkeypatch):
    import pbpf_lab.report as report

    class Finalizer:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives while this runs

    drawn = report.figure_png

    def figure_png(fig, *a, **k):
        Finalizer()  # made and collected at once: Python ignores what its __del__ raises
        return drawn(fig, *a, **k)

    monkeypatch.setattr(report, "figure_png", figure_png)
    out = tmp_path / "r"
    code, stdout, err = cli(capsys, "run", MAP0, *M, "--runs", "1", "--out", str(out))
    assert code == 130 and "Exception ignored" not in err and "Traceback" not in err
    assert error_lines(err) == ["pbpf-lab run: interrupted"]
    assert os.listdir(tmp_path) == []  # no report, not even half of one
    assert "report:" not in stdout


def test_library_arguments_of_the_wrong_kind_raise_typed_errors():
    from pbpf_lab.errors import SettingsError
    from pbpf_lab.maps import paper_map
    from pbpf_lab.pbpf import plan

    m = paper_map("map4")
    for kw in (dict(rng="x"), dict(rng=-1), dict(settings=None)):
        with pytest.raises(SettingsError):
            plan(m.workspace(), m.start_m, m.goal_m, **kw)


def test_leftovers_of_a_killed_run_are_removed_by_the_next(capsys, tmp_path):
    # A run killed with SIGKILL cannot clean up: the next run beside it does.
    r = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    stale = tmp_path / f".t2.{r.stdout.strip()}-0123456789ab.partial"
    stale.mkdir()
    code, out, err = cli(
        capsys, "reproduce", "--runs", "1", "--variants", "paper", "--out", str(tmp_path / "t2")
    )
    assert code == 0 and os.listdir(tmp_path) == ["t2"]


# === Issue 21: a generator per class ========================================================
#
# Each class of the issue gets cases made by a generator (hypothesis, or the package's own
# structure: the modules a child imports, the parser's options), not only its reproduction.
# The heavier sweeps, as real processes under 4 GiB, are in benchmarks/bench_limits.py.


def hypo(examples: int):
    """Settings of these property tests (derandomized in CI, see conftest.py)."""
    if os.environ.get("HYPOTHESIS_PROFILE") == "explore":
        examples *= 5
    return settings(
        deadline=None,
        max_examples=examples,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


def run_cli(argv, cwd, env=None, timeout=120, **kw):
    """``python -m pbpf_lab argv`` as a real process: (exit code, stdout, stderr)."""
    full = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    r = subprocess.run(
        [sys.executable, "-m", "pbpf_lab", *argv],
        capture_output=True,
        cwd=cwd,
        env=full,
        timeout=timeout,
        **kw,
    )
    return r.returncode, r.stdout.decode("utf-8", "replace"), r.stderr.decode("utf-8", "replace")


@functools.lru_cache(maxsize=1)
def avif_bytes() -> bytes:
    """The bundled map0 as AVIF (decoded in a child process)."""
    import cv2

    ok, buf = cv2.imencode(".avif", cv2.imread(MAP0))
    assert ok
    return buf.tobytes()


# --- class 1: no code from the current folder ----------------------------------------------


def modules_a_child_imports() -> set[str]:
    """The top-level modules the AVIF decoder's child imports: every one a file in the
    current folder could shadow (the generator of this class's cases)."""
    code = "import cv2, numpy\nprint(' '.join(sorted({m.split('.')[0] for m in sys.modules})))"
    r = subprocess.run(
        _child.python_argv(code, memory_bytes=1 << 30),
        capture_output=True,
        text=True,
        env=_child.child_env(),
    )
    assert r.returncode == 0, r.stderr
    return set(r.stdout.split())


def plant(folder: Path, names) -> None:
    """A module of each name in ``folder`` that leaves a file when it is imported."""
    for name in names:
        (folder / f"{name}.py").write_text(
            f"open({str(folder / ('PWNED-' + name))!r}, 'w').close()\n"
        )


def test_no_child_runs_code_from_the_current_folder(tmp_path, monkeypatch):
    names = modules_a_child_imports() | {"sitecustomize", "usercustomize", "tornado", "jupyterlab"}
    assert {"cv2", "numpy", "resource", "json"} <= names  # what it imports, found, not listed
    plant(tmp_path, names)
    monkeypatch.chdir(tmp_path)
    # The command as `python -m pbpf_lab`, whose own path starts with the current folder ...
    (tmp_path / "map.avif").write_bytes(avif_bytes())
    code, out, err = run_cli(["detect", "map.avif", "--json"], tmp_path)
    assert code == 0 and json.loads(out)["image"]["width"] == 640, err
    # ... and every kind of child the package starts: the decoder, the video reader, a
    # module run as a server is, the reaper.
    assert decode_image_shape(avif_bytes()) == (480, 640)
    with pytest.raises(CameraError):
        image_input.capture_frame(str(tmp_path / "none.mp4"))
    r = subprocess.run(
        _child.module_argv("json.tool", "--help"), capture_output=True, env=_child.child_env()
    )
    assert r.returncode == 0
    _child.remove_on_death(tmp_path / "nothing-here")
    _child.forget(tmp_path / "nothing-here")
    assert not list(tmp_path.glob("PWNED-*")), sorted(p.name for p in tmp_path.glob("PWNED-*"))


def decode_image_shape(data: bytes):
    from pbpf_lab.image_input import decode_image

    return decode_image(data, "x.avif").shape


def npy(arr) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=True)
    return buf.getvalue()


@hypo(40)
@given(
    answer=st.one_of(
        st.binary(max_size=200),
        st.sampled_from(
            [
                b"",
                npy(np.zeros((4, 4), np.int64)),  # no decoder's type
                npy(np.zeros((4, 4, 9), np.uint8)),  # 9 channels
                npy(np.zeros((0, 4), np.uint8)),  # empty
                npy(np.zeros(5, np.uint8)),  # 1-D
                npy(np.array([object()], dtype=object)),  # a pickle
                npy(np.zeros((3000, 2001), np.uint8)),  # over the limit
            ]
        ),
    ),
    code=st.sampled_from([0, 0, 0, 1, 3, 4, 70, -9]),
)
def test_a_childs_answer_is_checked_not_trusted(monkeypatch, answer, code):
    # Whatever a child says (it printed, died half-way, was not ours): an array within the
    # limits, or one line.
    def fake(code_, args, data, name, what, memory_bytes):
        return subprocess.CompletedProcess([], code, answer, b"")

    monkeypatch.setattr(image_input, "_run_child", fake)
    try:
        arr = decode_image_shape(avif_bytes())
    except ImageError as exc:
        assert "\n" not in str(exc)
    else:
        assert code == 0 and len(arr) == 2


def test_a_child_under_a_hard_memory_limit_still_decodes(tmp_path):
    # setrlimit(RLIM_INFINITY) under `ulimit -v` raised ValueError: every AVIF was "corrupt".
    f = tmp_path / "x.avif"
    f.write_bytes(avif_bytes())
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))\n"
        "from pbpf_lab.image_input import load_image\n"
        "print(load_image(sys.argv[1]).shape)\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(f)],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        timeout=120,
    )
    assert r.returncode == 0 and r.stdout.strip() == "(480, 640)", r.stderr


# --- class 2: no bomb past the header check ------------------------------------------------


def _chunk(kind: bytes, body: bytes) -> bytes:
    return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")


def _ancillary(kind: bytes, inflated: int) -> bytes:
    stream = zlib.compress(bytes(inflated), 9)
    if kind == b"iTXt":
        return _chunk(kind, b"k\0\1\0en\0\0" + stream)
    if kind in (b"zTXt", b"iCCP"):
        return _chunk(kind, b"k\0\0" + stream)
    return _chunk(kind, b"k\0" + bytes(min(inflated, 1000)))  # tEXt, a private chunk


@hypo(30)
@given(
    chunks=st.lists(
        st.tuples(
            st.sampled_from([b"zTXt", b"iTXt", b"iCCP", b"tEXt", b"prVt"]),
            st.sampled_from([0, 10, 1 << 16, 1 << 20, 3 << 20]),
        ),
        max_size=12,
    ),
    copies=st.sampled_from([1, 2, 30, 300]),
    after=st.booleans(),
)
def test_png_ancillary_chunks_are_bounded_before_and_after_the_image(chunks, copies, after):
    import cv2

    from pbpf_lab._image_headers import MAX_PNG_ANCILLARY, MAX_PNG_INFLATED_BYTES

    png = cv2.imencode(".png", np.full((16, 16), 200, np.uint8))[1].tobytes()
    extra = b"".join(_ancillary(k, n) for k, n in chunks) * copies
    iend = png.rindex(b"IEND") - 4
    data = png[:iend] + extra + png[iend:] if after else png[:33] + extra + png[33:]
    n = len(chunks) * copies
    inflated = copies * sum(size for kind, size in chunks if kind in (b"zTXt", b"iTXt", b"iCCP"))
    if n > MAX_PNG_ANCILLARY or inflated > MAX_PNG_INFLATED_BYTES:
        with pytest.raises(ImageError, match="ancillary|inflate"):
            image_input.check_declared(data, "x.png")
    else:  # within the bounds: still an image
        assert image_input.decode_image(data, "x.png").shape == (16, 16)


HDR_LINES = [
    b"#a comment",
    b"FORMAT=32-bit_rle_rgbe",
    b"EXPOSURE=1.0",
    b" ",
    b"\t",
    b"-Y 30000 +X 30000",
    b"+Y 30000 +X 30000",
    b"A" * 127,
    b"B" * 126,
    b"C" * 200,
]


@hypo(60)
@given(
    lines=st.lists(st.sampled_from(HDR_LINES), max_size=6),
    size=st.tuples(st.integers(1, 7), st.integers(1, 7)),
    gap=st.sampled_from([b"\n", b"\n\n", b" \n\n"]),
)
def test_an_hdr_header_is_read_as_opencv_reads_it(lines, size, gap):
    # Decoy size lines, white-space lines, lines cut by a 128-byte fgets: whatever OpenCV
    # decodes, the header check saw the same size (or refused the file).
    import cv2

    from pbpf_lab._image_headers import Malformed, declared

    h, w = size
    head = b"#?RADIANCE\n" + b"".join(line + b"\n" for line in lines)
    if b"FORMAT" not in head:
        head += b"FORMAT=32-bit_rle_rgbe\n"
    data = head + gap + f"-Y {h} +X {w}\n".encode() + bytes([128, 128, 128, 129]) * (w * h)
    try:
        d = declared(data)
    except Malformed:
        return  # refused: never a bomb
    arr = image_input._imdecode(data, "HDR") if d.width * d.height <= 10_000 else None
    if arr is not None and d.width * d.height <= 10_000:
        assert (arr.shape[1], arr.shape[0]) == (d.width, d.height), head + gap
    assert cv2 is not None


@hypo(40)
@given(
    tokens=st.tuples(
        st.sampled_from(["5", "+5", "-5", " 5", "5x", "05", "0", "4294967301", "9" * 30, "#5"]),
        st.sampled_from(["3", "+3", "3#", " 3", "0", "2147483651"]),
    )
)
def test_a_pfm_header_is_read_as_opencv_reads_it(tokens):
    from pbpf_lab._image_headers import Malformed, declared

    data = f"PF\n{tokens[0]} {tokens[1]}\n-1\n".encode() + bytes(4 * 3 * 5 * 3)
    try:
        d = declared(data)
    except Malformed:
        return
    if not (0 < d.width <= 64 and 0 < d.height <= 64):
        return  # a size refused later (zero) or too large to decode here
    arr = image_input._imdecode(data, "PFM")
    if arr is not None:
        assert (arr.shape[1], arr.shape[0]) == (d.width, d.height), tokens


def _tiff_with(entries: list[tuple[int, int, int]], w: int, h: int) -> bytes:
    # A little-endian TIFF, uncompressed 8-bit gray, with the IFD entries given (tag, type,
    # value) in order, duplicates included.
    pixels = bytes(w * h)
    offset = 8 + 2 + 12 * len(entries) + 4
    ifd = len(entries).to_bytes(2, "little")
    for tag, kind, value in entries:
        value = offset if tag == 273 else value
        ifd += tag.to_bytes(2, "little") + kind.to_bytes(2, "little") + (1).to_bytes(4, "little")
        ifd += value.to_bytes(4, "little")
    return b"II*\0" + (8).to_bytes(4, "little") + ifd + bytes(4) + pixels


@hypo(40)
@given(
    dup_w=st.lists(st.sampled_from([16, 30000, 9, 65535]), max_size=2),
    dup_h=st.lists(st.sampled_from([12, 30000, 7]), max_size=2),
    first=st.booleans(),
)
def test_a_tiff_tag_given_twice_is_bounded_by_the_larger(dup_w, dup_h, first):
    w, h = 16, 12
    base = [(258, 3, 8), (259, 3, 1), (262, 3, 1), (273, 4, 0), (277, 3, 1), (278, 3, h)]
    base += [(279, 4, w * h)]
    sizes = [(256, 3, v) for v in dup_w] + [(257, 3, v) for v in dup_h]
    real = [(256, 3, w), (257, 3, h)]
    entries = (real + sizes + base) if first else (sizes + real + base)
    data = _tiff_with(entries, w, h)
    wide = max([w, *dup_w]) * max([h, *dup_h])
    if wide > image_input.MAX_IMAGE_PIXELS:
        with pytest.raises(ImageError, match="too large"):
            image_input.check_declared(data, "x.tif")
    else:
        d = image_input.check_declared(data, "x.tif")
        assert d.width * d.height >= w * h


def test_a_camera_file_gets_the_header_check(tmp_path, monkeypatch):
    # --camera FILE went to OpenCV's VideoCapture unchecked: a 16000 x 16000 PNG cost 25 s.
    from test_image_input import BIG, CRAFTED, SMALL_SIDES

    def tripwire(*args, **kwargs):
        raise AssertionError("a bomb reached a decoder")

    monkeypatch.setattr(image_input, "_run_child", tripwire)
    for fmt, make in CRAFTED.items():
        if fmt.startswith(("AVIF", "JPEG XL")):
            continue
        side = min(BIG, SMALL_SIDES.get(fmt, BIG))
        f = tmp_path / "bomb.img"
        f.write_bytes(make(side, side))
        with pytest.raises(CameraError, match="too large"):
            image_input.capture_frame(str(f))
        with pytest.raises(CameraError, match="too large"):  # a camera kept open (drive)
            image_input.open_video(str(f))
    fifo = tmp_path / "cam"
    os.mkfifo(fifo)
    for device in (str(fifo), "/dev/zero", str(tmp_path)):
        for open_camera in (image_input.capture_frame, image_input.open_video):
            with pytest.raises(CameraError, match="not a camera"):
                open_camera(device)


# --- class 3: nothing replaced but a regular file the command may write ---------------------


def _destination(kind: str, where: Path) -> Path:
    """A destination of one kind at ``where`` (made if need be)."""
    import socket

    p = where / f"dest-{kind.replace(' ', '-')}"
    if kind == "device":
        return Path("/dev/null")
    if kind == "link to a device":
        p.symlink_to("/dev/null")
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
        s.close()
    elif kind == "folder":
        p.mkdir()
        (p / "mine.txt").write_text("mine")
    elif kind == "read-only file":
        p.write_text("mine")
        p.chmod(0o444)
    elif kind == "link to a folder":
        (where / "real").mkdir(exist_ok=True)
        p.symlink_to(where / "real")
    elif kind == "link to nothing":
        p.symlink_to(where / "nowhere")
    return p


def _state(p: Path):
    st_ = os.lstat(p)
    return (st_.st_mode, st_.st_ino, st_.st_rdev, st_.st_size)


DESTINATIONS = [
    "device",
    "link to a device",
    "fifo",
    "socket",
    "folder",
    "read-only file",
    "link to nothing",
]


@pytest.mark.parametrize("kind", DESTINATIONS)
def test_a_file_output_replaces_only_a_regular_file(capsys, tmp_path, monkeypatch, no_work, kind):
    # plan --figure /dev/null replaced the device node (as root); every writer of a file
    # refuses anything but a regular file it may write, before any work, and leaves it.
    from pbpf_lab.errors import OutputError
    from pbpf_lab.output import check_output_file, write_bytes

    monkeypatch.chdir(tmp_path)
    p = _destination(kind, tmp_path)
    before = _state(p)
    refused(capsys, "plan", "--map", "map0", "--figure", str(p), message="cannot write")
    for attempt in (lambda: check_output_file(p), lambda: write_bytes(p, b"x")):
        with pytest.raises(OutputError):
            attempt()
    assert _state(p) == before


@pytest.mark.parametrize("kind", ["device", "link to a device", "fifo", "socket", "read-only file"])
def test_a_results_folder_replaces_only_a_folder(capsys, tmp_path, monkeypatch, no_work, kind):
    monkeypatch.chdir(tmp_path)
    p = _destination(kind, tmp_path)
    before = _state(p)
    refused(capsys, "run", MAP0, *M, "--out", str(p), "--force", message="not a folder")
    refused(capsys, "reproduce", "--out", str(p), "--force", message="not a folder")
    assert _state(p) == before


APPEARING = ["file", "folder with a file", "empty folder", "link", "fifo"]


def _appear(kind: str, p: Path) -> None:
    if kind == "file":
        p.write_text("theirs")
    elif kind.startswith("folder"):
        p.mkdir()
        (p / "theirs.txt").write_text("theirs")
    elif kind == "empty folder":
        p.mkdir()
    elif kind == "link":
        p.symlink_to("/etc/hostname")
    else:
        os.mkfifo(p)


@hypo(20)
@given(kind=st.sampled_from(APPEARING), force=st.booleans(), existed=st.booleans())
def test_what_appears_while_a_folder_is_staged_is_never_deleted(
    tmp_path_factory, kind, force, existed
):
    # A folder that appeared between the check and the commit was deleted with its contents.
    from pbpf_lab.errors import OutputError, OutputExistsError
    from pbpf_lab.output import staged_directory

    d = tmp_path_factory.mktemp("stage")
    out = d / "report"
    if existed:
        out.mkdir()
        (out / "old.txt").write_text("old")
    if existed and not force:
        return  # refused at the check
    took = []

    def meanwhile():
        if existed:  # what was checked is swapped for something else
            shutil.rmtree(out)
        _appear(kind, out)
        took.append(_state(out))

    try:
        with staged_directory(out, force=force, before_commit=meanwhile) as tmp:
            (tmp / "report.json").write_text("{}")
    except (OutputExistsError, OutputError):
        assert _state(out) == took[0]  # left as it appeared
        if kind.startswith("folder"):
            assert (out / "theirs.txt").read_text() == "theirs"
    else:
        # Only an empty folder may be taken over (nothing is lost): the results are there.
        assert kind == "empty folder" and not existed and (out / "report.json").exists()
    assert leftovers(d) == []


@hypo(15)
@given(kind=st.sampled_from(APPEARING))
def test_what_appears_while_a_file_is_written_is_never_replaced(tmp_path_factory, kind):
    from unittest import mock

    from pbpf_lab import output as out_mod
    from pbpf_lab.errors import OutputError

    d = tmp_path_factory.mktemp("file")
    p = d / "figure.png"
    checked = out_mod._target_file
    appeared = []

    def check_then_appear(path):
        result = checked(path)
        _appear(kind, p)  # after the check, before the commit
        appeared.append(_state(p))
        return result

    with mock.patch.object(out_mod, "_target_file", check_then_appear):
        with pytest.raises(OutputError, match="appeared"):
            out_mod.write_bytes(p, b"png")
    assert _state(p) == appeared[0] and leftovers(d) == []
    if kind == "file":
        assert p.read_text() == "theirs"


# --- class 4: no process left behind -------------------------------------------------------


def _session(sid: int) -> list[tuple[int, str]]:
    """(pid, state) of the live processes of a session (zombies are gone, only unreaped)."""
    out = subprocess.run(["ps", "-o", "pid=,stat=", "-s", str(sid)], capture_output=True, text=True)
    rows = [line.split() for line in out.stdout.splitlines() if line.strip()]
    return [(int(pid), st_) for pid, st_ in rows if not st_.startswith("Z")]


SIGNALS_ENDED = [
    ("SIGTERM", False, 143, "terminated (SIGTERM)"),
    ("SIGKILL", False, -9, None),
    ("SIGINT", True, 130, "interrupted"),  # Ctrl-C: the terminal signals the whole group
    ("SIGHUP", False, 129, "hung up (SIGHUP)"),
]


@pytest.mark.skipif(shutil.which("ps") is None, reason="needs ps")
@pytest.mark.parametrize(
    "name, group, code, said", SIGNALS_ENDED, ids=[s[0] for s in SIGNALS_ENDED]
)
def test_a_signalled_command_takes_its_workers_with_it(tmp_path, name, group, code, said):
    import time

    argv = ["plan", "--map", "map4", "--runs", "500", "--workers", "2", *FAST]
    proc = subprocess.Popen(
        [sys.executable, "-m", "pbpf_lab", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 90
        while len(_session(proc.pid)) < 3:  # the command and its two workers
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.1)
        (os.killpg if group else os.kill)(proc.pid, getattr(signal, name))
        out, err = proc.communicate(timeout=30)  # stdout closes: no worker holds it
    finally:
        for _ in range(50):
            if not _session(proc.pid):
                break
            time.sleep(0.1)
        left = _session(proc.pid)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # this test's own processes, if any are left
        proc.wait()
    assert left == []
    assert proc.returncode == code
    lines = error_lines(err.decode())
    assert "Traceback" not in err.decode()
    assert lines == ([] if said is None else [f"pbpf-lab plan: {said}"]), lines


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_while_python_shuts_down_ends_in_one_line(tmp_path, name):
    # A signal that comes after the command's work, while Python joins the pool's threads at
    # exit, was printed as "Exception ignored in: <module 'threading'>" and a traceback.
    late = (
        "import os, signal, sys, threading\n"
        f"threading._register_atexit(lambda: os.kill(os.getpid(), signal.{name}))\n"
        "from pbpf_lab.cli import main\n"
        "sys.argv = ['pbpf-lab', 'plan', '--map', 'map0', '--runs', '1', "
        "'--population', '4', '--generations', '1']\n"
        "sys.exit(main())\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", late],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        timeout=120,
    )
    said, code = {"SIGINT": ("interrupted", 130), "SIGTERM": ("terminated (SIGTERM)", 143)}[name]
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert error_lines(proc.stderr) == [f"pbpf-lab plan: {said}"]
    assert proc.returncode == code


# --- class 5: sizes and budgets checked before the work -------------------------------------


@hypo(25)
@given(
    shape=st.sampled_from([(120, 160), (200, 150), (96, 300)]),
    length=st.floats(0.55, 1.0),
    angle=st.sampled_from([0, 30, 90]),
    kind=st.sampled_from(["line", "disk", "radius range"]),
)
def test_an_oversized_template_is_refused_before_it_is_built(shape, length, angle, kind):
    # A long line template was averaged over 18 rotations (and the design ran) before it
    # was found larger than the image; a disk of radius 990 px on 6 MP ran past a minute.
    from unittest import mock

    import cv2

    from pbpf_lab import detection, template
    from pbpf_lab.detection import DetectionSettings, detect
    from pbpf_lab.errors import SettingsError, TemplateError
    from pbpf_lab.template import bundled_template

    bundled_template()  # made once per process, from its image: not the work checked here
    img = np.full(shape, 0.6, np.float32)
    side = min(shape)
    reach = length * side  # the template's side, as a fraction of the image's shorter one

    def tripwire(*args, **kwargs):
        raise AssertionError("the work started before the size was checked")

    with (
        mock.patch.object(template.cv2, "warpAffine", tripwire),
        mock.patch.object(detection, "design_gmf", tripwire),
    ):
        if kind == "line":
            t = np.full((int(reach) + 12, int(reach) + 12), 200, np.uint8)
            c = (t.shape[1] // 2, t.shape[0] // 2)
            dx = int(0.5 * (reach - 6) * np.cos(np.radians(angle)))
            dy = int(0.5 * (reach - 6) * np.sin(np.radians(angle)))
            cv2.line(t, (c[0] - dx, c[1] - dy), (c[0] + dx, c[1] + dy), 40, 2)
            with pytest.raises(TemplateError, match="larger than the image allows"):
                detect(img, template=t)
        elif kind == "disk":
            with pytest.raises(TemplateError, match="image allows"):
                detect(img, radius_px=reach / 2)
        else:
            with pytest.raises(SettingsError, match="larger than"):
                detect(img, settings=DetectionSettings(radius_range_px=(reach / 4, reach / 2)))


def test_the_floor_mask_of_a_large_template_is_made_on_a_smaller_image(monkeypatch):
    # Its blur and dilation cost the pixels times their width: for a wide one, the mask is
    # made on the image scaled down so that the blur is MASK_FULL_SIGMA_PX wide there.
    import cv2

    from pbpf_lab import gmf
    from pbpf_lab.template import disk_template

    sizes = []
    blur = cv2.GaussianBlur

    def recorded(src, ksize, sigma, *args, **kwargs):
        sizes.append((src.shape, sigma))
        return blur(src, ksize, sigma, *args, **kwargs)

    monkeypatch.setattr(gmf.cv2, "GaussianBlur", recorded)
    img = np.full((600, 800), 0.6) + np.random.default_rng(0).normal(0, 0.01, (600, 800))
    for radius, scaled in ((10.0, False), (150.0, True)):
        tpl = disk_template(radius)  # made first: it measures its own edge's blur
        sizes.clear()
        gmf.floor_statistics(img, tpl)
        (shape, sigma), *_ = sizes
        assert (shape[0] < 600) == scaled and sigma <= gmf.MASK_FULL_SIGMA_PX * 2


@hypo(20)
@given(
    side_m=st.sampled_from([10.0, 1e3, 5e4, 1e7]),
    n=st.integers(0, 3),
)
def test_the_optimum_is_sampled_to_the_missions_size(side_m, n):
    # A 50 km workspace was sampled every 5 mm: 14 million points, 2.7 GB.
    from pbpf_lab.optimal import MAX_SAMPLES, optimal_path
    from pbpf_lab.workspace import Workspace

    obs = [(side_m * (0.3 + 0.15 * k), side_m * 0.5, side_m * 0.02) for k in range(n)]
    ws = Workspace(obs, side_m, side_m)
    opt = optimal_path(ws, (side_m * 0.05, side_m * 0.5), (side_m * 0.95, side_m * 0.45))
    assert opt.reached and len(opt.path_m) <= MAX_SAMPLES + 2 * len(opt.pieces) + 1
    assert opt.length_m >= 0.9 * side_m * 0.9


# --- class 6: no traceback on ordinary inputs ----------------------------------------------

circle = st.tuples(st.floats(0.3, 1.4), st.floats(0.3, 1.0), st.floats(0.01, 0.2))


@st.composite
def degenerate_obstacles(draw):
    """Obstacles as people place them: some twice, some inside others, some touching."""
    base = draw(st.lists(circle, min_size=1, max_size=5))
    out = list(base)
    for x, y, r in base:
        kind = draw(st.sampled_from(["same", "inside", "touching", "concentric", "none"]))
        if kind == "same":
            out.append((x, y, r))
        elif kind == "inside":
            out.append((x + r / 4, y, r / 2))
        elif kind == "touching":
            out.append((x + 2 * r, y, r))
        elif kind == "concentric":
            out.append((x, y, 1.5 * r))
    return out


@hypo(60)
@given(obstacles=degenerate_obstacles(), robot=st.sampled_from([0.0, 0.03]))
def test_the_optimum_of_degenerate_obstacles_is_found(obstacles, robot):
    # Two identical obstacles raised IndexError in the tangent graph.
    from pbpf_lab.errors import MissionError
    from pbpf_lab.optimal import optimal_path
    from pbpf_lab.workspace import Workspace

    ws = Workspace(obstacles, 1.74, 1.305)
    start, goal = (0.05, 0.05), (1.7, 1.25)
    try:
        opt = optimal_path(ws, start, goal, robot_radius_m=robot)
    except MissionError:
        return  # the start or goal is inside one
    assert opt.length_m >= np.hypot(1.65, 1.2) - 1e-9
    if opt.reached:
        assert ws.clearances_m(opt.path_m, robot).min() >= -1e-6


def test_closed_standard_streams_give_no_traceback(tmp_path):
    # Started with stdout closed (>&-), the final flush met None; with stderr closed, the
    # one line went to stdout.
    for argv, close, code in (
        (["plan", "--map", "map4", *FAST], 1, 0),
        (["detect", "nope.png"], 2, 2),
        (["detect", "nope.png"], 1, 2),
    ):
        r = subprocess.run(
            ["bash", "-c", f'exec "$@" {close}>&-', "-", sys.executable, "-m", "pbpf_lab", *argv],
            capture_output=True,
            cwd=tmp_path,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
            timeout=120,
        )
        assert r.returncode == code and b"Traceback" not in r.stderr + r.stdout, r
        assert (r.stdout if close == 2 else b"") == b""


ENVIRONMENTS = {
    "NUMBA_DISABLE_JIT": ({"NUMBA_DISABLE_JIT": "1"}, None),
    "stdout on /dev/full": ({}, "/dev/full"),
    "ASCII-only stdout": ({"PYTHONIOENCODING": "ascii"}, None),
    "C locale": ({"LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}, None),
}


@pytest.mark.parametrize("name", ENVIRONMENTS)
def test_ordinary_environments_give_no_traceback(tmp_path, name):
    # NUMBA_DISABLE_JIT=1 broke plan, run, demo and reproduce on import; a full stdout, an
    # ASCII-only one and a C locale with a non-ASCII file name ended in tracebacks, exit 1.
    env, stdout = ENVIRONMENTS[name]
    img = tmp_path / "café→.png"
    shutil.copy(MAP0, img)
    # What each environment breaks: text on stdout (detect prints the file's name), or any
    # command (a plan: detection interpreted takes a while, its import is tried below).
    detect, plan = ["detect", str(img)], ["plan", "--map", "map4", *FAST, "--json"]
    commands = [plan] if name in ("NUMBA_DISABLE_JIT", "stdout on /dev/full") else [detect]
    for argv in commands:
        with open(stdout or os.devnull, "w") as out:
            r = subprocess.run(
                [sys.executable, "-m", "pbpf_lab", *argv],
                stdout=out if stdout else subprocess.PIPE,
                stderr=subprocess.PIPE,
                cwd=tmp_path,
                env=dict(os.environ, PYTHONPATH=str(ROOT), **env),
                timeout=300,
            )
        err = r.stderr.decode("utf-8", "replace")
        assert "Traceback" not in err, err
        if stdout:
            assert r.returncode == 2 and error_lines(err)[-1].endswith("No space left on device")
        else:
            assert r.returncode == 0 and error_lines(err) == [], err
    if name == "NUMBA_DISABLE_JIT":  # the other commands import
        code = (
            "import pbpf_lab.cli.run, pbpf_lab.cli.demo, pbpf_lab.cli.reproduce, pbpf_lab.pipeline"
        )
        r = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT), **env),
        )
        assert r.returncode == 0, r.stderr


def test_a_full_disk_under_out_is_one_line(tmp_path):
    # A write that fails (here: the file-size limit, as a full disk fails it) is exit 2, one
    # line, and leaves no half report.
    import resource

    r = subprocess.run(
        [sys.executable, "-m", "pbpf_lab", "run", MAP0, *M, "--runs", "1", "--out", "r"],
        capture_output=True,
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000)),
        timeout=300,
    )
    err = r.stderr.decode()
    assert r.returncode == 2 and "Traceback" not in err, err
    assert error_lines(err)[-1].startswith("pbpf-lab run: error: cannot write"), err
    assert os.listdir(tmp_path) == []


# --- class 7: one line, control characters escaped ------------------------------------------

RAW_CONTROL = re.compile(
    "[\\x00-\\x08\\x0b-\\x1f\\x7f-\\x9f\\u2028\\u2029\\u202a-\\u202e\\u2066-\\u2069]"
)


def usage_mistakes():
    """Every kind of usage error argparse makes, for every subcommand, from its parser."""
    import argparse

    from pbpf_lab.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    cases = [[], ["nope"], ["--nope"]]
    for name, parser in sub.choices.items():
        cases += [[name, "--nope", "x"], [name, "a", "b", "c", "d"]]
        for action in parser._actions:
            if not action.option_strings or action.nargs == 0:
                continue
            flag = action.option_strings[-1]
            cases.append([name, flag])  # its value missing
            if action.choices:
                cases.append([name, flag, "nope\x1b[2J"])
            if action.type in (int, float):
                cases.append([name, flag, "abc\nnext line"])
    return cases


@pytest.mark.parametrize("argv", usage_mistakes(), ids=lambda a: " ".join(a)[:40] or "nothing")
def test_every_usage_error_is_one_line(capsys, argv):
    # argparse printed its usage, two to ten lines.
    code, out, err = cli(capsys, *argv)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("pbpf-lab"), err
    assert not RAW_CONTROL.search(lines[0]), lines[0]


@hypo(40)
@given(
    name=st.text(
        st.sampled_from(list("ab.-_é→") + ["\n", "\r", "\x1b", "\x07", "\x9b", "\u202e", "\t"]),
        min_size=1,
        max_size=12,
    ),
    exists=st.booleans(),
)
def test_file_names_with_control_characters_reach_no_terminal_raw(capsys, tmp_path, name, exists):
    # A file name with ANSI escapes reached the terminal raw; one with a newline made two lines.
    if name in (".", "..") or "/" in name:
        return
    import tempfile

    p = Path(tempfile.mkdtemp(dir=tmp_path)) / name  # examples share tmp_path
    if exists:
        shutil.copy(MAP0, p)
    code, out, err = cli(capsys, "detect", str(p), "--metres-per-px", "0" if exists else "0.01")
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert not RAW_CONTROL.search(lines[0]) and not RAW_CONTROL.search(out), (lines, out)


def test_a_read_only_home_adds_no_line_and_leaves_nothing(tmp_path):
    # matplotlib warns (two lines) and makes a temporary folder where HOME is read-only.
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    code, out, err = run_cli(
        ["plan", "--map", "map4", *FAST, "--figure", "f.png"],
        tmp_path,
        env={"HOME": "/proc", "TMPDIR": str(tmp), "XDG_CONFIG_HOME": "", "XDG_CACHE_HOME": ""},
    )
    assert code == 0 and error_lines(err) == [], err
    assert (tmp_path / "f.png").exists() and os.listdir(tmp) == []


# --- class 8: no secret on a command line --------------------------------------------------


@pytest.mark.parametrize("command", sorted(__import__("pbpf_lab.cli").cli.STOPPED_BY_CTRL_C))
def test_a_servers_token_is_on_no_command_line(monkeypatch, tmp_path, command):
    # Voila got --Voila.token=...; every server the command starts gets its token in its
    # environment only.
    import urllib.parse

    from pbpf_lab.cli import _jupyter

    seen = {}

    def serve(argv, port, url, **kw):
        seen.update(argv=argv, url=url, **kw)
        return 0

    monkeypatch.setattr(_jupyter, "serve", serve)
    monkeypatch.chdir(tmp_path)
    assert main([command, "--no-browser"]) == 0
    token = urllib.parse.parse_qs(urllib.parse.urlparse(seen["url"]).query)["token"][0]
    assert len(token) >= 32
    assert not any(token in a for a in seen["argv"]), seen["argv"]
    assert seen["env"]["JUPYTER_TOKEN"] == token


FAKE_SERVER = """
import socket, sys, time
s = socket.socket()
s.bind(("127.0.0.1", int(sys.argv[1])))
s.listen(4)
time.sleep(float(sys.argv[2]))
"""

RECORDING_BROWSER = """#!/bin/sh
# What the browser is given, and what a user of the machine could see meanwhile.
{{ echo "argv: $*"; ls -l "${{1#file://}}"; echo "tmp: $(ls -A "$TMPDIR")";
  cat /proc/$PPID/cmdline | tr '\\0' ' '; echo; cat "${{1#file://}}"; }} > {out}
"""


def test_the_browser_is_opened_on_a_private_page_not_the_token(tmp_path):
    # `pbpf-lab lab` put the token URL in the browser's argv (ps shows it to every user).
    record = tmp_path / "browser.txt"
    browser = tmp_path / "browser.sh"
    browser.write_text(RECORDING_BROWSER.format(out=record))
    browser.chmod(0o755)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    code = (
        "import sys\n"
        "from pbpf_lab.cli._jupyter import new_token, pick_port, serve\n"
        "port, token = pick_port(None), new_token()\n"
        "argv = [sys.executable, '-c', sys.argv[1], str(port), '4']\n"
        "url = f'http://127.0.0.1:{port}/?token={token}'\n"
        "serve(argv, port, url, open_browser=True, what='Fake', env={'JUPYTER_TOKEN': token})\n"
        "print(token)\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, FAKE_SERVER],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=dict(
            os.environ,
            PYTHONPATH=str(ROOT),
            BROWSER=str(browser),
            TMPDIR=str(tmp),
            JUPYTER_RUNTIME_DIR=str(tmp_path / "runtime"),
        ),
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    token = r.stdout.split()[-1]
    seen = record.read_text()
    argv_line = next(line for line in seen.splitlines() if line.startswith("argv:"))
    assert token not in argv_line and "file://" in argv_line
    assert "-rw-------" in seen  # the page is the user's alone
    assert f"token={token}" in seen  # ... and forwards to the lab
    assert "tmp: \n" in seen  # TMPDIR held nothing while the server ran (its log: no name)
    page = Path(argv_line.split("file://")[1].strip())
    assert not page.exists()  # removed when the server stopped
    assert os.listdir(tmp) == []


# --- class 9: nothing left behind, even by a SIGKILL ---------------------------------------

KILL_POINTS = {
    # Where the process is killed, as code run in it: each kills itself (SIGKILL) there.
    "inside a staged folder": (
        "from pbpf_lab.output import staged_directory\n"
        "with staged_directory('a/b/report') as d:\n"
        "    (d / 'half.png').write_bytes(b'x' * 1000)\n"
        "    die()\n"
    ),
    "while OpenCV reads an HDR": (
        "import cv2, numpy as np\n"
        "from pbpf_lab import image_input\n"
        "data = cv2.imencode('.hdr', np.ones((8, 8, 3), np.float32))[1].tobytes()\n"
        "real = cv2.imread\n"
        "image_input.cv2.imread = lambda *a: (snapshot(), die())\n"
        "image_input.decode_image(data, 'x.hdr')\n"
    ),
    "while matplotlib starts (HOME read-only)": (
        "import os\n"
        "os.environ['HOME'] = '/proc'\n"
        "from pbpf_lab import cli\n"
        "import pbpf_lab.cli.plan as plan\n"
        "def run(args):\n"
        "    import matplotlib\n"
        "    matplotlib.get_configdir()\n"
        "    snapshot(); die()\n"
        "plan.run = run\n"
        "cli.main(['plan', '--map', 'map4'])\n"
    ),
    "while the lab's page is open": (
        "from pbpf_lab.cli._jupyter import redirect_page\n"
        "page = redirect_page('http://127.0.0.1:1/?token=x')\n"
        "print(page, flush=True)\n"
        "die()\n"
    ),
}

KILLER = """
import os, signal, sys
def die():
    os.kill(os.getpid(), signal.SIGKILL)
def snapshot():  # what TMPDIR holds at the moment of the kill, for the test to see
    with open(os.environ["SNAPSHOT"], "w") as fh:
        fh.write(" ".join(os.listdir(os.environ["TMPDIR"])))
"""


@pytest.mark.parametrize("point", KILL_POINTS)
def test_a_sigkill_leaves_nothing_in_the_folder_or_tmpdir(tmp_path, point):
    import time

    work, tmp, runtime = tmp_path / "work", tmp_path / "tmp", tmp_path / "runtime"
    for d in (work, tmp, runtime):
        d.mkdir()
    snap = tmp_path / "snapshot.txt"
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmp), SNAPSHOT=str(snap))
    env["JUPYTER_RUNTIME_DIR"] = str(runtime)
    r = subprocess.run(
        [sys.executable, "-c", KILLER + KILL_POINTS[point]],
        capture_output=True,
        text=True,
        cwd=work,
        env=env,
        timeout=120,
    )
    assert r.returncode == -signal.SIGKILL, r.stderr
    for _ in range(50):  # the reaper works once the process is gone
        if not any(os.listdir(d) for d in (work, tmp, runtime)):
            break
        time.sleep(0.1)
    assert [os.listdir(d) for d in (work, tmp, runtime)] == [[], [], []]
    if point.startswith("while OpenCV"):
        assert snap.read_text() == ""  # OpenCV's copy had no name, even while it was read


def test_a_write_that_fails_midway_is_one_line(capsys, tmp_path, monkeypatch):
    # The room is checked first (a full disk, a small ulimit -f); a write that fails anyway
    # (the disk filled meanwhile) is an OutputError too: one line, exit 2, nothing half.
    import errno

    real = os.fdopen

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: Full(real(fd, *a, **k)))
    monkeypatch.chdir(tmp_path)
    refused(capsys, "plan", "--map", "map4", *FAST, "--figure", "f.png", message="No space left")
    assert os.listdir(tmp_path) == []
