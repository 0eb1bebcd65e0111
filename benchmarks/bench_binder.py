"""A Binder-like fresh environment: does the first detection wait for numba?

    PYTHONPATH=. python benchmarks/bench_binder.py            # 3 fresh processes per row
    PYTHONPATH=. python benchmarks/bench_binder.py --runs 5 --keep /tmp/binder-env

What repo2docker does, in a temporary folder: the committed tree (``git archive HEAD``, no
``__pycache__``: as a clone), a fresh venv, ``pip install -r binder/requirements.txt``, then
``binder/postBuild``. Then, in fresh processes started through ``binder/start`` (as a new
container runs them), the first ``detect`` on a bundled map and the first plan, each in its
own process (target: the first detection <= 1 s); the imports (the detector, the maps and
``pbpf_lab.pbpf``) and the map drawn are timed apart from the first call.

Beside it, in the same run and the same environment:
- cold: the kernels not compiled ahead (the numba cache emptied), as before postBuild warmed
  them: the first detection compiles;
- another CPU: the cache built by postBuild, but the process started without binder/start's
  ``NUMBA_CPU_NAME=generic``, as a container on a CPU other than the builder's would be
  (numba keys its cache by the CPU: it compiles again).
The ratios are warm / cold, median of the per-run ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import fragment, record

ROOT = Path(__file__).resolve().parents[1]

FIRST = r"""
import json, time
t0 = time.perf_counter()
from pbpf_lab.detection import detect
from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
from pbpf_lab.pbpf import plan
m = paper_map("map3")
image = m.render(rng=BUNDLED_SEEDS[m.name]).image
t1 = time.perf_counter()
if "{what}" == "detect":
    d = detect(image)
    assert d.n_obstacles == 12, d.n_obstacles
else:
    assert plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False).reached
t2 = time.perf_counter()
print(json.dumps({{"imports_s": t1 - t0, "first_s": t2 - t1}}))
"""


def run(cmd, cwd, env, what):
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"{what} failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return time.perf_counter() - t0, out.stdout


def clear_numba_cache(tree: Path) -> int:
    gone = 0
    for f in [*tree.joinpath("pbpf_lab").rglob("*.nbi"), *tree.joinpath("pbpf_lab").rglob("*.nbc")]:
        f.unlink()
        gone += 1
    return gone


def first(tree: Path, env: dict, what: str, via_start: bool) -> dict:
    cmd = [str(tree / ".venv" / "bin" / "python"), "-c", FIRST.format(what=what)]
    if via_start:
        cmd = [str(tree / "binder" / "start"), *cmd]
    _, out = run(cmd, tree, env, f"the first {what}")
    return json.loads(out.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--keep", type=Path, default=None, help="build the environment here")
    args = ap.parse_args()
    with record("bench_binder"):
        return measure(args)


def measure(args) -> int:
    tree = args.keep or Path(tempfile.mkdtemp(prefix="bench-binder-"))
    tree.mkdir(parents=True, exist_ok=True)
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", "HEAD"],
            capture_output=True,
            check=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
        env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("PYTHONPATH", "NUMBA_CPU_NAME", "NUMBA_CACHE_DIR", "VIRTUAL_ENV")
        }
        env["PATH"] = f"{tree / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
        runtime = (tree / "binder" / "runtime.txt").read_text().strip()
        print("## A Binder-like fresh environment\n")
        print(
            f"binder/runtime.txt: {runtime}; this run: Python "
            f"{sys.version_info.major}.{sys.version_info.minor} ({sys.executable})"
        )
        venv_s, _ = run([sys.executable, "-m", "venv", str(tree / ".venv")], tree, env, "venv")
        pip_s, _ = run(
            [str(tree / ".venv" / "bin" / "pip"), "install", "-q", "-r", "binder/requirements.txt"],
            tree,
            env,
            "pip install",
        )
        post_s, post_out = run(["bash", "binder/postBuild"], tree, env, "postBuild")
        print(
            f"venv {venv_s:.1f} s; pip install -r binder/requirements.txt {pip_s:.1f} s "
            f"(pip's cache warm); binder/postBuild "
            f"{fragment('postbuild_s', f'{post_s:.1f} s')}: "
            f"{post_out.strip().splitlines()[-1]}\n"
        )

        rows = {"warm": [], "another CPU": [], "cold": [], "warm plan": [], "cold plan": []}
        for _ in range(args.runs):
            # Warm first (postBuild's cache), then a process as on another CPU (it compiles
            # into a second, host-keyed entry), then cold (all entries removed).
            rows["warm"].append(first(tree, env, "detect", via_start=True))
            rows["warm plan"].append(first(tree, env, "plan", via_start=True))
            rows["another CPU"].append(first(tree, env, "detect", via_start=False))
            clear_numba_cache(tree)
            rows["cold"].append(first(tree, env, "detect", via_start=True))
            clear_numba_cache(tree)
            rows["cold plan"].append(first(tree, env, "plan", via_start=True))
            clear_numba_cache(tree)
            run(["bash", "binder/postBuild"], tree, env, "postBuild")  # warm again

        print(f"First call in a fresh process, median of {args.runs} (each run a new process):\n")
        table = [
            "| what | imports, s | first call, s | min-max | / cold (median of per-run "
            "ratios) | target | |",
            "|---|---|---|---|---|---|---|",
        ]
        ok = True
        quoted: dict[str, float] = {}
        for name, key, cold, target in (
            ("first detection, warmed by postBuild", "warm", "cold", 1.0),
            ("first detection, cache built for another CPU", "another CPU", "cold", None),
            ("first detection, cold (no warm-up)", "cold", "cold", None),
            ("first plan, warmed by postBuild", "warm plan", "cold plan", None),
            ("first plan, cold (no warm-up)", "cold plan", "cold plan", None),
        ):
            first_s = [r["first_s"] for r in rows[key]]
            imports = statistics.median(r["imports_s"] for r in rows[key])
            ratio = statistics.median(
                a["first_s"] / b["first_s"] for a, b in zip(rows[key], rows[cold], strict=True)
            )
            med = statistics.median(first_s)
            quoted[key] = med
            verdict = "" if target is None else "PASS" if med <= target else "FAIL"
            ok &= target is None or med <= target
            table.append(
                f"| {name} | {imports:.2f} | {med:.3f} | {min(first_s):.3f}-"
                f"{max(first_s):.3f} | {ratio:.2f} | "
                f"{'' if target is None else f'<= {target:g} s'} | {verdict} |"
            )
        print(fragment("first_call_table", "\n".join(table)))
        q = {k: f"{v:.2f} s" if "cold" not in k else f"{v:.1f} s" for k, v in quoted.items()}
        print(
            f"\nThe first detection in a fresh container: "
            f"{fragment('first_detection_s', q['warm'])} warmed by postBuild, "
            f"{fragment('cold_detection_s', q['cold'])} cold; the first plan "
            f"{fragment('first_plan_s', q['warm plan'])} warmed, "
            f"{fragment('cold_plan_s', q['cold plan'])} cold."
        )
        return 0 if ok else 1
    finally:
        if args.keep is None:
            shutil.rmtree(tree, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
