"""Test configuration: property tests draw the same examples on every run (CI must not flake),
and a developer can widen the search with ``HYPOTHESIS_PROFILE=explore``."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
