"""A live meshcat server for the 3D view, on 127.0.0.1 only, that cannot outlive its kernel.

meshcat 0.3.2 as shipped (measured, docs/viewer.md): its HTTP/websocket server listens on all
interfaces; it runs in its own session, so it survives its parent when that is killed hard
(nbval orphans it) and every new one drifts to the next port; ``Visualizer.close()`` raises
``AttributeError``; its server's stderr is a pipe nobody reads. Here:

- the server is :mod:`pbpf_lab.viewer._server`: meshcat's bridge with its listen pinned to
  127.0.0.1 (the ZeroMQ socket already is), started with its own process group;
- the URLs are the ones the server prints (the port drifts when one is taken: never assume
  7000);
- :meth:`LiveServer.close` closes the server's stdin (it stops on EOF), then terminates its
  process group, then kills it; the same runs from a ``weakref.finalize`` when the object is
  collected or the interpreter exits, and if the kernel dies hard the server sees its stdin
  close and stops by itself;
- the ZeroMQ socket has timeouts, so a dead server raises :class:`~pbpf_lab.errors.ServerError`
  instead of hanging the kernel.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path

import meshcat
import zmq
from meshcat.visualizer import ViewerWindow

from ..errors import ServerError

SERVER_SCRIPT = Path(__file__).with_name("_server.py")
#: Address the server listens on.
HOST = "127.0.0.1"


def _read_urls(proc: subprocess.Popen, timeout_s: float) -> tuple[str, str]:
    # readline() alone could block for ever on a server that hangs before printing.
    lines: list[str] = []
    buf = b""
    deadline = time.monotonic() + timeout_s
    out = proc.stdout
    if out is None:
        raise ServerError("the meshcat server was started without a pipe for its output")
    with selectors.DefaultSelector() as sel:
        sel.register(out, selectors.EVENT_READ)
        while len(lines) < 2:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ServerError(f"the meshcat server did not start within {timeout_s:g} s")
            if not sel.select(left):
                continue
            chunk = os.read(out.fileno(), 4096)
            if not chunk:
                raise ServerError("the meshcat server exited before it started")
            buf += chunk
            *done, buf = buf.split(b"\n")
            lines += [d.decode("utf-8", "replace").strip() for d in done if d.strip()]
    urls = dict(line.split("=", 1) for line in lines[:2] if "=" in line)
    if set(urls) != {"zmq_url", "web_url"}:
        raise ServerError(f"unexpected output from the meshcat server: {lines[:2]!r}")
    return urls["zmq_url"], urls["web_url"]


def _stop(proc: subprocess.Popen, log, grace_s: float = 3.0) -> None:
    # Module-level, and given only what it needs, so weakref.finalize keeps no viewer alive.
    if proc.poll() is None:
        try:
            _close(proc.stdin)  # the server stops by itself on EOF ...
            proc.wait(timeout=grace_s)
        except (OSError, subprocess.TimeoutExpired):
            pass
    for sig in (signal.SIGTERM, getattr(signal, "SIGKILL", signal.SIGTERM)):
        if proc.poll() is not None:
            break
        try:  # ... else its whole group is ended, then killed
            if hasattr(os, "killpg"):
                os.killpg(proc.pid, sig)
            else:
                proc.terminate()
        except (ProcessLookupError, PermissionError):
            break
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            pass
    for f in (proc.stdin, proc.stdout, log):
        _close(f)


def _close(f) -> None:
    if f is not None:
        with contextlib.suppress(OSError):
            f.close()


class _Window(ViewerWindow):
    # meshcat's window without its print() and with timeouts on the socket.
    def __init__(self, zmq_url: str, web_url: str, timeout_s: float):
        self.server_proc = None
        self.zmq_url, self.web_url, self.timeout_ms = zmq_url, web_url, int(timeout_s * 1000)
        self.connect_zmq()

    def connect_zmq(self):
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(self.zmq_url)

    def send(self, command):
        try:
            return super().send(command)
        except zmq.ZMQError as exc:
            raise ServerError(
                f"the meshcat server at {self.zmq_url} did not answer: {exc}"
            ) from None

    def close(self):
        self.zmq_socket.close(linger=0)


class LiveServer:
    """A meshcat server on 127.0.0.1 and a ``meshcat.Visualizer`` connected to it.

    Parameters
    ----------
    timeout_s : float
        How long to wait for the server to start, and for each answer, s. Default 10.

    Attributes
    ----------
    url : str
        The page to open, ``http://127.0.0.1:<port>/static/``.
    zmq_url : str
    visualizer : meshcat.Visualizer
    pid : int
        The server's process id (also its process group's).

    Raises
    ------
    ServerError
        The server did not start (its stderr is in the message).

    Examples
    --------
    Not run here (it starts a process)::

        with LiveServer() as server:
            server.visualizer["box"].set_object(meshcat.geometry.Box([0.1, 0.1, 0.1]))
            print(server.url)
    """

    def __init__(self, timeout_s: float = 10.0):
        env = dict(os.environ)
        # Find meshcat where this process found it (meshcat's own launcher does the same).
        site = str(Path(meshcat.__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH")) if p)
        log = tempfile.TemporaryFile()
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-u", str(SERVER_SCRIPT)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            env=env,
            start_new_session=True,
        )
        self._finalizer = weakref.finalize(self, _stop, proc, log)
        try:
            self.zmq_url, self.url = _read_urls(proc, timeout_s)
        except ServerError as exc:
            proc.kill()  # it said nothing useful in time: read why, then stop
            proc.wait()
            message = f"{exc}: {_tail(log)}"
            self._finalizer()
            raise ServerError(message) from None
        self.start_seconds = time.perf_counter() - t0
        self.pid = proc.pid
        self._proc, self._log = proc, log
        self.visualizer = meshcat.Visualizer(window=_Window(self.zmq_url, self.url, timeout_s))

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._proc.poll() is None

    def close(self) -> None:
        """Stop the server and its process group; safe to call twice."""
        try:
            self.visualizer.window.close()
        except zmq.ZMQError:
            pass
        self._finalizer()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _tail(log, n: int = 2000) -> str:
    try:
        log.seek(0)
        text = log.read().decode("utf-8", "replace")
    except (OSError, ValueError):
        return "no output"
    return text[-n:].strip() or "no output"
