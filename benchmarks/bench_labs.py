"""How long each lab notebook takes to run, in the test mode CI uses and at full size.

Each notebook is executed headless as the tests do (nbclient, a fresh kernel, in a scratch
folder), ``--rounds`` times per mode; the table gives the median wall time, kernel start
included. The target is ``<= 60 s`` per notebook in test mode (ideally about 15 s) on the
shared 2-core machine.

    PYTHONPATH=. python benchmarks/bench_labs.py [--rounds N] [--modes test,full] [NOTEBOOK ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_once(path: Path, test_mode: bool) -> float:
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    old = os.environ.get("PBPF_LAB_TEST_MODE")
    os.environ["PBPF_LAB_TEST_MODE"] = "1" if test_mode else "0"
    try:
        with tempfile.TemporaryDirectory() as work:
            t0 = time.perf_counter()
            nbclient.NotebookClient(
                nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": work}}
            ).execute()
            return time.perf_counter() - t0
    finally:
        if old is None:
            os.environ.pop("PBPF_LAB_TEST_MODE", None)
        else:
            os.environ["PBPF_LAB_TEST_MODE"] = old


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("notebooks", nargs="*", help="default: every lab (nbgrader) notebook")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--modes", default="test,full")
    args = p.parse_args(argv)
    from pbpf_lab_instructor import notebooks_dir

    # The instructor's versions: the student versions stop at their first check.
    books = (
        [Path(n) for n in args.notebooks]
        if args.notebooks
        else sorted(notebooks_dir().glob("*.ipynb"))
    )
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    run_once(books[0], True)  # warm numba's cache and the imports once, untimed
    print(
        f"Median wall time of {args.rounds} run(s) per notebook and mode, kernel start "
        "included (nbclient, as the tests run them).\n"
    )
    print("| notebook | " + " | ".join(f"{m} mode (s)" for m in modes) + " |")
    print("|---|" + "---|" * len(modes))
    for book in books:
        cells = []
        for m in modes:
            times = [run_once(book, m == "test") for _ in range(args.rounds)]
            cells.append(f"{statistics.median(times):.1f} ({min(times):.1f}-{max(times):.1f})")
        print(f"| {book.stem} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
