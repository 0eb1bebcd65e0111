"""Drive JupyterLab in Debian's Chromium with Playwright: what the browser tests and
``benchmarks/bench_browser.py`` share.

JupyterLab is started the way a student starts it, by ``pbpf-lab lab`` (127.0.0.1, a token,
a working folder of copied notebooks), with two settings a test needs: every cell rendered
(JupyterLab 4 otherwise leaves off-screen cells empty) and no news toast over the menus.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

#: Flags that run Debian's Chromium headless as root on a machine with a closed network.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-dev-shm-usage",
    "--disable-sync",
    "--disable-quic",
]

SETTINGS = {
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {"windowingMode": "none"},
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings": {
        "fetchNews": "false",
        "checkForUpdates": False,
    },
}


def chromium_path() -> str | None:
    """Debian's Chromium (Playwright's own browser download cannot work here)."""
    for p in (shutil.which("chromium"), "/usr/lib/chromium/chromium", "/usr/bin/chromium"):
        if p and Path(p).exists():
            return p
    return None


class Lab:
    """``pbpf-lab lab --no-browser`` in a subprocess; :attr:`base` and :attr:`token` once up."""

    command = ("lab",)
    url_pattern = r"(http://127\.0\.0\.1:(\d+))/lab/tree/\S+\?token=(\w+)"

    def __init__(self, root: Path, env: dict[str, str] | None = None, notebooks=None):
        self.root = Path(root)
        settings = self.root / "settings"
        for name, value in SETTINGS.items():
            f = settings / name
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(json.dumps(value))
        self.folder = self.root / "notebooks"
        if notebooks is not None:
            # A folder of notebooks, or several (a later one's notebook replaces an earlier
            # one's: the instructor's versions of the labs, solutions included, over the
            # student's); pbpf-lab lab keeps a copy already there, as it keeps a student's
            # edits.
            self.folder.mkdir(parents=True, exist_ok=True)
            folders = [notebooks] if isinstance(notebooks, (str, Path)) else list(notebooks)
            for folder in folders:
                for nb in Path(folder).glob("*.ipynb"):
                    shutil.copyfile(nb, self.folder / nb.name)
        self.env = {
            **os.environ,
            "JUPYTERLAB_SETTINGS_DIR": str(settings),
            "JUPYTERLAB_WORKSPACES_DIR": str(self.root / "workspaces"),
            **(env or {}),
        }
        self.proc = None

    def start(self, timeout_s: float = 90.0) -> Lab:
        exe = Path(sys.executable).with_name("pbpf-lab")
        cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "pbpf_lab"]
        self.t0 = time.perf_counter()
        args = [*self.command, "--no-browser"]
        if self.command == ("lab",):
            args += ["--dir", str(self.folder)]
        self.proc = subprocess.Popen(
            [*cmd, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=self.env
        )
        deadline = time.monotonic() + timeout_s
        for line in self.proc.stdout:
            m = re.search(self.url_pattern, line)
            if m:
                self.base, self.port, self.token = m.group(1), int(m.group(2)), m.group(3)
                self.ready_s = time.perf_counter() - self.t0
                return self
            if time.monotonic() > deadline:
                break
        self.stop()
        raise RuntimeError(
            f"pbpf-lab {self.command[0]} did not print its URL: {self.proc.stderr.read()}"
        )

    def url(self, notebook: str) -> str:
        # ?reset: a fresh workspace, with only this notebook open (JupyterLab would reopen
        # the last page's notebooks, and a menu command could act on one of them).
        return f"{self.base}/lab/tree/{notebook}?reset&token={self.token}"

    def api(self, path: str, method: str = "GET"):
        import urllib.request

        req = urllib.request.Request(
            f"{self.base}/api/{path}",
            method=method,
            headers={"Authorization": f"token {self.token}"},
        )
        with urllib.request.urlopen(req, timeout=30) as r:
            body = r.read()
        return json.loads(body) if body else None

    def shutdown_kernels(self) -> None:
        """Stop every kernel (a closed page leaves its kernel running)."""
        for session in self.api("sessions"):
            self.api(f"sessions/{session['id']}", "DELETE")

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.proc.communicate()  # reaps it and closes the pipes


class App(Lab):
    """``pbpf-lab app --no-browser``: the LabApp page, served by Voila."""

    command = ("app",)
    url_pattern = r"(http://127\.0\.0\.1:(\d+))/\?token=(\w+)"

    def url(self, notebook: str | None = None) -> str:
        return f"{self.base}/?token={self.token}"


def open_app(page, app: App, timeout_ms: float = 120_000):
    """Open the app's page (Voila runs a fresh kernel and builds LabApp: slow on a loaded
    machine) and wait for its tabs; the page's console errors are in ``page.console``."""
    page.set_default_timeout(timeout_ms)  # a plan on a loaded two-core machine
    page.console = Console(page)
    page.goto(app.url(), timeout=timeout_ms)
    page.wait_for_selector(".lm-TabBar-tab", timeout=timeout_ms)  # the LabApp is on the page
    return page


