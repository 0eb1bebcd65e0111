"""``python -m pbpf_lab`` is ``pbpf-lab``.

``python -m`` puts the current folder first on ``sys.path``: every module the command imports
later (``resource`` when it decodes an AVIF, ``webbrowser``, matplotlib) would be looked for
there first, and a ``resource.py`` beside the user's image would run. The entry is removed
before anything else is imported; the package itself is already found.
"""

import os
import sys

if sys.path and (sys.path[0] == "" or os.path.realpath(sys.path[0]) == os.path.realpath(".")):
    del sys.path[0]

from .cli import main  # noqa: E402  (after the path is safe)

sys.exit(main())
