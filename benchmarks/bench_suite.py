"""The whole test suite under load: ``pytest --all`` with a CPU-bound process beside it on
every core, as on a shared machine.

    PYTHONPATH=. python benchmarks/bench_suite.py              # two hogs on this 2-core machine
    PYTHONPATH=. python benchmarks/bench_suite.py --hogs 0     # the suite alone

Target (issue 20): the whole suite passes with two CPU hogs beside it, in under 20 minutes.
The hogs are ``python -c 'while 1: pass'``, one per core by default. The script says what
else ran on the machine meanwhile (the load average before the hogs start: other people's
work on a shared machine counts too), and writes benchmarks/results/bench_suite.md.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from _results import fragment, machine, save

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--hogs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("pytest_args", nargs="*", default=["--all"])
    args = ap.parse_args()
    head = machine()
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.hogs)]
    try:
        t0 = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args.pytest_args],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        minutes = (time.perf_counter() - t0) / 60
        load = os.getloadavg()
    finally:
        for h in hogs:  # ours: ended by their own ids
            h.kill()
            h.wait()
    tail = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else "(no output)"
    summary = re.sub(r"=+", "", tail).strip()
    failed = [line for line in done.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    ok = done.returncode == 0
    text = "\n".join(
        [
            "# The whole suite under load\n",
            f"Run {head}.\n",
            f"`pytest {' '.join(args.pytest_args)}` with {args.hogs} CPU-bound process(es) "
            f"beside it (`python -c 'while 1: pass'`): "
            f"{fragment('minutes', f'{minutes:.1f} min')}, "
            f"{fragment('result', 'passed' if ok else 'FAILED')} "
            f"({summary}); load average {load[0]:.1f} at the end.\n",
            f"Target: passes with {args.hogs} hogs in under 20 min: "
            f"{'**met**' if ok and minutes < 20 else '**not met**'}.\n",
            *(["Failures:\n", *(f"- {line}" for line in failed), ""] if failed else []),
        ]
    )
    print(text)
    save("bench_suite" if args.hogs else "bench_suite_alone", text)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
