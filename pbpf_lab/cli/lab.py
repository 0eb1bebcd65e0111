"""Open the lab: JupyterLab on 127.0.0.1 in a working folder with the notebooks copied.

The notebooks ship inside the package; they are copied into ``--dir`` (default
``pbpf-lab-notebooks`` in the current folder), and a copy already there is never
overwritten, so a student's edits survive the next ``pbpf-lab lab``. JupyterLab listens on
127.0.0.1 only, on a free port (or ``--port``), behind a fresh token; the command prints
the URL, opens a browser on the walk-through (unless ``--no-browser``) and serves until
Ctrl-C.
"""

from __future__ import annotations

import argparse

DEFAULT_DIR = "pbpf-lab-notebooks"
DEFAULT_NOTEBOOK = "01_walkthrough"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``pbpf-lab lab``."""
    p.add_argument(
        "notebook",
        nargs="?",
        default=DEFAULT_NOTEBOOK,
        help=f"the notebook to open (default {DEFAULT_NOTEBOOK})",
    )
    p.add_argument(
        "--dir",
        default=DEFAULT_DIR,
        metavar="DIR",
        help=f"working folder for the notebooks (default ./{DEFAULT_DIR})",
    )
    p.add_argument("--port", type=int, default=None, help="port on 127.0.0.1 (default: free)")
    p.add_argument("--no-browser", action="store_true", help="print the URL only")


def run(args: argparse.Namespace) -> int:
    """Copy the notebooks, serve JupyterLab until Ctrl-C; 0 when it stopped normally."""
    from urllib.parse import quote

    from .._child import module_argv
    from ..errors import InputError
    from ..output import printable
    from ._jupyter import (
        HOST,
        copy_notebooks,
        jupyter_available,
        new_token,
        pick_port,
        root_flag,
        serve,
    )

    jupyter_available(
        "jupyterlab",
        "install pbpf-lab with its dependencies (pip install pbpf-lab) to get JupyterLab",
    )
    port, token = pick_port(args.port), new_token()  # a taken port: refused before any copy
    folder, copied, kept = copy_notebooks(args.dir)
    name = args.notebook if args.notebook.endswith(".ipynb") else args.notebook + ".ipynb"
    if not (folder / name).exists():
        shipped = sorted(p.stem for p in folder.glob("*.ipynb"))
        raise InputError(
            f"no notebook {name!r} in {printable(folder)}; there are: {', '.join(shipped)}"
        )
    if copied:
        print(f"copied {len(copied)} notebook(s) into {printable(folder)}/", flush=True)
    for k in kept:
        print(f"kept your edited {printable(folder / k)} (delete it for a fresh copy)", flush=True)
    # Isolated: `python -m` would import a tornado.py from the folder the command runs in.
    argv = module_argv(
        "jupyterlab",
        "--no-browser",
        f"--ServerApp.ip={HOST}",
        f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0",
        f"--ServerApp.root_dir={folder.resolve()}",
        *root_flag(),
    )
    url = f"http://{HOST}:{port}/lab/tree/{quote(name)}?token={token}"
    # The token travels in the environment, not on a command line other users can read.
    return serve(
        argv,
        port,
        url,
        open_browser=not args.no_browser,
        what="JupyterLab",
        env={"JUPYTER_TOKEN": token},
    )
