"""``python -m pbpf_lab`` is ``pbpf-lab``."""

import sys

from .cli import main

sys.exit(main())
