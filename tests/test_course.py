"""The labs (notebooks 02-06, nbgrader's format) checked both ways.

- In this process, fast: every check passes on the instructor's solution; on each planted
  wrong answer (tests/course_planted.py), alone, the checks of that function fail with a
  report that names a failed case, and every other check still passes; on the student
  version's stubs every check fails as "not written yet".
- With nbgrader itself (``nbgrader generate_assignment`` and ``nbgrader autograde`` in a
  course folder): nbgrader accepts the notebooks; the released student versions are what
  :mod:`pbpf_lab.course.release` makes; autograded, the instructor's copy scores full marks
  on every autograded cell, the student version and the planted answers score nothing, and
  the student reads in each failed cell which case failed and why.
"""

from __future__ import annotations

import inspect
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from course_planted import PLANTED

from pbpf_lab.course import release

ROOT = Path(__file__).resolve().parents[1]
LABS = [
    p
    for p in sorted((ROOT / "notebooks").glob("*.ipynb"))
    if release.is_assignment(json.loads(p.read_text()))
]
IDS = [p.stem for p in LABS]


def _cells(nb):
    return nb["cells"]


def _src(cell):
    s = cell["source"]
    return "".join(s) if isinstance(s, list) else s


def _meta(cell):
    return cell.get("metadata", {}).get("nbgrader", {})


def _grade_cells(nb):
    """The autograded cells: grade cells with code."""
    return [c for c in _cells(nb) if _meta(c).get("grade") and c["cell_type"] == "code"]


def _solutions(nb):
    return [c for c in _cells(nb) if _meta(c).get("solution") and c["cell_type"] == "code"]


def _defined(cell) -> str:
    return re.search(r"^def (\w+)\(", _src(cell), re.M).group(1)


def _checked(cell) -> str:
    """The student's function a grade cell checks: ``lab.check_x(fn)``."""
    return re.search(r"lab\.check_\w+\((\w+)", _src(cell)).group(1)


def _namespace(nb, replace: dict | None = None) -> dict:
    """The notebook's imports and its solution cells (or replacements), run here."""
    ns: dict = {}
    code = [c for c in _cells(nb) if c["cell_type"] == "code"]
    exec(compile(_src(code[0]), "imports", "exec"), ns)
    for cell in _solutions(nb):
        gid = _meta(cell)["grade_id"]
        exec(compile((replace or {}).get(gid, _src(cell)), gid, "exec"), ns)
    return ns


def _grade(ns, cell):
    """Run a grade cell; None if it passed, else the AssertionError it raised."""
    try:
        exec(compile(_src(cell), _meta(cell)["grade_id"], "exec"), ns)
    except AssertionError as exc:
        return exc
    return None


@pytest.fixture(scope="module", params=LABS, ids=IDS)
def lab(request):
    return request.param.stem, json.loads(request.param.read_text())


def test_the_course_has_four_labs_and_the_table2_notebook():
    assert IDS == [
        "02_lab_vision",
        "03_lab_field",
        "04_lab_evolution",
        "05_lab_tracking",
        "06_table2",
    ]
    assert set(PLANTED) == set(IDS)


def test_every_check_passes_on_the_solution(lab, capsys):
    name, nb = lab
    ns = _namespace(nb)
    failed = {_meta(c)["grade_id"]: str(e) for c in _grade_cells(nb) if (e := _grade(ns, c))}
    assert not failed


def test_every_exercise_has_a_check_with_points_and_hidden_cases(lab):
    name, nb = lab
    grades = _grade_cells(nb)
    checked = {_checked(c) for c in grades}
    assert {_defined(c) for c in _solutions(nb)} == checked
    assert all(float(_meta(c)["points"]) > 0 for c in grades)
    ns = _namespace(nb)
    for c in grades:
        fn = eval(re.search(r"(lab\.check_\w+)\(", _src(c)).group(1), ns)
        if "hidden" in inspect.signature(fn).parameters:
            assert "### BEGIN HIDDEN TESTS" in _src(c), _meta(c)["grade_id"]


