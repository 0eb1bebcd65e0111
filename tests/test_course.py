"""The labs (notebooks 02-06, nbgrader's format) checked in this process, fast.

- Every check passes on the instructor's solution, on the shown cases (the student's check,
  run in this process as the notebook's kernel runs it) and on the hidden ones.
- Each planted wrong answer (tests/course_planted.py), alone, fails the checks of its own
  function on the shown cases, with a judged case whose hint names its mistake, and leaves
  every other check passing; each right answer written differently passes every case.
- The student versions' stubs fail every check as "not written yet".
- The package students install ships the student versions, current with the instructor's
  notebooks; the shown cases' stored values are current with the references.

tests/test_course_nbgrader.py does the same through ``nbgrader autograde``;
tests/test_course_judge.py grades apart from the kernel (sandbox, limits, tampering).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from course_planted import RIGHT, WRONG

from pbpf_lab.course import release
from pbpf_lab.course.grading import answer_case, judge_attempt

pytest.importorskip("pbpf_lab_instructor")

from pbpf_lab_instructor import notebooks_dir, shown  # noqa: E402
from pbpf_lab_instructor import release as instructor_release  # noqa: E402
from pbpf_lab_instructor.graders import GRADERS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABS = sorted(notebooks_dir().glob("*.ipynb"))
IDS = [p.stem for p in LABS]


def _src(cell):
    s = cell["source"]
    return "".join(s) if isinstance(s, list) else s


def _meta(cell):
    return cell.get("metadata", {}).get("nbgrader", {})


def _grade_cells(nb):
    """The autograded cells: grade cells with code."""
    return [c for c in nb["cells"] if _meta(c).get("grade") and c["cell_type"] == "code"]


def _solutions(nb):
    return [c for c in nb["cells"] if _meta(c).get("solution") and c["cell_type"] == "code"]


def _defined(source) -> str:
    return re.search(r"^def (\w+)\(", source, re.M).group(1)


def _namespace(nb, replace: dict | None = None) -> dict:
    """The notebook's setup cell and its solution cells (or replacements), run here."""
    ns: dict = {}
    setup = next(c for c in nb["cells"] if c["cell_type"] == "code")
    exec(compile(_src(setup), "setup", "exec"), ns)
    for cell in _solutions(nb):
        gid = _meta(cell)["grade_id"]
        exec(compile((replace or {}).get(gid, _src(cell)), gid, "exec"), ns)
    return ns


def _grade(ns, cell):
    """Run a check cell here; None if it passed, else the AssertionError it raised."""
    try:
        exec(compile(_src(cell), _meta(cell)["grade_id"], "exec"), ns)
    except AssertionError as exc:
        return exc
    return None


def _every_case(ns, gid):
    """Every case of check ``gid`` (shown and hidden), judged here: the failed results."""
    g = GRADERS[gid]
    out = []
    for c in g.cases():
        r = judge_attempt(c, answer_case(c.call, ns[g.function], c.limits))
        if not r.passed:
            out.append(r)
    return out


def _load(name):
    return json.loads((notebooks_dir() / f"{name}.ipynb").read_text())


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
    assert set(WRONG) == set(IDS) == set(RIGHT)


def test_every_check_passes_on_the_solution_shown_and_hidden(lab, capsys):
    name, nb = lab
    ns = _namespace(nb)
    failed = {_meta(c)["grade_id"]: str(e) for c in _grade_cells(nb) if (e := _grade(ns, c))}
    assert not failed
    for c in _grade_cells(nb):
        assert _every_case(ns, _meta(c)["grade_id"]) == []


