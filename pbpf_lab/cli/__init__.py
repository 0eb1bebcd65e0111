"""The ``pbpf-lab`` command: every stage of the method, headless.

Each subcommand lives in its own module of this package with ``add_arguments(parser)`` and
``run(args) -> int``; heavy imports happen inside ``run`` so ``pbpf-lab --help`` stays fast.
A user's mistake (any :class:`~pbpf_lab.errors.PbpfLabError`) becomes one line on stderr and
exit code 2; Ctrl-C exits with 130 and a closed pipe with 141, both without a traceback.

Ctrl-C is counted as well as raised (:class:`Interrupts`): Python raises KeyboardInterrupt
wherever the main thread is, and inside a finalizer (a ``__del__`` while a figure is drawn)
it is printed as "Exception ignored" and swallowed, so a command went on to exit 0. Commands
call ``args.check_interrupt()`` at their checkpoints (each run, each figure, before results
move into place), and the exit code is 130 whenever Ctrl-C was pressed (except for the
servers, :data:`STOPPED_BY_CTRL_C`, which Ctrl-C ends normally). SIGTERM and SIGHUP (a
closed terminal) unwind the same way, so a pool's workers and a half-written output go
with the command; they exit with 143 and 129.

Whatever the command meets, stderr gets one line: argparse's usage errors are one line
(``--help`` has the rest), control characters in a message are escaped, the libraries'
log records and warnings (matplotlib's "created a temporary cache directory", ...) are not
printed, and a stdout that cannot take the text (``/dev/full``, an ASCII-only terminal)
is said in that line, not in a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import io
import logging
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence

from .. import __version__
from ..errors import PbpfLabError

#: Subcommand name -> one-line help. Each has a module ``pbpf_lab.cli.<name>``.
COMMANDS = {
    "detect": "find the circular obstacles in an image (GMF correlation)",
    "calibrate": "measure the camera's lens from checkerboard photos; print the board, markers",
    "plan": "plan a path among obstacles with the pseudo-bacterial potential field",
    "reproduce": "rerun the paper's Table 2 on the six bundled maps",
    "run": "image -> obstacles -> path -> motion commands, with a report",
    "demo": "the whole pipeline on bundled map0 with its Table 2 mission",
    "drive": "drive a robot to a goal, the camera correcting every leg (simulated by default)",
    "lab": "open the notebooks in JupyterLab (127.0.0.1, a working folder of copies)",
    "app": "the whole lab as one page without code, served by Voila on 127.0.0.1",
}


class Parser(argparse.ArgumentParser):
    """argparse's parser, with a usage error in one line (the usage is ``--help``'s)."""

    def error(self, message: str):
        """Print ``prog: error: message`` as one line and exit with 2."""
        from ..output import one_line

        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pbpf-lab`` with every subcommand."""
    parser = Parser(
        prog="pbpf-lab",
        description="Vision-based robot path planning: GMF obstacle detection and the "
        "pseudo-bacterial potential field (PBPF).",
    )
    parser.add_argument("--version", action="version", version=f"pbpf-lab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_ in COMMANDS.items():
        module = importlib.import_module(f"{__name__}.{name}")
        # Under ``python -OO`` docstrings are stripped: the one-line help stands in.
        doc = (module.__doc__ or help_).strip().splitlines()[0]
        p = sub.add_parser(name, help=help_, description=doc)
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


#: Commands that run until Ctrl-C stops them (the servers): for them Ctrl-C is the normal
#: end, and their own exit code stands.
STOPPED_BY_CTRL_C = frozenset({"lab", "app"})


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP: unwinds as Ctrl-C does (every ``except KeyboardInterrupt`` cleans
    up for it too), and is reported with its own name and exit code.
    """

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(signum)
        self.signum = int(signum)


#: The signals that end a command as Ctrl-C does, with what the command says and its exit
#: code (128 + the signal's number, as a shell reports it).
SIGNALS = {signal.SIGINT: ("interrupted", 130)}
for _name, _said in (("SIGTERM", "terminated (SIGTERM)"), ("SIGHUP", "hung up (SIGHUP)")):
    if hasattr(signal, _name):
        SIGNALS[getattr(signal, _name)] = (_said, 128 + getattr(signal, _name))


class Interrupts:
    """The SIGINT, SIGTERM and SIGHUP handler of a command: counts each, then raises
    KeyboardInterrupt (:class:`Terminated` for the last two).
    """

    def __init__(self) -> None:
        self.count = 0
        self.signum = signal.SIGINT

    def _exception(self) -> KeyboardInterrupt:
        return KeyboardInterrupt() if self.signum == signal.SIGINT else Terminated(self.signum)

    def __call__(self, signum, frame) -> None:
        """Count the signal and raise."""
        self.count += 1
        if self.signum == signal.SIGINT:  # the first signal other than Ctrl-C names the end
            self.signum = signum
        raise self._exception()

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed, even if it was swallowed."""
        if self.count:
            raise self._exception()


@contextlib.contextmanager
def _handling(interrupts: Interrupts) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only: nothing to install
        return
    previous = {}
    for signum in SIGNALS:
        hup = signum == getattr(signal, "SIGHUP", None)
        if not (hup and signal.getsignal(signum) is signal.SIG_IGN):  # nohup's stays ignored
            previous[signum] = signal.signal(signum, interrupts)
    previous_hook = sys.unraisablehook

    def hook(unraisable) -> None:
        # A KeyboardInterrupt swallowed in a finalizer: counted (once more is harmless), not
        # printed.
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
            interrupts.count += 1
        else:
            previous_hook(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        sys.unraisablehook = previous_hook


#: What a write that failed for want of room or of a working device is (exit 2, one line):
#: the machine's state, not a bug of the command.
_WRITE_ERRNOS = frozenset(
    getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EIO", "EROFS") if hasattr(errno, n)
)


def _safe_streams() -> None:
    # Text that the terminal's encoding lacks (an ASCII-only stdout, a Latin-1 locale) is
    # shown escaped instead of raising UnicodeEncodeError.
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError, OSError, io.UnsupportedOperation):
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]