def _planted(name):
    return [(name, gid) for gid in PLANTED[name]]


@pytest.mark.parametrize(
    "name,gid",
    [p for n in IDS for p in _planted(n)],
    ids=[f"{n}:{g}" for n in IDS for _, g in _planted(n)],
)
def test_a_planted_wrong_answer_fails_its_checks_and_only_those(name, gid, capsys):
    nb = json.loads((ROOT / "notebooks" / f"{name}.ipynb").read_text())
    wrong = PLANTED[name][gid]
    fn = re.search(r"^def (\w+)\(", wrong, re.M).group(1)
    ns = _namespace(nb, {gid: wrong})
    mine = [c for c in _grade_cells(nb) if _checked(c) == fn]
    others = [c for c in _grade_cells(nb) if _checked(c) != fn]
    assert mine, f"no check calls {fn}"
    for cell in mine:
        err = _grade(ns, cell)
        assert err is not None, f"{_meta(cell)['grade_id']} passed a planted wrong {fn}"
        # A failed case, judged: not a crash of the check itself.
        assert re.search(r"\d+ of \d+ cases fail\. First: .+: ", str(err)), str(err)
        assert "not written yet" not in str(err)
    for cell in others:
        assert _grade(ns, cell) is None, f"{_meta(cell)['grade_id']} fails on a wrong {fn}"


def test_the_student_version_fails_every_check_as_not_written(lab, capsys):
    name, nb = lab
    student = release.student_version(nb)
    replace = {_meta(c)["grade_id"]: _src(c) for c in _solutions(student)}
    ns = _namespace(nb, replace)
    for cell in _grade_cells(nb):  # the instructor's grade cells: hidden cases included
        err = _grade(ns, cell)
        assert err is not None and "not written yet" in str(err), _meta(cell)["grade_id"]


def test_the_student_version_holds_no_solution_and_no_hidden_case(lab):
    name, nb = lab
    student = release.student_version(nb)
    text = json.dumps(student)
    for marker in (
        "BEGIN SOLUTION",
        "END SOLUTION",
        "BEGIN HIDDEN TESTS",
        "hidden=True",
        "Model answer",
    ):
        assert marker not in text, marker
    for cell in _solutions(student):
        assert _src(cell).rstrip().endswith(
            "# YOUR CODE HERE\n    raise NotImplementedError()"
        ) or "YOUR ANSWER HERE" in _src(cell)
    assert all(not c.get("outputs") for c in _cells(student) if c["cell_type"] == "code")


