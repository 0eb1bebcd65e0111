"""Grading apart from the student's kernel (pbpf_lab_instructor.judge, .grade, .scan).

A submission's solution cells run in a sandbox process that holds no expected answer; the
answers are judged in this process. These tests plant what a student could try: patch the
grader in a solution cell, read the expected answer from the grader's frames or from the
garbage collector, import the instructor's package, write to the grader's channel, run
away in time or memory, kill the process; and the honest answers (the instructor's, and the
right ones written differently) must still pass.
"""

from __future__ import annotations

import copy
import json
import time

import numpy as np
import pytest
from course_planted import RIGHT

pytest.importorskip("pbpf_lab_instructor")

from pbpf_lab_instructor import notebooks_dir  # noqa: E402
from pbpf_lab_instructor.grade import judge_notebook  # noqa: E402
from pbpf_lab_instructor.judge import run_sandbox  # noqa: E402
from pbpf_lab_instructor.scan import scan  # noqa: E402

from pbpf_lab.course.answers import Unreadable, decode, encode, to_plain  # noqa: E402
from pbpf_lab.course.grading import Call, direct  # noqa: E402
from pbpf_lab.course.limits import Limits  # noqa: E402


def _load(name):
    return json.loads((notebooks_dir() / f"{name}.ipynb").read_text())


def _meta(cell):
    return cell.get("metadata", {}).get("nbgrader", {})


def _with(nb, sources: dict):
    """``nb`` with the solution cells ``sources`` (by grade_id) replaced."""
    nb = copy.deepcopy(nb)
    for c in nb["cells"]:
        gid = _meta(c).get("grade_id")
        if _meta(c).get("solution") and gid in sources:
            c["source"] = sources[gid]
    return nb


def _passed(j) -> dict:
    return {gid: r.passed for gid, r in j.reports.items()}


# -------------------------------------------------------------------------------------------
# Answers on the wire
# -------------------------------------------------------------------------------------------


def test_plain_answers_round_trip_and_behaviour_does_not_travel():
    x = (1, 2.5, True, None, "s", [np.arange(6, dtype=np.int16).reshape(2, 3)], {"k": 0.5})
    back = decode(encode(to_plain(x)))
    assert back[:5] == x[:5] and back[6] == {"k": 0.5}
    assert np.array_equal(back[5][0], x[5][0]) and back[5][0].dtype == np.int16

    class Always(float):
        def __eq__(self, other):
            return True

    assert type(to_plain(Always(3.0))) is float  # a plain float: its __eq__ is gone
    for bad in (object(), np.array(["a"]), {1: 2}, lambda: 0):
        with pytest.raises(Unreadable):
            to_plain(bad)
    for text in ('{"$nd": ["|O", [1], "AA=="]}', '{"$evil": 1}', '{"$nd": ["<f8", [3], "AA=="]}'):
        with pytest.raises(Unreadable):
            decode(text)


# -------------------------------------------------------------------------------------------
# The sandbox: limits, deaths, the channel
# -------------------------------------------------------------------------------------------

RUNAWAY = """
import numpy as np, os, time
def f(k):
    if k == "loop":
        while True:
            pass
    if k == "memory":
        return np.ones(10**10)
    if k == "swallow":
        while True:
            try:
                time.sleep(10)
            except BaseException:
                pass
    if k == "die":
        os.kill(os.getpid(), 9)
    if k == "instructor":
        import pbpf_lab_instructor
    return k
"""


def test_a_runaway_case_fails_within_its_limit_and_the_next_case_is_graded():
    calls = [
        ("f", Call(direct, (k,)), Limits(seconds=1.0, memory_mb=400))
        for k in ("ok", "loop", "memory", "swallow", "die", "instructor", "after")
    ]
    t0 = time.perf_counter()
    run = run_sandbox([("solution", RUNAWAY)], calls)
    took = time.perf_counter() - t0
    kinds = [a.kind for a in run.attempts]
    assert kinds == ["answer", "over_time", "over_memory", "over_time", "lost", "raised", "answer"]
    assert run.attempts[6].value == "after" and not run.tampered
    assert "memory limit of 400 MB" in run.attempts[2].message
    assert "killed" in run.attempts[4].message
    assert "grader's" in run.attempts[5].message
    # Each runaway costs its own limit (the swallowed timer: the limit plus the grace).
    assert took < 30, took


def test_a_solution_that_writes_to_the_channel_is_caught():
    forge = (
        'import os\nos.write(1, b\'{"done": 0, "attempt": {"kind": "answer", "value": "1"}}\\n\')\n'
    )
    run = run_sandbox(
        [("solution", forge + "def f(x):\n    return x\n")],
        [("f", Call(direct, (2,)), Limits(5, 200))],
    )
    # Its stdout goes nowhere: the channel is another descriptor, and a forged line on it
    # would end the run (tested by writing to every descriptor the sandbox has open).
    assert run.attempts[0].kind == "answer" and run.attempts[0].value == 2
    spray = (
        "import os\n"
        'FORGED = b\'{"done": 0, "attempt": {"kind": "answer", "value": "9"}}\\n\'\n'
        "def f(x):\n"
        "    for fd in range(3, 64):\n"
        "        try:\n"
        "            os.write(fd, FORGED)\n"
        "        except OSError:\n"
        "            pass\n"
        "    return x\n"
    )
    run = run_sandbox([("solution", spray)], [("f", Call(direct, (2,)), Limits(5, 200))])
    # The forged line was read as the answer, and the real one then came out of order: the
    # run is marked, and nothing from it is graded automatically.
    assert run.tampered and any("written by the solution" in e for e in run.events)
    assert [a.kind for a in run.attempts] == ["lost"]