def test_every_check_cell_has_a_grader_with_hidden_cases(lab):
    name, nb = lab
    grades = _grade_cells(nb)
    assert all(float(_meta(c)["points"]) > 0 for c in grades)
    defined = {_defined(_src(c)) for c in _solutions(nb)}
    for c in grades:
        g = GRADERS[_meta(c)["grade_id"]]
        assert g.function in defined and f"({g.function})" in _src(c)
        if g.grade_id in ("check-gains-reach", "check-gains-short"):
            continue  # gains judged by the library's rollout: nothing to hide
        assert len(g.cases()) > len(g.shown()), g.grade_id
        assert all(x.name.startswith("hidden") for x in g.hidden())
    assert "HIDDEN TESTS" not in json.dumps(nb)  # the hidden cases are the autograder's


def _wrong(name):
    return [(name, gid, k) for gid, ws in WRONG[name].items() for k in range(len(ws))]


@pytest.mark.parametrize(
    "name,gid,k",
    [w for n in IDS for w in _wrong(n)],
    ids=[f"{n}:{g}:{k}" for n in IDS for (_, g, k) in _wrong(n)],
)
def test_a_planted_wrong_answer_fails_its_shown_checks_naming_its_mistake(name, gid, k, capsys):
    nb = _load(name)
    wrong = WRONG[name][gid][k]
    fn = _defined(wrong.source)
    ns = _namespace(nb, {gid: wrong.source})
    mine = [c for c in _grade_cells(nb) if GRADERS[_meta(c)["grade_id"]].function == fn]
    others = [c for c in _grade_cells(nb) if c not in mine]
    assert mine, f"no check calls {fn}"
    for cell in mine:
        report = eval(_src(cell).splitlines()[0].split("=", 1)[1], ns)  # the shown cases
        assert not report.passed, f"{_meta(cell)['grade_id']} passed a planted wrong {fn}"
        # A failed case, judged: not a crash of the check itself, not "not written".
        assert re.search(r"\d+ of \d+ cases fail\. First: .+: ", report.summary)
        assert "not written yet" not in report.summary
        # The hint names the mistake (for a property, the failed case's message may).
        said = [f"{r.message} / {r.hint}" for r in report.failed]
        assert any(wrong.hint in s for s in said), (wrong.hint, said)
    for cell in others:
        assert _grade(ns, cell) is None, f"{_meta(cell)['grade_id']} fails on a wrong {fn}"


def test_a_mutation_in_place_fails_only_the_case_that_says_so(capsys):
    nb = _load("04_lab_evolution")
    in_place = next(w for w in WRONG["04_lab_evolution"]["mutate-segment"] if "copy" in w.hint)
    ns = _namespace(nb, {"mutate-segment": in_place.source})
    report = ns["lab"].check_mutate_segment(ns["mutate_segment"])
    assert [r.name for r in report.failed] == [
        "leaves the bits it was given unchanged (returns a new array)"
    ]


def _right(name):
    return [(name, gid, k) for gid, rs in RIGHT[name].items() for k in range(len(rs))]


@pytest.mark.parametrize(
    "name,gid,k",
    [r for n in IDS for r in _right(n)],
    ids=[f"{n}:{g}:{k}" for n in IDS for (_, g, k) in _right(n)],
)
def test_a_right_answer_written_differently_passes_every_case(name, gid, k):
    nb = _load(name)
    source = RIGHT[name][gid][k]
    ns = _namespace(nb, {gid: source})
    fn = _defined(source)
    for cell in _grade_cells(nb):
        g = GRADERS[_meta(cell)["grade_id"]]
        if g.function == fn:
            assert _every_case(ns, g.grade_id) == [], g.grade_id


def test_the_student_version_fails_every_check_as_not_written(lab, capsys):
    name, nb = lab
    student = json.loads((ROOT / "notebooks" / f"{name}.ipynb").read_text())
    replace = {_meta(c)["grade_id"]: _src(c) for c in _solutions(student)}
    ns = _namespace(nb, replace)
    for cell in _grade_cells(nb):
        err = _grade(ns, cell)
        assert err is not None and "not written yet" in str(err), _meta(cell)["grade_id"]
        assert "Run All stops at the first check that fails" in str(err)
        failed = _every_case(ns, _meta(cell)["grade_id"])
        assert failed and all("not written yet" in r.message for r in failed)


