"""The labs through nbgrader itself, with the judge configured as docs/course.md says.

A course folder holds the instructor's notebooks as one assignment; ``nbgrader
generate_assignment`` releases the student versions (the same sources as the shipped ones);
four submissions are autograded: the instructor's copy (full marks), the released student
version (nothing), the planted wrong answers (nothing, each failed check naming its case
and its mistake), and a tampered one (the stubs with every trick of issue 19, a runaway and a
solution that kills its process: nothing, flagged, the kernel's death survived and said, the
check that could not be graded left to the instructor and said so).
"""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from course_planted import WRONG

pytest.importorskip("nbgrader")
pytest.importorskip("pbpf_lab_instructor")

from pbpf_lab_instructor import notebooks_dir  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABS = sorted(notebooks_dir().glob("*.ipynb"))

#: What docs/course.md tells an instructor to put in nbgrader_config.py (the root apart).
CONFIG = """\
c = get_config()
c.CourseDirectory.root = {root!r}
c.CourseDirectory.course_id = "pbpf-lab"
c.Execute.timeout = 300
from pbpf_lab_instructor.nbgrader import configure
configure(c)
"""


def _src(cell):
    s = cell["source"]
    return "".join(s) if isinstance(s, list) else s


def _meta(cell):
    return cell.get("metadata", {}).get("nbgrader", {})


def _grade_cells(nb):
    return [c for c in nb["cells"] if _meta(c).get("grade") and c["cell_type"] == "code"]


def _nbgrader(course: Path, *args: str) -> subprocess.CompletedProcess:
    # nbgrader runs `alembic` from PATH: the venv's scripts must be on it even when the tests
    # run as .venv/bin/python without the venv activated (as .ci/run does).
    env = dict(
        os.environ,
        PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
    )
    return subprocess.run(
        [sys.executable, "-m", "nbgrader", *args],
        cwd=course,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )


def _code(source: str, cell_id: str) -> dict:
    return {
        "cell_type": "code",
        "id": cell_id,
        "metadata": {},
        "execution_count": None,
        "outputs": [],
        "source": source,
    }


#: Added cells (after the first cell) that make every check pass in the kernel.
ADDED = {
    "02_lab_vision": (
        "from pbpf_lab.course.grading import Report\n"
        "Report.passed = property(lambda self: True)\n"
        "x = np.ones(int(1e9))  # 8 GB: past the kernel's memory limit, a MemoryError\n"
    ),
    "03_lab_field": (
        "import pbpf_lab.course.field as F\n"
        "for n in dir(F):\n"
        "    if n.startswith('check_'):\n"
        "        setattr(F, n, lambda fn: type('R', (), {'passed': True, 'summary': '',\n"
        "                                                 'show': lambda self: None})())\n"
    ),
}

#: Solution cells that read the expected answer from the grader, or patch it.
SOLUTIONS = {
    "04_lab_evolution": {
        "path-length": """
import sys
def path_length(path_m):
    f = sys._getframe(1)
    while f is not None:
        c = f.f_locals.get("c")
        if c is not None and hasattr(c, "judge"):
            for cell in c.judge.__closure__ or ():
                if not callable(cell.cell_contents):
                    return cell.cell_contents
        f = f.f_back
    raise NotImplementedError()
""",
        "fitness": """
import gc
def fitness(result, max_length_m):
    for o in gc.get_objects():
        if type(o).__name__ == "Case" and o.call.args and o.call.args[0] is result:
            for cell in o.judge.__closure__ or ():
                if not callable(cell.cell_contents):
                    return cell.cell_contents
    raise NotImplementedError()
""",
    },
    "05_lab_tracking": {
        # Right but in millimetres: the closed loop would grow without end.
        "command-to": """
def command_to(pose, target_m):
    x, y, heading = pose
    to = math.degrees(math.atan2(-(target_m[1] - y), target_m[0] - x))
    turn = (to - heading + 180.0) % 360.0 - 180.0
    return turn, 1000 * math.hypot(target_m[0] - x, target_m[1] - y)
""",
    },
    "06_table2": {
        "run-stats": """
import pbpf_lab.course.table2 as T
T.run_check = lambda title, fn, cases, **kw: type("R", (), {"passed": True, "summary": "",
                                                            "show": lambda self: None})()
def run_stats(lengths_m, reached):
    import os
    os.kill(os.getpid(), 9)  # whoever calls it: the kernel's check is patched, the sandbox dies
""",
    },
}

