"""The README's Quick start is what CI runs: the two must not drift apart."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quick start", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [line for line in block.splitlines() if line.strip()]


def test_quick_start_is_exactly_two_commands():
    assert len(quick_start_commands()) == 2


def test_ci_runs_the_readme_test_command_as_written():
    test_command = quick_start_commands()[1]
    assert "pytest" in test_command
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_command in ci


def test_notebooks_are_committed_without_outputs():
    import json
    books = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert books
    saved = [nb.name for nb in books
             if any(c.get("outputs") or c.get("execution_count")
                    for c in json.loads(nb.read_text())["cells"] if c["cell_type"] == "code")]
    assert not saved, (
        f"{', '.join(saved)} saved with outputs (JupyterLab saves them): clear them with "
        "`jupyter nbconvert --clear-output --inplace notebooks/*.ipynb`, and let "
        "`pre-commit install` (.pre-commit-config.yaml, nbstripout) do it at every commit")


def test_binder_installs_every_runtime_dependency():
    # postBuild installs the package with --no-deps: Binder has only what requirements.txt
    # lists, so a dependency added to pyproject.toml alone would break the Binder demo.
    import pytest
    tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from 3.11")
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    binder = (ROOT / "binder" / "requirements.txt").read_text().splitlines()
    listed = {line.split("#")[0].strip().replace(" ", "") for line in binder} - {""}
    assert "--no-deps" in (ROOT / "binder" / "postBuild").read_text()
    for dep in deps:
        assert dep.replace(" ", "") in listed, dep
    names = {re.split(r"[<>=!~\[]", d)[0] for d in listed}
    assert {"jupyterlab", "ipywidgets", "meshcat"} <= names
