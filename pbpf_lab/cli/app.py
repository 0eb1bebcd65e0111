"""The whole lab as one page without code: LabApp served by Voilà on 127.0.0.1.

The desktop face, for a lecture projector or a student who should not see code: the shipped
notebook ``app.ipynb`` (the tabs of :class:`pbpf_lab.widgets.LabApp`) rendered by Voilà,
which hides its code cells and starts a fresh kernel for each page load. Voilà listens on
127.0.0.1 only, on a free port (or ``--port``), behind a fresh token; the command prints
the URL, opens a browser (unless ``--no-browser``) and serves until Ctrl-C. Voilà runs as
:mod:`pbpf_lab.cli._voila` sets it up: a page's kernel is shut down when the page goes (and
one left without a page is culled), and the page asks nothing of a CDN.
"""

from __future__ import annotations

import argparse

#: The shipped notebook Voilà renders.
APP_NOTEBOOK = "app.ipynb"

#: The JupyterLab extensions the page loads: Voilà's widget manager and the widgets it
#: renders. Voilà would load every extension installed beside it, and some are JupyterLab's
#: own pages that fail outside it (notebook 7's and nbgrader's, which the test and course
#: extras bring, throw on the console). anywidget: the live 3D view and the browser camera.
EXTENSIONS = (
    "@voila-dashboards/widgets-manager8",
    "@jupyter-widgets/jupyterlab-manager",
    "anywidget",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options: ``--port``, ``--no-browser``."""
    p.add_argument("--port", type=int, default=None, help="port on 127.0.0.1 (default: free)")
    p.add_argument("--no-browser", action="store_true", help="print the URL only")


def run(args: argparse.Namespace) -> int:
    """Serve the app's page until Ctrl-C; 0 when stopped (:func:`._jupyter.serve`)."""
    import sys
    from importlib.resources import as_file, files

    from ._jupyter import HOST, jupyter_available, new_token, pick_port, serve

    jupyter_available(
        "voila", "install pbpf-lab with its dependencies (pip install pbpf-lab) to get Voilà"
    )
    port, token = pick_port(args.port), new_token()
    with as_file(files("pbpf_lab.notebooks") / APP_NOTEBOOK) as nb:
        argv = [
            sys.executable,
            "-m",
            "pbpf_lab.cli._voila",
            str(nb),
            "--no-browser",
            f"--port={port}",
            f"--Voila.ip={HOST}",
            "--Voila.port_retries=0",
            # The token comes from JUPYTER_TOKEN: a command line is readable by every user.
            "--Voila.auto_token=True",
            *(f"--VoilaConfiguration.extension_allowlist={e}" for e in EXTENSIONS),
        ]
        return serve(
            argv,
            port,
            f"http://{HOST}:{port}/?token={token}",
            open_browser=not args.no_browser,
            what="Voila",
            env={"JUPYTER_TOKEN": token},
            cwd=nb.parent,
        )
