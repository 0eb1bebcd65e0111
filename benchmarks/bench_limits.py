"""Every hostile input of issue 12, and the largest inputs accepted, as real processes under
4 GiB of address space: exit code, one line on stderr, nothing left on disk, time, memory.

Each case runs ``python -m pbpf_lab ...`` in a fresh folder under ``ulimit -v 4194304``
(4 GiB), ``ROUNDS`` times; the table gives the median wall time and the largest resident
memory of the rounds, the worst of each against the targets (20 s, and no failure to allocate
within the 4 GiB: a MemoryError would show as an unexpected exit code or message), and
checks every round: the expected exit code, exactly one line on stderr besides progress
when the command refuses, no traceback, no file left but the output asked for. The baseline
``detect map0.png`` (a normal command) is timed in the same rounds: ``x base`` is each case's
median over the baseline's, so a slower machine shifts both.

The largest inputs: an image of ``MAX_IMAGE_PIXELS`` (the whole ``run``, report included)
and a plan among ``MAX_OBSTACLES`` obstacles on a cluttered floor.

Run: ``PYTHONPATH=. python benchmarks/bench_limits.py [ROUNDS]`` (about 5 minutes for 3).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from pbpf_lab.image_input import MAX_IMAGE_PIXELS
from pbpf_lab.maps import data_path
from pbpf_lab.workspace import MAX_OBSTACLES

LIMIT_KB = 4 * 1024 * 1024
TARGET_S = 20.0
MAP0 = str(data_path("map0.png"))
M = ["--start", "1.305,0.653", "--goal", "0.326,0.653"]


def make_inputs(d: Path, port: int) -> list[tuple[str, list[str], set[int], str]]:
    """(name, argv, exit codes allowed, output the case may leave) per case."""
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
    (d / "toomany.json").write_text(
        json.dumps(
            {
                "obstacles_m": np.hstack(
                    [np.tile(xy[:1], (10_000, 1)), np.full((10_000, 1), 0.004)]
                ).tolist()
            }
        )
    )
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
    zero = np.zeros((side, side), np.uint8)
    cv2.imwrite(str(d / "largest_zeros.png"), zero)  # compresses to a few kB: a small bomb
    url = f"http://127.0.0.1:{port}/stream.mjpg"
    bad, zero_ = {2}, {0}
    return [
        ("baseline: detect map0.png", ["detect", MAP0], zero_, ""),
        ("1 JPEG claiming 30000 x 30000 px", ["detect", "bomb.jpg"], bad, ""),
        ("1 ... as --background", ["detect", MAP0, "--background", "bomb.jpg"], bad, ""),
        ("1 ... through run", ["run", "bomb.jpg", *M, "--out", "out"], bad, ""),
        (
            f"2 {MAX_OBSTACLES} obstacles, cluttered floor",
            ["plan", "--obstacles", "many.json", *M, "--robot-radius", "0.003"],
            {0, 1},
            "",
        ),
        ("2 10^4 obstacles", ["plan", "--obstacles", "toomany.json", *M], bad, ""),
        ("2 --obstacles /dev/zero", ["plan", "--obstacles", "/dev/zero", *M], bad, ""),
        ("2 --obstacles FIFO", ["plan", "--obstacles", "fifo.json", *M], bad, ""),
        ("2 a 400-digit number", ["plan", "--obstacles", "bigint.json", *M], bad, ""),
        ("2 nesting 100000 deep", ["plan", "--obstacles", "deep.json", *M], bad, ""),
        ("2 metres_per_px 'abc'", ["plan", "--obstacles", "abc.json", *M], bad, ""),
        ("3 start == goal, plan", ["plan", "--map", "map0", "--goal", "1.305,0.653"], bad, ""),
        (
            "3 start == goal, run",
            ["run", MAP0, "--start", "0.2,0.2", "--goal", "0.2,0.2", "--out", "out"],
            bad,
            "",
        ),
        ("4 run --out /proc/x", ["run", MAP0, *M, "--out", "/proc/x"], bad, ""),
        ("4 run --out /sys/x", ["run", MAP0, *M, "--out", "/sys/x"], bad, ""),
        ("4 run --out report.json/sub", ["run", MAP0, *M, "--out", "report.json/sub"], bad, ""),
        ("4 run --out . --force", ["run", MAP0, *M, "--out", ".", "--force"], bad, ""),
        (
            "4 plan --figure /proc/x.png",
            ["plan", "--map", "map0", "--figure", "/proc/x.png"],
            bad,
            "",
        ),
        ("4 reproduce --out /proc/t2", ["reproduce", "--out", "/proc/t2"], bad, ""),
        (
            "5 run on a non-UTF-8 file name",
            [
                "run",
                os.fsdecode(b"floor\xff.png"),
                "--start",
                "0.2,0.2",
                "--goal",
                "1.5,1.1",
                "--out",
                "out",
            ],
            zero_,
            "out",
        ),
        (
            "6 run --metres-per-px 0",
            ["run", MAP0, *M, "--metres-per-px", "0", "--out", "out"],
            bad,
            "",
        ),
        ("7 plan --runs 10^12", ["plan", "--map", "map0", "--runs", "1000000000000"], bad, ""),
        (
            "8 --camera 99999999999999999999",
            ["detect", "--camera", "99999999999999999999"],
            bad,
            "",
        ),
        ("8 a camera URL that never answers", ["detect", "--camera", url], bad, ""),
        ("9 --force over a file", ["run", MAP0, *M, "--out", "report.json", "--force"], bad, ""),
        ("10 libpng's complaint (corrupt PNG)", ["detect", "corrupt.png"], bad, ""),
        ("10 --metres-per-px 1e308", ["detect", MAP0, "--metres-per-px", "1e308"], bad, ""),
        (
            "11 detect --json --metres-per-px 1e308",
            ["detect", MAP0, "--json", "--metres-per-px", "1e308"],
            bad,
            "",
        ),
        (
            f"largest image ({MAX_IMAGE_PIXELS / 1e6:g} MP): whole run",
            [
                "run",
                "largest.png",
                "--start",
                "0.5,0.5",
                "--goal",
                "5,5",
                "--radius",
                "20",
                "--out",
                "out",
            ],
            {0, 1},
            "out",
        ),
        (
            f"largest image, all zeros ({(d / 'largest_zeros.png').stat().st_size} bytes)",
            ["run", "largest_zeros.png", "--start", "0.5,0.5", "--goal", "5,5", "--out", "out"],
            {0, 1},
            "out",
        ),
    ]


def silent_server() -> tuple[socket.socket, list]:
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
    return server, held


def run_case(argv: list[str], cwd: Path) -> tuple[int, str, float, int]:
    cmd = f"ulimit -v {LIMIT_KB} && exec {sys.executable} -m pbpf_lab " + " ".join(
        "'" + a.replace("'", "'\\''") + "'" for a in argv
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    t0 = time.perf_counter()
    p = subprocess.Popen(
        ["bash", "-c", cmd], cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    err = p.stderr.read().decode("utf-8", "replace")
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, err, time.perf_counter() - t0, usage.ru_maxrss


PROGRESS = {"drawing the report ...", "detecting obstacles ..."}


def problems(
    code: int, err: str, allowed: set[int], before: set[str], after: set[str], output: str
) -> list[str]:
    out = []
    lines = [t.strip() for t in err.replace("\r", "\n").splitlines()]
    lines = [t for t in lines if t and t not in PROGRESS and not re.search(r"\d+/\d+ \[", t)]
    if code not in allowed:
        out.append(f"exit {code}")
    if "Traceback" in err or "Exception ignored" in err:
        out.append("traceback")
    if code == 2 and len(lines) != 1:
        out.append(f"{len(lines)} lines on stderr")
    left = after - before - ({output} if output else set())
    if left:
        out.append(f"left {sorted(left)}")
    return out


def main() -> int:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    server, held = silent_server()
    results: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        cases = make_inputs(d, server.getsockname()[1])
        for _ in range(rounds):
            for name, argv, allowed, output in cases:
                before = set(os.listdir(d))
                code, err, seconds, rss = run_case(argv, d)
                after = set(os.listdir(d))
                bad = problems(code, err, allowed, before, after, output)
                if output and (d / output).exists():
                    shutil.rmtree(d / output)
                results.setdefault(name, []).append((code, seconds, rss, bad, err))
    server.close()
    base = statistics.median(s for _, s, _, _, _ in results[cases[0][0]])
    print(
        f"{rounds} rounds, each case a fresh process under ulimit -v {LIMIT_KB} kB (4 GiB); "
        f"median wall time, worst time, largest resident memory; x base = median over the "
        f"baseline's ({base:.2f} s)\n"
    )
    print("| case | exit | median s | worst s | x base | max RSS MB | checks |")
    print("|---|---|---|---|---|---|---|")
    ok = True
    for name, runs in results.items():
        codes = sorted({c for c, *_ in runs})
        times = [s for _, s, _, _, _ in runs]
        rss = max(r for _, _, r, _, _ in runs) / 1024
        bad = sorted({b for *_, bs, _ in runs for b in bs})
        ok &= not bad and max(times) <= TARGET_S
        print(
            f"| {name} | {','.join(map(str, codes))} | {statistics.median(times):.2f} | "
            f"{max(times):.2f} | {statistics.median(times) / base:.1f} | {rss:.0f} | "
            f"{'; '.join(bad) or 'ok'} |"
        )
    print(f"\nevery case ok, within {TARGET_S:g} s and 4 GiB: {ok}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
