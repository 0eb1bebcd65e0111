"""The graders' shared machinery (pbpf_lab.course.grading, .answers, .limits) and the
student-version maker (pbpf_lab_instructor.release)."""

import numpy as np
import pytest

pytest.importorskip("pbpf_lab_instructor")

from pbpf_lab_instructor.release import student_version  # noqa: E402

from pbpf_lab.course import in_test_mode, size
from pbpf_lab.course.grading import (  # noqa: E402
    NOT_WRITTEN,
    RUN_ALL_NOTE,
    Call,
    Case,
    Report,
    case,
    close,
    direct,
    equal,
    run_check,
)


def test_close_compares_shapes_values_and_nans():
    cmp = close(atol=0.1, rtol=0.0)
    assert cmp(np.array([1.0, np.nan]), np.array([1.05, np.nan])) is None
    assert "shape" in cmp(np.zeros(3), np.zeros(2))
    assert "index (1,) expected nan, got 2" in cmp(np.array([1.0, 2.0]), np.array([1.0, np.nan]))
    assert cmp(0.5, 0.7) == "expected 0.7, got 0.5 (off by 0.2)"
    assert "not numbers" in cmp("abc", 1.0)
    assert cmp(np.inf, 1.0).startswith("expected 1, got inf")


def test_a_stub_fails_every_case_and_a_bug_fails_its_own():
    calls = []

    def stub(x):
        calls.append(x)
        raise NotImplementedError()

    r = run_check("f", stub, [case("a", (1,), 1), case("b", (2,), 2)])
    assert calls == [1]  # stopped at the first NotImplementedError
    assert [x.message for x in r.results] == [NOT_WRITTEN, NOT_WRITTEN] and not r.passed

    def buggy(x):
        return {1: 1}[x]  # KeyError on 2

    r = run_check("f", buggy, [case("a", (1,), 1), case("b", (2,), 2, hint="look at b")])
    assert [x.passed for x in r.results] == [True, False]
    assert r.results[1].message == "raised KeyError: 2"
    assert r.summary == (
        f"f: 1 of 2 cases fail. First: b: raised KeyError: 2. Hint: look at b. {RUN_ALL_NOTE}"
    )


def test_a_non_function_and_a_judge_that_cannot_read_the_answer():
    r = run_check("f", 3, [case("a", (1,), 1)])
    assert not r.passed and "expected a function" in r.results[0].message
    bad_judge = Case("odd", Call(direct), lambda got: got.nope, "")
    r = run_check("f", lambda: 1, [bad_judge])
    assert "could not be read" in r.results[0].message


def test_a_report_reads_as_text_and_as_a_table():
    r = run_check(
        "f<x>", lambda x: x, [case("same", (1,), 1), case("off", (1,), 2, hint="add one")]
    )
    text, html = str(r), r._repr_html_()
    assert "1 of 2 cases pass" in text and "FAIL off" in text and "hint: add one" in text
    assert "f&lt;x&gt;" in html and html.count("<tr>") == 3 and "add one" in html
    both = r + run_check("g", lambda: 0, [case("zero", (), 0)])
    assert len(both.results) == 3 and both.title == "f<x>"
    assert not Report("empty").passed
    assert equal([1, 2], [1, 2]) is None and equal(True, False) == "expected False, got True"


def test_test_mode_reads_the_variable():
    assert [in_test_mode({"PBPF_LAB_TEST_MODE": v}) for v in (" 1 ", "yes", "0", " ")] == [
        True,
        True,
        False,
        False,
    ]
    assert not in_test_mode({})
    # The repository's conftest sets it for every test run.
    assert in_test_mode() and size(30, 3) == 3


def _nb(*sources, solution=True):
    cells = [
        {
            "cell_type": "code",
            "source": s,
            "outputs": [{"x": 1}],
            "execution_count": 3,
            "metadata": {
                "nbgrader": {
                    "solution": solution,
                    "grade": False,
                    "grade_id": f"c{i}",
                    "locked": False,
                }
            },
        }
        for i, s in enumerate(sources)
    ]
    return {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}


def test_student_version_replaces_regions_indented_and_refuses_broken_ones():
    nb = _nb("def f():\n    x = 1\n    ### BEGIN SOLUTION\n    return x\n    ### END SOLUTION\n")
    out = student_version(nb)
    assert out["cells"][0]["source"] == (
        "def f():\n    x = 1\n    # YOUR CODE HERE\n    raise NotImplementedError()\n"
    )
    assert out["cells"][0]["outputs"] == [] and out["cells"][0]["execution_count"] is None
    assert nb["cells"][0]["outputs"] == [{"x": 1}]  # the instructor's copy is untouched
    assert student_version(_nb("x = 1"))["cells"][0]["source"] == (
        "# YOUR CODE HERE\nraise NotImplementedError()"
    )
    with pytest.raises(ValueError, match="nested"):
        student_version(_nb("### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION"))
    with pytest.raises(ValueError, match="has no"):
        student_version(_nb("### BEGIN HIDDEN TESTS\nx = 1", solution=False))