def test_release_writes_student_versions_and_keeps_a_students_work(tmp_path):
    walk = ROOT / "notebooks" / "01_walkthrough.ipynb"
    assert release.student_notebook_bytes(walk) == walk.read_bytes()
    (tmp_path / "03_lab_field.ipynb").write_text("my work")
    out = subprocess.run(
        [sys.executable, "-m", "pbpf_lab.course.release", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "03_lab_field.ipynb").read_text() == "my work"
    assert "kept" in out.stdout and "03_lab_field" in out.stdout
    vision = json.loads((tmp_path / "02_lab_vision.ipynb").read_text())
    assert vision == json.loads(
        json.dumps(
            release.student_version(
                json.loads((ROOT / "notebooks" / "02_lab_vision.ipynb").read_text())
            )
        )
    )
    bad = subprocess.run(
        [sys.executable, "-m", "pbpf_lab.course.release"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


def test_pbpf_lab_lab_copies_the_labs_as_student_versions(tmp_path):
    from pbpf_lab.cli._jupyter import copy_notebooks

    folder, copied, _ = copy_notebooks(tmp_path)
    assert set(IDS) <= {Path(n).stem for n in copied}
    for p in LABS:
        copy = json.loads((folder / p.name).read_text())
        assert copy == json.loads(json.dumps(release.student_version(json.loads(p.read_text()))))
        assert "BEGIN SOLUTION" not in (folder / p.name).read_text()


# -------------------------------------------------------------------------------------------
# nbgrader itself
# -------------------------------------------------------------------------------------------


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
        timeout=900,
    )


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """A course folder: the labs as one assignment, generated, then three submissions
    autograded: the instructor's copy, the released student version, the planted answers."""
    pytest.importorskip("nbgrader")
    root = tmp_path_factory.mktemp("course")
    (root / "nbgrader_config.py").write_text(
        "c = get_config()\n"
        f"c.CourseDirectory.root = {str(root)!r}\n"
        "c.CourseDirectory.course_id = 'pbpf-lab'\n"
        "c.Execute.timeout = 300\n"
    )
    src = root / "source" / "labs"
    src.mkdir(parents=True)
    for p in LABS:
        shutil.copy(p, src / p.name)
    gen = _nbgrader(root, "generate_assignment", "labs", "--force")
    assert gen.returncode == 0, gen.stdout + gen.stderr
    for student in ("solution", "stub", "planted"):
        (root / "submitted" / student / "labs").mkdir(parents=True)
    for p in LABS:
        shutil.copy(p, root / "submitted" / "solution" / "labs" / p.name)
        shutil.copy(
            root / "release" / "labs" / p.name, root / "submitted" / "stub" / "labs" / p.name
        )
        nb = json.loads(p.read_text())
        for cell in _solutions(nb):
            cell["source"] = PLANTED[p.stem][_meta(cell)["grade_id"]]
        (root / "submitted" / "planted" / "labs" / p.name).write_text(json.dumps(nb))
    auto = _nbgrader(root, "autograde", "labs", "--force")
    assert auto.returncode == 0, auto.stdout + auto.stderr
    return root


def _scores(course: Path, student: str) -> dict[tuple[str, str], tuple[float, float]]:
    from nbgrader.api import Gradebook

    out = {}
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}", "pbpf-lab") as gb:
        for p in LABS:
            nb = json.loads(p.read_text())
            for cell in _grade_cells(nb):
                gid = _meta(cell)["grade_id"]
                g = gb.find_grade(gid, p.stem, "labs", student)
                out[(p.stem, gid)] = (g.auto_score, g.max_score)
    return out


def test_nbgrader_releases_what_pbpf_lab_release_makes(course):
    for p in LABS:
        ours = release.student_version(json.loads(p.read_text()))
        theirs = json.loads((course / "release" / "labs" / p.name).read_text())
        assert [(c["cell_type"], _src(c)) for c in _cells(theirs)] == [
            (c["cell_type"], _src(c)) for c in _cells(ours)
        ], p.name


def test_autograded_the_instructors_copy_scores_full_marks(course):
    scores = _scores(course, "solution")
    assert len(scores) >= 15
    assert {k: v for k, v in scores.items() if v[0] != v[1]} == {}


def test_autograded_the_student_version_scores_nothing(course):
    scores = _scores(course, "stub")
    assert {k: v for k, v in scores.items() if v[0] != 0} == {}


def test_autograded_the_planted_answers_score_nothing(course):
    scores = _scores(course, "planted")
    assert {k: v for k, v in scores.items() if v[0] != 0} == {}


def _text(x) -> str:
    return "".join(x) if isinstance(x, list) else x


def test_a_failed_check_tells_the_student_which_case_and_why(course):
    for p in LABS:
        nb = json.loads((course / "autograded" / "planted" / "labs" / p.name).read_text())
        for cell in _grade_cells(nb):
            text = "".join(
                _text(o.get("data", {}).get("text/plain", ""))
                if "data" in o
                else o.get("evalue", "")
                for o in cell["outputs"]
            )
            html = "".join(
                _text(o.get("data", {}).get("text/html", ""))
                for o in cell["outputs"]
                if "data" in o
            )
            assert re.search(r"cases fail\. First: .+: .+", text), (p.name, text)
            assert "FAIL" in text and "hint" in text.lower() and "<table>" in html
