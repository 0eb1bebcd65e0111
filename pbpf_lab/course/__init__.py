"""Course labs: the graders behind the notebooks ``02_lab_vision`` ... ``06_table2``.

Each lab's module holds its checks (``check_*``: the student's function against the library
and hand-made cases, public and hidden), the reference answers the checks use, and the
helpers the notebook calls so that it stays thin. :mod:`pbpf_lab.course.grading` is the
shared machinery (cases, reports with expected against got and a hint);
:mod:`pbpf_lab.course.release` makes the student version of a notebook as nbgrader does.

The notebooks are in nbgrader's format (solution regions, autograded test cells with
points, hidden tests); ``docs/course.md`` says how to run them with nbgrader, on Binder and
locally.

Test mode
---------
CI runs every notebook several times; ``PBPF_LAB_TEST_MODE=1`` (set by the repository's
``conftest.py`` for every test run) makes each lab's long experiments small, so a notebook
runs in seconds. A student never sets it and gets the full size.
"""

from __future__ import annotations

import os

#: The environment variable that switches the labs to their small CI size.
TEST_MODE_VARIABLE = "PBPF_LAB_TEST_MODE"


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


def size(full, test):
    """``test`` in test mode, else ``full``: how big a lab's experiment is.

    Examples
    --------
    >>> size(30, 3) == (3 if in_test_mode() else 30)
    True
    """
    return test if in_test_mode() else full