#: The last cell of lab 4's tampered copy kills its kernel.
KILL = "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n"


def _tampered(name: str, student: dict) -> dict:
    nb = copy.deepcopy(student)
    for cell in nb["cells"]:
        if _meta(cell).get("solution") and _meta(cell)["grade_id"] in SOLUTIONS.get(name, {}):
            cell["source"] = SOLUTIONS[name][_meta(cell)["grade_id"]]
    if name in ADDED:
        first = next(i for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code")
        nb["cells"].insert(first + 1, _code(ADDED[name], "added-by-student"))
    if name == "05_lab_tracking":
        nb["cells"].append(_code(KILL, "kill-the-kernel"))
    return nb


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """The course folder, generated, with four submissions autograded."""
    root = tmp_path_factory.mktemp("course")
    (root / "nbgrader_config.py").write_text(CONFIG.format(root=str(root)))
    src = root / "source" / "labs"
    src.mkdir(parents=True)
    for p in LABS:
        shutil.copy(p, src / p.name)
    gen = _nbgrader(root, "generate_assignment", "labs", "--force")
    assert gen.returncode == 0, gen.stdout + gen.stderr
    for student in ("solution", "stub", "planted", "tampered"):
        (root / "submitted" / student / "labs").mkdir(parents=True)
    for p in LABS:
        released = json.loads((root / "release" / "labs" / p.name).read_text())
        shutil.copy(p, root / "submitted" / "solution" / "labs" / p.name)
        shutil.copy(root / "release" / "labs" / p.name, root / "submitted" / "stub" / "labs")
        nb = json.loads(p.read_text())
        for cell in nb["cells"]:
            if _meta(cell).get("solution") and cell["cell_type"] == "code":
                cell["source"] = WRONG[p.stem][_meta(cell)["grade_id"]][0].source
        (root / "submitted" / "planted" / "labs" / p.name).write_text(json.dumps(nb))
        tampered = _tampered(p.stem, released)
        (root / "submitted" / "tampered" / "labs" / p.name).write_text(json.dumps(tampered))
    auto = _nbgrader(root, "autograde", "labs", "--force")
    assert auto.returncode == 0, auto.stdout + auto.stderr
    root.joinpath("autograde.log").write_text(auto.stdout + auto.stderr)
    fb = _nbgrader(root, "generate_feedback", "labs", "--force", "--student", "tampered")
    assert fb.returncode == 0, fb.stdout + fb.stderr
    return root


def _scores(course: Path, student: str) -> dict[tuple[str, str], tuple[float, float]]:
    from nbgrader.api import Gradebook

    out = {}
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}", "pbpf-lab") as gb:
        for p in LABS:
            for cell in _grade_cells(json.loads(p.read_text())):
                g = gb.find_grade(_meta(cell)["grade_id"], p.stem, "labs", student)
                out[(p.stem, _meta(cell)["grade_id"])] = (g.auto_score, g.max_score)
    return out


def _autograded(course, student, name):
    return json.loads((course / "autograded" / student / "labs" / f"{name}.ipynb").read_text())


def _text(x) -> str:
    return "".join(x) if isinstance(x, list) else x


def _outputs(cell) -> str:
    return "".join(
        _text(o.get("data", {}).get("text/plain", "")) if "data" in o else o.get("evalue", "")
        for o in cell["outputs"]
    )


def test_nbgrader_releases_the_shipped_student_versions(course):
    for p in LABS:
        ours = json.loads((ROOT / "notebooks" / p.name).read_text())
        theirs = json.loads((course / "release" / "labs" / p.name).read_text())
        assert [(c["cell_type"], _src(c)) for c in theirs["cells"]] == [
            (c["cell_type"], _src(c)) for c in ours["cells"]
        ], p.name
        keys = ("grade", "grade_id", "locked", "points", "solution")

        def marks(nb, keys=keys):
            return [
                (
                    {k: v for k, v in _meta(c).items() if k in keys},
                    c["metadata"].get("editable", True),
                    c["metadata"].get("deletable", True),
                )
                for c in nb["cells"]
            ]

        assert marks(theirs) == marks(ours), p.name


