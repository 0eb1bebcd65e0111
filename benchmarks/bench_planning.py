"""Benchmark of the planning stage: speed and quality targets, measured in one run.

    PYTHONPATH=. python benchmarks/bench_planning.py            # the full check (~1 min)
    PYTHONPATH=. python benchmarks/bench_planning.py --quick    # 5 runs per map, fewer repeats

The full run writes benchmarks/results/bench_planning.md (the README and docs quote it).

Targets (brief):
1. One PBPF run with the default settings <= 0.5 s after warm-up (median per map).
2. The compiled rollout >= 20x faster than the same loop interpreted by Python, on the same
   paths (those the GA actually evaluates), measured here side by side.
3. ``reproduce`` (every variant, 30 runs, six maps) <= 60 s on this machine.
4. Every map: the best path of the default variant reaches the goal with no collision at the
   robot radius; best <= paper best and mean <= paper mean; ratios to the optimum.
5. The field under a slider: one frame of the app's FieldExplorer (sample U and F on the
   200 x 150 display grid, roll the path out with the new gains, redraw, encode the PNG)
   <= 100 ms, a response that feels instant. Baselines in the same rounds: the same field
   evaluated with every obstacle on every cell, and the figure's draw alone.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from _results import fragment, record

from pbpf_lab.maps import paper_maps
from pbpf_lab.optimal import optimal_path
from pbpf_lab.pbpf import PBPFSettings, plan
from pbpf_lab.rollout import _rollout_core, _rollout_core_jit, warm_up
from pbpf_lab.table2 import VARIANTS, reproduce_table2, to_markdown


def timed(fn, repeats):
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def bench_plan_speed(repeats):
    print("## 1. One PBPF run, default settings (genes 'via'), after warm-up\n")
    table = ["| map | median s | evaluations | s per 1000 paths |", "|---|---|---|---|"]
    worst, medians = 0.0, []
    for m in paper_maps():
        ws = m.workspace()
        opt = optimal_path(ws, m.start_m, m.goal_m)
        seeds = iter(range(10**6))
        t = timed(
            lambda ws=ws, m=m, seeds=seeds, opt=opt: plan(
                ws, m.start_m, m.goal_m, rng=next(seeds), record=False, optimal=opt
            ),
            repeats,
        )
        n = PBPFSettings().ga.evaluations(len(PBPFSettings().encoding().genes))
        worst = max(worst, t)
        medians.append(t)
        table.append(f"| {m.name} | {t:.3f} | {n} | {1000 * t / n:.3f} |")
    print(fragment("plan_speed_table", "\n".join(table)))
    print(f"\none run: {fragment('plan_s', f'{min(medians):.2f}-{max(medians):.2f} s')}")
    print(
        f"\nslowest map median: {worst:.3f} s (target <= 0.5 s): "
        f"{'PASS' if worst <= 0.5 else 'FAIL'}\n"
    )
    return worst <= 0.5


def kernel_args(ws, start, goal, genes, settings, as_lists):
    obs = ws.obstacles_m
    ro = settings.rollout
    ka, kr, rho0 = genes[0], genes[1], genes[2]
    via = genes[3:].reshape(-1, 2)
    n = ro.max_steps + len(via) + 3
    conv = (lambda a: [float(v) for v in a]) if as_lists else (lambda a: np.array(a, dtype=float))
    return (
        conv(obs[:, 0]),
        conv(obs[:, 1]),
        conv(obs[:, 2] + ro.robot_radius_m),
        len(obs),
        conv(list(via[:, 0]) + [goal[0]]),
        conv(list(via[:, 1]) + [goal[1]]),
        len(via) + 1,
        float(start[0]),
        float(start[1]),
        float(ka),
        float(kr),
        float(rho0),
        ro.step_m,
        ro.max_steps,
        float(ws.width_m),
        float(ws.height_m),
        ro.trap_window,
        ro.trap_progress,
        ro.capture_m,
        ro.max_virtual,
        ro.virtual_rho0_m,
        math.inf,  # no bound: every path to its end
        conv(np.zeros(n)),
        conv(np.zeros(n)),
        conv(np.zeros(max(ro.max_virtual, 1))),
        conv(np.zeros(max(ro.max_virtual, 1))),
        [0] * len(obs) if as_lists else np.zeros(len(obs), dtype=np.int64),
        [0.0] * len(obs) if as_lists else np.zeros(len(obs)),
        [0.0] * len(obs) if as_lists else np.zeros(len(obs)),
    )


def bench_rollout_speed(n_paths):
    print("## 2. The rollout: numba against the same loop interpreted (same paths)\n")
    print(
        "Paths: the population of every generation of one recorded default plan per map "
        f"({n_paths} per map), run by `_rollout_core` compiled and by its `.py_func`"
        " (the interpreted loop), on numpy arrays and on Python lists.\n"
    )
    table = [
        "| map | steps/path | numba us/path | python(lists) us/path | "
        "python(numpy) us/path | speed-up vs lists | vs numpy |",
        "|---|---|---|---|---|---|---|",
    ]
    settings = PBPFSettings()
    ratios = []
    for m in paper_maps():
        ws = m.workspace()
        p = plan(ws, m.start_m, m.goal_m, settings, rng=0)
        genes = np.concatenate([g.genes for g in p.history])[:n_paths]
        fast = [kernel_args(ws, m.start_m, m.goal_m, g, settings, False) for g in genes]
        lists = [kernel_args(ws, m.start_m, m.goal_m, g, settings, True) for g in genes]
        out_fast = [_rollout_core_jit(*a) for a in fast]
        out_slow = [_rollout_core(*a) for a in lists]
        # Same paths: same point counts, outcomes and lengths.
        assert all(
            a[:2] == b[:2] and math.isclose(a[4], b[4], rel_tol=1e-9, abs_tol=1e-12)
            for a, b in zip(out_fast, out_slow, strict=True)
        )
        steps = statistics.mean(o[0] - 1 for o in out_fast)
        t_jit = timed(lambda fast=fast: [_rollout_core_jit(*a) for a in fast], 5) / len(fast)
        t_py = timed(lambda lists=lists: [_rollout_core(*a) for a in lists], 3) / len(fast)
        t_np = timed(lambda fast=fast: [_rollout_core(*a) for a in fast], 1) / len(fast)
        ratios.append(t_py / t_jit)
        table.append(
            f"| {m.name} | {steps:.0f} | {1e6 * t_jit:.1f} | {1e6 * t_py:.0f} | "
            f"{1e6 * t_np:.0f} | {t_py / t_jit:.0f}x | {t_np / t_jit:.0f}x |"
        )
    print(fragment("rollout_speed_table", "\n".join(table)))
    worst = min(ratios)
    print(
        f"\nsmallest speed-up (against the faster interpreted variant, lists): {worst:.0f}x "
        f"(target >= 20x): {'PASS' if worst >= 20 else 'FAIL'}\n"
    )
    return worst >= 20


def bench_reproduce(runs):
    print(f"## 3-4. reproduce: {len(VARIANTS)} variants x 6 maps x {runs} runs\n")
    t0 = time.perf_counter()
    rows = reproduce_table2(runs=runs)
    seconds = time.perf_counter() - t0
    ok_time = seconds <= 60
    print(fragment("table2_full", to_markdown(rows)))
    print(
        f"reproduce wall time: {fragment('reproduce_s', f'{seconds:.1f} s')} for "
        f"{fragment('reproduce_runs', str(len(rows) * runs))} runs "
        f"(target <= 60 s): {'PASS' if ok_time else 'FAIL'}\n"
    )
    print(readme_summary(rows))
    print("Targets per map, default variant `via`:\n")
    table = [
        "| map | best reached | min clearance (m) | best <= paper best | "
        "mean <= paper mean | best/optimal | mean/optimal |",
        "|---|---|---|---|---|---|---|",
    ]
    all_ok = ok_time
    for r in rows:
        if r.variant != "via":
            continue
        best = r.result.best_run
        v = r.values()
        clear = r.result.workspace.path_clearance_m(best.path_m, r.result.settings.robot_radius_m)
        checks = (
            best.reached,
            clear >= -1e-12,
            v["best_m"] <= v["paper_best_m"],
            v["mean_m"] <= v["paper_mean_m"],
        )
        all_ok &= all(checks)
        table.append(
            f"| {r.map} | {'yes' if checks[0] else 'NO'} | {clear:.4f} | "
            f"{'yes' if checks[2] else 'NO'} ({v['best_m']:.3f} vs {v['paper_best_m']:.3f}) |"
            f" {'yes' if checks[3] else 'NO'} ({v['mean_m']:.3f} vs {v['paper_mean_m']:.3f})"
            f" | {v['best_over_optimal']:.3f} | {v['mean_over_optimal']:.3f} |"
        )
    print(fragment("targets_table", "\n".join(table)) + "\n")
    return all_ok


def readme_summary(rows) -> str:
    """The README's Table 2 and its sentences, as fragments."""
    via = [r.values() for r in rows if r.variant == "via"]
    paper = {r.map: r.values() for r in rows if r.variant == "paper"}
    table = [
        "| map | reached | best | mean | worst | std | paper best | paper mean | optimal | "
        "best / optimal |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in via:
        table.append(
            f"| {v['map']} | {v['success_rate']:.0%} | {v['best_m']:.3f} | {v['mean_m']:.3f} | "
            f"{v['worst_m']:.3f} | {v['std_m']:.3f} | {v['paper_best_m']:.3f} | "
            f"{v['paper_mean_m']:.3f} | {v['optimal_m']:.3f} | {v['best_over_optimal']:.3f} |"
        )
    # Percent over the optimum, to 0.1 % (+ 0.0: no "-0.0" where a sampled path rounds under).
    best = [round(100 * (v["best_over_optimal"] - 1), 1) + 0.0 for v in via]
    mean = [round(100 * (v["mean_over_optimal"] - 1), 1) + 0.0 for v in via]
    beats = all(v["best_m"] <= v["paper_best_m"] and v["mean_m"] <= v["paper_mean_m"] for v in via)
    trapped = [k for k, v in paper.items() if v["success_rate"] == 0]
    reached = {k: v for k, v in paper.items() if v["success_rate"] > 0}
    lengths = ", ".join(f"{v['best_m']:.3f}" for v in reached.values())
    return "\n".join(
        [
            "### For the README\n",
            fragment("table2", "\n".join(table)),
            "",
            f"Default planner: best and mean "
            f"{fragment('beats_paper', 'shorter than' if beats else 'NOT all shorter than')} "
            f"the paper's on all six maps, within "
            f"{fragment('best_within', f'{min(best):.1f}-{max(best):.1f} %')} (best) and "
            f"{fragment('mean_within', f'{min(mean):.1f}-{max(mean):.1f} %')} (mean) of the "
            f"optimum. The paper's gene set: trapped on "
            f"{fragment('paper_trapped', ' and '.join(trapped) or 'none')}; on "
            f"{', '.join(reached)} its best paths are "
            f"{fragment('paper_reached_m', lengths + ' m')}.\n",
        ]
    )


def bench_slider(repeats):
    from pbpf_lab.field import FieldParams, field_grid, force_terms
    from pbpf_lab.rollout import rollout
    from pbpf_lab.widgets import FieldExplorer

    m = paper_maps()[3]
    ws = m.workspace()
    print(
        f"## 5. The field under a slider ({m.name}, {ws.n_obstacles} obstacles, 200 x 150 grid), "
        f"median of {repeats} rounds, each timing every variant in turn\n"
    )
    # The app's own widget, its kr slider swept over the range the GA searches: every frame
    # has new gains, and a frame is everything a drag costs (field, path, draw, JPEG).
    explorer = FieldExplorer(ws, m.start_m, m.goal_m)
    gains = [FieldParams(ka=1.0, kr=float(k), rho0_m=0.2) for k in np.logspace(-8, -2, repeats)]
    q = np.stack(np.meshgrid(explorer.grid.x_m, explorer.grid.y_m), axis=-1)

    def frame(p):
        explorer.kr.value = p.kr

    variants = {
        "field on every cell (baseline)": lambda p: force_terms(q, ws, m.goal_m, p),
        "field_grid (blocks within reach)": lambda p: field_grid(ws, m.goal_m, p),
        "rollout of the path": lambda p: rollout(ws, m.start_m, m.goal_m, p),
        "figure draw alone": lambda p: explorer.figure.canvas.draw(),
        "FieldExplorer: one slider frame (all of it, the JPEG included)": frame,
    }
    times = {k: [] for k in variants}
    for p in gains:
        for k, fn in variants.items():
            t0 = time.perf_counter()
            fn(p)
            times[k].append(time.perf_counter() - t0)
    base = np.array(times["field on every cell (baseline)"])
    table = [
        "| step | ms (median) | / every-cell field (median of per-round ratios) |",
        "|---|---|---|",
    ]
    for k, v in times.items():
        table.append(f"| {k} | {1e3 * np.median(v):.2f} | {np.median(np.array(v) / base):.2f} |")
    print(fragment("slider_table", "\n".join(table)))
    ms = 1e3 * float(np.median(times[list(variants)[-1]]))
    print(
        f"\none slider frame: {fragment('slider_ms', f'{ms:.0f} ms')}, {1000 / ms:.0f} "
        f"frames/s (target <= 100 ms, "
        f"the limit of a response that feels instant): {'PASS' if ms <= 100 else 'FAIL'}\n"
    )
    return ms <= 100


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 runs per map, fewer repeats")
    args = ap.parse_args()
    warm_up()
    with record("bench_planning", save_it=not args.quick):  # a quick run writes nothing
        ok = bench_plan_speed(repeats=3 if args.quick else 7)
        ok &= bench_rollout_speed(n_paths=20 if args.quick else 60)
        ok &= bench_reproduce(runs=5 if args.quick else 30)
        ok &= bench_slider(repeats=20 if args.quick else 60)
        print("ALL TARGETS MET" if ok else "SOME TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
