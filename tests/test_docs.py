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
    saved = [
        nb.name
        for nb in books
        if any(
            c.get("outputs") or c.get("execution_count")
            for c in json.loads(nb.read_text())["cells"]
            if c["cell_type"] == "code"
        )
    ]
    assert not saved, (
        f"{', '.join(saved)} saved with outputs (JupyterLab saves them): clear them with "
        "`jupyter nbconvert --clear-output --inplace notebooks/*.ipynb`, and let "
        "`pre-commit install` (.pre-commit-config.yaml, nbstripout) do it at every commit"
    )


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


def test_the_project_cites_its_own_method_page_not_a_file_it_does_not_ship():
    # METHOD.md lived outside the repository; docs/method.md is the project's own.
    method = (ROOT / "docs" / "method.md").read_text()
    sections = set(re.findall(r"^## (\d+)\. ", method, re.M))
    cited = set()
    for folder in ("pbpf_lab", "docs", "tests", "notebooks", "benchmarks", "scripts"):
        for f in (ROOT / folder).rglob("*"):
            if f.suffix not in (".py", ".md", ".ipynb", ".json") or "__pycache__" in f.parts:
                continue
            text = f.read_text(encoding="utf-8")
            if f.name != "test_docs.py":
                assert not re.search(r"METHOD\b", text) and "../shared" not in text, f
            cited |= set(re.findall(r"(?:docs/)?method\.md\)? §(\d+)", text))
    assert cited and cited <= sections, cited - sections
    for eq in range(1, 15):  # every equation of the paper is stated
        assert f"({eq})" in method or f"eq. {eq}" in method, eq


def _sync_results():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "sync_results", ROOT / "scripts" / "sync_results.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_figure_the_docs_quote_is_the_one_its_benchmark_wrote():
    problems = _sync_results().stale()
    assert not problems, (
        "\n".join(problems) + "\nrun the benchmark, then `python scripts/sync_results.py`"
    )


def test_a_stale_quote_is_found_and_rewritten(tmp_path):
    sync = _sync_results()
    (tmp_path / "results").mkdir()
    (tmp_path / "docs").mkdir()
    (tmp_path / "results" / "bench_x.md").write_text(
        "<!-- begin t -->1.5 s<!-- end t -->\n<!-- begin rows -->\n| a |\n| b |\n<!-- end rows -->"
    )
    readme = tmp_path / "README.md"
    readme.write_text(
        "takes <!-- from bench_x.md#t -->9 s<!-- /from --> here;\n"
        "<!-- from bench_x.md#rows -->\n| old |\n<!-- /from -->\n"
        "and <!-- from bench_x.md#gone -->?<!-- /from -->"
    )
    problems = sync.stale(tmp_path, tmp_path / "results")
    assert "README.md: quotes bench_x.md#gone, which no results file holds" in problems
    assert "README.md: 2 quote(s) differ from benchmarks/results" in problems
    new, missing = sync.synced(readme.read_text(), sync.fragments(tmp_path / "results"))
    assert missing == ["bench_x.md#gone"]
    assert "takes <!-- from bench_x.md#t -->1.5 s<!-- /from --> here" in new
    assert "<!-- from bench_x.md#rows -->\n| a |\n| b |\n<!-- /from -->" in new
