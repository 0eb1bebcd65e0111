"""Time and memory limits for a student's code: a case that runs past them fails, and the
process that ran it (the student's kernel, or the autograder's sandbox) survives.

- **Time**: an interval timer (``SIGALRM``) raises :class:`OverTime` in the main thread when
  the limit passes. :class:`OverTime` derives from :class:`BaseException`, so a student's
  ``except Exception`` does not swallow it. A long call inside C (one huge numpy operation)
  is stopped when it returns to Python; the autograder's sandbox also has a wall clock
  outside the process (``pbpf_lab_instructor.judge``).
- **Memory**: the address space (``RLIMIT_AS``) may grow by at most the budget while the code
  runs; an allocation past it raises :class:`MemoryError` instead of growing the process
  until the machine kills it. Linux only (read from ``/proc/self/status``); elsewhere no
  memory limit is set.

Both are restored when the block ends, so the kernel goes on as before.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

try:  # POSIX only
    import resource
except ImportError:  # pragma: no cover - Windows
    resource = None  # type: ignore[assignment]


class OverTime(BaseException):
    """Raised in the running code when its time limit has passed."""


@dataclass(frozen=True)
class Limits:
    """How long and how much memory one case (or one experiment) may take.

    Attributes
    ----------
    seconds : float
        Wall-clock time, s. Default 20.
    memory_mb : int
        Address space the code may add to the process, MB. Default 1536: far more than any
        right answer needs (the largest, a correlation plane, is 1 MB), far less than the
        machine has.
    """

    seconds: float = 20.0
    memory_mb: int = 1536


def address_space_bytes() -> int | None:
    """The process's address space now (``VmSize``), bytes; None where it cannot be read.

    Examples
    --------
    >>> n = address_space_bytes()
    >>> n is None or n > 0
    True
    """
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


@contextlib.contextmanager
def memory_limit(memory_mb: float | None) -> Iterator[None]:
    """Let the address space grow by at most ``memory_mb`` inside the block (then restore
    the limit as it was); nothing where ``RLIMIT_AS`` or ``/proc`` is missing.
    """
    now = address_space_bytes()
    if resource is None or not memory_mb or now is None or not hasattr(resource, "RLIMIT_AS"):
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    want = now + int(memory_mb * 2**20)
    if hard != resource.RLIM_INFINITY:
        want = min(want, hard)
    if soft != resource.RLIM_INFINITY:
        want = min(want, soft)
    try:
        resource.setrlimit(resource.RLIMIT_AS, (want, hard))
    except (ValueError, OSError):  # pragma: no cover - a platform that refuses
        yield
        return
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _raise_over_time(signum, frame):
    raise OverTime()


@contextlib.contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Raise :class:`OverTime` in the block once ``seconds`` have passed (main thread only;
    elsewhere, or without ``SIGALRM``, no limit). An enclosing limit still holds: the
    shorter of the two applies, and the outer one is re-armed with its time left.

    Examples
    --------
    >>> import time
    >>> try:
    ...     with time_limit(0.05):
    ...         time.sleep(1)
    ... except OverTime:
    ...     print("stopped")
    stopped
    """
    usable = (
        seconds
        and math.isfinite(seconds)
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
    )
    if not usable:
        yield
        return
    assert seconds is not None  # usable says so
    old_handler = signal.signal(signal.SIGALRM, _raise_over_time)
    old_left, _ = signal.getitimer(signal.ITIMER_REAL)
    t0 = time.monotonic()
    mine = float(seconds) if not old_left else min(float(seconds), old_left)
    signal.setitimer(signal.ITIMER_REAL, mine)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        if old_left:
            # The enclosing limit, with what is left of it (at least a tick, so it fires).
            signal.setitimer(signal.ITIMER_REAL, max(old_left - (time.monotonic() - t0), 1e-3))


@contextlib.contextmanager
def limited(limits: Limits) -> Iterator[None]:
    """Both limits at once (see :func:`time_limit` and :func:`memory_limit`)."""
    with memory_limit(limits.memory_mb), time_limit(limits.seconds):
        yield


@contextlib.contextmanager
def guarded(what: str, limits: Limits) -> Iterator[None]:
    """Run a lab's experiment's call of the student's ``what`` within ``limits``; past them,
    raise :class:`~pbpf_lab.errors.LimitError` saying so (the kernel goes on).

    Examples
    --------
    >>> import time
    >>> with guarded("slow", Limits(seconds=0.05)):  # doctest: +ELLIPSIS
    ...     time.sleep(1)
    Traceback (most recent call last):
    ...
    pbpf_lab.errors.LimitError: your slow was stopped: it ran past its time limit of 0.05 s ...
    """
    from ..errors import LimitError

    try:
        with limited(limits):
            yield
    except OverTime:
        raise LimitError(f"your {what} was {over_time_message(limits)}") from None
    except MemoryError:
        raise LimitError(f"your {what} was {over_memory_message(limits)}") from None


def over_time_message(limits: Limits) -> str:
    """What a student reads when a case ran past its time."""
    return f"stopped: it ran past its time limit of {limits.seconds:g} s (an endless loop?)"


def over_memory_message(limits: Limits) -> str:
    """What a student reads when a case asked for more memory than its limit."""
    return (
        f"stopped: it asked for more than its memory limit of {limits.memory_mb} MB "
        "(an array far too large: a unit off by 1000?)"
    )


__all__ = [
    "Limits",
    "OverTime",
    "limited",
    "guarded",
    "memory_limit",
    "time_limit",
    "address_space_bytes",
    "over_time_message",
    "over_memory_message",
]
