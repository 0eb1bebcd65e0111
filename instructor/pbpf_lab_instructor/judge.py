"""Run a student's solution cells in a sandbox process and collect the attempts at each case.

The autograder's side of :mod:`pbpf_lab.course.sandbox`. The expected answers never leave
this process: the sandbox gets the cells and the cases' calls (inputs and a probe), and
sends back, case by case, what the student's function returned (plain JSON, decoded by
:func:`pbpf_lab.course.answers.decode`, never unpickled). The judges then run here.

Each case has its time and memory limit inside the sandbox; here, a wall clock per case
(its limit plus :data:`GRACE_S`) stops a sandbox that no longer answers (a loop inside C, a
solution that catches the timer). A sandbox that dies or is stopped loses the case it was
running (``"lost"`` when it died on its own, a timeout when it was stopped) and a new one
answers the cases after it, so one runaway case costs only itself.

The solution's code can write to the channel (it is a file descriptor of its process). A
forged answer is no more than an answer the function could have returned; a message out of
order ends the run, and every case of the notebook is then left to the instructor
("could not be graded": the submission is flagged).
"""

from __future__ import annotations

import json
import os
import pickle
import select
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

from pbpf_lab.course.answers import Unreadable, decode
from pbpf_lab.course.grading import Attempt, Call
from pbpf_lab.course.limits import Limits, over_time_message

#: Seconds a sandbox gets beyond a case's own limit before it is stopped from outside.
GRACE_S = 5.0
#: The grader's packages, which a solution cannot import in the sandbox.
BLOCKED = ("pbpf_lab_instructor", "nbgrader")
#: Environment variables the sandbox keeps (nothing else: no tokens of the hub's).
KEPT_ENV = ("PATH", "LANG", "LC_ALL", "PBPF_LAB_TEST_MODE", "NUMBA_CACHE_DIR", "TMPDIR")


@dataclass(frozen=True)
class SandboxSettings:
    """How the sandbox runs.

    Attributes
    ----------
    setup_seconds : float
        Time for the setup and solution cells together, s. Default 60 (the imports take
        2-4 s).
    memory_mb : int
        Address space the sandbox may add after its imports, MB. Default 3072: each case
        has its own, smaller limit (:class:`~pbpf_lab.course.limits.Limits`) within it.
    python : str
        The interpreter (default: this one, so the sandbox has the same ``pbpf_lab``).
    """

    setup_seconds: float = 60.0
    memory_mb: int = 3072
    python: str = sys.executable


@dataclass
class SandboxRun:
    """What the sandbox made of a notebook's cells and calls.

    Attributes
    ----------
    setup : list of (label, error or None)
        Each cell run before the cases, and the error it raised.
    attempts : list of Attempt
        One per call, in order.
    events : list of str
        What went wrong with the sandbox itself (a death, a stop, a line out of place):
        for the instructor.
    tampered : bool
        Whether the channel carried a message out of place (written by the solution).
    """

    setup: list = field(default_factory=list)
    attempts: list = field(default_factory=list)
    events: list = field(default_factory=list)
    tampered: bool = False


def _env(home: str) -> dict[str, str]:
    env = {k: os.environ[k] for k in KEPT_ENV if k in os.environ}
    env.update(
        HOME=home,
        MPLBACKEND="Agg",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        PYTHONDONTWRITEBYTECODE="1",
    )
    return env


