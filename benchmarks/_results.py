"""Where a benchmark's tables go: ``benchmarks/results/<name>.md``, committed.

The README and the docs quote figures from these files, never by hand. A benchmark marks
each part it lets the docs quote as a *fragment*::

    <!-- begin NAME -->text, one line or many<!-- end NAME -->

and a doc quotes it where it stands as::

    <!-- from FILE#NAME -->text<!-- /from -->

``python scripts/sync_results.py`` copies every fragment into the places that quote it;
tests/test_docs.py fails when a quote differs from its fragment, so figures cannot drift.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from pbpf_lab.output import write_text

RESULTS = Path(__file__).resolve().parent / "results"


def fragment(name: str, text: str) -> str:
    """``text`` marked as the fragment ``name`` (a line of its own if ``text`` has several)."""
    if "\n" in text.strip():
        return f"<!-- begin {name} -->\n{text.strip()}\n<!-- end {name} -->"
    return f"<!-- begin {name} -->{text.strip()}<!-- end {name} -->"


def machine() -> str:
    """One line saying where and when the benchmark ran (the figures depend on it)."""
    root = Path(__file__).resolve().parents[1]
    head = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (
        f"{time.strftime('%Y-%m-%d')}, commit {head or '?'}, Python "
        f"{platform.python_version()}, {cores} cores, load average "
        f"{os.getloadavg()[0]:.1f} at the start"
    )


def save(name: str, markdown: str) -> Path:
    """Write ``benchmarks/results/<name>.md`` whole (the previous file stays on failure)."""
    command = " ".join(["python", f"benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    text = (
        f"<!-- Written by `{command.strip()}`; do not edit: the docs quote it "
        "(scripts/sync_results.py). -->\n\n" + markdown.strip() + "\n"
    )
    return write_text(RESULTS / f"{name}.md", text)


class record:
    """Tee what a benchmark prints into ``benchmarks/results/<name>.md`` (written on success).

    ``with record("bench_x", save_it=not args.quick): print(...)``: the file is the printed
    Markdown, under a line saying where and when it ran; a quick run saves nothing.
    """

    def __init__(self, name: str, save_it: bool = True):
        self.name, self.save_it, self.parts = name, save_it, []

    def __enter__(self) -> record:
        import contextlib

        self._stdout = sys.stdout
        self._redirect = contextlib.redirect_stdout(self)
        self._redirect.__enter__()
        print(f"Run {machine()}.\n")
        return self

    def write(self, text: str) -> int:
        self.parts.append(text)
        return self._stdout.write(text)

    def flush(self) -> None:
        self._stdout.flush()

    def __exit__(self, kind, value, tb) -> bool:
        self._redirect.__exit__(kind, value, tb)
        if kind is None and self.save_it:
            save(self.name, "".join(self.parts))
        return False
