"""The Hub suite needs JupyterHub (the test extra), configurable-http-proxy (npm: ``.ci/run``
installs it into ``node_modules/``) and, for its browser student, Chromium with Playwright.
Without them it is skipped on a developer's machine and fails in CI (``CI`` set), where a
missing piece is a broken CI, not a reason to pass."""

from __future__ import annotations

import os
import sys
from importlib.util import find_spec
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: browser, course_planted

from browser._lab_driver import chromium_path, skip_or_fail  # noqa: E402

from ._hub import proxy_command  # noqa: E402


def _missing() -> str | None:
    if os.name != "posix" or not Path("/proc/self").exists():
        return "the Hub suite reads Linux's /proc"
    if find_spec("jupyterhub") is None:
        return "JupyterHub is not installed (the test extra)"
    if proxy_command() is None:
        return "configurable-http-proxy is not installed (npm install, as .ci/run does)"
    if chromium_path() is None or find_spec("playwright") is None:
        return "Chromium or Playwright is missing (apt-get install chromium; the test extra)"
    return None


def pytest_collection_modifyitems(config, items):
    skip_or_fail(items, "tests/hub", "the Hub suite", _missing())