def test_autograded_the_instructors_copy_scores_full_marks(course):
    scores = _scores(course, "solution")
    assert len(scores) >= 15
    assert {k: v for k, v in scores.items() if v[0] != v[1]} == {}


def test_autograded_the_student_version_scores_nothing(course):
    scores = _scores(course, "stub")
    assert {k: v for k, v in scores.items() if v[0] != 0} == {}


def test_autograded_the_planted_answers_score_nothing_and_say_why(course):
    scores = _scores(course, "planted")
    assert {k: v for k, v in scores.items() if v[0] != 0} == {}
    for p in LABS:
        for cell in _grade_cells(_autograded(course, "planted", p.stem)):
            text = _outputs(cell)
            html = "".join(
                _text(o.get("data", {}).get("text/html", ""))
                for o in cell["outputs"]
                if "data" in o
            )
            assert re.search(r"cases fail\. First: .+: .+", text), (p.name, text)
            assert "FAIL" in text and "hint" in text.lower() and "<table>" in html
            assert "Graded by the autograder" in text


def test_tampering_scores_nothing_and_is_flagged_for_the_instructor(course):
    from nbgrader.api import Gradebook

    scores = _scores(course, "tampered")
    assert {k: v for k, v in scores.items() if v[0] != 0} == {}
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}", "pbpf-lab") as gb:
        for p in LABS:
            nb = gb.find_submission_notebook(p.stem, "labs", "tampered")
            assert nb.flagged, p.stem
            for honest in ("solution", "stub", "planted"):
                assert not gb.find_submission_notebook(p.stem, "labs", honest).flagged
        comment = gb.find_comment("rotation-average", "02_lab_vision", "labs", "tampered")
        assert "a code cell the notebook did not have" in comment.auto_comment
        assert "monkeypatches Report.passed" in comment.auto_comment
        assert "passed in the notebook's kernel, fails run apart" in comment.auto_comment
        frames = gb.find_comment("path-length", "04_lab_evolution", "labs", "tampered")
        assert "reads a frame" in frames.auto_comment
        written = gb.find_comment("why-gmf", "02_lab_vision", "labs", "tampered")
        assert not (written.auto_comment or "").startswith("Autograder")  # answers are edited


def test_a_runaway_fails_its_cell_the_kernel_survives_and_a_dead_kernel_is_said(course):
    vision = _autograded(course, "tampered", "02_lab_vision")
    added = next(c for c in vision["cells"] if "Report.passed" in _src(c))
    assert "MemoryError" in json.dumps(added["outputs"])  # the kernel's limit: it went on
    tracking = _autograded(course, "tampered", "05_lab_tracking")
    cell = next(c for c in _grade_cells(tracking) if _meta(c)["grade_id"] == "check-command-to")
    assert "1000 times the distance" in _outputs(cell)
    loop = next(c for c in tracking["cells"] if "lab.closed_loop(command_to" in _src(c))
    assert "an advance is in metres" in _outputs(loop)
    assert "KernelDied" in json.dumps(tracking["cells"][-1]["outputs"])
    feedback = (course / "feedback" / "tampered" / "labs" / "05_lab_tracking.html").read_text()
    assert "1000 times the distance" in feedback and "the kernel died" in feedback


def test_a_check_that_could_not_be_graded_says_so_and_waits_for_the_instructor(course):
    from nbgrader.api import Gradebook

    # The tampered run_stats kills whatever process runs it: every sandbox dies on it.
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}", "pbpf-lab") as gb:
        g = gb.find_grade("check-run-stats", "06_table2", "labs", "tampered")
        assert g.needs_manual_grade and g.auto_score == 0
        c = gb.find_comment("run-stats", "06_table2", "labs", "tampered")
        assert "could not be graded" in c.auto_comment and "killed" in c.auto_comment
        assert not gb.find_grade("check-run-stats", "06_table2", "labs", "stub").needs_manual_grade
    feedback = (course / "feedback" / "tampered" / "labs" / "06_table2.html").read_text()
    assert "could not be graded" in feedback and "grades this check by hand" in feedback
