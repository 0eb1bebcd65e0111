"""The student versions of the labs, made from the instructor's notebooks as ``nbgrader
generate_assignment`` makes them.

The notebooks in this package (``pbpf_lab_instructor/notebooks``) are the instructor's: they
hold the solutions and the model answers. The student package (``pbpf_lab``) ships their
student versions, committed in the repository's ``notebooks/`` (``pbpf-lab lab`` and Binder
open those); ``tests/test_course.py`` checks that they are current and that nbgrader makes
the same sources. The transformations are nbgrader's preprocessors':

- ``ClearSolutions``: each region between ``### BEGIN SOLUTION`` and ``### END SOLUTION``
  becomes ``# YOUR CODE HERE`` / ``raise NotImplementedError()`` (indented as the region);
  a solution cell without a region (a written answer) becomes ``YOUR ANSWER HERE``;
- ``ClearHiddenTests``: regions between ``### BEGIN HIDDEN TESTS`` and ``### END HIDDEN
  TESTS`` are removed (the labs have none: their hidden cases are the autograder's,
  :mod:`pbpf_lab_instructor.graders`);
- ``ClearOutput`` and ``LockCells``: outputs cleared; grade and locked cells neither
  deletable nor editable, solution cells not deletable.

``python -m pbpf_lab_instructor.release DEST`` writes the student version of every lab into
``DEST`` (replacing what is there: run it on the repository's ``notebooks/`` after changing
a lab).
"""

from __future__ import annotations

import copy
import json
import re
import sys
from importlib.resources import files
from pathlib import Path

CODE_STUB = ("# YOUR CODE HERE", "raise NotImplementedError()")
TEXT_STUB = ("YOUR ANSWER HERE",)


def _source(cell) -> str:
    s = cell.get("source", "")
    return "".join(s) if isinstance(s, list) else s


def _meta(cell) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {})


def _clear_regions(text: str, begin: str, end: str, stub=None) -> tuple[str, bool]:
    out, inside, found = [], False, False
    for line in text.split("\n"):
        if begin in line:
            if inside:
                raise ValueError(f"nested {begin!r} regions")
            inside = found = True
            indent = re.match(r"\s*", line).group(0)
            out += [indent + s for s in (stub or ())]
        elif end in line:
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise ValueError(f"a {begin!r} region has no {end!r}")
    return "\n".join(out), found


def student_version(nb: dict) -> dict:
    """The student version of a notebook (as JSON-like dicts), a new object."""
    nb = copy.deepcopy(nb)
    for cell in nb.get("cells", []):
        meta = _meta(cell)
        text = _source(cell)
        stub = CODE_STUB if cell["cell_type"] == "code" else TEXT_STUB
        text, replaced = _clear_regions(text, "BEGIN SOLUTION", "END SOLUTION", stub)
        if meta.get("solution") and not replaced:
            text = "\n".join(stub)
        text, _ = _clear_regions(text, "BEGIN HIDDEN TESTS", "END HIDDEN TESTS")
        cell["source"] = text
        if cell["cell_type"] == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
        md = cell.setdefault("metadata", {})
        if meta.get("solution"):
            md["deletable"] = False
        elif meta.get("grade") or meta.get("locked"):
            md["deletable"] = False
            md["editable"] = False
    return nb


def is_assignment(nb: dict) -> bool:
    """Whether a notebook has nbgrader cells (solutions or grade cells)."""
    return any(_meta(c).get("solution") or _meta(c).get("grade") for c in nb.get("cells", []))


def student_notebook_bytes(path: str | Path) -> bytes:
    """What a student gets for the notebook at ``path``: its student version, written as
    nbformat writes, or the file itself when it has no nbgrader cells.
    """
    data = Path(path).read_bytes()
    nb = json.loads(data)
    if not is_assignment(nb):
        return data
    return (json.dumps(student_version(nb), indent=1, ensure_ascii=False) + "\n").encode()


def instructor_notebooks() -> list[Path]:
    """The instructor's notebooks, in order."""
    folder = files("pbpf_lab_instructor") / "notebooks"
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".ipynb"))


def write_student_versions(dest: str | Path) -> list[Path]:
    """Write the student version of every lab into ``dest`` (replacing any there)."""
    from pbpf_lab.output import write_bytes

    folder = Path(dest)
    folder.mkdir(parents=True, exist_ok=True)
    return [write_bytes(folder / p.name, student_notebook_bytes(p)) for p in instructor_notebooks()]


def main(argv: list[str] | None = None) -> int:
    """``python -m pbpf_lab_instructor.release DEST``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0].startswith("-"):
        print("usage: python -m pbpf_lab_instructor.release DEST", file=sys.stderr)
        return 2
    try:
        written = write_student_versions(args[0])
    except OSError as exc:
        print(f"cannot write into {args[0]}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    for p in written:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
