"""Hostile inputs stay within 4 GiB of address space: real processes under ``ulimit -v``.

Their time and memory against the targets are measured by ``benchmarks/bench_limits.py``;
here only that the process neither runs out of memory nor fails untidily.
"""

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def under_4_gib(argv, cwd):
    cmd = 'ulimit -v 4194304 && exec "$0" -m pbpf_lab "$@"'
    return subprocess.run(
        ["bash", "-c", cmd, sys.executable, *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ulimit -v is Linux's")
def test_a_bomb_and_the_most_obstacles_fit_in_4_gib(tmp_path):
    jpg = bytearray(cv2.imencode(".jpg", np.zeros((48, 64), np.uint8))[1].tobytes())
    sof = jpg.index(b"\xff\xc0")
    jpg[sof + 5 : sof + 9] = struct.pack(">HH", 30000, 30000)
    (tmp_path / "bomb.jpg").write_bytes(bytes(jpg))
    rng = np.random.default_rng(5)
    xy = rng.uniform([0.4, 0.1], [1.1, 1.2], (1000, 2))
    (tmp_path / "many.json").write_text(
        json.dumps({"obstacles_m": np.column_stack([xy, np.full(1000, 0.004)]).tolist()})
    )
    r = under_4_gib(["detect", "bomb.jpg"], tmp_path)
    assert r.returncode == 2 and "too large" in r.stderr and len(r.stderr.splitlines()) == 1
    r = under_4_gib(
        [
            "plan",
            "--obstacles",
            "many.json",
            "--start",
            "1.305,0.653",
            "--goal",
            "0.326,0.653",
            "--robot-radius",
            "0.003",
            "--generations",
            "2",
        ],
        tmp_path,
    )
    assert r.returncode in (0, 1) and r.stderr == "", r.stderr
    assert "optimal: shortest path" in r.stdout
    assert sorted(os.listdir(tmp_path)) == ["bomb.jpg", "many.json"]
