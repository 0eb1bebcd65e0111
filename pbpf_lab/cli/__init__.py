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
servers, :data:`STOPPED_BY_CTRL_C`, which Ctrl-C ends normally).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from .. import __version__
from ..errors import PbpfLabError

#: Subcommand name -> one-line help. Each has a module ``pbpf_lab.cli.<name>``.
COMMANDS = {
    "detect": "find the circular obstacles in an image (GMF correlation)",
    "plan": "plan a path among obstacles with the pseudo-bacterial potential field",
    "reproduce": "rerun the paper's Table 2 on the six bundled maps",
    "run": "image -> obstacles -> path -> motion commands, with a report",
    "demo": "the whole pipeline on bundled map0 with its Table 2 mission",
    "drive": "drive a robot to a goal, the camera correcting every leg (simulated by default)",
    "lab": "open the notebooks in JupyterLab (127.0.0.1, a working folder of copies)",
    "app": "the whole lab as one page without code, served by Voila on 127.0.0.1",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pbpf-lab`` with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="pbpf-lab",
        description="Vision-based robot path planning: GMF obstacle detection and the "
        "pseudo-bacterial potential field (PBPF).",
    )
    parser.add_argument("--version", action="version", version=f"pbpf-lab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_ in COMMANDS.items():
        module = importlib.import_module(f"{__name__}.{name}")
        p = sub.add_parser(name, help=help_, description=module.__doc__.strip().splitlines()[0])
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


#: Commands that run until Ctrl-C stops them (the servers): for them Ctrl-C is the normal
#: end, and their own exit code stands.
STOPPED_BY_CTRL_C = frozenset({"lab", "app"})


class Interrupts:
    """The SIGINT handler of a command: counts each Ctrl-C, then raises KeyboardInterrupt."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum, frame) -> None:
        self.count += 1
        raise KeyboardInterrupt

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed, even if it was swallowed."""
        if self.count:
            raise KeyboardInterrupt


@contextlib.contextmanager
def _handling(interrupts: Interrupts) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only: nothing to install
        return
    previous_handler = signal.signal(signal.SIGINT, interrupts)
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
        signal.signal(signal.SIGINT, previous_handler)
        sys.unraisablehook = previous_hook


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pbpf-lab``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    interrupts = Interrupts()
    args.check_interrupt = interrupts.check

    def fail(message: str, code: int) -> int:
        print(f"pbpf-lab {args.command}: {message}", file=sys.stderr)
        return code

    with _handling(interrupts):
        try:
            code = int(args._module.run(args) or 0)
        except PbpfLabError as exc:
            return fail(f"error: {exc}", 2)
        except KeyboardInterrupt:
            return fail("interrupted", 130)
        except MemoryError:
            return fail(
                "error: out of memory: the input asks for more than this machine gives the process",
                2,
            )
        except BrokenPipeError:
            # The reader went away (`pbpf-lab detect --json | head`): stop quietly, and
            # point stdout at /dev/null so Python's exit flush does not raise again.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 141
    if interrupts.count and args.command not in STOPPED_BY_CTRL_C:
        return fail("interrupted", 130)
    return code
