"""What students install holds no solution, no hidden case and no model answer.

The sdist of ``pbpf-lab`` is built from a copy of the repository, and the wheel from the
sdist, as ``python -m build`` does (each in an isolated environment with the build system
pyproject.toml asks for), and every file in them is read: no instructor notebook, no
solution region, no model answer, no hidden case, nothing of ``pbpf_lab_instructor``; the
labs they ship are the student versions.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Text that only the instructor's side holds.
MARKERS = (
    "BEGIN SOLUTION",
    "END SOLUTION",
    "BEGIN HIDDEN TESTS",
    "Model answer",
    "reference_rotation_average",
    "reference_matched_filter",
    "reference_mutate_segment",
    "hidden=True",
    "hidden: ",  # a hidden case's name
)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    src = tmp_path_factory.mktemp("src") / "pbpf_lab"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".git",
            ".venv",
            "venv",
            "build",
            "dist",
            "*.egg-info",
            "__pycache__",
            ".pytest_cache",
            ".hypothesis",
            ".ipynb_checkpoints",
        ),
    )
    pytest.importorskip("build")
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run(
        [sys.executable, "-m", "build", "--outdir", str(out), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    return next(out.glob("*.whl")), next(out.glob("*.tar.gz"))


def _members(path: Path) -> dict[str, bytes]:
    if path.suffix == ".whl":
        with zipfile.ZipFile(path) as z:
            return {n: z.read(n) for n in z.namelist()}
    with tarfile.open(path) as t:
        return {m.name: t.extractfile(m).read() for m in t.getmembers() if m.isfile()}


@pytest.mark.parametrize("kind", ["wheel", "sdist"])
def test_the_package_ships_no_solution_hidden_case_or_model_answer(built, kind):
    files = _members(built[0] if kind == "wheel" else built[1])
    assert any(n.endswith("notebooks/02_lab_vision.ipynb") for n in files)
    assert any(n.endswith("course/data/shown.npz") for n in files)
    for name, data in files.items():
        assert "instructor/" not in name and "pbpf_lab_instructor" not in name, name
        # The right answers written differently are solutions: never shipped.
        assert "course_planted" not in name, name
        if name.endswith(".npz"):
            continue  # numbers: the shown cases' expected values
        if "/tests/test_" in name:
            continue  # setuptools puts the tests in an sdist: they name the markers
        text = data.decode("utf-8", errors="replace")
        for marker in MARKERS:
            assert marker not in text, (kind, name, marker)


def test_the_labs_it_ships_are_the_student_versions(built):
    files = _members(built[0])
    labs = {n: d for n, d in files.items() if "/notebooks/0" in n and "walkthrough" not in n}
    assert len(labs) == 5
    for name, data in labs.items():
        nb = json.loads(data)
        sol = [
            c
            for c in nb["cells"]
            if c.get("metadata", {}).get("nbgrader", {}).get("solution")
            and c["cell_type"] == "code"
        ]
        assert sol and all("raise NotImplementedError()" in "".join(c["source"]) for c in sol)
        assert (ROOT / "notebooks" / Path(name).name).read_bytes() == data
