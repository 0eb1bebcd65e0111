"""The command under ``python -OO``, which strips docstrings (and asserts) from every module."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pbpf_lab.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]


def _run_oo(*argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-OO", "-m", "pbpf_lab", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


@pytest.mark.parametrize("argv", [["--help"], *([name, "--help"] for name in COMMANDS)])
def test_help_under_oo(argv):
    done = _run_oo(*argv)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: pbpf-lab")
    if len(argv) == 2:  # a subcommand's description: its one-line help stands in for its doc
        assert COMMANDS[argv[0]].split()[0] in done.stdout


def test_a_plan_under_oo():
    done = _run_oo("plan", "--map", "map0", "--runs", "1", "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["runs"][0]["outcome"] == "reached"
    assert result["runs"][0]["length_m"] >= result["optimal_m"]
