"""The autograder's sandbox: a fresh process that runs a student's solution cells and answers
the cases' calls, and holds no expected answer.

The autograder (``pbpf_lab_instructor.judge``) starts ``python -I -m
pbpf_lab.course.sandbox`` and writes a job to its stdin (a pickle: the autograder trusts
itself): the notebook's setup and solution cells, then the calls, each a
:class:`~pbpf_lab.course.grading.Call` (a probe of this package and the case's inputs) with
its :class:`~pbpf_lab.course.limits.Limits`. The sandbox

1. caps its own resources: address space (the job's ``memory_mb`` beyond what it has after
   its imports), CPU time (the job's time with a margin), files written (64 MB), no core
   dumps; the grader's own packages cannot be imported (``blocked``);
2. runs the cells in one namespace, in order, within ``setup_seconds``, its output thrown
   away;
3. for each call, from ``start``, writes ``{"start": k}``, runs the call on the student's
   function within the case's limits and writes ``{"done": k, "attempt": ...}``, the
   :class:`~pbpf_lab.course.grading.Attempt` with its answer as plain JSON
   (:mod:`pbpf_lab.course.answers`).

Each message is one line of JSON on the channel (the stdout it started with). The student's
code could write there too; the autograder reads the messages strictly in order, so a line
out of place ends the run (its remaining cases are not graded, and the submission is
flagged). A process that dies (killed at its wall clock, its memory, a crash) leaves the
cases it had not answered to a new sandbox.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import sys
from importlib.abc import MetaPathFinder

from .answers import encode
from .grading import Attempt, answer_case
from .limits import OverTime, address_space_bytes, time_limit

try:
    import resource
except ImportError:  # pragma: no cover - Windows: the autograder runs on Linux
    resource = None  # type: ignore[assignment]

#: What the sandbox writes at most to files (bytes): a solution has nothing to write.
MAX_FILE_BYTES = 64 * 2**20


class _Blocked(MetaPathFinder):
    """Refuse to import the grader's packages in the sandbox."""

    def __init__(self, names):
        self.names = tuple(names)

    def find_spec(self, fullname, path=None, target=None):  # noqa: D102 - the finder API
        if fullname.split(".")[0] in self.names:
            raise ImportError(f"{fullname} is the grader's, not for a solution to import")
        return None


def _cap(memory_mb: float, cpu_seconds: float) -> None:
    if resource is None:  # pragma: no cover
        return
    now = address_space_bytes()
    if now is not None and memory_mb:
        cap = now + int(memory_mb * 2**20)
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    cpu = int(cpu_seconds) + 1
    for limit, value in (
        (resource.RLIMIT_CPU, (cpu, cpu + 5)),
        (resource.RLIMIT_FSIZE, (MAX_FILE_BYTES, MAX_FILE_BYTES)),
        (resource.RLIMIT_CORE, (0, 0)),
    ):
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(limit, value)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg} (line {exc.lineno})"
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def run_cells(sources, namespace: dict, seconds: float) -> list[tuple[str, str | None]]:
    """Run each ``(label, code)`` in ``namespace``, in order, all within ``seconds``;
    returns ``(label, error or None)`` per cell. A cell that fails does not stop the next.
    """
    out: list[tuple[str, str | None]] = []
    try:
        with time_limit(seconds):
            for label, code in sources:
                try:
                    exec(compile(code, f"<{label}>", "exec"), namespace)
                    out.append((label, None))
                except OverTime:
                    raise
                except MemoryError:
                    out.append((label, "MemoryError: the cell asked for more than its memory"))
                except BaseException as exc:  # SystemExit too: the cell stops, not the sandbox
                    out.append((label, _one_line(exc)))
    except OverTime:
        out.append(("setup", f"the cells did not finish within {seconds:g} s"))
    return out


def answer_calls(job: dict, namespace: dict, send) -> None:
    """Answer the job's calls from ``job["start"]`` on, sending each attempt."""
    calls = job["calls"]
    for k in range(int(job.get("start", 0)), len(calls)):
        name, call, limits = calls[k]
        send({"start": k})
        fn = namespace.get(name)
        if fn is None:
            attempt = Attempt(
                "raised",
                message=f"there is no function named {name}: its solution cell did not define it",
            )
        else:
            attempt = answer_case(call, fn, limits)
        body = {"kind": attempt.kind, "message": attempt.message}
        if attempt.kind == "answer":
            body["value"] = encode(attempt.value)
        send({"done": k, "attempt": body})


def main() -> int:  # pragma: no cover - runs in the sandbox process (tests drive it)
    """Run the job on stdin (see the module docstring)."""
    job = pickle.load(sys.stdin.buffer)
    channel = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 0)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    sys.stdin = io.TextIOWrapper(io.BytesIO())
    sys.stdout = sys.stderr = io.TextIOWrapper(open(os.devnull, "wb"), write_through=True)

    def send(message: dict) -> None:
        channel.write(json.dumps(message, allow_nan=True) + "\n")
        channel.flush()

    total = float(job["setup_seconds"]) + sum(lim.seconds for _, _, lim in job["calls"])
    _cap(float(job["memory_mb"]), total + 10.0)
    sys.meta_path.insert(0, _Blocked(job.get("blocked", ())))
    namespace = {"__name__": "__main__", "__builtins__": __builtins__}
    setup = run_cells(job["sources"], namespace, float(job["setup_seconds"]))
    send({"ready": True, "setup": setup})
    answer_calls(job, namespace, send)
    send({"end": True})
    channel.close()
    os._exit(0)  # no atexit hook a solution may have registered


if __name__ == "__main__":  # pragma: no cover
    main()
