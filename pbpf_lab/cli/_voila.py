"""Voilà as ``pbpf-lab app`` runs it: one kernel per open page, and a page that works offline.

``python -m pbpf_lab.cli._voila NOTEBOOK [Voilà's options]`` is ``voila`` with three changes,
each for something measured with Voilà 0.5.13 in Chromium:

- **A page's kernel goes with the page.** Voilà starts a kernel for each page load and asks
  for it to be shut down from the page's ``beforeunload`` (a beacon to
  ``voila/api/shutdown/<id>``), but its page never sets the ``_xsrf`` cookie that the
  beacon must carry, so every request was refused (403) and each reload left its kernel
  behind: 11 reloads, 11 kernels, about 3 GB. :func:`set_xsrf_cookie` (Voilà's
  ``prelaunch_hook``) sets the cookie on the page's response.
- **A kernel without a page is culled.** A tab that dies or a machine that sleeps sends no
  beacon: a kernel idle with no page connected for :data:`CULL_IDLE_S` is shut down
  (jupyter_server's culler, checked every :data:`CULL_INTERVAL_S`). A connected page's
  kernel is never culled, however long it sits idle.
- **Nothing from a CDN, no false alarms in the console.** The page's template
  (``pbpf-lab``, beside this module) is Voilà's ``lab`` template without its two FontAwesome
  stylesheets from jsdelivr (the app's widgets draw no icon that needs them), and with the
  module-federation notes about ``@jupyterlab`` packages of the same major version kept off
  the console (:data:`TEMPLATE`'s docstring says why).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: Voilà's template for the app's page (in ``share/voila/templates/`` beside this module).
TEMPLATE = "pbpf-lab"
#: The Jupyter data folder holding :data:`TEMPLATE`.
SHARE = Path(__file__).with_name("share")
#: A kernel idle this long with no page connected is shut down, s. Long enough for a page to
#: connect after its notebook has run (a second or two), and for a laptop's lid to be closed
#: over a lecture's pause without losing the page.
CULL_IDLE_S = 120
#: How often kernels are checked for culling, s.
CULL_INTERVAL_S = 30


def set_xsrf_cookie(handler, notebook, cwd):
    """Voilà's ``prelaunch_hook``: make the page's response set the ``_xsrf`` cookie.

    Tornado sets the cookie the first time a handler reads its ``xsrf_token``; Voilà's page
    handler never does, so the page's shutdown beacon (which sends the cookie's value back)
    was refused. Returns the notebook unchanged.
    """
    handler.xsrf_token  # noqa: B018 - read for its side effect: the Set-Cookie header
    return notebook


def config():
    """The traitlets configuration the module docstring describes."""
    from traitlets.config import Config

    c = Config()
    c.VoilaConfiguration.prelaunch_hook = set_xsrf_cookie
    c.VoilaConfiguration.template = TEMPLATE
    c.MappingKernelManager.cull_idle_timeout = CULL_IDLE_S
    c.MappingKernelManager.cull_interval = CULL_INTERVAL_S
    c.MappingKernelManager.cull_connected = False
    c.MappingKernelManager.cull_busy = False
    return c


def main(argv: list[str] | None = None) -> None:
    """Run Voilà with :func:`config` under the command line's options (which win)."""
    from voila.app import Voila

    # Voilà finds templates in the Jupyter data folders; the app's is added for this process
    # (its kernels inherit it, harmlessly: the folder holds only the template).
    os.environ["JUPYTER_PATH"] = os.pathsep.join(
        p for p in (str(SHARE), os.environ.get("JUPYTER_PATH")) if p
    )
    Voila.launch_instance(sys.argv[1:] if argv is None else argv, config=config())


if __name__ == "__main__":  # pragma: no cover - run as a subprocess by pbpf-lab app
    main()
