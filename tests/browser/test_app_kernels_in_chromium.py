"""``pbpf-lab app`` over many page loads, offline: one kernel per open page, none left behind,
nothing asked of another host, and a quiet console.

Voilà starts a kernel for every page load. Its page asks for the kernel's shutdown when it
goes, which Voilà refused (no ``_xsrf`` cookie), and 11 reloads left 11 kernels (3 GB);
its template asked jsdelivr for FontAwesome. :mod:`pbpf_lab.cli._voila` fixes both; here
Chromium reloads the page 20 times with every request off 127.0.0.1 refused.
"""

from __future__ import annotations

import re
import secrets
import subprocess
import sys
import time
from importlib.resources import files
from pathlib import Path
from urllib.parse import urlparse

import pytest

from pbpf_lab.cli._jupyter import _listening, pick_port

from ._lab_driver import App, descendants, open_app

LOADS = 20


def _kernels(pid: int) -> list[int]:
    out = []
    for p in descendants(pid):
        try:
            cmd = Path(f"/proc/{p}/cmdline").read_bytes()
        except OSError:
            continue
        if b"ipykernel" in cmd:
            out.append(p)
    return out


def _wait_kernels(pid: int, at_most: int, timeout_s: float) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while len(k := _kernels(pid)) > at_most and time.monotonic() < deadline:
        time.sleep(0.2)
    return k


class Offline:
    """Every request of a browser context to a host other than 127.0.0.1 refused, and kept."""

    def __init__(self, context):
        self.refused: list[str] = []
        context.route("**/*", self._route)

    def _route(self, route):
        url = route.request.url
        if urlparse(url).hostname == "127.0.0.1" or url.startswith(("data:", "blob:")):
            route.continue_()
        else:
            self.refused.append(url)
            route.abort("internetdisconnected")


class Warnings:
    """The page's console warnings and errors, and its uncaught exceptions."""

    def __init__(self, page):
        self.lines: list[str] = []
        page.on(
            "console",
            lambda m: m.type in ("warning", "error") and self.lines.append(f"{m.type}: {m.text}"),
        )
        page.on("pageerror", lambda exc: self.lines.append(f"pageerror: {exc}"))


@pytest.fixture(scope="module")
def loaded(app, browser):
    """The app's page loaded :data:`LOADS` times in one tab, offline; the kernels counted
    after each load."""
    context = browser.new_context(viewport={"width": 1400, "height": 1100})
    offline = Offline(context)
    page = context.new_page()
    warnings = Warnings(page)
    counts, seconds = [], []
    for i in range(LOADS):
        t0 = time.perf_counter()
        if i == 0:
            open_app(page, app)
        else:
            page.reload(timeout=120_000)  # the page's beforeunload runs, as on F5
            page.wait_for_selector(".lm-TabBar-tab", timeout=120_000)
        seconds.append(time.perf_counter() - t0)
        counts.append(len(_kernels(app.proc.pid)))
    notes = page.evaluate("() => window.pbpfLab.sharedVersionNotes")
    yield {
        "app": app,
        "page": page,
        "offline": offline,
        "warnings": warnings,
        "counts": counts,
        "seconds": seconds,
        "notes": notes,
    }
    context.close()


def test_after_20_page_loads_one_kernel_is_alive_and_none_once_the_page_goes(loaded):
    app, page = loaded["app"], loaded["page"]
    # The shutdown of the page before is asked as the page goes, and done while the next
    # one loads: at most the new page's kernel and the last one's, still stopping.
    assert max(loaded["counts"]) <= 2, loaded["counts"]
    assert len(_wait_kernels(app.proc.pid, 1, 30)) == 1
    page.close(run_before_unload=True)  # the tab closed: its kernel goes with it
    assert _wait_kernels(app.proc.pid, 0, 30) == []


def test_the_page_asks_no_other_host_for_anything(loaded):
    assert loaded["offline"].refused == []


def test_the_console_has_no_warning_and_the_version_notes_are_same_major(loaded):
    assert loaded["warnings"].lines == [], "\n".join(loaded["warnings"].lines)
    for note in loaded["notes"]:  # what was kept off the console: same major versions only
        versions = re.findall(r"\^?(\d+)\.\d+\.\d+", note)
        assert len(versions) == 2 and versions[0] == versions[1], note


def test_a_kernel_whose_page_died_is_culled_and_a_connected_one_kept(browser, tmp_path):
    # A tab that dies sends nothing; Voilà as `pbpf-lab app` runs it, with the culler's
    # times shortened, shuts the orphan down and keeps the open page's kernel.
    from pbpf_lab.cli.app import EXTENSIONS

    port, token = pick_port(None), secrets.token_hex(16)
    nb = Path(str(files("pbpf_lab.notebooks") / "app.ipynb"))
    argv = [
        sys.executable,
        "-m",
        "pbpf_lab.cli._voila",
        str(nb),
        "--no-browser",
        f"--port={port}",
        "--Voila.ip=127.0.0.1",
        f"--Voila.token={token}",
        *(f"--VoilaConfiguration.extension_allowlist={e}" for e in EXTENSIONS),
        "--MappingKernelManager.cull_idle_timeout=6",
        "--MappingKernelManager.cull_interval=1",
    ]
    log = open(tmp_path / "voila.log", "wb")
    proc = subprocess.Popen(argv, cwd=nb.parent, stdout=log, stderr=subprocess.STDOUT)
    app = App(tmp_path)
    app.proc, app.base, app.token = proc, f"http://127.0.0.1:{port}", token
    try:
        deadline = time.monotonic() + 60
        while not _listening(port) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        kept = open_app(browser.new_page(), app)
        dying = open_app(browser.new_page(), app)
        assert len(_kernels(proc.pid)) == 2
        dying.close()  # no beforeunload: as a crashed tab
        assert len(_wait_kernels(proc.pid, 1, 30)) == 1
        time.sleep(8)  # past the idle time again: the connected page's kernel stays
        assert len(_kernels(proc.pid)) == 1
        assert "9 of 9 found" in kept.inner_text("body")
        kept.close()
    finally:
        app.stop()
        log.close()
    text = (tmp_path / "voila.log").read_text(errors="replace")
    assert re.search(r"Culling '\w+' kernel .* with 0 connections", text), text[-2000:]
    assert "403 POST" not in text
