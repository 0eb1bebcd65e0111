"""The release's metadata: one version, a licence, a changelog that names the version."""

import re
from pathlib import Path

import pytest

import pbpf_lab

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]


def test_the_changelog_names_the_package_version_as_its_newest_release():
    text = (ROOT / "CHANGELOG.md").read_text()
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+[^\]]*)\]", text, re.M)
    assert releases, "CHANGELOG.md has no release heading like '## [0.1.0] - 2026-12-18'"
    assert releases[0] == pbpf_lab.__version__


def test_the_licence_is_the_one_pyproject_names():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT"
    assert project["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    # One version source: pyproject reads pbpf_lab.__version__.
    assert "version" in project["dynamic"] and "version" not in project
