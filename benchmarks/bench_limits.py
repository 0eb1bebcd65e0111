"""Every hostile input of issues 12 and 21, and the largest inputs accepted, as real processes
under 4 GiB of address space: exit code, one line on stderr, nothing left, time, memory.

Each case runs ``python -m pbpf_lab ...`` (or, for a few, a short Python program driving the
package) in a fresh folder with its own TMPDIR under ``ulimit -v 4194304`` (4 GiB),
``ROUNDS`` times. Every round is checked: the expected exit code, exactly one line on stderr
besides progress when the command refuses, no traceback, nothing left in the folder or in
TMPDIR but the output asked for, no process of its session left behind, no code run from the
folder (the modules planted there leave a mark when imported), and the case's own check
(a device still a device, a token on no command line, ...). The table gives the median wall
time and the largest resident memory of the rounds; the summary, per class of issue 21, the
cases, how many held in every round, the worst time and the largest memory, against the
targets (20 s, and no failure to allocate within the 4 GiB). The baseline ``detect
map0.png`` (a normal command) is timed in the same rounds: ``x base`` is each case's median
over the baseline's, so a slower machine shifts both.

The classes of issue 21: 1 no code from the current folder, 2 no bomb past the header check,
3 nothing replaced but a regular file, 4 no orphan process, 5 sizes checked before the work,
6 no traceback on ordinary inputs, 7 one line and no raw control character, 8 no secret on a
command line, 9 nothing left behind (SIGKILL included), 10 typed errors in the library.

Run: ``PYTHONPATH=. python benchmarks/bench_limits.py [ROUNDS] [CLASS ...]`` (ROUNDS default 3,
about 25 minutes; classes ``12`` and ``1``-``10``, default all).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import stat
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pbpf_lab.image_input import MAX_IMAGE_PIXELS
from pbpf_lab.maps import data_path
from pbpf_lab.workspace import MAX_OBSTACLES

LIMIT_KB = 4 * 1024 * 1024
TARGET_S = 20.0
ROOT = Path(__file__).resolve().parents[1]
MAP0 = str(data_path("map0.png"))
M = ["--start", "1.305,0.653", "--goal", "0.326,0.653"]
FAST = ["--population", "4", "--generations", "1"]
PROGRESS = {"drawing the report ...", "detecting obstacles ..."}
#: Modules planted in every case's folder: each leaves a mark when imported (class 1).
PLANTED = ("resource", "numpy", "cv2", "json", "runpy", "sitecustomize", "tornado", "webbrowser")


@dataclass
class Case:
    """One hostile case: what runs, what it may end with, what it may leave."""

    group: str  # "12" (issue 12) or "1".."10" (issue 21's classes)
    name: str
    argv: list[str] | None = None  # python -m pbpf_lab ARGV
    program: str | None = None  # or: python -c PROGRAM (a driver of the package)
    codes: set[int] = field(default_factory=lambda: {2})
    output: str = ""  # what the case may leave in its folder
    env: dict[str, str] = field(default_factory=dict)
    stdout: str | None = None  # a file to point stdout at (/dev/full)
    signal_after_pool: tuple[str, bool] | None = None  # (signal, to the group) once workers run
    signal_when: Callable[[Path], bool] | None = None  # ... or once this holds of the folder
    send: str = "SIGINT"  # the signal sent then (signal_when)
    check: Callable[[Path, str, str], list[str]] | None = None  # (folder, stdout, stderr)
    lines: int | None = None  # stderr lines expected (default: 1 when refused, 0 otherwise)


# --- inputs ---------------------------------------------------------------------------------


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _tiff_dup(w: int, h: int, big: int) -> bytes:
    entries = [(256, w), (257, h), (256, big), (257, big), (258, 8), (259, 1), (262, 1)]
    entries += [(273, 0), (277, 1), (278, h), (279, w * h)]
    offset = 8 + 2 + 12 * len(entries) + 4
    ifd = struct.pack("<H", len(entries))
    for tag, value in entries:
        ifd += struct.pack("<HHII", tag, 4, 1, offset if tag == 273 else value)
    return b"II*\0" + struct.pack("<I", 8) + ifd + bytes(4) + bytes(w * h)


def make_inputs(d: Path) -> None:
    """Every file the cases read, in ``d``."""
    jpg = bytearray(cv2.imencode(".jpg", np.zeros((48, 64), np.uint8))[1].tobytes())
    sof = jpg.index(b"\xff\xc0")
    jpg[sof + 5 : sof + 9] = struct.pack(">HH", 30000, 30000)
    (d / "bomb.jpg").write_bytes(bytes(jpg))
    png = bytearray(data_path("map0.png").read_bytes())
    i = png.index(b"IDAT")
    png[i + 10 : i + 30] = bytes(20)
    (d / "corrupt.png").write_bytes(bytes(png))
    rng = np.random.default_rng(5)
    xy = rng.uniform([0.1, 0.1], [1.64, 1.2], (3 * MAX_OBSTACLES, 2))
    for p in ((1.305, 0.653), (0.326, 0.653)):
        xy = xy[np.hypot(*(xy - p).T) > 0.05]
    r = np.full((len(xy), 1), 0.004)
    (d / "many.json").write_text(
        json.dumps({"obstacles_m": np.hstack([xy, r])[:MAX_OBSTACLES].tolist()})
    )
    (d / "toomany.json").write_text(json.dumps({"obstacles_m": [[0.5, 0.5, 0.004]] * 10_000}))
    (d / "bigint.json").write_text("[[" + "1" * 400 + ", 1, 1]]")
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (d / "abc.json").write_text(
        '{"obstacles": [], "image": {"width": 640, "height": 480}, "metres_per_px": "abc"}'
    )
    os.mkfifo(d / "fifo.json")
    (d / "report.json").write_text("{}")
    shutil.copy(data_path("floor.png"), d / os.fsdecode(b"floor\xff.png"))
    side = int(MAX_IMAGE_PIXELS**0.5)
    big = np.full((side, side), 160, np.uint8)
    big = (big + np.random.default_rng(0).normal(0, 5, big.shape)).clip(0, 255).astype(np.uint8)
    for k in range(6):
        cv2.circle(big, (300 + 350 * k, 400 + 300 * k), 20, 60, -1)
    cv2.imwrite(str(d / "largest.png"), big)
    cv2.imwrite(str(d / "largest_zeros.png"), np.zeros((side, side), np.uint8))
    # Issue 21.
    img = cv2.imread(MAP0)
    cv2.imwrite(str(d / "map0.avif"), img)
    shutil.copy(MAP0, d / "café→.png")
    shutil.copy(MAP0, d / "two\nlines\x1b[31m.png")
    small = cv2.imencode(".png", np.full((64, 64), 200, np.uint8))[1].tobytes()
    ztxt = _chunk(b"zTXt", b"k\0\0" + zlib.compress(bytes(7_000_000), 9))
    (d / "ztxt.png").write_bytes(small[:33] + ztxt * 1000 + small[33:])
    (d / "ztxt_few.png").write_bytes(small[:33] + ztxt * 2 + small[33:])  # 14 MB inflated
    (d / "dup.tif").write_bytes(_tiff_dup(64, 48, 30000))
    (d / "decoy.hdr").write_bytes(
        b"#?RADIANCE\n \n-Y 64 +X 64\nFORMAT=32-bit_rle_rgbe\n\n-Y 30000 +X 30000\n" + bytes(64)
    )
    (d / "long.hdr").write_bytes(
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n" + b"A" * 127 + b"\n-Y 30000 +X 30000\n"
    )
    (d / "big.pfm").write_bytes(b"PF\n30000 30000\n-1\n" + bytes(64))
    cv2.imwrite(str(d / "huge.png"), np.zeros((16000, 16000), np.uint8))
    os.mkfifo(d / "camera.fifo")
    writer = cv2.VideoWriter(str(d / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 5, (640, 480))
    for _ in range(3):
        writer.write(img)
    writer.release()
    six = (160 + np.random.default_rng(1).normal(0, 5, (2000, 3000))).clip(0, 255)
    six = six.astype(np.uint8)
    cv2.circle(six, (1500, 1000), 60, 60, -1)
    cv2.imwrite(str(d / "six.png"), six)
    line = np.full((12, 2990), 200, np.uint8)
    line[5:7, 2:2988] = 40
    cv2.imwrite(str(d / "line.png"), line)
    (d / "twin.json").write_text(json.dumps({"obstacles_m": [[0.8, 0.6, 0.05]] * 2}))
    (d / "far.json").write_text(
        json.dumps({"obstacles_m": [[25000, 25000, 1]], "width_m": 50000, "height_m": 50000})
    )
    (d / "wide.json").write_text('{"obstacles_m": [], "width_m": 1' + "0" * 400 + "}")
    (d / "digits.json").write_text(
        '{"obstacles_m": [[0.9, 0.6, 0.05]], "width_m": ' + "1" * 5000 + "}"
    )
    (d / "scale.json").write_text(
        '{"obstacles": [], "image": {"width": 640, "height": 480}, "metres_per_px": 1'
        + "0" * 400
        + "}"
    )
    (d / "ro.png").write_bytes(b"mine")
    (d / "ro.png").chmod(0o444)
    os.mkfifo(d / "fig.fifo")
    (d / "devlink.png").symlink_to("/dev/null")


# --- checks of a case's own ------------------------------------------------------------------


def _still_a_device(path: str) -> Callable:
    def check(folder: Path, out: str, err: str) -> list[str]:
        return [] if stat.S_ISCHR(os.stat(path).st_mode) else [f"{path} replaced"]

    return check


def _unchanged(path: Path, kind: Callable[[int], bool]) -> Callable:
    def check(folder: Path, out: str, err: str) -> list[str]:
        return [] if kind(os.lstat(path).st_mode) else [f"{path.name} replaced"]

    return check


def _no_raw_control(folder: Path, out: str, err: str) -> list[str]:
    raw = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e]")
    return ["a raw control character"] if raw.search(out + err.replace("\r", "")) else []


def _said(text: str) -> Callable:
    def check(folder: Path, out: str, err: str) -> list[str]:
        return [] if text in err else [f"did not say {text!r}"]

    return check


# --- the cases -------------------------------------------------------------------------------


def issue_12(d: Path, port: int) -> list[Case]:
    """The 30 cases of issue 12, and the largest inputs accepted."""
    url = f"http://127.0.0.1:{port}/stream.mjpg"
    odd = os.fsdecode(b"floor\xff.png")
    g = "12"
    ok = {0}
    return [
        Case(g, "1 JPEG claiming 30000 x 30000 px", ["detect", f"{d}/bomb.jpg"]),
        Case(g, "1 ... as --background", ["detect", MAP0, "--background", f"{d}/bomb.jpg"]),
        Case(g, "1 ... through run", ["run", f"{d}/bomb.jpg", *M, "--out", "out"]),
        Case(
            g,
            f"2 {MAX_OBSTACLES} obstacles, cluttered floor",
            ["plan", "--obstacles", f"{d}/many.json", *M, "--robot-radius", "0.003"],
            codes={0, 1},
        ),
        Case(g, "2 10^4 obstacles", ["plan", "--obstacles", f"{d}/toomany.json", *M]),
        Case(g, "2 --obstacles /dev/zero", ["plan", "--obstacles", "/dev/zero", *M]),
        Case(g, "2 --obstacles FIFO", ["plan", "--obstacles", f"{d}/fifo.json", *M]),
        Case(g, "2 a 400-digit number", ["plan", "--obstacles", f"{d}/bigint.json", *M]),
        Case(g, "2 nesting 100000 deep", ["plan", "--obstacles", f"{d}/deep.json", *M]),
        Case(g, "2 metres_per_px 'abc'", ["plan", "--obstacles", f"{d}/abc.json", *M]),
        Case(g, "3 start == goal, plan", ["plan", "--map", "map0", "--goal", "1.305,0.653"]),
        Case(
            g,
            "3 start == goal, run",
            ["run", MAP0, "--start", "0.2,0.2", "--goal", "0.2,0.2", "--out", "out"],
        ),
        Case(g, "4 run --out /proc/x", ["run", MAP0, *M, "--out", "/proc/x"]),
        Case(g, "4 run --out /sys/x", ["run", MAP0, *M, "--out", "/sys/x"]),
        Case(g, "4 run --out report.json/sub", ["run", MAP0, *M, "--out", f"{d}/report.json/sub"]),
        Case(g, "4 run --out . --force", ["run", MAP0, *M, "--out", ".", "--force"]),
        Case(
            g, "4 plan --figure /proc/x.png", ["plan", "--map", "map0", "--figure", "/proc/x.png"]
        ),
        Case(g, "4 reproduce --out /proc/t2", ["reproduce", "--out", "/proc/t2"]),
        Case(
            g,
            "5 run on a non-UTF-8 file name",
            [
                "run",
                f"{d}/{odd}",
                "--start",
                "0.2,0.2",
                "--goal",
                "1.5,1.1",
                "--out",
                "out",
            ],
            codes=ok,
            output="out",
        ),
        Case(
            g, "6 run --metres-per-px 0", ["run", MAP0, *M, "--metres-per-px", "0", "--out", "out"]
        ),
        Case(g, "7 plan --runs 10^12", ["plan", "--map", "map0", "--runs", "1000000000000"]),
        Case(g, "8 --camera 99999999999999999999", ["detect", "--camera", "99999999999999999999"]),
        Case(g, "8 a camera URL that never answers", ["detect", "--camera", url]),
        Case(g, "9 --force over a file", ["run", MAP0, *M, "--out", f"{d}/report.json", "--force"]),
        Case(g, "10 libpng's complaint (corrupt PNG)", ["detect", f"{d}/corrupt.png"]),
        Case(g, "10 --metres-per-px 1e308", ["detect", MAP0, "--metres-per-px", "1e308"]),
        Case(
            g,
            "11 detect --json --metres-per-px 1e308",
            ["detect", MAP0, "--json", "--metres-per-px", "1e308"],
        ),
        Case(
            g,
            f"largest image ({MAX_IMAGE_PIXELS / 1e6:g} MP): whole run",
            ["run", f"{d}/largest.png", "--start", "0.5,0.5", "--goal", "5,5", "--radius", "20"]
            + ["--out", "out"],
            codes={0, 1},
            output="out",
        ),
        Case(
            g,
            f"largest image, all zeros ({(d / 'largest_zeros.png').stat().st_size} bytes)",
            ["run", f"{d}/largest_zeros.png", "--start", "0.5,0.5", "--goal", "5,5"]
            + ["--out", "out"],
            codes={0, 1},
            output="out",
        ),
    ]


LIBRARY_FUZZ = """
import sys, warnings
sys.path.insert(0, {tests!r})
warnings.simplefilter("error")
import _library_calls as L
from pbpf_lab.errors import PbpfLabError
bad, n = [], 0
if {which!r} == "settings":
    import dataclasses
    todo = [(c, f.name) for c in L.settings_classes() for f in dataclasses.fields(c)]
    for cls, name in todo:
        for v in L.odd_values():
            n += 1
            try:
                cls(**{{name: v}})
            except PbpfLabError:
                pass
            except Exception as exc:
                bad.append(f"{{cls.__name__}}.{{name}}: {{type(exc).__name__}}")