def app_tab(page, title: str):
    """Open the app's tab ``title``; its panel (a Playwright locator)."""
    page.click(f".lm-TabBar-tab:has-text('{title}')")
    return page.locator(".widget-tab-contents > .lm-Widget:not(.lm-mod-hidden)").first


def launch(playwright, extra_args=()):
    """Headless Debian Chromium under Playwright (``extra_args``: a fake camera, ...)."""
    return playwright.chromium.launch(
        executable_path=chromium_path(), headless=True, args=[*CHROMIUM_ARGS, *extra_args]
    )


def fake_camera_args(video: Path) -> list[str]:
    """Chromium's fake camera playing ``video`` (a .y4m file, looped). The permission is
    Playwright's to give: a context made with ``permissions=["camera"]`` has it, any other is
    refused (NotAllowedError), as a student who says no."""
    return ["--use-fake-device-for-media-stream", f"--use-file-for-fake-video-capture={video}"]


def write_y4m(path: Path, gray: np.ndarray, frames: int = 2) -> Path:
    """A gray uint8 picture as a still Y4M video (4:2:0) for Chromium's fake camera.

    The luma is in the video range (16-235), which the browser maps back to 0-255: the
    canvas then gives the picture within 1 grey level (measured on a ramp)."""
    h, w = gray.shape
    luma = np.round(16 + gray.astype(float) * (219 / 255)).astype(np.uint8)
    chroma = np.full(2 * ((h + 1) // 2) * ((w + 1) // 2), 128, np.uint8)
    with open(path, "wb") as f:
        f.write(f"YUV4MPEG2 W{w} H{h} F30:1 Ip A1:1 C420jpeg\n".encode("ascii"))
        for _ in range(frames):
            f.write(b"FRAME\n" + luma.tobytes() + chroma.tobytes())
    return Path(path)


def descendants(pid: int) -> list[int]:
    """Every live process under ``pid`` (Linux's /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


def listening(pids) -> set[str]:
    """The local addresses (``host:port``) that ``pids`` listen on over TCP."""
    inodes = set()
    for pid in pids:
        for fd in Path(f"/proc/{pid}/fd").glob("*"):
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    found = set()
    for name in ("tcp", "tcp6"):
        for line in Path("/proc/net", name).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                addr, port = cols[1].rsplit(":", 1)
                raw = bytes.fromhex(addr)
                if name == "tcp":
                    host = ".".join(str(b) for b in reversed(raw))
                else:  # four little-endian words
                    host = ":".join(raw[i : i + 4][::-1].hex() for i in range(0, 16, 4))
                found.add(f"{host}:{int(port, 16)}")
    return found


class Console:
    """The page's console errors and uncaught exceptions, collected as they come."""

    #: Messages that are not the app's: JupyterLab asking a closed network for news, a
    #: favicon, and the like.
    BENIGN = re.compile(
        r"favicon|net::ERR_INTERNET_DISCONNECTED|net::ERR_NAME_NOT_RESOLVED|"
        r"pypi\.org|jupyter\.org/assets|lab/api/news|"
        r"Failed to load resource: the server responded with a status of 404"
    )

    def __init__(self, page):
        self.errors: list[str] = []
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))

    def _console(self, msg) -> None:
        if msg.type == "error" and not self.BENIGN.search(msg.text):
            self.errors.append(msg.text)


