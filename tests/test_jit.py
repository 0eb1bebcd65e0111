"""The compiled kernels (rollout and radius) work however the package is installed."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Both kernel modules, through their public functions: a path, and a detection (radii).
USE_BOTH = (
    "import pbpf_lab.rollout as R, pbpf_lab.radius as D;"
    "from pbpf_lab.workspace import Workspace;"
    "from pbpf_lab.detection import detect;"
    "from pbpf_lab.scene import synthesize_scene;"
    "r = R.rollout(Workspace([]), (0.1, 0.1), (0.5, 0.1));"
    "d = detect(synthesize_scene([(60, 50, 19.8)], (100, 120), rng=0).image);"
    "import pbpf_lab._jit as J;"
    "print(J.is_cached(R.kernel), J.is_cached(D._flood), r.outcome.value, d.n_obstacles,"
    " J.cache_dir(D._flood))"
)


def _run(env, cwd=None):
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", USE_BOTH],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        # Every kernel compiled cold: about 15 s alone, ten times that on a loaded two-core
        # machine; bounded, but not by a quiet machine's time.
        timeout=900,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_without_a_writable_cache_the_kernels_still_compile_and_run():
    # Force numba's "no locator available" case (a read-only install with a read-only
    # home): every kernel module must fall back to compiling in memory.
    env = dict(os.environ, NUMBA_CACHE_LOCATOR_CLASSES="IPythonCacheLocator", PYTHONPATH=str(ROOT))
    assert _run(env) == ["False", "False", "reached", "1", "None"]


def test_a_read_only_package_caches_in_the_user_cache_folder(tmp_path):
    # No writable __pycache__ beside the modules (here: a file in its way, as root ignores
    # permissions): numba moves the cache to the user's cache folder, silently.
    site = tmp_path / "site"
    shutil.copytree(
        ROOT / "pbpf_lab", site / "pbpf_lab", ignore=shutil.ignore_patterns("__pycache__")
    )
    (site / "pbpf_lab" / "__pycache__").write_text("not a folder")
    env = dict(os.environ, PYTHONPATH=str(site), XDG_CACHE_HOME=str(tmp_path / "cache"))
    rollout_cached, radius_cached, outcome, n, where = _run(env, cwd=tmp_path)
    assert (rollout_cached, radius_cached, outcome, n) == ("True", "True", "reached", "1")
    assert where.startswith(str(tmp_path / "cache" / "numba"))
    names = {p.name.split(".")[0] for p in Path(where).iterdir() if p.suffix == ".nbc"}
    assert {"rollout", "radius"} <= names


def test_plans_interpreted_are_the_compiled_plans():
    # NUMBA_DISABLE_JIT runs the kernels as plain Python, where numpy's scalar types keep
    # their width: a 12-bit gene summed from uint8 bits wrapped at 256, and every plan
    # differed from the compiled one (map4's first run stuck instead of reaching the goal).
    argv = [sys.executable, "-m", "pbpf_lab", "plan", "--map", "map4", "--runs", "2"]
    argv += ["--population", "4", "--generations", "2", "--json"]
    lengths = []
    for disable in ("0", "1"):
        env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_DISABLE_JIT=disable)
        out = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=900)
        assert out.returncode in (0, 1), out.stderr
        lengths.append([(r["outcome"], r["length_m"]) for r in json.loads(out.stdout)["runs"]])
    assert lengths[0] == lengths[1]
