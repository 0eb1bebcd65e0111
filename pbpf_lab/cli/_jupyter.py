"""Start a Jupyter server (JupyterLab or Voilà) for a student: on 127.0.0.1, with a token, on a
free port, and stopped with the command that started it.

The server is a child process: it listens on loopback only (a student's notebook must not be
open to the network), with a fresh random token in the URL. The command waits until the port
accepts connections, prints the URL (and opens a browser unless told not to), then waits
for the server; Ctrl-C, SIGTERM or the command's own death (SIGKILL included: the child asks
the kernel to signal it) stop the server with it.

The token opens terminals, so it never appears on a command line, which every user of a
shared machine can read (``ps``): the server gets it in its environment, and the browser is
opened on a page only the user can read (0600, in Jupyter's runtime folder) that forwards
to the URL, as Jupyter's own ``use_redirect_file`` does. The server is started isolated
(:func:`pbpf_lab._child.module_argv`: ``python -m`` would import a ``tornado.py`` from the
folder the command runs in), and its log is a file without a name, so a kill leaves nothing
in TMPDIR.
"""

from __future__ import annotations

import contextlib
import ctypes
import html
import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .._child import remove_on_death
from ..checks import describe
from ..errors import ServerError, SettingsError
from ..output import printable

HOST = "127.0.0.1"
#: How long a server may take to listen before the command gives up (a cold JupyterLab
#: start takes 2-5 s here; a first run builds caches).
START_TIMEOUT_S = 60.0


def pick_port(port: int | None) -> int:
    """``port`` if it is free on 127.0.0.1, or a free one the system picks when None.

    Raises
    ------
    SettingsError
        A port outside 1-65535.
    ServerError
        ``port`` is taken.
    """
    if port is not None and not 1 <= port <= 65535:
        raise SettingsError(f"--port must be 1-65535, got {describe(port)}")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((HOST, port or 0))
        except OSError:
            raise ServerError(
                f"port {port} on {HOST} is taken; pick another with --port, "
                "or leave --port out for a free one"
            ) from None
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((HOST, port)) == 0


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    # Linux: SIGTERM the server when the command dies, however it dies.
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _terminated(signum, frame):
    # SIGTERM unwinds like Ctrl-C, so the server is stopped by the same finally.
    raise KeyboardInterrupt


def copy_notebooks(folder: str | Path) -> tuple[Path, list[str], list[str]]:
    """Copy the shipped notebooks into ``folder``; a copy already there is never overwritten.

    Returns ``(folder, copied, kept)``: the names copied now and the names left as they were
    because the student's copy differs from the shipped one (an edited notebook).
    """
    from importlib.resources import files

    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ServerError(
            f"cannot make the working folder {printable(folder)}: {exc.strerror or exc}"
        ) from None
    copied, kept = [], []
    from ..checks import read_regular_file
    from ..output import write_bytes

    for src in sorted(files("pbpf_lab.notebooks").iterdir(), key=lambda p: p.name):
        if not src.name.endswith(".ipynb"):
            continue
        dst = folder / src.name
        # The labs ship as the instructor's versions (solutions, hidden tests): a student
        # gets the version nbgrader would release. Other notebooks are copied as they are.
        from ..course.release import student_notebook_bytes

        data = student_notebook_bytes(Path(str(src)))
        if os.path.lexists(dst):
            # The student's copy, read as any file a user names: a FIFO would block for ever.
            mine = read_regular_file(dst, MAX_NOTEBOOK_BYTES, ServerError, "notebook")
            if mine != data:
                kept.append(src.name)
            continue
        try:
            write_bytes(dst, data)
        except OSError as exc:
            raise ServerError(f"cannot write {printable(dst)}: {exc.strerror or exc}") from None
        copied.append(src.name)
    return folder, copied, kept


#: Largest notebook of the student's read back to compare with the shipped one, bytes.
MAX_NOTEBOOK_BYTES = 64 << 20


def _runtime_dir() -> Path:
    # Jupyter's runtime folder (the user's alone), where the server keeps its own files.
    try:
        from jupyter_core.paths import jupyter_runtime_dir

        folder = Path(jupyter_runtime_dir())
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        return folder
    except (ImportError, OSError):
        return Path(tempfile.gettempdir())