class _Channel:
    """The sandbox's messages, one JSON line each, read with a deadline."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc
        self.buffer = b""
        self.closed = False

    def read(self, deadline: float) -> dict | None:
        """The next message, or None when the sandbox ended or the deadline passed."""
        fd = self.proc.stdout.fileno()
        while b"\n" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([fd], [], [], left)
            if not ready:
                return None
            chunk = os.read(fd, 1 << 20)
            if not chunk:  # the sandbox ended: wait for it, so that its end can be told
                self.closed = True
                try:
                    self.proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    pass
                return None
            self.buffer += chunk
            if len(self.buffer) > 80 * 2**20:
                raise Unreadable("a message of more than 80 MB")
        line, self.buffer = self.buffer.split(b"\n", 1)
        try:
            message = json.loads(line)
        except ValueError:
            raise Unreadable("a line that is not JSON") from None
        if not isinstance(message, dict):
            raise Unreadable("a message that is not an object")
        return message


def _stop(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()
    proc.stdout.close()


def _attempt(body) -> Attempt:
    if not isinstance(body, dict):
        raise Unreadable("an attempt that is not an object")
    kind, message = body.get("kind"), body.get("message", "")
    kinds = ("answer", "not_written", "raised", "over_time", "over_memory", "unreadable")
    if kind not in kinds or not isinstance(message, str):
        raise Unreadable("an attempt of an unknown kind")
    if kind == "answer":
        text = body.get("value")
        if not isinstance(text, str):
            raise Unreadable("an answer without a value")
        try:
            return Attempt("answer", decode(text))
        except Unreadable as exc:
            return Attempt("unreadable", message=f"the answer is {exc}")
    return Attempt(kind, message=message[:2000])


def _died(proc: subprocess.Popen) -> str:
    code = proc.poll()
    if code is None:
        return "it stopped answering"
    if code < 0:
        name = signal.Signals(-code).name
        why = {
            "SIGKILL": "killed (out of memory, or its CPU time)",
            "SIGXCPU": "past its CPU time",
            "SIGSEGV": "crashed",
            "SIGABRT": "aborted",
        }.get(name, "stopped")
        return f"the process running it was {why} ({name})"
    return f"the process running it exited (code {code})"


def run_sandbox(
    sources: list[tuple[str, str]],
    calls: list[tuple[str, Call, Limits]],
    settings: SandboxSettings | None = None,
) -> SandboxRun:
    """Run ``sources`` (``(label, code)``, in order) in a sandbox, then answer every call
    (``(function name, Call, Limits)``); see the module docstring.
    """
    settings = settings or SandboxSettings()
    run = SandboxRun(attempts=[None] * len(calls))
    start = 0
    first = True
    while start < len(calls) or first:
        start = _one_sandbox(sources, calls, start, settings, run, first)
        first = False
        if run.tampered:
            break
    for k, a in enumerate(run.attempts):
        if run.tampered:
            # Whatever came over a channel the solution wrote to is not trusted: the
            # instructor grades it by hand.
            why = "the solution wrote to the grader's channel"
            run.attempts[k] = Attempt("lost", message=f"could not be graded: {why}")
        elif a is None:
            run.attempts[k] = Attempt("lost", message="could not be graded: lost")
    return run


def _one_sandbox(sources, calls, start, settings, run, first) -> int:
    """One sandbox process from call ``start``; returns the first call still to answer."""
    with tempfile.TemporaryDirectory(prefix="pbpf-sandbox-") as home:
        job = {
            "sources": sources,
            "calls": calls,
            "start": start,
            "setup_seconds": settings.setup_seconds,
            "memory_mb": settings.memory_mb,
            "blocked": BLOCKED,
        }
        proc = subprocess.Popen(
            [settings.python, "-I", "-m", "pbpf_lab.course.sandbox"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            cwd=home,
            env=_env(home),
            start_new_session=True,
        )
        try:
            proc.stdin.write(pickle.dumps(job))
            proc.stdin.close()
        except BrokenPipeError:
            pass
        try:
            return _follow(proc, calls, start, settings, run, first)
        finally:
            _stop(proc)


def _follow(proc, calls, start, settings, run, first) -> int:  # noqa: C901 - the protocol
    channel = _Channel(proc)
    try:
        ready = channel.read(time.monotonic() + settings.setup_seconds + 30.0)
        if ready is None or not ready.get("ready"):
            if ready is not None:
                raise Unreadable("a message before the sandbox was ready")
            why = _died(proc) if proc.poll() is not None else "its cells did not finish"
            run.events.append(f"the solution cells could not run: {why}")
            if first:
                run.setup = [("setup", f"could not run: {why}")]
            for k in range(start, len(calls)):
                run.attempts[k] = Attempt("lost", message=f"could not be graded: {why}")
            return len(calls)
        if first:
            run.setup = [tuple(x) for x in ready.get("setup", [])]
        for k in range(start, len(calls)):
            limits = calls[k][2]
            msg = channel.read(time.monotonic() + 10.0)
            if msg is None:
                why = _died(proc)
                run.events.append(f"case {k}: {why}")
                run.attempts[k] = Attempt("lost", message=f"could not be graded: {why}")
                return k + 1
            if msg.get("start") != k:
                raise Unreadable(f"expected case {k} to start")
            msg = channel.read(time.monotonic() + limits.seconds + GRACE_S)
            if msg is None:
                stopped = not channel.closed and proc.poll() is None
                why = over_time_message(limits) if stopped else _died(proc)
                run.events.append(f"case {k}: {why}")
                if stopped:
                    run.attempts[k] = Attempt("over_time", message=why)
                else:
                    run.attempts[k] = Attempt("lost", message=f"could not be graded: {why}")
                return k + 1
            if msg.get("done") != k or set(msg) != {"done", "attempt"}:
                raise Unreadable(f"expected case {k}'s answer")
            run.attempts[k] = _attempt(msg["attempt"])
        end = channel.read(time.monotonic() + 10.0)
        if end is not None and end != {"end": True}:
            raise Unreadable("a message after the last case")
        return len(calls)
    except Unreadable as exc:
        run.tampered = True
        run.events.append(f"the sandbox's channel carried {exc}: written by the solution?")
        return len(calls)
