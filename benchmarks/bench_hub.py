"""A class on a real JupyterHub: the nbgrader round trip for 20 students, measured.

JupyterHub (the test extra) with configurable-http-proxy from npm (``npm install
configurable-http-proxy``, as ``.ci/run`` does), everything on 127.0.0.1. The instructor
releases the field lab; 20 students fetch it, work it (right, one wrong answer each from
``tests/course_planted.py``, blank, tampered; two of them typing in JupyterLab in Chromium, the
others through their server's API) and Run All in their own kernels at once, then submit; the
instructor collects, autogrades each submission alone, releases the feedback and exports the
grades; every student fetches the feedback. ``tests/hub/_roundtrip.py`` does the work,
``tests/hub/test_hub_round_trip.py`` runs it for 4 students in CI.

Printed: each server's start (all 21 asked for at once), each student kernel's memory after
Run All (RSS, and USS: the pages it alone holds), the Hub's and a student server's response
time to a request before the students start (the baseline) and while they run, as a ratio of
medians measured in the same run, each submission's autograde time, and whether every grade is
what its answer must get.

    PYTHONPATH=. python benchmarks/bench_hub.py [--students 20] [--browser 2] [--full]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from dataclasses import asdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.hub import _course as course  # noqa: E402
from tests.hub._roundtrip import round_trip, summary  # noqa: E402


def verdicts(result) -> list[tuple[str, str, str, str]]:
    """``(student, kind, total, verdict)`` for each student: the grade against what the
    answer must get, and the notebook flagged for the instructor exactly when tampered."""
    out = []
    for s in result.students:
        want = course.expected_scores(s.kind)
        total = f"{sum(s.scores.values()):g} / 9" if s.scores else "not graded"
        if s.error:
            verdict = "ERROR: " + s.error.strip().splitlines()[-1][:120]
        elif s.scores != want:
            verdict = f"WRONG: expected {want}"
        elif s.flagged != (s.kind == "tampered"):
            verdict = "WRONG: " + ("flagged" if s.flagged else "not flagged")
        else:
            verdict = "as expected" + (", flagged" if s.flagged else "")
        out.append((s.name + (" (browser)" if s.browser else ""), s.kind, total, verdict))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--students", type=int, default=20)
    ap.add_argument("--browser", type=int, default=2, help="students in Chromium (default 2)")
    ap.add_argument("--full", action="store_true", help="the lab at full size (not test mode)")
    ap.add_argument("--root", type=Path, default=None, help="keep the Hub's folder here")
    ap.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    args = ap.parse_args(argv)
    root = args.root or Path(tempfile.mkdtemp(prefix="bench-hub-"))
    t0 = time.perf_counter()
    result = round_trip(root, args.students, args.browser, test_mode=not args.full)
    total = time.perf_counter() - t0
    kinds = Counter(k.split(":")[0] for k in (s.kind for s in result.students))
    print(
        f"# nbgrader round trip on JupyterHub: {args.students} students "
        f"({', '.join(f'{n} {k}' for k, n in kinds.items())}; {args.browser} in Chromium), "
        f"lab {course.LAB}, {'full size' if args.full else 'test mode'}\n"
    )
    print(summary(result))
    print("\n| student | answer | autograded | grade |\n|---|---|---|---|")
    for row in verdicts(result):
        print("| " + " | ".join(row) + " |")
    print("\ninstructor: " + "; ".join(result.instructor_log))
    print(f"left running after the Hub's SIGINT: {result.left or 'nothing'}")
    print(f"whole round trip: {total:.0f} s (folder {root})")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "students": [
                        asdict(s) | {"feedback": len(s.feedback)} for s in result.students
                    ],
                    "idle_ms": result.idle_ms,
                    "busy_ms": result.busy_ms,
                    "idle_server_ms": result.idle_server_ms,
                    "busy_server_ms": result.busy_server_ms,
                    "phases_s": result.phases_s,
                    "total_s": total,
                },
                indent=1,
            )
        )
    bad = [v for v in verdicts(result) if v[3].startswith(("ERROR", "WRONG"))]
    return 1 if bad or result.left else 0


if __name__ == "__main__":
    sys.exit(main())