_REDIRECT = re.compile(r"pbpf-lab-(\d+)-open\.html$")


def _remove_stale_redirects(folder: Path) -> None:
    # The pages of commands that were killed outright (SIGKILL): theirs to remove, now.
    from ..output import _alive

    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            m = _REDIRECT.match(entry.name)
            if m and not _alive(int(m.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def redirect_page(url: str) -> Path:
    """Write a page that forwards the browser to ``url``, readable by the user alone (0600),
    and return its path: the browser is opened on it, so the token stays off every command
    line. Remove it when the server stops.
    """
    folder = _runtime_dir()
    _remove_stale_redirects(folder)
    page = folder / f"pbpf-lab-{os.getpid()}-open.html"
    text = (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8">'
        f'<meta http-equiv="refresh" content="0;url={html.escape(url)}">'
        "<title>pbpf-lab</title></head>"
        f'<body><a href="{html.escape(url)}">Open the lab</a></body></html>\n'
    )
    with contextlib.suppress(FileNotFoundError):
        page.unlink()
    remove_on_death(page)  # a SIGKILL leaves no token behind either
    fd = os.open(page, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    return page


def _open_browser(url: str) -> Path | None:
    import webbrowser

    try:
        page = redirect_page(url)
    except OSError:
        return None  # no page, no browser: the URL is printed
    webbrowser.open(page.as_uri())
    return page


def _stop_server(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_listening(proc: subprocess.Popen, port: int, log, what: str) -> None:
    t0 = time.monotonic()
    while not _listening(port):
        if proc.poll() is not None:
            log.seek(0)
            lines = log.read().decode("utf-8", "replace").strip().splitlines()
            reason = lines[-1] if lines else f"exit code {proc.returncode}"
            raise ServerError(f"{what} did not start: {reason}")
        if time.monotonic() - t0 > START_TIMEOUT_S:
            raise ServerError(
                f"{what} did not listen on {HOST}:{port} within {START_TIMEOUT_S:.0f} s"
            )
        time.sleep(0.1)


def serve(
    argv: list[str],
    port: int,
    url: str,
    *,
    open_browser: bool,
    what: str,
    env: dict[str, str] | None = None,
    cwd: str | Path | None = None,
) -> int:
    """Run the server ``argv`` until it stops or the command is interrupted; return 0.

    ``url`` is printed once the port accepts connections (the browser, if asked for, is
    opened on :func:`redirect_page`). Raises :class:`ServerError` when the server exits
    before it listens (its last line of stderr is the reason) or takes more than
    :data:`START_TIMEOUT_S`.
    """
    from .._child import child_env

    # The server's log goes to a file without a name, read back only to say why it did not
    # start: its chatter (kernels started, files saved) is not the student's business.
    page = None
    with tempfile.TemporaryFile() as log:
        # Its own session: Ctrl-C reaches the command only, which then stops the server
        # (one path for Ctrl-C, SIGTERM and errors).
        proc = subprocess.Popen(
            argv,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            env=child_env({**os.environ, **(env or {})}),
            cwd=cwd,
            start_new_session=True,
            preexec_fn=_die_with_parent if sys.platform == "linux" else None,
        )
        previous = signal.signal(signal.SIGTERM, _terminated)
        try:
            _wait_listening(proc, port, log, what)
            print(f"{what} is serving on {HOST} only (Ctrl-C stops it):\n  {url}", flush=True)
            if open_browser:
                page = _open_browser(url)
            proc.wait()
            return 0
        except KeyboardInterrupt:
            print(f"{what} stopped.", flush=True)
            return 0
        finally:
            signal.signal(signal.SIGTERM, previous)
            _stop_server(proc)
            if page is not None:
                with contextlib.suppress(OSError):
                    page.unlink()


def new_token() -> str:
    """A fresh random token for the server's URL."""
    return secrets.token_hex(24)


def jupyter_available(module: str, extra_hint: str) -> None:
    """Raise :class:`ServerError` if ``module`` (``jupyterlab``, ``voila``) is not installed."""
    from importlib.util import find_spec

    if find_spec(module) is None:
        raise ServerError(
            f"{module} is not installed in this Python ({sys.executable}); {extra_hint}"
        )


def root_flag() -> list[str]:
    """``--allow-root`` when running as root (Jupyter refuses root without it: containers)."""
    return ["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
