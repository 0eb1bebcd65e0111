"""The real-browser suite: JupyterLab (started by ``pbpf-lab lab``) and Voilà (``pbpf-lab app``)
in Debian's Chromium, driven by Playwright.

Without Chromium or Playwright the suite is skipped on a developer's machine and fails in CI
(``CI`` set): ``.ci/run`` installs Chromium, so a missing browser there is a broken CI, not a
reason to pass. Screenshots go to ``$PBPF_LAB_SCREENSHOTS`` (default ``build/screenshots``);
``docs/screenshots`` holds a set the docs show.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ._lab_driver import Lab, chromium_path, launch, skip_or_fail

ROOT = Path(__file__).resolve().parents[2]


def _missing() -> str | None:
    if chromium_path() is None:
        return "Chromium is not installed (apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright is not installed (the test extra)"
    return None


def pytest_collection_modifyitems(config, items):
    skip_or_fail(items, "tests/browser", "the browser suite", _missing())


@pytest.fixture(scope="session")
def shots() -> Path:
    d = Path(os.environ.get("PBPF_LAB_SCREENSHOTS", ROOT / "build" / "screenshots"))
    d.mkdir(parents=True, exist_ok=True)
    return d


@pytest.fixture(scope="session")
def lab(tmp_path_factory):
    # The labs as the instructor has them (solutions in), so that Run All runs them through.
    books = [ROOT / "notebooks", ROOT / "instructor" / "pbpf_lab_instructor" / "notebooks"]
    lab = Lab(tmp_path_factory.mktemp("lab"), notebooks=books).start()
    yield lab
    lab.stop()


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    """``pbpf-lab app`` (Voila), one per test module."""
    from ._lab_driver import App

    a = App(tmp_path_factory.mktemp("app")).start()
    yield a
    a.stop()


@pytest.fixture(scope="module")
def playwright():
    """One Playwright per module: its sync API cannot be started twice in one thread, and
    while it runs its event loop is the thread's running loop, which the kernel-side tests
    after the browser modules (the 3D view's coalescing, asyncio.run) must not meet."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        yield p


@pytest.fixture(scope="module")
def browser(playwright):
    b = launch(playwright)
    yield b
    b.close()
