"""Students on the Hub in Chromium: log in, fetch the lab from nbgrader's assignment list, type
their answers into the solution cells, Run All, save, submit, and later fetch the feedback
and open it, as a student does in JupyterLab.

One Playwright and one browser for all of them, each student in a browser context of their
own (their own Hub cookie), one after the other in the calling thread (Playwright's sync API
keeps to one thread), while the other students work through the API in theirs.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from . import _course as course
from ._hub import HubError

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from browser._lab_driver import SETTINGS, launch, wait_all_ran, wait_kernel_idle  # noqa: E402

TIMEOUT_MS = 180_000
#: The feedback is on disk when the list shows its link: this is a short wait.
FEEDBACK_TIMEOUT_MS = 30_000


def write_lab_settings(home: Path) -> None:
    """JupyterLab settings in a student's home: every cell rendered (a test reads them all)
    and no news toast over the menus."""
    for name, value in SETTINGS.items():
        f = home / ".jupyter" / "lab" / "user-settings" / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(json.dumps(value))


def _type(page, editor, text: str, tries: int = 3) -> None:
    """Replace a cell's text by ``text``, typed (as pasted) into its editor; checked in the
    editor, and typed again if a keystroke went astray (a cell still being rendered)."""
    for _ in range(tries):
        editor.click()
        page.keyboard.press("Control+a")
        page.keyboard.insert_text(text)
        shown = editor.evaluate(
            "el => [...el.querySelectorAll('.cm-line')].map(l => l.textContent).join('\\n')"
        )
        if shown == text:
            return
        page.wait_for_timeout(500)
    raise AssertionError(f"could not type into the cell: it shows {shown!r}")


def _wait_saved(hub, user: str, worked: dict) -> int:
    """Wait until the notebook on the server holds what was typed; the code cells that ran."""
    # (Read back through the server: the tab's dirty mark goes before the file is written.)
    deadline = time.monotonic() + 60
    while True:
        try:
            saved = hub.user_api(
                user,
                "GET",
                f"/api/contents/{course.ASSIGNMENT}/{course.LAB}.ipynb?content=1",
            )["content"]
        except HubError as exc:  # read while being written (jupyter_server writes in
            if exc.status != 400 or time.monotonic() > deadline:  # place): again
                raise
            time.sleep(0.5)
            continue
        diff = [
            (course.src(g), course.src(w))
            for g, w in zip(saved["cells"], worked["cells"], strict=True)
            if course.src(g) != course.src(w)
        ]
        if not diff:
            return sum(
                c["cell_type"] == "code" and c.get("execution_count") is not None
                for c in saved["cells"]
            )
        if time.monotonic() > deadline:
            raise AssertionError(
                f"the saved notebook is not what was typed: {diff[0][0]!r} where "
                f"{diff[0][1]!r} was typed ({len(diff)} cells differ)"
            )
        time.sleep(0.5)


class BrowserStudents:
    """Chromium for the ``browser`` students; :meth:`work` in the students' phase,
    :meth:`feedback` after the feedback is released, :meth:`close` at the end."""

    def __init__(self):
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self.browser = launch(self._pw)
        self.pages: dict[str, object] = {}

    def close(self) -> None:
        try:
            self.browser.close()
        finally:
            self._pw.stop()

    def _login(self, hub, s):
        context = self.browser.new_context(viewport={"width": 1400, "height": 1000})
        page = context.new_page()
        page.set_default_timeout(TIMEOUT_MS)
        page.goto(hub.url + "/hub/login")
        page.fill("input[name=username]", s.name)
        page.fill("input[name=password]", hub.password)
        page.click("[type=submit]")
        page.wait_for_url(f"**/user/{s.name}/lab**")
        page.wait_for_selector(".jp-LabShell")
        self.pages[s.name] = page
        return page

    def _assignment_list(self, page):
        page.click("div.lm-MenuBar-itemLabel:text-is('Nbgrader')")
        page.click("li[data-command='nbgrader:open-assignment-list']")
        page.wait_for_selector("#nbgrader-assignment-list")
        return page.locator("#nbgrader-assignment-list")

    def work(self, hub, students) -> None:
        """Each student: fetch, type, Run All, save, submit (through the page)."""
        for s in students:
            try:
                self._work(hub, s)
            except Exception as exc:  # recorded on the student, as the API students' are
                s.error = f"browser: {type(exc).__name__}: {exc}"[:2000]
                shot = hub.root / f"browser-{s.name}.png"
                page = self.pages.get(s.name)
                if page is not None:
                    page.screenshot(path=str(shot))

    def _work(self, hub, s) -> None:
        from ._roundtrip import kernel_pid, memory_mb

        page = self._login(hub, s)
        alist = self._assignment_list(page)
        alist.locator("#released_assignments_list button:text-is('Fetch')").click()
        link = alist.locator("#fetched_assignments_list a.assignment-notebooks-link")
        link.wait_for()
        link.click()
        alist.locator(f"#fetched_assignments_list a:text-is('{course.LAB}')").click()
        page.wait_for_selector(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Cell")
        released = hub.user_api(
            s.name, "GET", f"/api/contents/{course.ASSIGNMENT}/{course.LAB}.ipynb?content=1"
        )["content"]
        worked = course.answer(released, s.kind)
        if len(worked["cells"]) != len(released["cells"]):
            raise ValueError("a browser student only retypes cells (no added cell)")
        panel = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden)")
        # The kernel is up (its status reads idle) before typing, as a student waits.
        wait_kernel_idle(page, TIMEOUT_MS)
        for i, (before, after) in enumerate(zip(released["cells"], worked["cells"], strict=True)):
            if course.src(before) == course.src(after):
                continue
            _type(page, panel.locator(".jp-Cell").nth(i).locator(".cm-content"), course.src(after))
        t0 = time.perf_counter()
        page.click("div.lm-MenuBar-itemLabel:text-is('Run')")
        page.click("li[data-command='runmenu:run-all']:not(.lm-mod-disabled)")
        try:
            wait_all_ran(page, TIMEOUT_MS)
        except AssertionError as stopped:  # Run All stops at a failed check, as for anyone
            s.stopped_at = str(stopped)[-200:]
        s.run_all_s = time.perf_counter() - t0
        sessions = hub.user_api(s.name, "GET", "/api/sessions")
        pid = kernel_pid(hub, sessions[0]["kernel"]["id"]) if sessions else None
        if pid:
            s.kernel_rss_mb, s.kernel_uss_mb = memory_mb(pid)
        page.keyboard.press("Control+s")
        s.cells_run = _wait_saved(hub, s.name, worked)
        page.locator(".lm-TabBar-tab:has-text('Assignments')").click()
        alist.locator("#fetched_assignments_list button:text-is('Submit')").click()
        alist.locator("#submitted_assignments_list .list_item").first.wait_for()
        s.submitted = True

    def feedback(self, hub, students) -> None:
        """Each student fetches the feedback from the assignment list and opens it."""
        for s in students:
            page = self.pages.get(s.name)
            if page is None or not s.submitted:
                continue
            try:
                alist = page.locator("#nbgrader-assignment-list")
                alist.locator("#refresh_assignments_list").click()
                button = alist.locator(
                    "#submitted_assignments_list button:text-is('Fetch Feedback')"
                )
                button.first.click()
                view = alist.locator("#submitted_assignments_list a:has-text('view feedback')")
                view.first.wait_for(timeout=FEEDBACK_TIMEOUT_MS)
                found = sorted(
                    hub.home(s.name).glob(f"{course.ASSIGNMENT}/feedback/*/{course.LAB}.html")
                )
                s.feedback = found[-1].read_text(errors="replace") if found else ""
            except Exception as exc:
                s.error += f"\nbrowser feedback: {type(exc).__name__}: {exc}"[:2000]
                page.screenshot(path=str(hub.root / f"browser-{s.name}-feedback.png"))
                (hub.root / f"browser-{s.name}-feedback.html").write_text(
                    page.locator("#submitted_assignments_list").inner_html()
                )
