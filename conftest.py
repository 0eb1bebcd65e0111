"""Test configuration for the whole repository.

Every test run uses the labs' test mode (pbpf_lab.course): the notebooks' long experiments
(30 runs of a planner, 100 robot runs) shrink to a few, so each notebook runs in seconds.
Set here, at the repository's top, so that it holds before anything is collected: nbval and
nbclient start their kernels (and the browser suite its JupyterLab) as children of this
process, and children inherit the environment. ``PBPF_LAB_TEST_MODE=0 pytest`` runs the
notebooks at full size.

Markers: ``browser`` (a real Chromium), ``course`` (the labs and notebooks executed, nbgrader)
and ``slow`` (any other test over a few seconds) are given here by path (:data:`MARKS`).
A plain ``pytest`` is a developer's run: the unit tests, without those three (a summary line
says how many were left out). ``pytest --all`` runs everything, as CI does; ``-m browser``,
a file or a test named on the command line runs what it names.
"""

import os

import pytest

os.environ.setdefault("PBPF_LAB_TEST_MODE", "1")

#: The labs in notebooks/ are the student versions (their checks fail until written): nbval
#: runs the instructor's, under instructor/ (tests/test_course.py checks the two agree).
collect_ignore_glob = ["notebooks/0[2-6]_*.ipynb"]

#: Node-id prefixes and the marker each test under them gets.
MARKS = {
    "tests/browser/": "browser",
    "tests/hub/": "slow",
    "tests/test_course.py": "course",
    "tests/test_notebooks.py": "course",
    "notebooks/": "course",
    "instructor/pbpf_lab_instructor/notebooks/": "course",
    # Compile the kernels in fresh processes (cold caches): a minute or more each.
    "tests/test_jit.py::test_a_read_only_package_caches_in_the_user_cache_folder": "slow",
    "tests/test_jit.py::test_without_a_writable_cache_the_kernels_still_compile_and_run": "slow",
    "tests/test_limits.py::test_a_bomb_and_the_most_obstacles_fit_in_4_gib": "slow",
    "tests/test_cli_fuzz.py": "slow",
    "tests/test_cli_lab.py::test_app_serves_the_lab_without_code_cells": "slow",
    "tests/test_cli_lab.py::test_lab_serves_the_walkthrough_on_loopback_behind_a_token": "slow",
    "tests/test_cli_optimized.py::test_a_plan_under_oo": "slow",
    "tests/test_pbpf.py::test_warm_up_loads_every_kernel_a_plan_runs": "slow",
}
#: What a plain ``pytest`` leaves out.
LEFT_OUT = ("browser", "course", "slow")


def pytest_addoption(parser):
    parser.addoption(
        "--all",
        action="store_true",
        help="run every test: the browser, course and slow ones too (CI does)",
    )


def pytest_configure(config):
    plain = config.args_source == pytest.Config.ArgsSource.TESTPATHS
    if plain and not config.option.markexpr and not config.getoption("--all"):
        config.option.markexpr = " and ".join(f"not {m}" for m in LEFT_OUT)
        config._pbpf_left_out = True


@pytest.hookimpl(tryfirst=True)  # before pytest's own -m selection reads the markers
def pytest_collection_modifyitems(config, items):
    for item in items:
        for prefix, mark in MARKS.items():
            if item.nodeid.startswith(prefix):
                item.add_marker(mark)


def pytest_terminal_summary(terminalreporter, config):
    if getattr(config, "_pbpf_left_out", False):
        n = len(terminalreporter.stats.get("deselected", []))
        terminalreporter.write_line(
            f"{n} browser, course and slow tests left out of this plain run: "
            "`pytest --all` runs them (as CI does)"
        )
