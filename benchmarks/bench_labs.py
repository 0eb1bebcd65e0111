"""How long each lab notebook takes to run: in the test mode CI uses, at full size (a
student's run), and as ``nbgrader autograde`` runs it (``autograde``: full settings, but
``NBGRADER_EXECUTION=autograde``, under which the experiments run small).

Each notebook (the instructor's version) is executed headless as the tests do (nbclient, a
fresh kernel, in a scratch folder), ``--rounds`` times per mode; the table gives the median
wall time, kernel start included, and the slowest cell's median. The target is ``<= 60 s``
per notebook in test mode (ideally about 15 s) on the shared 2-core machine; under autograde
no cell should take more than a few seconds.

    python benchmarks/bench_labs.py [--rounds N] [--modes test,full,autograde] [NOTEBOOK ...]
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


#: The environment of each mode.
MODES = {
    "test": {"PBPF_LAB_TEST_MODE": "1"},
    "full": {"PBPF_LAB_TEST_MODE": "0"},
    # As the judge's Execute runs a submission (pbpf_lab_instructor.nbgrader).
    "autograde": {
        "PBPF_LAB_TEST_MODE": "0",
        "NBGRADER_EXECUTION": "autograde",
        "PBPF_LAB_JUDGE": "1",
    },
}


def run_once(path: Path, mode: str) -> tuple[float, float]:
    """The wall time of one run of ``path`` in ``mode``, and its slowest cell's, s."""
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    keys = ("PBPF_LAB_TEST_MODE", "NBGRADER_EXECUTION", "PBPF_LAB_JUDGE")
    old = {k: os.environ.get(k) for k in keys}
    for k in keys:
        os.environ.pop(k, None)
    os.environ.update(MODES[mode])
    cells: list[float] = []
    starts: dict[int, float] = {}
    try:
        with tempfile.TemporaryDirectory() as work:
            t0 = time.perf_counter()
            nbclient.NotebookClient(
                nb,
                timeout=1800,
                kernel_name="python3",
                resources={"metadata": {"path": work}},
                on_cell_execute=lambda cell, cell_index: starts.__setitem__(
                    cell_index, time.perf_counter()
                ),
                on_cell_executed=lambda cell, cell_index, execute_reply: cells.append(
                    time.perf_counter() - starts[cell_index]
                ),
            ).execute()
            return time.perf_counter() - t0, max(cells, default=0.0)
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("notebooks", nargs="*", help="default: every lab (nbgrader) notebook")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--modes", default="test,full,autograde")
    args = p.parse_args(argv)
    from pbpf_lab_instructor import notebooks_dir

    # The instructor's versions: the student versions stop at their first check.
    books = (
        [Path(n) for n in args.notebooks]
        if args.notebooks
        else sorted(notebooks_dir().glob("*.ipynb"))
    )
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    run_once(books[0], "test")  # warm numba's cache and the imports once, untimed
    print(
        f"Median wall time of {args.rounds} run(s) per notebook and mode, kernel start "
        "included (nbclient, as the tests run them), and in brackets the slowest cell's.\n"
    )
    print("| notebook | " + " | ".join(f"{m} (s)" for m in modes) + " |")
    print("|---|" + "---|" * len(modes))
    for book in books:
        row = []
        for m in modes:
            runs = [run_once(book, m) for _ in range(args.rounds)]
            total = statistics.median(t for t, _ in runs)
            slowest = statistics.median(c for _, c in runs)
            row.append(f"{total:.1f} [{slowest:.1f}]")
        print(f"| {book.stem} | " + " | ".join(row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
