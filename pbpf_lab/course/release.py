"""The student version of a lab notebook, made as ``nbgrader generate_assignment`` makes it.

The notebooks in the repository (and in the package, ``pbpf_lab.notebooks``) are the
instructor's: they hold the solutions and the hidden tests. On a JupyterHub nbgrader releases
student versions; without nbgrader (a student's own machine, ``pbpf-lab lab``, Binder) this
module makes the same ones, with the same source transformations as nbgrader's
preprocessors (``tests/test_course.py`` checks that the sources come out identical):

- ``ClearSolutions``: each region between ``### BEGIN SOLUTION`` and ``### END SOLUTION``
  becomes ``# YOUR CODE HERE`` / ``raise NotImplementedError()`` (indented as the region);
  a solution cell without a region (a written answer) becomes ``YOUR ANSWER HERE``;
- ``ClearHiddenTests``: regions between ``### BEGIN HIDDEN TESTS`` and ``### END HIDDEN
  TESTS`` are removed;
- ``ClearOutput`` and ``LockCells``: outputs cleared; grade cells neither deletable nor
  editable, solution cells not deletable.

A notebook without nbgrader cells (the walk-through) comes back byte for byte.

Run ``python -m pbpf_lab.course.release DEST`` to write the student versions of every
shipped notebook into ``DEST`` (a notebook already there is kept).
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


def shipped_notebooks() -> list[Path]:
    """The notebooks in the package, in order."""
    return sorted(
        Path(str(p)) for p in files("pbpf_lab.notebooks").iterdir() if p.name.endswith(".ipynb")
    )


def write_student_notebooks(dest: str | Path) -> tuple[list[Path], list[Path]]:
    """Write the student version of every shipped notebook into ``dest``; a notebook already
    there is kept (a student's work is never overwritten). Returns ``(written, kept)``.
    """
    from ..output import write_bytes

    folder = Path(dest)
    folder.mkdir(parents=True, exist_ok=True)
    written, kept = [], []
    for src in shipped_notebooks():
        target = folder / src.name
        if target.exists():
            kept.append(target)
            continue
        write_bytes(target, student_notebook_bytes(src))
        written.append(target)
    return written, kept


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0].startswith("-"):
        print("usage: python -m pbpf_lab.course.release DEST", file=sys.stderr)
        return 2
    try:
        written, kept = write_student_notebooks(args[0])
    except OSError as exc:
        print(f"cannot write into {args[0]}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    for p in written:
        print(f"wrote {p}")
    for p in kept:
        print(f"kept {p} (already there)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
