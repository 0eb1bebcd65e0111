"""Benchmark of the live planner: a 30-run plan, the first plan of a fresh process, same paths.

    PYTHONPATH=. python benchmarks/bench_plan_live.py               # 5 rounds, ~5 min
    PYTHONPATH=. python benchmarks/bench_plan_live.py --rounds 3 --baseline REF

Targets (issue 20), on this 2-core machine, each beside the baseline in the same run:
1. a 30-run plan of map0's mission (30 calls of ``plan``, seeds 0-29, warm) <= 0.5 s;
2. the first plan in a fresh process after binder/postBuild's warm-up <= 0.5 s, timed as
   benchmarks/bench_binder.py times it: the first call of ``plan`` (map3), in a process that
   has imported the detector (numpy, scipy, numba), the maps and ``pbpf_lab.pbpf`` and drawn
   a map first (those imports reported apart);
3. the same best path lengths on the six maps (within 0.5 %), 30 seeds each.

The baseline is the planner as it was before this work (``--baseline``, default the commit
before it), exported with ``git archive`` into a temporary folder and run by the same Python
beside this tree. Every measurement runs in fresh processes, baseline and this tree
alternating round by round; times are medians over rounds, and each ratio (this tree /
baseline) is the median of the rounds' ratios, so a drift of the shared machine's speed
cancels. Beside target 2: numba's own start-up in the same kind of process (the first call of
a cached one-line kernel), the floor of any first plan that runs compiled code.

Writes benchmarks/results/bench_plan_live.md (the docs quote it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from _results import fragment, machine, save

ROOT = Path(__file__).resolve().parents[1]
#: The planner before the bounded clones, the compiled mutation and the prepared batch.
BASELINE = "1a4e6bb"

WARM = """
import json, statistics, time
from pbpf_lab.maps import paper_map
from pbpf_lab.pbpf import plan
m = paper_map("map0")
ws = m.workspace()
plan(ws, m.start_m, m.goal_m, rng=0, record=False)  # the kernels loaded: warm
runs, cpu = [], []
for _ in range({repeats}):
    t0, c0 = time.perf_counter(), time.process_time()
    for seed in range(30):
        plan(ws, m.start_m, m.goal_m, rng=seed, record=False)
    runs.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
app = []
for seed in range(10):  # as the app plans: every generation recorded
    t0 = time.perf_counter()
    plan(ws, m.start_m, m.goal_m, rng=seed, record=True)
    app.append(time.perf_counter() - t0)
print(json.dumps({{"thirty_s": statistics.median(runs), "thirty_cpu_s": statistics.median(cpu),
                  "app_s": statistics.median(app)}}))
"""

FIRST = """
import json, time
t0 = time.perf_counter()
from pbpf_lab.detection import detect
from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
{imports}
m = paper_map("map3")
image = m.render(rng=BUNDLED_SEEDS[m.name]).image
t1 = time.perf_counter()
{what}
t2 = time.perf_counter()
print(json.dumps({{"imports_s": t1 - t0, "first_s": t2 - t1}}))
"""
FIRST_PLAN = {
    "imports": "from pbpf_lab.pbpf import plan",
    "what": "assert plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False).reached",
}
FIRST_KERNEL = {"imports": "import one_line", "what": "assert one_line.twice(21) == 42"}
ONE_LINE = """
import numba

@numba.njit(cache=True)
def twice(x):
    return 2 * x
"""

POSTBUILD = """
from pbpf_lab.detection import detect
from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
import one_line
try:  # what each tree's binder/postBuild warms: the whole planner, or the rollout alone
    from pbpf_lab.pbpf import warm_up
except ImportError:
    from pbpf_lab.rollout import warm_up
warm_up()
m = paper_map("map0")
detect(m.render(rng=BUNDLED_SEEDS[m.name]).image)
one_line.twice(21)
"""

PATHS = """
import json
from pbpf_lab.maps import paper_maps
from pbpf_lab.pbpf import plan
out = {}
for m in paper_maps():
    ws = m.workspace()
    out[m.name] = [plan(ws, m.start_m, m.goal_m, rng=s, record=False).length_m for s in range(30)]