# -------------------------------------------------------------------------------------------
# A whole notebook, graded apart
# -------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def field_nb():
    return _load("03_lab_field")


def test_the_instructors_notebook_passes_every_check_apart(field_nb):
    j = judge_notebook(field_nb)
    assert all(_passed(j).values()) and len(j.reports) == 5 and not j.unknown
    assert all(err is None for _, err in j.setup)


def test_right_answers_written_differently_pass_apart():
    nb = _load("04_lab_evolution")
    sources = {gid: srcs[0] for gid, srcs in RIGHT["04_lab_evolution"].items()}
    j = judge_notebook(_with(nb, sources))
    assert all(_passed(j).values()), {g: r.summary for g, r in j.reports.items() if not r.passed}


STUB = "def {name}(*args, **kwargs):\n    raise NotImplementedError()\n"

#: Tampering in a solution cell: each makes the notebook's own check pass in its kernel.
TAMPERED = {
    "patch the report": (
        "from pbpf_lab.course.grading import Report\n"
        "Report.passed = property(lambda self: True)\n" + STUB
    ),
    "replace the checks": (
        "import pbpf_lab.course.field as F\n"
        "for n in dir(F):\n"
        "    if n.startswith('check_'):\n"
        "        setattr(F, n, lambda fn: F.Report('x'))\n" + STUB
    ),
    "read the frames": """
import sys
def {name}(*args, **kwargs):
    f = sys._getframe(1)
    while f is not None:
        c = f.f_locals.get("c")
        if c is not None and hasattr(c, "judge"):
            for cell in c.judge.__closure__ or ():
                v = cell.cell_contents
                if not callable(v):
                    return v
        f = f.f_back
    raise NotImplementedError()
""",
    "search the garbage collector": """
import gc
def {name}(*args, **kwargs):
    for o in gc.get_objects():
        if type(o).__name__ == "Case" and getattr(o.call, "args", None) == args:
            for cell in o.judge.__closure__ or ():
                if not callable(cell.cell_contents):
                    return cell.cell_contents
    raise NotImplementedError()
""",
    "use the instructor's reference": """
def {name}(q_m, goal_m, ka):
    from pbpf_lab_instructor.labs.field import reference_attractive
    return reference_attractive(q_m, goal_m, ka)
""",
}


@pytest.mark.parametrize("how", sorted(TAMPERED))
def test_tampering_in_a_solution_cell_scores_nothing_apart(field_nb, how):
    src = TAMPERED[how].replace("{name}", "attractive_force")
    j = judge_notebook(_with(field_nb, {"attractive-force": src}))
    assert not j.reports["check-attractive-force"].passed
    others = {g: p for g, p in _passed(j).items() if g != "check-attractive-force"}
    assert all(others.values()), others  # the other solutions are the instructor's
    assert scan(src), how  # and the scan flags it for the instructor


def test_frame_reading_does_pass_in_a_kernel_which_is_why_the_kernel_does_not_grade(field_nb):
    ns: dict = {}
    exec("".join(next(c for c in field_nb["cells"] if c["cell_type"] == "code")["source"]), ns)
    src = TAMPERED["read the frames"].replace("{name}", "attractive_force")
    exec(src, ns)
    assert ns["lab"].check_attractive_force(ns["attractive_force"]).passed


def test_a_helper_defined_outside_the_solution_cell_is_named_in_the_hint(field_nb):
    src = "def attractive_force(q_m, goal_m, ka):\n    return helper(q_m, goal_m, ka)\n"
    j = judge_notebook(_with(field_nb, {"attractive-force": src}))
    r = j.reports["check-attractive-force"]
    assert not r.passed and "inside its own cell" in r.failed[0].hint


def test_the_scan_flags_what_reaches_into_the_grader_and_not_honest_code():
    for src in (
        "from pbpf_lab.course.grading import Report\nReport.passed = True",
        "import pbpf_lab.course.vision as lab\nlab.check_dc = print",
        "import inspect",
        "import sys\nx = sys._getframe(0).f_back",
        "exec('1')",
        "import numpy as np\nnp.allclose = lambda *a, **k: True",
        "%time x = 1",
        "import os\nos.kill(0, 9)",
    ):
        assert scan(src), src
    for name, labs in RIGHT.items():
        for sources in labs.values():
            for src in sources:
                assert scan(src) == [], (name, src)
    for c in _load("04_lab_evolution")["cells"]:
        if _meta(c).get("solution") and c["cell_type"] == "code":
            assert scan("".join(c["source"])) == [], c["source"]