def _writable_folder(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def _matplotlib_folder() -> None:
    # Where HOME is read-only, matplotlib makes a temporary folder of its own in TMPDIR,
    # which a SIGKILL leaves there. The command makes it instead, handed to the reaper.
    if "MPLCONFIGDIR" in os.environ or "matplotlib" in sys.modules:
        return
    home = os.path.expanduser("~")
    config = os.environ.get("XDG_CONFIG_HOME") or os.path.join(home, ".config")
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    if all(_writable_folder(os.path.join(d, "matplotlib")) for d in (config, cache)):
        return
    import atexit
    import shutil
    import tempfile

    from .._child import remove_on_death

    try:
        folder = tempfile.mkdtemp(prefix="pbpf-lab-matplotlib-")
    except OSError:
        return  # no TMPDIR either: matplotlib copes, without a cache
    remove_on_death(folder)
    atexit.register(shutil.rmtree, folder, True)
    os.environ["MPLCONFIGDIR"] = folder


def _detach_stdout() -> None:
    # Point stdout at /dev/null, so Python's exit flush does not fail again.
    with contextlib.suppress(OSError, ValueError, AttributeError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


@contextlib.contextmanager
def _quiet_libraries() -> Iterator[None]:
    # Log records nobody configured a handler for (matplotlib's cache-folder warning) and
    # warnings are the libraries' business, not one more line on the user's stderr. (Under
    # pytest, whose filters turn warnings into errors, those still raise.)
    last_resort = logging.lastResort
    logging.lastResort = logging.NullHandler()
    with warnings.catch_warnings():
        warnings.showwarning = lambda *args, **kwargs: None
        try:
            yield
        finally:
            logging.lastResort = last_resort


def _run(args, fail) -> int:
    try:
        code = int(args._module.run(args) or 0)
        if sys.stdout is not None:  # None: started with stdout closed (>&-)
            sys.stdout.flush()  # a full stdout fails here, not in Python's exit
        return code
    except PbpfLabError as exc:
        return fail(f"error: {exc}", 2)
    except KeyboardInterrupt as exc:
        said, code = SIGNALS.get(getattr(exc, "signum", signal.SIGINT), SIGNALS[signal.SIGINT])
        return fail(said, code)
    except MemoryError:
        return fail(
            "error: out of memory: the input asks for more than this machine gives the process",
            2,
        )
    except BrokenPipeError:
        # The reader went away (`pbpf-lab detect --json | head`): stop quietly.
        _detach_stdout()
        return 141
    except OSError as exc:
        if exc.errno not in _WRITE_ERRNOS:
            raise
        where = f" {exc.filename}" if exc.filename else " standard output"
        _detach_stdout()
        return fail(f"error: cannot write{where}: {exc.strerror}", 2)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pbpf-lab``; returns the exit code."""
    _safe_streams()
    _matplotlib_folder()
    parser = build_parser()
    args = parser.parse_args(argv)
    interrupts = Interrupts()
    args.check_interrupt = interrupts.check

    said: list[str] = []

    def fail(message: str, code: int) -> int:
        from ..output import one_line

        said.append(message)
        if sys.stderr is None:  # started with stderr closed: print(file=None) is stdout
            return code
        with contextlib.suppress(OSError, ValueError):  # a terminal that is gone (SIGHUP)
            print(f"pbpf-lab {args.command}: {one_line(message)}", file=sys.stderr, flush=True)
        return code

    with _handling(interrupts), _quiet_libraries():
        code = _run(args, fail)
    if interrupts.count and args.command not in STOPPED_BY_CTRL_C and not said:
        # Ctrl-C swallowed where Python ignores exceptions (a finalizer): still an interrupt.
        code = fail(*SIGNALS.get(interrupts.signum, SIGNALS[signal.SIGINT]))
    if argv is None:  # the process's own command, not a call from Python
        _end_on_late_signals(fail, bool(said), code)
    return code


def _end_on_late_signals(fail, said: bool, code: int) -> None:
    """Handle a signal that comes once the work is done, while Python shuts down.

    Python joins the pools' threads at exit; Ctrl-C there printed "Exception ignored in:
    <module 'threading'>" and a traceback, and SIGTERM ended the process without a word. The
    command's outputs are complete by now: the process ends at once, in one line if nothing
    was said yet.
    """
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame) -> None:
        if said:
            os._exit(code)
        os._exit(fail(*SIGNALS.get(signum, SIGNALS[signal.SIGINT])))

    for signum in SIGNALS:
        if not (
            signum == getattr(signal, "SIGHUP", None) and signal.getsignal(signum) is signal.SIG_IGN
        ):
            signal.signal(signum, handler)
