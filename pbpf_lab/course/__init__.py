"""Course labs: the checks behind the notebooks ``02_lab_vision`` ... ``06_table2``.

Each lab's module holds the checks a student runs (``check_*``: the student's function on
the cases the lab shows, against expected values stored in ``data/shown.npz``), and the
helpers the notebook calls so that it stays thin. :mod:`pbpf_lab.course.grading` is the
shared machinery (cases, reports with expected against got and a hint that names the likely
mistake); :mod:`pbpf_lab.course.limits` gives every case a time and memory limit;
:mod:`pbpf_lab.course.sandbox` is the process in which the autograder runs a student's code.

This package is what students install: it holds the student versions of the notebooks and
no solution, no hidden case and no model answer. Those are in the instructor's package
(``instructor/`` in the repository, ``pbpf_lab_instructor``), which grades under
``nbgrader autograde``; ``docs/course.md`` says how, and what is protected.

Test mode
---------
CI runs every notebook several times; ``PBPF_LAB_TEST_MODE=1`` (set by the repository's
``conftest.py`` for every test run) makes each lab's long experiments small, so a notebook
runs in seconds. A student never sets it and gets the full size.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

#: The environment variable that switches the labs to their small CI size.
TEST_MODE_VARIABLE = "PBPF_LAB_TEST_MODE"

#: The stored expected values of the shown cases (written by ``pbpf_lab_instructor.shown``).
SHOWN_PATH = Path(__file__).with_name("data") / "shown.npz"


def in_test_mode(environ=None) -> bool:
    """Whether the labs run at their small CI size (``PBPF_LAB_TEST_MODE`` set, not 0), in
    ``environ`` (default: this process's environment).

    Examples
    --------
    >>> [in_test_mode({"PBPF_LAB_TEST_MODE": v}) for v in ("1", "0", "")]
    [True, False, False]
    """
    env = os.environ if environ is None else environ
    return env.get(TEST_MODE_VARIABLE, "").strip() not in ("", "0")


def autograding(environ=None) -> bool:
    """Whether ``nbgrader autograde`` runs this notebook (it sets ``NBGRADER_EXECUTION``).

    Examples
    --------
    >>> autograding({"NBGRADER_EXECUTION": "autograde"}), autograding({})
    (True, False)
    """
    env = os.environ if environ is None else environ
    return env.get("NBGRADER_EXECUTION", "") == "autograde"


def size(full, test):
    """``test`` in test mode or under ``nbgrader autograde``, else ``full``: how big a lab's
    experiment is. A grade does not depend on the experiments, so the autograder runs them
    small (a notebook in seconds, not minutes); a student's own run is full size.

    Examples
    --------
    >>> size(30, 3) == (3 if in_test_mode() or autograding() else 30)
    True
    """
    return test if in_test_mode() or autograding() else full


class Progress:
    """A line under a cell that says how far a long experiment is ("run 7 of 30, 12 s"),
    updated in place (a display, not a widget: it stays readable in a saved notebook).

    Call it as ``progress(done, total)``; outside IPython it does nothing.
    """

    def __init__(self, what: str):
        self.what = what
        self.handle = None
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, *_) -> None:
        """Show that ``done`` of ``total`` are done."""
        try:
            from IPython.display import Markdown, display
        except ImportError:  # pragma: no cover - IPython comes with every notebook
            return
        s = time.perf_counter() - self.t0
        left = f", about {s / done * (total - done):.0f} s left" if 0 < done < total else ""
        text = Markdown(f"*{self.what}: {done} of {total} done, {s:.0f} s{left}*")
        if self.handle is None:
            self.handle = display(text, display_id=True)
        else:
            self.handle.update(text)


@functools.cache
def shown_values() -> dict:
    """The expected values (and mistakes' answers) of every lab's shown cases, by key."""
    from .grading import stored_values

    return stored_values(SHOWN_PATH)
