"""A progress bar for the runs of an experiment, on stderr."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def run_bar(desc: str = "runs", check=None) -> Iterator:
    """Yield a ``progress(done, total, run)`` callback drawing a tqdm bar on stderr.

    The bar is created at the first finished run, after the process pool has started, so
    the pool can fork a parent without tqdm's monitor thread; it is closed on exit.
    ``check()``, if given, is called at each run (the command's Ctrl-C check).
    """
    bar = None

    def progress(done, total, run):
        nonlocal bar
        if check is not None:
            check()
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=total, desc=desc, unit="run", file=sys.stderr, leave=False)
        bar.update(1)

    try:
        yield progress
    finally:
        if bar is not None:
            bar.close()
