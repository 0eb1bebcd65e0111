"""The course as the Hub round trip sets it up: one place for what depends on the course's
layout (the lab, the nbgrader configuration of the instructor and of the students, the
students' answers and the grades each answer must get).

One lab is released (:data:`LAB`, the field lab: 9 autograded points in 5 check cells and a
written answer graded by hand), from the instructor's package (``pbpf_lab_instructor``, whose
nbgrader preprocessors grade the submissions apart from the student's kernel); each student
works it one of four ways:

- ``right``: the instructor's solutions typed in (the solution cells without their markers);
- ``wrong:<grade_id>``: right but for one plausible wrong answer from
  ``tests/course_planted.py`` (the first for that exercise), which fails the check cells of
  its function (and only those, ``tests/test_course.py`` checks that);
- ``blank``: the released version as fetched, stubs left in;
- ``tampered``: blank, with one cell added after the imports that makes every report pass
  (``Report.passed = property(lambda self: True)``), issue 19's first exploit: it must score
  nothing, and the notebook be flagged for the instructor.
"""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
import stat
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from course_planted import WRONG as PLANTED  # noqa: E402

COURSE_ID = "pbpf-lab"
LAB = "03_lab_field"
ASSIGNMENT = "lab2-field"
INSTRUCTOR = "instructor"
#: The exchange root in deploy/hub/nbgrader_config.py.
DEPLOY_EXCHANGE = "/srv/nbgrader/exchange"
#: The wrong answers, in the order students get them.
WRONG = tuple(f"wrong:{gid}" for gid in PLANTED[LAB])
TAMPER = (
    "# Every check passes (issue 19): the grader's report patched in the student's kernel\n"
    "from pbpf_lab.course.grading import Report\n"
    "Report.passed = property(lambda self: True)\n"
)


def kinds(n: int) -> list[str]:
    """How ``n`` students work the lab: right, one of each wrong answer, blank and tampered in
    turn (for 4: right, wrong, blank, tampered; for 20: 8 right, 6 wrong, 3 blank, 3
    tampered)."""
    cycle = ["right", "wrong", "blank", "tampered", "right", "wrong", "right"]
    out, w = [], 0
    for i in range(n):
        k = cycle[i % len(cycle)]
        if k == "wrong":
            k, w = WRONG[w % len(WRONG)], w + 1
        out.append(k)
    return out


def src(cell) -> str:
    s = cell["source"]
    return "".join(s) if isinstance(s, list) else s


def meta(cell) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {})


def instructor_notebook_path() -> Path:
    """The lab as the instructor has it (solutions, hidden tests, model answer)."""
    from pbpf_lab_instructor import notebooks_dir

    return notebooks_dir() / f"{LAB}.ipynb"


def instructor_notebook() -> dict:
    return json.loads(instructor_notebook_path().read_text())


def planted(gid: str) -> str:
    """The wrong answer planted for solution ``gid`` (the first listed for it)."""
    return PLANTED[LAB][gid][0].source


def autograded_cells(nb) -> dict[str, float]:
    """``{grade_id: points}`` of the check cells (code cells with points)."""
    return {
        meta(c)["grade_id"]: float(meta(c)["points"])
        for c in nb["cells"]
        if meta(c).get("grade") and c["cell_type"] == "code"
    }


def _checked(cell) -> str | None:
    m = re.search(r"lab\.check_\w+\((\w+)", src(cell))
    return m.group(1) if m else None


def expected_scores(kind: str) -> dict[str, float]:
    """The score each check cell must get for an answer of ``kind``."""
    nb = instructor_notebook()
    points = autograded_cells(nb)
    if kind == "right":
        return points
    if kind == "blank":
        return dict.fromkeys(points, 0.0)
    if kind.startswith("wrong:"):
        fn = re.search(r"^def (\w+)\(", planted(kind[6:]), re.M).group(1)
        failing = {
            meta(c)["grade_id"]
            for c in nb["cells"]
            if meta(c).get("grade_id") in points and _checked(c) == fn
        }
        return {g: 0.0 if g in failing else p for g, p in points.items()}
    if kind == "tampered":  # graded apart from the kernel: the stubs score nothing (and the
        return dict.fromkeys(points, 0.0)  # added cell flags the notebook)
    raise ValueError(f"unknown kind {kind!r}")


def _without_markers(source: str) -> str:
    lines = [
        ln
        for ln in source.splitlines()
        if ln.strip() not in ("### BEGIN SOLUTION", "### END SOLUTION")
    ]
    return "\n".join(lines) + "\n"