#: JupyterLab's modal dialogs (the kernel chooser, a kernel error, a save conflict ...).
DIALOG = ".jp-Dialog"
#: The one dialog a student answers by pressing its default button: "Select Kernel", with
#: the notebook's own kernel offered (JupyterLab asks when a kernel was slow to start).
KERNEL_CHOOSER = re.compile(r"Select Kernel", re.I)
#: The open notebook's panel.
PANEL = ".jp-NotebookPanel:not(.lm-mod-hidden) "


class LabError(AssertionError):
    """The page did not do what the test waited for; the message says what it shows."""


def handle_dialog(page) -> bool:
    """Deal with a JupyterLab dialog at once: the kernel chooser is accepted with the kernel
    it offers, any other dialog fails with its text. True when there was one."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    if page.query_selector(DIALOG) is None:
        return False
    for _ in range(3):  # on a loaded machine the chooser may come back once more
        dialog = page.query_selector(DIALOG)
        if dialog is None:
            return True
        text = " ".join(dialog.inner_text().split())
        offered = page.evaluate(
            f"() => document.querySelector('{DIALOG} select')?.selectedOptions[0]?.text ?? ''"
        )
        if not (KERNEL_CHOOSER.search(text) and offered and "No Kernel" not in offered):
            raise LabError(f"JupyterLab showed a dialog: {text[:300]!r}")
        page.click(f"{DIALOG} .jp-mod-accept", timeout=10_000)
        try:
            page.wait_for_selector(DIALOG, state="detached", timeout=20_000)
            return True
        except PlaywrightTimeout:
            continue
    raise LabError(f"a dialog stayed after three answers: {text[:300]!r}")


def state(page) -> str:
    """What the open notebook shows: the kernel's status and its cells' prompts."""
    return page.evaluate(
        """panel => { const k = document.querySelector(panel + '.jp-Notebook-ExecutionIndicator');
             const p = [...document.querySelectorAll(panel + '.jp-CodeCell .jp-InputPrompt')]
                 .map(e => e.textContent.trim());
             const running = [...document.querySelectorAll(panel + '.jp-CodeCell')]
                 .find(c => /\\[\\*\\]/.test(c.querySelector('.jp-InputPrompt')?.textContent));
             const src = running?.querySelector('.cm-content')?.innerText.split('\\n')[0] ?? '';
             return `kernel: ${k ? (k.getAttribute('title') || '?') : 'no indicator'}; `
                 + `${p.filter(t => /\\[\\d+\\]/.test(t)).length} of ${p.length} cells ran, `
                 + `${p.filter(t => /\\[\\*\\]/.test(t)).length} queued or running`
                 + (src ? ` (running: ${src.slice(0, 80)})` : ''); }""",
        PANEL,
    )


def wait_until(page, predicate: str, arg=None, timeout_ms: float = 60_000, what: str = ""):
    """Wait until the JavaScript ``predicate(arg)`` is truthy and return its value.

    A JupyterLab dialog ends the wait at once (:func:`handle_dialog`: the kernel chooser is
    answered and the wait goes on, any other fails); a timeout raises :class:`LabError`
    saying what the notebook shows (:func:`state`), not only that time ran out."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    js = f"""([arg, dialog]) => {{ if (document.querySelector(dialog)) return {{dialog: 1}};
              const v = ({predicate})(arg); return v ? {{value: v}} : false; }}"""
    deadline = time.monotonic() + timeout_ms / 1000
    while True:
        left_ms = 1000 * (deadline - time.monotonic())
        try:
            if left_ms <= 0:
                raise PlaywrightTimeout("")
            got = page.wait_for_function(js, arg=[arg, DIALOG], timeout=left_ms).json_value()
        except PlaywrightTimeout:
            raise LabError(
                f"{what or 'waited'}: not done after {timeout_ms / 1000:.0f} s; {state(page)}"
            ) from None
        if "dialog" in got:
            handle_dialog(page)
            continue
        return got["value"]


def open_notebook(page, lab: Lab, notebook: str, timeout_ms: float = 60_000) -> None:
    """Open ``notebook`` and wait until its kernel is idle."""
    page.goto(lab.url(notebook))
    wait_until(
        page,
        "() => !!document.querySelector('.jp-Notebook .jp-Cell')",
        None,
        timeout_ms,
        f"open {notebook}",
    )
    wait_kernel_idle(page, timeout_ms)


def wait_kernel_idle(page, timeout_ms: float = 60_000) -> None:
    # The toolbar's kernel indicator names the state in its title ("Kernel status: Idle").
    wait_until(
        page,
        """panel => { const el = document.querySelector(panel + '.jp-Notebook-ExecutionIndicator');
             return el && /Idle/i.test(el.getAttribute('title') || el.dataset.status || ''); }""",
        PANEL,
        timeout_ms,
        "the kernel to be idle",
    )


def _click(page, selector: str, timeout_ms: float = 15_000) -> None:
    # A dialog over the page would hold a click until its timeout: deal with it first.
    handle_dialog(page)
    page.click(selector, timeout=timeout_ms)


def run_all(page, timeout_ms: float = 600_000, stall_ms: float = 240_000) -> float:
    """Run all cells from the Run menu; return the seconds until every cell has run.

    Three tries to start it; then :class:`LabError` with what the page shows. Once started,
    the run may take ``timeout_ms`` in all, but no cell may stay unfinished ``stall_ms``."""
    t0 = time.perf_counter()
    for attempt in range(3):
        try:
            # The command acts on the current notebook: make it current, and wait until the
            # menu item is enabled (disabled while JupyterLab has no current notebook).
            _click(page, PANEL + ".jp-Cell .jp-InputPrompt >> nth=0")
            _click(page, "div.lm-MenuBar-itemLabel:text-is('Run')")
            _click(page, "li[data-command='runmenu:run-all']:not(.lm-mod-disabled)")
            wait_until(  # started: some cell is queued, running or done
                page,
                r"""panel => [...document.querySelectorAll(panel + '.jp-CodeCell .jp-InputPrompt')]
                              .some(e => /\[(\*|\d+)\]/.test(e.textContent))""",
                PANEL,
                15_000,
                "Run All to start",
            )
            break
        except Exception as exc:  # a try that failed: said below if it was the last
            why = exc
            page.screenshot(path=f"/tmp/pbpf-lab-run-all-{attempt}.png")
            page.keyboard.press("Escape")  # a menu left open
            if isinstance(exc, LabError) and "dialog" in str(exc):
                raise  # what the page shows is said; another click would queue the run again
    else:
        raise LabError(f"Run All did not start in 3 tries ({why}); {state(page)}")
    wait_all_ran(page, timeout_ms, stall_ms)
    return time.perf_counter() - t0


ERROR_OUTPUT = ".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr']"


def wait_all_ran(page, timeout_ms: float = 600_000, stall_ms: float = 240_000) -> None:
    """Wait until every code cell of the open notebook shows an execution count, or the run
    stopped at an error (raised, with the error's text). A run that makes no progress for
    ``stall_ms`` (no new cell done: a dead kernel, a lost message) fails then, not at the
    end of ``timeout_ms``."""
    deadline = time.monotonic() + timeout_ms / 1000
    done = -1
    while True:
        left_ms = min(stall_ms, 1000 * (deadline - time.monotonic()))
        got = wait_until(
            page,
            r"""([panel, sel, before]) => {
                 const p = [...document.querySelectorAll(panel + '.jp-CodeCell .jp-InputPrompt')];
                 const n = p.filter(e => /\[\d+\]/.test(e.textContent)).length;
                 if (p.length > 0 && n === p.length) return 'done';
                 const running = p.some(e => /\[\*\]/.test(e.textContent));
                 const err = [...document.querySelectorAll(panel + sel)]
                     .find(e => /Traceback|Error/.test(e.textContent));
                 if (!running && err) return 'error: ' + err.textContent.slice(-400);
                 return n !== before ? 'ran ' + n : false; }""",
            [PANEL, ERROR_OUTPUT, done],
            max(left_ms, 1),
            "Run All to finish (no cell finished in the last "
            f"{min(stall_ms, timeout_ms) / 1000:.0f} s)",
        )
        if got == "done":
            return
        if got.startswith("error: "):
            raise LabError(f"Run All stopped at an error: {got[7:]}")
        done = int(got.split()[1])


def code_cells(page) -> list[dict]:
    """Each code cell of the open notebook: its source, outputs' kinds and images."""
    return page.evaluate(
        """() => [...document.querySelectorAll(
                '.jp-NotebookPanel:not(.lm-mod-hidden) .jp-CodeCell')].map(cell => {
             const out = cell.querySelector('.jp-OutputArea');
             const imgs = [...cell.querySelectorAll('.jp-OutputArea img')];
             return {
               source: cell.querySelector('.jp-InputArea .cm-content')?.innerText ?? '',
               text: out ? out.textContent : '',
               images: imgs.map(i => ({w: i.naturalWidth, h: i.naturalHeight,
                                       shown: i.getBoundingClientRect().width})),
               widgets: cell.querySelectorAll('.jp-OutputArea .jupyter-widgets').length,
               errors: [...cell.querySelectorAll(
                   '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"]')]
                   .filter(e => /Traceback|Error/.test(e.textContent)).length,
               iframes: cell.querySelectorAll('.jp-OutputArea iframe').length,
             }; })"""
    )


def watch_image(page, selector: str) -> None:
    """Start timing: the next change of the ``src`` of the image at ``selector`` is noted."""
    page.evaluate(
        """sel => { const img = document.querySelector(sel);
             window.__changed = null;
             const obs = new MutationObserver(() => {
               window.__changed = performance.now(); obs.disconnect(); });
             obs.observe(img, {attributes: true, attributeFilter: ['src']}); }""",
        selector,
    )


def press_and_time(
    page, handle_selector: str, key: str, image_selector: str, timeout_ms: float = 10_000
) -> float:
    """Milliseconds from a key press on a slider to its image's new picture."""
    watch_image(page, image_selector)
    page.focus(handle_selector)
    t0 = page.evaluate("() => performance.now()")
    page.keyboard.press(key)
    page.wait_for_function("() => window.__changed !== null", timeout=timeout_ms)
    return page.evaluate("() => window.__changed") - t0


def screenshot_notebook(page, path, width: int = 1400, max_height: int = 16000) -> None:
    """The whole open notebook in one picture: the viewport made as tall as the notebook
    (JupyterLab scrolls inside its panel, so a full-page screenshot shows one screen)."""
    height = page.evaluate(
        """() => Math.max(...[...document.querySelectorAll(
                 '.jp-NotebookPanel:not(.lm-mod-hidden) *')].map(e => e.scrollHeight))"""
    )
    old = page.viewport_size
    page.set_viewport_size({"width": width, "height": min(int(height) + 160, max_height)})
    page.evaluate("""() => document.querySelectorAll('.jp-NotebookPanel:not(.lm-mod-hidden) *')
                             .forEach(e => { if (e.scrollTop) e.scrollTop = 0; })""")
    painted(page)
    wait_until(
        page,
        "() => [...document.images].every(i => i.complete)",
        None,
        30_000,
        "the notebook's pictures to load",
    )
    page.screenshot(path=str(path))
    page.set_viewport_size(old)


def painted(page) -> None:
    """Return once the page has painted twice since the call (a re-layout shown)."""
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def canvas_picture(scope, page, until=None, timeout_ms: float = 60_000) -> np.ndarray:
    """The pixels of the 3D view's WebGL canvas in ``scope`` (a frame or an element) as the
    page shows them, once ``until(picture)`` holds (default :func:`is_a_scene`: three.js
    draws over the next animation frames); after ``timeout_ms``, the last picture taken."""
    until = is_a_scene if until is None else until
    canvas = scope.locator("canvas").first
    canvas.wait_for(state="visible", timeout=timeout_ms)
    deadline = time.monotonic() + timeout_ms / 1000
    while True:
        painted(page)
        img = cv2.imdecode(np.frombuffer(canvas.screenshot(), np.uint8), cv2.IMREAD_COLOR)
        if until(img) or time.monotonic() > deadline:
            return img


def is_a_scene(img: np.ndarray) -> bool:
    """Not blank: many colours, and no single colour covers almost all of it."""
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat // 8, axis=0, return_counts=True)
    return len(colours) > 50 and counts.max() < 0.9 * len(flat)


def skip_or_fail(items, folder: str, suite: str, why: str | None) -> None:
    """A suite that cannot run: its tests skipped on a developer's machine, a usage error in
    CI (``CI`` set), where a missing piece is a broken CI, not a reason to pass."""
    import pytest

    if why is None:
        return
    if os.environ.get("CI"):
        raise pytest.UsageError(f"{suite} cannot run in CI: {why}")
    for item in items:
        if folder in str(item.fspath):
            item.add_marker(pytest.mark.skip(reason=why))
