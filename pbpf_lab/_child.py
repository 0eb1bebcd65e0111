"""Python child processes that run no code from the current folder, and die with their parent.

``python -c CODE`` and ``python -m MODULE`` put the current folder first on ``sys.path``: a
``numpy.py`` or ``resource.py`` beside the user's image (or in a lab's notebook folder) was
imported and run by the child that decodes AVIF. Every Python child the package starts goes
through :func:`python_argv`: ``python -I`` (isolated: no current folder, no ``PYTHON*``
variables, no user site), with the parent's own import path handed over whole, less the
current folder and relative entries, so the child finds the same packages and nothing else.

:func:`remove_on_death` hands a path to a reaper child, which removes it if this process dies
first, however it dies (a folder staged for results, a page with a token).

The child's prelude also makes it die with its parent (``PR_SET_PDEATHSIG`` on Linux, so a
decoder whose command was killed does not run on), and, given a memory budget, limits its
address space to what it holds after start-up plus the budget, within any hard limit the
parent already has (``ulimit -v``). The caller checks the child's answer: its exit code and
what it wrote, never taken on trust.

Not the paper's: a guard of the command line and the decoders.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import json
import os
import signal
import sys

#: The environment variable that carries the import path to the child (the command line
#: of a process is public; its environment is not, and this is no secret anyway).
PATH_VARIABLE = "PBPF_LAB_CHILD_PATH"

# Runs first in every child: the import path, death with the parent, the memory budget.
# argv: the budget in bytes (0: none), the parent's pid and the signal the child gets when
# the parent dies come first and are removed.
_PRELUDE = """
import os, sys
sys.path[:] = __import__("json").loads(os.environ.pop("PBPF_LAB_CHILD_PATH", "[]")) or sys.path
_budget, _parent, _death = (int(sys.argv.pop(1)) for _ in range(3))
if sys.platform == "linux":
    try:
        __import__("ctypes").CDLL(None).prctl(1, _death)  # PR_SET_PDEATHSIG
    except Exception:
        pass
if _parent and os.getppid() != _parent:
    os._exit(70)  # the parent died before the request took hold
if _budget:
    try:
        import resource
        with open("/proc/self/statm") as _fh:
            _held = int(_fh.read().split()[0]) * resource.getpagesize()
        _soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
        _want = _held + _budget
        if _hard != resource.RLIM_INFINITY:
            _want = min(_want, _hard)
        resource.setrlimit(resource.RLIMIT_AS, (_want, _hard))
    except (ImportError, OSError, ValueError):
        pass  # no /proc (not Linux): bounded in time only
"""


def import_path() -> list[str]:
    """``sys.path`` of this process less what names the current folder: ``""``, relative
    entries, and the current folder itself.
    """
    try:
        here = os.path.realpath(os.getcwd())
    except OSError:  # the current folder was removed
        here = None
    return [
        p
        for p in sys.path
        if isinstance(p, str) and os.path.isabs(p) and os.path.realpath(p) != here
    ]


def python_argv(
    code: str, *args: str, memory_bytes: int = 0, death_signal: int = signal.SIGKILL
) -> list[str]:
    """The command line of an isolated Python child running ``code`` with ``args`` in its
    ``sys.argv[1:]``; pass :func:`child_env` as its environment.

    ``memory_bytes`` > 0 limits the child's address space to what it holds after start-up
    plus that many bytes (Linux). ``death_signal`` is what the child gets when this
    process dies (Linux): SIGKILL, or SIGTERM for a server that should stop its own
    children first.

    Examples
    --------
    >>> python_argv("print(1)")[1]
    '-I'
    """
    return [
        sys.executable,
        "-I",
        "-c",
        _PRELUDE + code,
        str(int(memory_bytes)),
        str(os.getpid() if death_signal else 0),  # 0: a child meant to outlive this one
        str(int(death_signal)),
        *args,
    ]


def module_argv(module: str, *args: str, death_signal: int = signal.SIGTERM) -> list[str]:
    """:func:`python_argv` for ``python -m module args``, without the current folder (by
    default SIGTERM'd when this process dies: a server stops its kernels then).
    """
    code = (
        f"import runpy\nsys.argv[0] = {module!r}\n"
        f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
    )
    return python_argv(code, *args, death_signal=death_signal)


def child_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a child started with :func:`python_argv`: this process's (or
    ``env``) with the import path added.
    """
    out = dict(os.environ if env is None else env)
    out[PATH_VARIABLE] = json.dumps(import_path())
    return out


# The reaper: a child that outlives this process by a moment. It reads "+HEX" (remove this
# path, a folder with its contents), "~HEX" (remove this folder if empty), "-HEX" (forget
# it) lines, HEX the path's bytes; at end of input, this process's death included, it
# removes what is still registered: the folders staged under SIGKILL go with the process.
_REAPER = """
import os, shutil
whole, empty = {}, {}
for line in sys.stdin.buffer:
    sign, path = line[:1], bytes.fromhex(line[1:].strip().decode("ascii"))
    whole.pop(path, None), empty.pop(path, None)
    if sign == b"+":
        whole[path] = True
    elif sign == b"~":
        empty[path] = True
for path in whole:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            os.unlink(path)
        except OSError:
            pass
for path in reversed(list(empty)):
    try:
        os.rmdir(path)
    except OSError:
        pass
"""


@functools.lru_cache(maxsize=1)
def _reaper(pid: int):
    # One per process (pid: a forked child gets its own); None where it cannot start.
    import subprocess

    try:
        proc = subprocess.Popen(
            python_argv(_REAPER, death_signal=0),
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=child_env(),
            start_new_session=True,  # a kill of the command's process group spares it
        )
    except OSError:
        return None
    atexit.register(_close_reaper, proc)
    return proc


def _close_reaper(proc) -> None:
    # A normal exit: the reaper reads the end of its input, removes nothing left, and ends.
    with contextlib.suppress(OSError, ValueError):
        proc.stdin.close()
    with contextlib.suppress(Exception):
        proc.wait(5)


def _tell(sign: str, path: str | os.PathLike) -> None:
    proc = _reaper(os.getpid())
    if proc is None or proc.stdin is None:
        return
    try:
        where = os.fsencode(os.path.abspath(path))  # the reaper's folder is not ours
        proc.stdin.write(f"{sign}{where.hex()}\n".encode("ascii"))
        proc.stdin.flush()
    except (OSError, ValueError):
        pass  # the reaper is gone: the next write beside the path removes it instead


def remove_on_death(path: str | os.PathLike, *, only_if_empty: bool = False) -> None:
    """Have ``path`` removed (a folder with its contents, or only if empty) if this process
    dies before :func:`forget` is called for it, SIGKILL included.
    """
    _tell("~" if only_if_empty else "+", path)


def forget(path: str | os.PathLike) -> None:
    """Undo :func:`remove_on_death` for ``path``."""
    _tell("-", path)
