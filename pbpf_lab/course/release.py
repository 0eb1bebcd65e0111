"""Copy the labs for a student: ``python -m pbpf_lab.course.release DEST``.

The notebooks this package ships (``pbpf_lab.notebooks``) are the student versions of the
labs (made from the instructor's by ``pbpf_lab_instructor.release``, as ``nbgrader
generate_assignment`` makes them) and the walk-through. This module copies them into a
working folder; a notebook already there is kept (a student's work is never overwritten).
``pbpf-lab lab`` does the same before it opens JupyterLab.
"""

from __future__ import annotations

import sys
from importlib.resources import files
from pathlib import Path


def student_notebook_bytes(path: str | Path) -> bytes:
    """What a student gets for the shipped notebook at ``path``: the file as it is (the
    package ships student versions only).
    """
    return Path(path).read_bytes()


def shipped_notebooks() -> list[Path]:
    """The notebooks in the package, in order."""
    return sorted(
        Path(str(p)) for p in files("pbpf_lab.notebooks").iterdir() if p.name.endswith(".ipynb")
    )


def write_student_notebooks(dest: str | Path) -> tuple[list[Path], list[Path]]:
    """Copy every shipped notebook into ``dest``; a notebook already there is kept (a
    student's work is never overwritten). Returns ``(written, kept)``.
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
    """``python -m pbpf_lab.course.release DEST``."""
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