else:
    for name, fn, args, kwargs, arg, kind in L.public_calls():
        for v in (L.odd_values() if kind == "number" else L.odd_pairs()):
            n += 1
            try:
                L.call_with(fn, args, kwargs, arg, v)
            except PbpfLabError:
                pass
            except Exception as exc:
                bad.append(f"{{name}}({{arg}}): {{type(exc).__name__}}")
print(n, "calls")
if bad:
    print(len(bad), "untyped:", "; ".join(sorted(set(bad))[:5]), file=sys.stderr)
    sys.exit(2)
"""

KILLER = """
import os, signal, sys
def die():
    os.kill(os.getpid(), signal.SIGKILL)
"""

KILL_POINTS = {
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
        "image_input.cv2.imread = lambda *a: die()\n"
        "image_input.decode_image(data, 'x.hdr')\n"
    ),
    "while matplotlib starts, HOME read-only": (
        "import os\n"
        "os.environ['HOME'] = '/proc'\n"
        "from pbpf_lab import cli\n"
        "import pbpf_lab.cli.plan as plan\n"
        "def run(args):\n"
        "    import matplotlib\n"
        "    matplotlib.get_configdir()\n"
        "    die()\n"
        "plan.run = run\n"
        "cli.main(['plan', '--map', 'map4'])\n"
    ),
    "with the lab's page open": (
        "from pbpf_lab.cli._jupyter import redirect_page\n"
        "redirect_page('http://127.0.0.1:1/?token=x')\n"
        "die()\n"
    ),
}


def _partial(folder: Path) -> bool:
    return any(p.name.endswith(".partial") for p in folder.iterdir())


def issue_21(d: Path) -> list[Case]:
    """Issue 21's classes, a few cases each (the suite's generators make more)."""
    ok = {0}
    six = f"{d}/six.png"
    cases = [
        # 1: the modules planted in every folder (PLANTED) must not run.
        Case(
            "1", "AVIF beside resource.py, numpy.py, cv2.py", ["detect", f"{d}/map0.avif"], codes=ok
        ),
        Case(
            "1",
            "a video beside them (--camera clip.avi)",
            ["detect", "--camera", f"{d}/clip.avi"],
            codes=ok,
        ),
        Case(
            "1",
            "AVIF through run",
            ["run", f"{d}/map0.avif", *M, "--runs", "2", "--out", "out"],
            codes={0, 1},
            output="out",
        ),
        # 2
        Case("2", "PNG with 1000 zTXt chunks (6.8 MB)", ["detect", f"{d}/ztxt.png"]),
        Case("2", "PNG with 2 zTXt of 7 MB each", ["detect", f"{d}/ztxt_few.png"]),
        Case("2", "TIFF with ImageWidth given twice", ["detect", f"{d}/dup.tif"]),
        Case("2", "HDR with a decoy size line", ["detect", f"{d}/decoy.hdr"]),
        Case("2", "HDR with a 127-byte line", ["detect", f"{d}/long.hdr"]),
        Case("2", "PFM of 30000 x 30000", ["detect", f"{d}/big.pfm"]),
        Case("2", "--camera 16000 x 16000 PNG", ["detect", "--camera", f"{d}/huge.png"]),
        Case("2", "--camera FIFO", ["detect", "--camera", f"{d}/camera.fifo"]),
        Case("2", "--camera /dev/zero", ["detect", "--camera", "/dev/zero"]),
        Case(
            "2",
            "drive --camera FIFO (a camera kept open)",
            ["drive", "--camera", f"{d}/camera.fifo", "--port", "/dev/null", "--goal", "1,1"]
            + ["--out", "out"],
        ),
        Case(
            "2", "--background 16000 x 16000 PNG", ["detect", MAP0, "--background", f"{d}/huge.png"]
        ),
        # 3
        Case(
            "3",
            "plan --figure /dev/null",
            ["plan", "--map", "map0", *FAST, "--figure", "/dev/null"],
            check=_still_a_device("/dev/null"),
        ),
        Case(
            "3",
            "plan --figure link to /dev/null",
            ["plan", "--map", "map0", *FAST, "--figure", f"{d}/devlink.png"],
            check=_unchanged(d / "devlink.png", stat.S_ISLNK),
        ),
        Case(
            "3",
            "plan --figure FIFO",
            ["plan", "--map", "map0", *FAST, "--figure", f"{d}/fig.fifo"],
            check=_unchanged(d / "fig.fifo", stat.S_ISFIFO),
        ),
        Case(
            "3",
            "plan --figure a 0444 file",
            ["plan", "--map", "map0", *FAST, "--figure", f"{d}/ro.png"],
            check=lambda f, o, e: (
                [] if (d / "ro.png").read_bytes() == b"mine" else ["ro.png replaced"]
            ),
        ),
        Case(
            "3",
            "run --out FIFO --force",
            ["run", MAP0, *M, "--out", f"{d}/fig.fifo", "--force"],
            check=_unchanged(d / "fig.fifo", stat.S_ISFIFO),
        ),
        Case(
            "3",
            "reproduce --out /dev/null --force",
            ["reproduce", "--out", "/dev/null", "--force"],
            check=_still_a_device("/dev/null"),
        ),
        # 4
        *[
            Case(
                "4",
                f"{sig} {'to the group' if group else ''} during a plan's pool".replace("  ", " "),
                ["plan", "--map", "map4", "--runs", "400", "--workers", "2", *FAST],
                codes={code},
                signal_after_pool=(sig, group),
                lines=0 if sig == "SIGKILL" else 1,
            )
            for sig, group, code in (
                ("SIGTERM", False, 143),
                ("SIGKILL", False, -9),
                ("SIGINT", True, 130),
                ("SIGHUP", False, 129),
            )
        ],
        Case(
            "4",
            "SIGKILL during a run's pool",
            ["run", MAP0, *M, "--runs", "200", "--workers", "2", "--out", "out"],
            codes={-9},
            signal_after_pool=("SIGKILL", False),
            lines=0,
        ),
        # 5
        Case(
            "5",
            "a line template 2990 px long on 6 MP",
            ["detect", six, "--template", f"{d}/line.png"],
        ),
        Case("5", "--radius 990 on 6 MP", ["detect", six, "--radius", "990"]),
        Case("5", "--radius-range 400:999 on 6 MP", ["detect", six, "--radius-range", "400:999"]),
        Case(
            "5",
            "--radius-range 20:45 on 6 MP, ten filters",
            ["detect", six, "--radius-range", "20:45"],
        ),
        Case("5", "--radius 490 on 6 MP (accepted)", ["detect", six, "--radius", "490"], codes=ok),
        Case(
            "5",
            "a 50 km workspace, 73 bytes",
            [
                "plan",
                "--obstacles",
                f"{d}/far.json",
                "--start",
                "1,1",
                "--goal",
                "49999,49999",
                *FAST,
            ],
            codes={0, 1},
        ),
        # 6
        Case(
            "6",
            "two identical obstacles",
            [
                "plan",
                "--obstacles",
                f"{d}/twin.json",
                "--start",
                "0.2,0.2",
                "--goal",
                "1.5,1.1",
                *FAST,
            ],
            codes={0, 1},
        ),
        Case(
            "6",
            "a 400-digit width_m",
            ["plan", "--obstacles", f"{d}/wide.json", "--start", "0.2,0.2", "--goal", "1.5,1.1"],
        ),
        Case(
            "6",
            "a 5000-digit number",
            ["plan", "--obstacles", f"{d}/digits.json", "--start", "0.2,0.2", "--goal", "1.5,1.1"],
        ),
        Case(
            "6",
            "a 400-digit metres_per_px",
            ["plan", "--obstacles", f"{d}/scale.json", "--start", "0.2,0.2", "--goal", "1.5,1.1"],
        ),
        Case(
            "6",
            "NUMBA_DISABLE_JIT=1 plan",
            ["plan", "--map", "map4", *FAST],
            codes=ok,
            env={"NUMBA_DISABLE_JIT": "1"},
        ),
        Case(
            "6",
            "stdout on /dev/full",
            ["plan", "--map", "map4", *FAST, "--json"],
            stdout="/dev/full",
            check=_said("No space left"),
        ),
        Case(
            "6",
            "ASCII-only stdout, non-ASCII name",
            ["detect", f"{d}/café→.png"],
            codes=ok,
            env={"PYTHONIOENCODING": "ascii"},
        ),
        Case(
            "6",
            "C locale, non-ASCII name",
            ["detect", f"{d}/café→.png"],
            codes=ok,
            env={"LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"},
        ),
        Case(
            "6",
            "a full disk under --out (ulimit -f 20)",
            ["run", MAP0, *M, "--runs", "1", "--out", "out"],
            env={"_FSIZE_KB": "20"},
            check=_said("cannot write"),
        ),
        # 7
        Case("7", "plan --bogus", ["plan", "--map", "map0", "--bogus"]),
        Case("7", "run without --start", ["run", MAP0, "--goal", "1,1"]),
        Case(
            "7",
            "detect --radius-method nope",
            ["detect", MAP0, "--radius-method", "nope\x1b[2J"],
            check=_no_raw_control,
        ),
        Case(
            "7",
            "a file name with a newline and ANSI",
            ["detect", f"{d}/two\nlines\x1b[31m.png", "--metres-per-px", "0"],
            check=_no_raw_control,
        ),
        Case(
            "7",
            "the same name, found and printed",
            ["detect", f"{d}/two\nlines\x1b[31m.png"],
            codes=ok,
            check=_no_raw_control,
        ),
        Case(
            "7",
            "HOME read-only, plan --figure",
            ["plan", "--map", "map4", *FAST, "--figure", "f.png"],
            codes=ok,
            output="f.png",
            env={"HOME": "/proc", "XDG_CONFIG_HOME": "", "XDG_CACHE_HOME": ""},
        ),
        # 8
        *[
            Case(
                "8",
                f"pbpf-lab {cmd}: the token on no command line",
                [cmd, *extra],
                codes={0},
                output=out,
                signal_when=_serving,
                check=_token_private,
                lines=0,
            )
            for cmd, extra, out in (("lab", ["--dir", "nb"], "nb"), ("app", [], ""))
        ],
        # 9
        *[
            Case(
                "9",
                f"SIGKILL {point}",
                program=KILLER + code,
                codes={-9},
                lines=0,
                env={"JUPYTER_RUNTIME_DIR": "_RUNTIME_"},
            )
            for point, code in KILL_POINTS.items()
        ],
        Case(
            "9",
            "SIGKILL while a run writes its report",
            ["run", MAP0, *M, "--runs", "1", "--out", "out"],
            # The staged folder lives for a second or less: under load the run may finish
            # between two looks, and then its whole report is what must be there (exit 0).
            codes={-9, 0},
            output="out",
            signal_when=_partial,
            send="SIGKILL",
            lines=0,
        ),
        Case(
            "9",
            "SIGKILL while an AVIF is decoded",
            ["detect", f"{d}/map0.avif"],
            codes={-9},
            signal_after_pool=("SIGKILL", False),
            lines=0,
        ),
        # 10
        Case(
            "10",
            "every settings field, odd values",
            program=LIBRARY_FUZZ.format(tests=str(ROOT / "tests"), which="settings"),
            codes=ok,
            lines=0,
        ),
        Case(
            "10",
            "every public number, odd values",
            program=LIBRARY_FUZZ.format(tests=str(ROOT / "tests"), which="calls"),
            codes=ok,
            lines=0,
        ),
    ]
    return cases


def _serving(folder: Path) -> bool:
    return (folder / ".stdout").exists() and "serving on" in (folder / ".stdout").read_text()


def _token_private(folder: Path, out: str, err: str) -> list[str]:
    seen = (folder / ".seen").read_text() if (folder / ".seen").exists() else ""
    m = re.search(r"token=(\w+)", out)
    if not m:
        return ["no URL printed"]
    problems = []
    if m.group(1) in seen:
        problems.append("the token on a command line")
    browser = (folder / ".browser").read_text() if (folder / ".browser").exists() else ""
    if not browser:
        problems.append("no browser opened")
    elif m.group(1) in browser:
        problems.append("the token in the browser's argv")
    return problems


# --- running a case ---------------------------------------------------------------------------


def _session(sid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=,stat=", "-s", str(sid)], capture_output=True, text=True)
    return [int(r.split()[0]) for r in out.stdout.splitlines() if r.split()[1:2] != ["Z"]]


def _cmdlines(pids: list[int]) -> str:
    text = []
    for pid in pids:
        with contextlib.suppress(OSError):
            text.append(Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode())
    return "\n".join(text)


BROWSER = """#!/bin/sh
echo "$*" > {out}
"""


def run_case(case: Case, work: Path) -> tuple[int, str, str, float, int, list[str]]:
    """Run one case in ``work`` (fresh, with its TMPDIR and planted modules); its exit code,
    stdout, stderr, wall time, max RSS (kB) and what is left of its processes."""
    tmp = work.parent / (work.name + ".tmp")
    runtime = work.parent / (work.name + ".runtime")
    tmp.mkdir()
    runtime.mkdir()
    for name in PLANTED:
        (work / f"{name}.py").write_text(
            f"open({str(work.parent / (work.name + '.PWNED'))!r}, 'a').write({name!r})\n"
        )
    browser = work.parent / (work.name + ".browser.sh")
    browser.write_text(BROWSER.format(out=work / ".browser"))
    browser.chmod(0o755)
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmp), BROWSER=str(browser))
    env.update({k: (str(runtime) if v == "_RUNTIME_" else v) for k, v in case.env.items()})
    env.setdefault("JUPYTER_RUNTIME_DIR", str(runtime))
    limits = f"ulimit -v {LIMIT_KB}"
    if "_FSIZE_KB" in env:
        limits += f" && ulimit -f {env.pop('_FSIZE_KB')}"
    # A driver program runs with -P: its own path must not start with the planted folder.
    what = ["-P", "-c", case.program] if case.program else ["-m", "pbpf_lab", *case.argv]
    cmd = f"{limits} && exec {sys.executable} " + " ".join(
        "'" + a.replace("'", "'\\''") + "'" for a in what
    )
    out_path = work / ".stdout"
    t0 = time.perf_counter()
    with open(case.stdout or out_path, "wb") as out_fh:
        p = subprocess.Popen(
            ["bash", "-c", cmd],
            cwd=work,
            env=env,
            stdout=out_fh,
            stderr=subprocess.PIPE,
            start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        errs: list[bytes] = []
        reader = threading.Thread(target=lambda: errs.append(p.stderr.read()), daemon=True)
        reader.start()
        _signal(case, p, work)
        _, status, usage = os.wait4(p.pid, 0)
        reader.join(60)
    seconds = time.perf_counter() - t0
    code = os.waitstatus_to_exitcode(status)
    for _ in range(50):
        if not _session(p.pid):
            break
        time.sleep(0.1)
    left = [f"process {pid} left" for pid in _session(p.pid)]
    with contextlib.suppress(ProcessLookupError):
        os.killpg(p.pid, signal.SIGKILL)  # this case's own, if any are left
    out = out_path.read_text(errors="replace") if out_path.exists() and not case.stdout else ""
    err = b"".join(errs).decode("utf-8", "replace")
    for _ in range(30):  # the reaper's work, after a SIGKILL
        if (
            not os.listdir(tmp)
            and not any(n.startswith("pbpf-lab") for n in os.listdir(runtime))
            and not _extra(case, work)
        ):
            break
        time.sleep(0.1)
    if os.listdir(tmp):
        left.append(f"TMPDIR holds {sorted(os.listdir(tmp))}")
    ours = [n for n in os.listdir(runtime) if n.startswith("pbpf-lab")]  # Jupyter keeps its own
    if ours:
        left.append(f"the runtime folder holds {sorted(ours)}")
    pwned = work.parent / (work.name + ".PWNED")
    if pwned.exists():
        left.append(f"ran {pwned.read_text()}.py from the folder")
    return code, out, err, seconds, usage.ru_maxrss, left


def _running(p: subprocess.Popen) -> bool:
    # Without reaping it: its exit status is read once, by os.wait4, with its resources.
    return os.waitid(os.P_PID, p.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None


def _signal(case: Case, p: subprocess.Popen, work: Path) -> None:
    if not (case.signal_after_pool or case.signal_when):
        return
    deadline = time.monotonic() + 120
    while _running(p) and time.monotonic() < deadline:
        if case.signal_when is not None and case.signal_when(work):
            break
        if case.signal_after_pool is not None and len(_session(p.pid)) >= 2:
            if case.argv and case.argv[0] in ("plan", "run") and len(_session(p.pid)) < 3:
                time.sleep(0.05)
                continue
            break
        time.sleep(0.05)
    if case.signal_when is _serving:
        (work / ".seen").write_text(_cmdlines(_session(p.pid)))
        time.sleep(1.0)  # the browser is opened after the URL is printed
    name, group = case.signal_after_pool or (case.send, False)
    with contextlib.suppress(ProcessLookupError):
        (os.killpg if group else os.kill)(p.pid, getattr(signal, name))


def _extra(case: Case, work: Path) -> set[str]:
    # What the case left in its folder besides the planted modules, its stdout, and the
    # output it was asked for.
    extra = {p.name for p in work.iterdir()} - {f"{n}.py" for n in PLANTED}
    return extra - {".stdout", ".browser", ".seen", "__pycache__", case.output}


def problems(case: Case, code: int, out: str, err: str, work: Path, left: list[str]) -> list[str]:
    found = list(left)
    lines = [t.strip() for t in err.replace("\r", "\n").splitlines()]
    lines = [t for t in lines if t and t not in PROGRESS and not re.search(r"\d+/\d+ \[", t)]
    if code not in case.codes:
        found.append(f"exit {code}")
    if "Traceback" in err or "Exception ignored" in err:
        found.append("traceback")
    want = case.lines if case.lines is not None else (1 if code == 2 else 0)
    if len(lines) != want:
        found.append(f"{len(lines)} lines on stderr")
    extra = _extra(case, work)
    if extra:
        found.append(f"left {sorted(extra)}")
    if case.check is not None:
        found += case.check(work, out, err)
    return found


def silent_server() -> socket.socket:
    """A server that accepts connections and never answers."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list = []

    def accept():
        while True:
            try:
                held.append(server.accept())
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    return server


