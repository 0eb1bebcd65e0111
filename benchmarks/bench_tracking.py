"""Commands a robot can drive, on the paper's Table 2 missions.

For each map: the best of 30 PBPF runs (seeds 0-29, the default planner, robot radius 3 cm)
becomes commands two ways, the old (every merged vertex of the path) and the new (shortcuts
within the path's clearance, ``pbpf_lab.tracking.shortcut_path``); the optimal path's own
commands (every 5 mm sample merged) are the yardstick of turning. Each command list is then
executed ``ROBOT_SEEDS`` times with the demo's 2 % wheel noise, open loop and with camera
feedback every 3 cm, and each executed trajectory is checked against the true obstacles.

Columns: commands and total turning (deg) of each command list; turning over the optimum's;
the length of the planned path (eq. 11) and of the commanded polyline; the commanded
polyline's clearance from the inflated obstacles (mm); for each way of executing, how many
of the ``ROBOT_SEEDS`` trajectories touched an obstacle, and the smallest clearance of the
median trajectory and of the worst (mm).

Run: ``PYTHONPATH=. python benchmarks/bench_tracking.py`` (about a minute on 2 cores); it
writes benchmarks/results/bench_tracking.md (the docs quote it).
"""

from __future__ import annotations

import sys

import numpy as np
from _results import fragment, record

from pbpf_lab.commands import CommandSettings, path_to_commands
from pbpf_lab.experiment import run_experiment
from pbpf_lab.maps import MAP_NAMES, paper_map
from pbpf_lab.robot import RobotSettings, simulate

ROBOT_RADIUS_M = 0.03
WHEEL_NOISE = 0.02  # the demo's (pbpf_lab.cli.demo.DEMO_WHEEL_NOISE)
RELOCALIZE_EVERY_M = 0.03  # pbpf_lab.cli.run.RELOCALIZE_EVERY_M
ROBOT_SEEDS = 20


def executed(cmds, ws, feedback: bool) -> tuple[int, float, float]:
    s = RobotSettings(
        wheel_noise=WHEEL_NOISE, relocalize_every_m=RELOCALIZE_EVERY_M if feedback else 0.0
    )
    clear = np.array(
        [simulate(cmds, s, rng=k).clearance_m(ws, ROBOT_RADIUS_M) for k in range(ROBOT_SEEDS)]
    )
    return int((clear < 0).sum()), float(np.median(clear)), float(clear.min())


def main() -> int:
    with record("bench_tracking"):
        return table()


def table() -> int:
    rows = []
    for name in MAP_NAMES:
        m = paper_map(name)
        ws = m.workspace()
        ex = run_experiment(ws, m.start_m, m.goal_m, runs=30, seed=0)
        path = ex.best_run.path_m
        old = path_to_commands(path, CommandSettings(shortcut=False))
        new = path_to_commands(path, CommandSettings(), ws, ROBOT_RADIUS_M)
        opt = path_to_commands(ex.optimal.path_m)
        rows.append(
            (
                name,
                len(old),
                old.rotation_deg,
                len(new),
                new.rotation_deg,
                opt.rotation_deg,
                new.path_length_m,
                new.distance_m,
                1000 * ws.path_clearance_m(new.vertices_m, ROBOT_RADIUS_M),
                executed(old, ws, False),
                executed(new, ws, False),
                executed(new, ws, True),
            )
        )
    n = ROBOT_SEEDS
    print(
        f"Table 2 missions, best of 30 runs; robot radius {ROBOT_RADIUS_M} m, "
        f"{100 * WHEEL_NOISE:g} % wheel noise, {n} robot seeds; clearances in mm\n"
    )
    print(
        "| map | old cmds | old turn° | new cmds | new turn° | optimum turn° | new/opt turn "
        "| path m (eq. 11) | commanded m | commanded clearance | old, open loop: touched, "
        "median, worst | new, open loop | new, camera feedback |"
    )
    print("|---|" + "---|" * 12)
    for name, no, to, nn, tn, topt, lp, lc, cc, eo, en, ef in rows:

        def ex_(e):
            return f"{e[0]}/{n}, {1000 * e[1]:.1f}, {1000 * e[2]:.1f}"

        print(
            f"| {name} | {no} | {to:.0f} | {nn} | {tn:.0f} | {topt:.0f} | {tn / topt:.2f} "
            f"| {lp:.3f} | {lc:.3f} | {cc:.1f} | {ex_(eo)} | {ex_(en)} | {ex_(ef)} |"
        )
    docs = [
        "| map | commands before | turning before | commands | turning | optimum's turning "
        "| ratio | commanded clearance |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, no, to, nn, tn, topt, _, _, cc, *_ in rows:
        docs.append(
            f"| {name} | {no} | {to:.0f}° | {nn} | {tn:.0f}° | {topt:.0f}° | {tn / topt:.2f} "
            f"| {cc:.1f} mm |"
        )
    print("\n" + fragment("commands_table", "\n".join(docs)))
    name, no, to, nn, tn, topt = rows[0][:6]  # map0, the demo's map, for the README
    touched = sum(r[11][0] for r in rows)
    print(
        f"\n{name}: {fragment('map0_commands', f'{nn} commands turning {tn:.0f}°')} "
        f"(the optimum's turn {fragment('map0_optimum_turn', f'{topt:.0f}°')}; every merged "
        f"vertex of the raw path: {fragment('map0_raw_commands', f'{no} commands and {to:.0f}°')}"
        f"); with camera feedback "
        f"{fragment('feedback_touched', f'{touched} of {len(rows) * n}')} noisy runs touched "
        "an obstacle."
    )
    ok = all(r[3] <= 20 and r[4] <= 1.3 * r[5] and r[11][0] == 0 for r in rows)
    print(
        f"\ntargets (<= 20 commands, turning <= 1.3 x the optimum's, no touch with camera "
        f"feedback) met on every map: {ok}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
