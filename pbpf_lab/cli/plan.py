"""Plan a path among circular obstacles with the pseudo-bacterial potential field (PBPF).

``pbpf-lab plan --map map0`` plans the paper's Table 2 mission on a bundled map;
``pbpf-lab plan --obstacles obstacles.json --start X,Y --goal X,Y`` plans on what
``pbpf-lab detect --json`` printed. Metres throughout, image frame (x right, y down).
With ``--runs N`` the planner runs N times with seeds S, S+1, ... (``--runs 1 --seed S+i``
replays run i) and the summary gives best/mean/worst/std over the runs that reached the
goal. ``--json`` prints one JSON object on stdout; progress goes to stderr.

Exit status: 0 when the best run reached the goal, 1 when no run did (the output says
why: stuck, collided, unreachable, ...), 2 on bad input.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..maps import MAP_NAMES

    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--map", choices=MAP_NAMES, help="a bundled map, with its Table 2 mission")
    src.add_argument(
        "--obstacles", metavar="FILE.json", help="obstacles as printed by `pbpf-lab detect --json`"
    )
    p.add_argument("--start", metavar="X,Y", help="start in metres (default: the map's)")
    p.add_argument("--goal", metavar="X,Y", help="goal in metres (default: the map's)")
    p.add_argument("--runs", type=int, default=1, help="independent runs (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run (default 0)")
    p.add_argument(
        "--robot-radius",
        type=float,
        default=0.03,
        metavar="M",
        help="robot radius in metres (default 0.03)",
    )
    p.add_argument(
        "--genes",
        choices=("via", "rho", "paper"),
        default="via",
        help="gene set: via = (ka, kr, rho0, one via-point), the default; "
        "rho = (ka, kr, rho0); paper = (ka, kr) as in the paper",
    )
    p.add_argument(
        "--escape",
        type=int,
        default=0,
        metavar="N",
        help="virtual obstacles allowed to escape traps (default 0: none)",
    )
    p.add_argument(
        "--step",
        type=float,
        default=0.005,
        metavar="M",
        help="step length in metres (default 0.005)",
    )
    p.add_argument(
        "--max-steps",
        type=int,
        default=4000,
        metavar="N",
        help="step budget per path (default 4000, 20 m at 5 mm)",
    )
    p.add_argument("--population", type=int, default=None, help="bacteria per generation")
    p.add_argument("--generations", type=int, default=None, help="generations per run")
    p.add_argument(
        "--workers", type=int, default=None, help="processes for --runs > 1 (default: one per core)"
    )
    p.add_argument("--figure", metavar="FILE.png", help="also draw the best plan to a PNG")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def settings_from(args):
    """The :class:`PBPFSettings` the command line asks for."""
    from dataclasses import replace

    from ..pbga import PBGASettings
    from ..pbpf import PBPFSettings
    from ..rollout import RolloutSettings

    ga = PBGASettings()
    if args.population is not None:
        ga = replace(ga, population=args.population)
    if args.generations is not None:
        ga = replace(ga, generations=args.generations)
    ro = RolloutSettings(
        step_m=args.step,
        robot_radius_m=args.robot_radius,
        max_virtual=args.escape,
        max_steps=args.max_steps,
    )
    return PBPFSettings(genes=args.genes, rollout=ro, ga=ga)


def mission_from(args):
    """``(name or None, workspace, start_m, goal_m, paper result or None)``."""
    from ..errors import MissionError
    from ..maps import paper_map
    from ..workspace import Workspace, parse_point

    if args.map:
        m = paper_map(args.map)
        ws, start, goal, paper = m.workspace(), m.start_m, m.goal_m, m.paper
    else:
        if not (args.start and args.goal):
            raise MissionError("--obstacles needs --start X,Y and --goal X,Y (metres)")
        ws, start, goal, paper = Workspace.from_json(args.obstacles), None, None, None
    if args.start:
        start = parse_point(args.start, "start")
    if args.goal:
        goal = parse_point(args.goal, "goal")
    return args.map, ws, start, goal, paper


def _summary(name, ex, paper) -> str:
    best = ex.best_run
    s = ex.stats
    g = best.genes
    where = name or "obstacles file"
    lines = [
        f"{where}: {ex.workspace.n_obstacles} obstacles, start ({ex.start_m[0]:.3f}, "
        f"{ex.start_m[1]:.3f}) m -> goal ({ex.goal_m[0]:.3f}, {ex.goal_m[1]:.3f}) m, "
        f"robot radius {ex.settings.robot_radius_m:g} m, genes '{ex.settings.genes}'"
    ]
    lines.append(f"best run (seed {best.seed}): {best.outcome.value}, {best.length_m:.3f} m")
    lines.append(f"  {best.reason}")
    gains = f"ka={g['ka']:.4g}, kr={g['kr']:.4g} (kr/ka={g['kr'] / g['ka']:.3g})"
    gains += f", rho0={g.get('rho0_m', ex.settings.rho0_m):.3f} m"
    vias = [(g[f"via{i}_x_m"], g[f"via{i}_y_m"]) for i in range(1, 9) if f"via{i}_x_m" in g]
    if vias:
        gains += ", via " + " ".join(f"({x:.3f}, {y:.3f})" for x, y in vias) + " m"
    lines.append(f"  {gains}")
    if s.n_runs > 1 and s.n_reached:
        lines.append(
            f"{s.n_runs} runs: {s.n_reached} reached ({s.success_rate:.0%}); over "
            f"those: best {s.best_m:.3f}, mean {s.mean_m:.3f}, worst {s.worst_m:.3f},"
            f" std {s.std_m:.3f} m"
        )
    elif s.n_runs > 1:
        lines.append(f"{s.n_runs} runs: none reached the goal")
        failed = sorted({r.outcome.value for r in ex.runs if not r.reached})
        if failed:
            lines.append(f"  failures: {', '.join(failed)}")
    opt = ex.optimal
    lines.append(f"optimal: {opt.reason}")
    if paper is not None:
        lines.append(
            f"paper (Table 2, {paper.runs} runs): best {paper.best_m:.3f}, mean "
            f"{paper.mean_m:.3f}, worst {paper.worst_m:.3f}, std {paper.std_m:.3f} m"
        )
    lines.append(f"time: {ex.seconds:.2f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..experiment import run_experiment
    from ..output import check_output_file, json_text, write_bytes
    from ._progress import run_bar

    if args.figure:
        check_output_file(args.figure)  # before the work, not after it
    name, ws, start, goal, paper = mission_from(args)
    settings = settings_from(args)
    check = getattr(args, "check_interrupt", None)
    with run_bar(check=check) as progress:
        ex = run_experiment(
            ws,
            start,
            goal,
            settings,
            runs=args.runs,
            seed=args.seed,
            progress=progress if args.runs > 1 else None,
            workers=args.workers,
        )
    if args.figure:
        from ..figures import figure_png

        png = figure_png(ex.replay(record=False).plot(), dpi=120)
        if check is not None:
            check()
        write_bytes(args.figure, png)
    if args.json:
        d = {"map": name, **ex.to_dict()}
        if paper is not None:
            d["paper"] = {k: getattr(paper, k) for k in paper.__dataclass_fields__}
        print(json_text(d, indent=None))
    else:
        print(_summary(name, ex, paper))
    return 0 if ex.best_run.reached else 1