print(json.dumps(out))
"""


def child(tree: Path, extra: Path, code: str) -> dict:
    env = dict(os.environ, PYTHONPATH=f"{tree}{os.pathsep}{extra}")
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=extra,
        env=env,
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        raise SystemExit(f"a child process failed in {tree}:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def export(ref: str, into: Path) -> Path:
    tree = into / f"baseline-{ref}"
    tree.mkdir()
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", ref, "pbpf_lab"],
        capture_output=True,
        check=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def rounds(n: int, trees: dict[str, Path], extra: Path, code: str) -> dict[str, list[dict]]:
    got: dict[str, list[dict]] = {k: [] for k in trees}
    for _ in range(n):
        for name, tree in trees.items():  # alternate: the machine's drift hits both
            got[name].append(child(tree, extra, code))
    return got


def median_of(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def ratio_of(got: dict[str, list[dict]], key: str) -> float:
    return statistics.median(
        b[key] / a[key] for a, b in zip(got["baseline"], got["this tree"], strict=True)
    )


def verdict(ok: bool) -> str:
    return "**met**" if ok else "**not met**"


def bench_warm(n: int, trees, extra, repeats: int) -> str:
    got = rounds(n, trees, extra, WARM.format(repeats=repeats))
    base, new = (median_of(got[k], "thirty_s") for k in ("baseline", "this tree"))
    app_base, app_new = (median_of(got[k], "app_s") for k in ("baseline", "this tree"))
    cpu_base, cpu_new = (median_of(got[k], "thirty_cpu_s") for k in ("baseline", "this tree"))
    r30, rapp = ratio_of(got, "thirty_s"), ratio_of(got, "app_s")
    table = "\n".join(
        [
            "| map0's mission, warm | baseline | this tree | this tree / baseline |",
            "|---|---|---|---|",
            f"| 30 calls of `plan`, seeds 0-29 | {base:.2f} s | {new:.2f} s | {r30:.2f} |",
            f"| the same, CPU time of the process | {cpu_base:.2f} s | {cpu_new:.2f} s | "
            f"{ratio_of(got, 'thirty_cpu_s'):.2f} |",
            f"| one plan as the app makes it (every generation recorded), median of 10 "
            f"seeds | {app_base * 1000:.0f} ms | {app_new * 1000:.0f} ms | {rapp:.2f} |",
        ]
    )
    return (
        f"## 1. A 30-run plan, warm ({n} rounds of fresh processes, each the median of "
        f"{repeats} repeats)\n\n{fragment('warm_table', table)}\n\n"
        f"Target: 30 calls <= 0.5 s: {verdict(new <= 0.5)} "
        f"({fragment('thirty_s', f'{new:.2f} s')}, "
        f"{fragment('thirty_ratio', f'{r30:.2f}x')} the baseline's time; CPU time "
        f"{fragment('thirty_cpu_s', f'{cpu_new:.2f} s')}: the rest of the wall-clock time "
        f"the process waited for a core of the shared machine).\n"
    )


def bench_first(n: int, trees, extra) -> str:
    for tree in trees.values():  # binder/postBuild: the kernels compiled into the cache
        child(tree, extra, POSTBUILD + "\nprint('{}')")
    got = rounds(n, trees, extra, FIRST.format(**FIRST_PLAN))
    floor = rounds(n, {"this tree": trees["this tree"]}, extra, FIRST.format(**FIRST_KERNEL))
    base, new = (median_of(got[k], "first_s") for k in ("baseline", "this tree"))
    imp_base, imp_new = (median_of(got[k], "imports_s") for k in ("baseline", "this tree"))
    nb = median_of(floor["this tree"], "first_s")
    table = "\n".join(
        [
            "| a fresh process after postBuild's warm-up | baseline | this tree | this tree / "
            "baseline |",
            "|---|---|---|---|",
            f"| the first call of `plan` (map3) | {base:.2f} s | {new:.2f} s "
            f"| {ratio_of(got, 'first_s'):.2f} |",
            f"| before it, apart: the imports (the detector, the maps, `pbpf_lab.pbpf`) and "
            f"the map drawn | {imp_base:.2f} s | {imp_new:.2f} s | |",
            f"| numba's own start-up: a cached one-line kernel's first call | | {nb:.2f} s | |",
        ]
    )
    return (
        f"## 2. The first plan in a fresh process ({n} processes each)\n\n"
        f"{fragment('first_table', table)}\n\n"
        f"Target: the first call of `plan` <= 0.5 s: {verdict(new <= 0.5)} "
        f"({fragment('first_s', f'{new:.2f} s')}, the imports apart; numba's start-up alone "
        f"{fragment('numba_start_s', f'{nb:.2f} s')}).\n"
    )


def bench_paths(trees, extra) -> str:
    got = {k: child(t, extra, PATHS) for k, t in trees.items()}
    rows = [
        "| map | best, baseline | best, this tree | difference | mean, baseline | "
        "mean, this tree |",
        "|---|---|---|---|---|---|",
    ]
    worst = 0.0
    for name, base in got["baseline"].items():
        new = got["this tree"][name]
        diff = abs(min(new) / min(base) - 1)
        worst = max(worst, diff)
        rows.append(
            f"| {name} | {min(base):.4f} m | {min(new):.4f} m | {100 * diff:.2f} % | "
            f"{statistics.mean(base):.4f} m | {statistics.mean(new):.4f} m |"
        )
    same = sum(got["baseline"][k] == got["this tree"][k] for k in got["baseline"])
    return (
        "## 3. The same paths (30 seeds per map, default settings)\n\n"
        + fragment("paths_table", "\n".join(rows))
        + f"\n\nTarget: best lengths within 0.5 %: {verdict(worst <= 0.005)} (largest "
        f"difference {100 * worst:.2f} %; {same} of 6 maps give every seed's length to the bit)."
        "\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3, help="30-run plans per process")
    ap.add_argument("--baseline", default=BASELINE, help=f"a git commit (default {BASELINE})")
    ap.add_argument(
        "--only", choices=("warm", "first", "paths"), help="one part (the file is not written)"
    )
    args = ap.parse_args()
    head = machine()
    with tempfile.TemporaryDirectory(prefix="bench-plan-live-") as tmp:
        extra = Path(tmp)
        (extra / "one_line.py").write_text(ONE_LINE)
        trees = {"baseline": export(args.baseline, extra), "this tree": ROOT}
        benches = {
            "warm": lambda: bench_warm(args.rounds, trees, extra, args.repeats),
            "first": lambda: bench_first(args.rounds, trees, extra),
            "paths": lambda: bench_paths(trees, extra),
        }
        parts = [
            "# The live planner\n",
            f"{head}; baseline: commit {args.baseline}. Times are wall-clock seconds.\n",
            *(run() for name, run in benches.items() if args.only in (None, name)),
        ]
    text = "\n".join(parts)
    print(text)
    if args.only is None:
        save("bench_plan_live", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
