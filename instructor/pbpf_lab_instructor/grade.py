"""Grade a submitted notebook apart from the notebook's own kernel.

:func:`judge_notebook` takes the notebook's setup cell (its first code cell, locked by
nbgrader: the autograder restores it) and its solution cells, runs them in a sandbox
(:mod:`.judge`) that answers every case of every check cell it knows (:mod:`.graders`),
and judges the answers here, where the expected values are. Nothing the notebook's other
cells did (an added cell that patches the grader, a kernel that reads the expected answer
from a frame) reaches this verdict.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from pbpf_lab.course.grading import Report, judge_attempt

from .graders import GRADERS, Grader
from .judge import SandboxRun, SandboxSettings, run_sandbox

#: The note under a report the autograder wrote.
AUTOGRADER_NOTE = (
    "Graded by the autograder: only this notebook's first cell and its solution cells were "
    "run, in a process of their own, on the cases shown and the hidden ones."
)

HINT_NAME = (
    "the autograder runs only the notebook's first cell and the solution cells: define "
    "what the function needs (helpers, imports) inside its own cell"
)


def _source(cell) -> str:
    s = cell.get("source", "")
    return "".join(s) if isinstance(s, list) else s


def _meta(cell) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {})


def setup_cells(nb) -> list[dict]:
    """The instructor's code the solutions may rely on: locked code cells that are neither
    grade nor solution cells (the first code cell when none is locked).
    """
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    locked = [
        c
        for c in code
        if _meta(c).get("locked") and not _meta(c).get("grade") and not _meta(c).get("solution")
    ]
    return locked or code[:1]


def solution_cells(nb) -> list[dict]:
    """The student's code cells, in order."""
    return [c for c in nb["cells"] if c["cell_type"] == "code" and _meta(c).get("solution")]


def defining_cell(nb, function: str) -> dict | None:
    """The solution cell that defines ``function``."""
    pattern = re.compile(rf"^\s*def\s+{re.escape(function)}\s*\(", re.M)
    return next((c for c in solution_cells(nb) if pattern.search(_source(c))), None)


@dataclass
class Judgement:
    """The autograder's verdicts on one notebook.

    Attributes
    ----------
    reports : dict
        ``grade_id -> Report`` for every check cell with a grader.
    unknown : list of str
        Check cells without a grader (left to the kernel's verdict).
    setup : list of (label, error or None)
        How the setup and solution cells ran in the sandbox.
    sandbox : SandboxRun
    """

    reports: dict = field(default_factory=dict)
    unknown: list = field(default_factory=list)
    setup: list = field(default_factory=list)
    sandbox: SandboxRun | None = None


def judge_notebook(nb, settings: SandboxSettings | None = None) -> Judgement:
    """Judge every check cell of ``nb`` (an nbformat notebook or its JSON as dicts)."""
    grade_cells = [c for c in nb["cells"] if c["cell_type"] == "code" and _meta(c).get("grade")]
    graders: list[Grader] = []
    out = Judgement()
    for c in grade_cells:
        gid = _meta(c).get("grade_id", "")
        if gid in GRADERS:
            graders.append(GRADERS[gid])
        else:
            out.unknown.append(gid)
    sources = [(_meta(c).get("grade_id") or "setup", _source(c)) for c in setup_cells(nb)]
    sources += [(_meta(c).get("grade_id", "solution"), _source(c)) for c in solution_cells(nb)]
    cases = [(g, c) for g in graders for c in g.cases()]
    calls = [(g.function, c.call, c.limits) for g, c in cases]
    run = run_sandbox(sources, calls, settings or SandboxSettings())
    out.sandbox, out.setup = run, run.setup
    results: dict[str, list] = {g.grade_id: [] for g in graders}
    for (g, c), attempt in zip(cases, run.attempts, strict=True):
        r = judge_attempt(c, attempt)
        if not r.passed and "raised NameError" in r.message:
            r = type(r)(r.name, r.status, r.got, r.message, HINT_NAME)
        results[g.grade_id].append(r)
    for g in graders:
        out.reports[g.grade_id] = Report(g.function, tuple(results[g.grade_id]), AUTOGRADER_NOTE)
    return out
