"""The ``pbpf-lab`` command: every stage of the method, headless.

Each subcommand lives in its own module of this package with ``add_arguments(parser)`` and
``run(args) -> int``; heavy imports happen inside ``run`` so ``pbpf-lab --help`` stays fast.
A user's mistake (any :class:`~pbpf_lab.errors.PbpfLabError`) becomes one line on stderr and
exit code 2; Ctrl-C exits with 130 and a closed pipe with 141, both without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Sequence

from .. import __version__
from ..errors import PbpfLabError

#: Subcommand name -> one-line help. Each has a module ``pbpf_lab.cli.<name>``.
COMMANDS = {
    "detect": "find the circular obstacles in an image (GMF correlation)",
    "plan": "plan a path among obstacles with the pseudo-bacterial potential field",
    "reproduce": "rerun the paper's Table 2 on the six bundled maps",
    "run": "image -> obstacles -> path -> motion commands, with a report",
    "demo": "the whole pipeline on bundled map0 with its Table 2 mission",
    "lab": "open the notebooks in JupyterLab (127.0.0.1, a working folder of copies)",
    "app": "the whole lab as one page without code, served by Voila on 127.0.0.1",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pbpf-lab`` with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="pbpf-lab",
        description="Vision-based robot path planning: GMF obstacle detection and the "
                    "pseudo-bacterial potential field (PBPF).")
    parser.add_argument("--version", action="version", version=f"pbpf-lab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_ in COMMANDS.items():
        module = importlib.import_module(f"{__name__}.{name}")
        p = sub.add_parser(name, help=help_, description=module.__doc__.strip().splitlines()[0])
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pbpf-lab``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._module.run(args) or 0)
    except PbpfLabError as exc:
        print(f"pbpf-lab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pbpf-lab {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`pbpf-lab detect --json | head`): stop quietly, and point
        # stdout at /dev/null so Python's exit flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