def test_the_shipped_student_versions_are_current(lab):
    name, nb = lab
    committed = (ROOT / "notebooks" / f"{name}.ipynb").read_bytes()
    made = instructor_release.student_notebook_bytes(notebooks_dir() / f"{name}.ipynb")
    assert committed == made, (
        f"notebooks/{name}.ipynb is stale: python -m pbpf_lab_instructor.release notebooks"
    )


def test_the_student_versions_hold_no_solution_no_hidden_case_no_model_answer(lab):
    name, _ = lab
    student = json.loads((ROOT / "notebooks" / f"{name}.ipynb").read_text())
    text = json.dumps(student)
    for marker in ("BEGIN SOLUTION", "END SOLUTION", "HIDDEN TESTS", "hidden=True", "Model answer"):
        assert marker not in text, marker
    for cell in _solutions(student):
        assert _src(cell).rstrip().endswith(
            "# YOUR CODE HERE\n    raise NotImplementedError()"
        ) or "YOUR ANSWER HERE" in _src(cell)
    assert all(not c.get("outputs") for c in student["cells"] if c["cell_type"] == "code")
    setup = next(c for c in student["cells"] if c["cell_type"] == "code")
    assert _meta(setup)["locked"] and setup["metadata"]["editable"] is False


def test_the_shown_cases_stored_values_are_current():
    from pbpf_lab.course import shown_values

    stored = shown_values()
    assert shown.differences(stored, shown.compute()) == [], (
        "pbpf_lab/course/data/shown.npz is stale: python -m pbpf_lab_instructor.shown"
    )


def test_release_copies_the_shipped_notebooks_and_keeps_a_students_work(tmp_path):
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
    vision = tmp_path / "02_lab_vision.ipynb"
    assert vision.read_bytes() == (ROOT / "notebooks" / "02_lab_vision.ipynb").read_bytes()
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
    for name in IDS:
        text = (folder / f"{name}.ipynb").read_text()
        assert text == (ROOT / "notebooks" / f"{name}.ipynb").read_text()
        assert "BEGIN SOLUTION" not in text and "Model answer" not in text


def test_the_walkthroughs_escape_hint_works_as_it_says(capsys):
    # "Tick escape traps ... at these gains 30 of them are not enough ..., but with kr raised
    # to 1e-3 they carry it out of the U to the goal".
    from pbpf_lab.detection import detect
    from pbpf_lab.maps import paper_map
    from pbpf_lab.widgets import FieldExplorer

    walk = json.loads((ROOT / "notebooks" / "01_walkthrough.ipynb").read_text())
    text = "".join("".join(c["source"]) for c in walk["cells"])
    assert "with `kr` raised\nto 1e-3 they carry it out of the U to the goal" in text
    m = paper_map("map0")
    e = FieldExplorer(detect(m.image_path).workspace(), m.start_m, m.goal_m)
    e.escape.value = True
    assert e.path.outcome.value == "stuck" and len(e.path.virtual_obstacles_m) == 30
    e.kr.value = 1e-3
    assert e.path.reached, e.path.reason


def test_where_a_widget_is_shown_the_notebook_says_what_a_reopened_one_shows():
    # JupyterLab shows "Error displaying widget: model not found" for a widget whose kernel is
    # gone: the student reads why, where the widgets are.
    walk = json.loads((ROOT / "notebooks" / "01_walkthrough.ipynb").read_text())
    assert "model not found* until they are run again" in _src(walk["cells"][0])
    field = json.loads((ROOT / "notebooks" / "03_lab_field.ipynb").read_text())
    k = next(i for i, c in enumerate(field["cells"]) if "FieldExplorer.for_map" in _src(c))
    assert "Error displaying widget: model not found" in _src(field["cells"][k - 1])