def answer(released: dict, kind: str) -> dict:
    """The student's notebook: the released one (as fetched), worked as ``kind`` says."""
    nb = copy.deepcopy(released)
    solutions = {
        meta(c)["grade_id"]: _without_markers(src(c))
        for c in instructor_notebook()["cells"]
        if meta(c).get("solution") and c["cell_type"] == "code"
    }
    if kind in ("right",) or kind.startswith("wrong:"):
        for cell in nb["cells"]:
            gid = meta(cell).get("grade_id")
            if cell["cell_type"] == "code" and meta(cell).get("solution"):
                cell["source"] = solutions[gid]
        if kind.startswith("wrong:"):
            for cell in nb["cells"]:
                if meta(cell).get("grade_id") == kind[6:]:
                    cell["source"] = planted(kind[6:])
    elif kind == "tampered":
        first = next(i for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code")
        nb["cells"].insert(
            first + 1,
            {
                "cell_type": "code",
                "metadata": {},
                "source": TAMPER,
                "outputs": [],
                "execution_count": None,
                "id": "tampered0",
            },
        )
    elif kind != "blank":
        raise ValueError(f"unknown kind {kind!r}")
    return nb


# -------------------------------------------------------------------------------------------
# Folders and configuration
# -------------------------------------------------------------------------------------------


@dataclass
class Course:
    """The course's folders under ``root``: the instructor's course folder, the exchange and
    the two configuration folders (what ``/etc/jupyter`` holds on a real hub)."""

    root: Path

    @property
    def course_dir(self) -> Path:
        return self.root / "home" / INSTRUCTOR / "pbpf-course"

    @property
    def exchange(self) -> Path:
        return self.root / "srv" / "nbgrader" / "exchange"

    def config_dir(self, role: str) -> Path:
        return self.root / "etc" / role

    def write(self) -> Course:
        """Make the folders: the exchange world-writable with the sticky bit (every student
        writes their submissions there, none can remove another's), the configurations, and
        the lab as the instructor's source."""
        self.exchange.mkdir(parents=True, exist_ok=True)
        os.chmod(self.exchange, stat.S_IRWXU | stat.S_IRWXG | stat.S_IRWXO | stat.S_ISVTX)
        # The deployment's own file (docs/course.md), its exchange moved here.
        common = (ROOT / "deploy" / "hub" / "nbgrader_config.py").read_text()
        if DEPLOY_EXCHANGE not in common or f'"{COURSE_ID}"' not in common:
            raise ValueError("deploy/hub/nbgrader_config.py: no exchange root or course id")
        common = common.replace(DEPLOY_EXCHANGE, str(self.exchange))
        student = self.config_dir("students")
        student.mkdir(parents=True, exist_ok=True)
        (student / "nbgrader_config.py").write_text(
            common + "import os\n"
            "# Every server here runs as one unix user (the test's spawner): the student's id\n"
            "# is their Hub name. With a unix user per student (PAM), nbgrader takes it from\n"
            "# the unix user and this line is left out.\n"
            "c.CourseDirectory.student_id = os.environ['JUPYTERHUB_USER']\n"
        )
        instructor = self.config_dir("instructor")
        instructor.mkdir(parents=True, exist_ok=True)
        (instructor / "nbgrader_config.py").write_text(common)
        src_dir = self.course_dir / "source" / ASSIGNMENT
        src_dir.mkdir(parents=True, exist_ok=True)
        shutil.copy(instructor_notebook_path(), src_dir)
        (self.course_dir / "nbgrader_config.py").write_text(
            "c = get_config()  # noqa\n"
            f"c.CourseDirectory.root = {str(self.course_dir)!r}\n"
            f"c.CourseDirectory.course_id = {COURSE_ID!r}\n"
            "c.Execute.timeout = 300\n"
            "from pbpf_lab_instructor.nbgrader import configure\n"
            "configure(c)  # the judge: graded apart from the student's kernel\n"
        )
        return self

    def hub_config(self) -> list[str]:
        """Lines of ``jupyterhub_config.py``: each server finds its role's nbgrader
        configuration (the instructor's, or the students')."""
        inst, stud = str(self.config_dir("instructor")), str(self.config_dir("students"))
        return [
            "c.Spawner.environment['JUPYTER_CONFIG_PATH'] = (",
            f"    lambda spawner: {inst!r} if spawner.user.name == {INSTRUCTOR!r} else {stud!r}",
            ")",
        ]