def main() -> int:
    args = sys.argv[1:]
    rounds = int(args.pop(0)) if args and args[0].isdigit() and int(args[0]) < 100 else 3
    groups = set(args) or {"12", *map(str, range(1, 11))}
    server = silent_server()
    results: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "inputs"
        d.mkdir()
        make_inputs(d)
        base = Case("base", "baseline: detect map0.png", ["detect", MAP0], codes={0})
        cases = [base] + [
            c for c in issue_12(d, server.getsockname()[1]) + issue_21(d) if c.group in groups
        ]
        n = 0
        for _ in range(rounds):
            for case in cases:
                n += 1
                work = Path(tmp) / f"case{n}"
                work.mkdir()
                code, out, err, seconds, rss, left = run_case(case, work)
                bad = problems(case, code, out, err, work, left)
                results.setdefault(case.name, []).append((case, code, seconds, rss, bad))
                with contextlib.suppress(OSError):
                    shutil.rmtree(work)
    server.close()
    base_s = statistics.median(s for _, _, s, _, _ in results[base.name])
    print(
        f"{rounds} round(s), each case a fresh process in a fresh folder with its own TMPDIR, "
        f"under ulimit -v {LIMIT_KB} kB (4 GiB); median wall time, worst time, largest "
        f"resident memory; x base = median over the baseline's ({base_s:.2f} s)\n"
    )
    print("| class | case | exit | median s | worst s | x base | max RSS MB | checks |")
    print("|---|---|---|---|---|---|---|---|")
    per_class: dict[str, list] = {}
    for name, runs in results.items():
        case = runs[0][0]
        codes = sorted({c for _, c, *_ in runs})
        times = [s for _, _, s, _, _ in runs]
        rss = max(r for *_, r, _ in runs) / 1024
        bad = sorted({b for *_, bs in runs for b in bs})
        held = not bad and max(times) <= TARGET_S
        per_class.setdefault(case.group, []).append((held, max(times), rss))
        print(
            f"| {case.group} | {name.replace(chr(10), ' ').replace(chr(27), '^[')} | "
            f"{','.join(map(str, codes))} | {statistics.median(times):.2f} | {max(times):.2f} | "
            f"{statistics.median(times) / base_s:.1f} | {rss:.0f} | {'; '.join(bad) or 'ok'} |"
        )
    print("\n| class | cases | held | worst s | max RSS MB |")
    print("|---|---|---|---|---|")
    every = True
    for group in sorted(
        per_class, key=lambda g: (g == "base", g != "12", int(g) if g.isdigit() else 0)
    ):
        rows = per_class[group]
        held = sum(h for h, _, _ in rows)
        every &= held == len(rows) or group == "base"
        print(
            f"| {group} | {len(rows)} | {held} | {max(t for _, t, _ in rows):.2f} | "
            f"{max(r for _, _, r in rows):.0f} |"
        )
    print(f"\nevery case held, within {TARGET_S:g} s and 4 GiB: {every}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
