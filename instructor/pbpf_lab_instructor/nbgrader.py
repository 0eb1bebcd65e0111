"""nbgrader preprocessors: the labs graded apart from the student's kernel.

``nbgrader autograde`` runs two lists of preprocessors per notebook (its ``Autograde``
converter): *sanitize* (outputs cleared, locked cells restored from the source, ...) and
*autograde* (``Execute`` runs the notebook in a kernel, ``SaveAutoGrades`` scores each
grade cell by whether its output holds an error). :func:`configure` adds:

- :class:`ScanSubmission`, first in *sanitize*: compares the submission with the source
  notebook before nbgrader restores it: added cells, edited locked cells, and code that
  reaches into the grader (:mod:`.scan`), for the instructor.
- :class:`JudgedExecute`, in place of ``Execute``: the kernel gets a memory limit and the
  environment that says the judge is on; a kernel that dies (a runaway cell) leaves an error
  in its cell, the cells after it are marked not run, and the notebook is still graded.
- :class:`JudgeChecks`, after it: each check cell's output is replaced by the verdict of
  :func:`.grade.judge_notebook` (the solution cells run in a sandbox, the answers judged
  here), an error when it failed, so nbgrader's score is the judge's.
- :class:`RecordJudgement`, after ``SaveAutoGrades``: the gradebook says what the judge saw:
  a comment on the solution cell (flags, cases past their limits, cases that could not be
  graded), "needs manual grading" where a case could not be graded, and the notebook
  flagged for the instructor.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode, from_dict
from nbgrader.api import Gradebook, MissingEntry
from nbgrader.preprocessors import (
    AssignLatePenalties,
    CheckCellMetadata,
    ClearOutput,
    DeduplicateIds,
    Execute,
    IgnorePattern,
    LimitOutput,
    NbGraderPreprocessor,
    OverwriteCells,
    OverwriteKernelspec,
    SaveAutoGrades,
)
from traitlets import Integer

from .grade import _meta, _source, defining_cell, judge_notebook
from .judge import SandboxSettings
from .scan import scan

#: Where the judge keeps its findings in the notebook's metadata, between preprocessors.
KEY = "pbpf_lab_judge"

#: Set in the kernel's environment by :class:`JudgedExecute`: the checks then know that a
#: judge grades them (``pbpf_lab.course.grading``).
JUDGE_VARIABLE = "PBPF_LAB_JUDGE"


def _record(nb, **items) -> dict:
    rec = nb.metadata.setdefault(KEY, {})
    for k, v in items.items():
        rec.setdefault(k, []).extend(v)
    return rec


def _source_notebook(pp: NbGraderPreprocessor, resources) -> dict | None:
    """The instructor's notebook for this submission (the course's source folder)."""
    coursedir = getattr(getattr(pp.parent, "parent", None), "coursedir", None)
    if coursedir is None:
        return None
    nbg = resources["nbgrader"]
    folder = coursedir.format_path(coursedir.source_directory, ".", nbg["assignment"])
    path = Path(folder) / f"{nbg['notebook']}.ipynb"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


class ScanSubmission(NbGraderPreprocessor):
    """Flag added cells, edited locked cells and code that reaches into the grader."""

    def preprocess(self, nb: NotebookNode, resources: ResourcesDict):  # noqa: D102
        source = _source_notebook(self, resources)
        flags = []
        known = {}
        if source is not None:
            known = {c.get("id"): c for c in source["cells"] if c.get("id")}
        for k, cell in enumerate(nb.cells):
            where = _meta(cell).get("grade_id") or f"cell {k + 1}"
            original = known.get(cell.get("id"))
            added = source is not None and original is None
            if added and cell.cell_type == "code":
                flags.append({"cell": where, "what": "a code cell the notebook did not have"})
            edited = original is not None and _source(original) != _source(cell)
            fixed = _meta(original or {}).get("locked") or _meta(original or {}).get("grade")
            if edited and fixed and not _meta(original).get("solution"):
                flags.append({"cell": where, "what": "a locked cell was edited (restored)"})
            if cell.cell_type == "code" and (added or edited or _meta(cell).get("solution")):
                for f in scan(_source(cell)):
                    flags.append({"cell": where, "what": f"line {f.line} {f.what}"})
        _record(nb, flags=flags)
        return nb, resources


class JudgedExecute(Execute):
    """nbgrader's ``Execute``, with a kernel that has a memory limit and survives a runaway
    cell's death without losing the submission.
    """

    kernel_memory_mb = Integer(
        6144,
        help="Address space the kernel may add after it starts, MB (0: no limit). A cell "
        "past it gets a MemoryError instead of the machine killing the kernel.",
    ).tag(config=True)

    def preprocess(self, nb, resources=None, km=None):  # noqa: D102
        self._dead_at = None
        old = os.environ.get(JUDGE_VARIABLE)
        os.environ[JUDGE_VARIABLE] = "1"
        try:
            return super().preprocess(nb, resources, km)
        finally:
            if old is None:
                os.environ.pop(JUDGE_VARIABLE, None)
            else:
                os.environ[JUDGE_VARIABLE] = old

    def preprocess_cell(self, cell, resources, index):  # noqa: D102
        from nbclient.exceptions import DeadKernelError

        if cell.cell_type != "code":
            return cell, resources
        if self._dead_at is not None:
            cell.outputs = [
                _error("NotRun", f"not run: the kernel died in cell {self._dead_at + 1}")
            ]
            return cell, resources
        if index == _first_code(self.nb) and self.kernel_memory_mb:
            self._limit_kernel()
        try:
            return super().preprocess_cell(cell, resources, index)
        except DeadKernelError:
            self._dead_at = index
            cell.outputs.append(
                _error(
                    "KernelDied",
                    "the kernel died running this cell (out of memory, or a crash): the "
                    "cells after it were not run; the checks are graded apart",
                )
            )
            _record(self.nb, events=[f"the kernel died in cell {index + 1}"])
            return cell, resources

    def _limit_kernel(self) -> None:
        code = (
            "import resource as _r\n"
            "with open('/proc/self/status') as _f:\n"
            "    _vm = [int(l.split()[1]) * 1024 for l in _f if l.startswith('VmSize:')][0]\n"
            f"_cap = _vm + {int(self.kernel_memory_mb)} * 2**20\n"
            "_r.setrlimit(_r.RLIMIT_AS, (_cap, _cap))\n"
            "del _r, _f, _vm, _cap\n"
        )
        try:
            self.wait_for_reply(self.kc.execute(code, silent=True, store_history=False))
        except Exception:  # pragma: no cover - a kernel without /proc: no limit
            self.log.warning("could not set the kernel's memory limit")


def _first_code(nb) -> int:
    return next((i for i, c in enumerate(nb.cells) if c.cell_type == "code"), -1)


def _error(name: str, text: str) -> NotebookNode:
    return from_dict(
        {"output_type": "error", "ename": name, "evalue": text, "traceback": [f"{name}: {text}"]}
    )


def _kernel_passed(cell) -> bool:
    return not any(o.get("output_type") == "error" for o in cell.get("outputs", []))


class JudgeChecks(NbGraderPreprocessor):
    """Replace each check cell's output with the judge's verdict (see the module)."""

    setup_seconds = Integer(60, help="Time for the solution cells in the sandbox, s.").tag(
        config=True
    )
    memory_mb = Integer(3072, help="Address space the sandbox may add, MB.").tag(config=True)

    def preprocess(self, nb: NotebookNode, resources: ResourcesDict):  # noqa: D102
        settings = SandboxSettings(setup_seconds=self.setup_seconds, memory_mb=self.memory_mb)
        j = judge_notebook(nb, settings)
        for gid in j.unknown:
            self.log.warning("check cell %s has no grader: the kernel's verdict stands", gid)
        flags, events, limits, ungraded = [], list(j.sandbox.events), [], []
        if j.sandbox.tampered:
            flags.append({"cell": "sandbox", "what": "the grader's channel was written to"})
        for label, error in j.setup:
            if error:
                events.append(f"{label} raised, run on its own: {error}")
        for cell in nb.cells:
            report = j.reports.get(_meta(cell).get("grade_id"))
            if cell.cell_type == "code" and report is not None:
                _judged(cell, report, flags, limits, ungraded)
        _record(nb, flags=flags, events=events, limits=limits, ungraded=ungraded)
        nb.metadata[KEY]["judged"] = sorted(j.reports)
        return nb, resources


def _judged(cell, report, flags: list, limits: list, ungraded: list) -> None:
    """Write the verdict into a check cell, noting what the instructor should see."""
    gid = _meta(cell).get("grade_id")
    if _kernel_passed(cell) and not report.passed:
        flags.append(
            {
                "cell": gid,
                "what": "passed in the notebook's kernel, fails run apart: other cells "
                "change what the solution does, or the grader",
            }
        )
    for r in report.results:
        if r.status == "ungraded":
            ungraded.append({"cell": gid, "what": f"{r.name}: {r.message}"})
        elif r.message.startswith("stopped:"):
            limits.append({"cell": gid, "what": f"{r.name}: {r.message}"})
    cell.outputs = _verdict(report)


def _verdict(report) -> list:
    text = str(report)
    outs = [
        from_dict(
            {
                "output_type": "display_data",
                "metadata": {},
                "data": {"text/html": report._repr_html_(), "text/plain": text},
            }
        )
    ]
    if report.ungraded:
        outs.append(
            _error(
                "NotGraded",
                f"{len(report.ungraded)} case(s) could not be graded: the instructor grades "
                "this check by hand. " + report.ungraded[0].message,
            )
        )
    elif not report.passed:
        outs.append(_error("AssertionError", report.summary))
    return outs


class RecordJudgement(NbGraderPreprocessor):
    """Write what the judge saw into the gradebook (see the module)."""

    def preprocess(self, nb: NotebookNode, resources: ResourcesDict):  # noqa: D102
        rec = nb.metadata.get(KEY, {})
        nbg = resources["nbgrader"]
        notebook, assignment, student = nbg["notebook"], nbg["assignment"], nbg["student"]
        notes: dict[str, list[str]] = {}
        # What no solution cell owns (an added cell, the kernel's death) goes on the first.
        first = next((_meta(c).get("grade_id") for c in nb.cells if _meta(c).get("solution")), None)
        for kind, label in (
            ("flags", "flagged"),
            ("limits", "past its limit"),
            ("ungraded", "could not be graded"),
        ):
            for item in rec.get(kind, []):
                target = self._solution_of(nb, item["cell"]) or first
                where = "" if target == item["cell"] else f"{item['cell']}: "
                notes.setdefault(target, []).append(f"{label}: {where}{item['what']}")
        for event in rec.get("events", []):
            notes.setdefault(first, []).append(f"note: {event}")
        with Gradebook(nbg["db_url"]) as gb:
            for item in rec.get("ungraded", []):
                try:
                    g = gb.find_grade(item["cell"], notebook, assignment, student)
                except MissingEntry:
                    continue
                g.needs_manual_grade = True
            for cell, lines in notes.items():
                try:
                    c = gb.find_comment(cell, notebook, assignment, student)
                except MissingEntry:
                    continue
                c.auto_comment = "Autograder: " + "; ".join(dict.fromkeys(lines))
            if rec.get("flags") or rec.get("ungraded") or rec.get("events"):
                gb.find_submission_notebook(notebook, assignment, student).flagged = True
            gb.db.commit()
        return nb, resources

    @staticmethod
    def _solution_of(nb, grade_id: str) -> str | None:
        """The solution cell a check cell grades (by the function its grader checks)."""
        from .graders import GRADERS

        g = GRADERS.get(grade_id)
        if g is None:
            cell = next((c for c in nb.cells if _meta(c).get("grade_id") == grade_id), None)
            return grade_id if cell is not None and _meta(cell).get("solution") else None
        sol = defining_cell(nb, g.function)
        return _meta(sol).get("grade_id") if sol is not None else None


def configure(c) -> None:
    """Put the judge into nbgrader's autograde: call ``configure(c)`` in the course's
    ``nbgrader_config.py`` (after ``c = get_config()``).
    """
    c.Autograde.sanitize_preprocessors = [
        ScanSubmission,
        ClearOutput,
        DeduplicateIds,
        OverwriteKernelspec,
        OverwriteCells,
        CheckCellMetadata,
    ]
    from nbconvert.preprocessors import ClearMetadataPreprocessor

    c.Autograde.autograde_preprocessors = [
        JudgedExecute,
        JudgeChecks,
        IgnorePattern,
        ClearMetadataPreprocessor,
        LimitOutput,
        SaveAutoGrades,
        RecordJudgement,
        AssignLatePenalties,
        CheckCellMetadata,
    ]
