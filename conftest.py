"""Every test run uses the labs' test mode (pbpf_lab.course): the notebooks' long experiments
(30 runs of a planner, 100 robot runs) shrink to a few, so each notebook runs in seconds.

Set here, at the repository's top, so that it holds before anything is collected: nbval and
nbclient start their kernels (and the browser suite its JupyterLab) as children of this
process, and children inherit the environment. ``PBPF_LAB_TEST_MODE=0 pytest`` runs the
notebooks at full size."""

import os

os.environ.setdefault("PBPF_LAB_TEST_MODE", "1")

#: The labs in notebooks/ are the student versions (their checks fail until written): nbval
#: runs the instructor's, under instructor/ (tests/test_course.py checks the two agree).
collect_ignore_glob = ["notebooks/0[2-6]_*.ipynb"]
