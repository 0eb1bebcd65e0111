"""Rerun the paper's Table 2 on the six bundled maps, beside the paper's figures and the optimum.

Every variant (paper, rho, rho+escape, via) runs ``--runs`` times on each map, seeds
S, S+1, ...; the tables (Markdown) go to stdout, and with ``--out DIR`` to
``DIR/table2.md`` and ``DIR/table2.csv``, written whole or not at all.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=30, help="runs per map and variant (default 30)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run (default 0)")
    p.add_argument("--out", metavar="DIR", help="write table2.md and table2.csv there")
    p.add_argument("--force", action="store_true", help="replace DIR if it exists")
    p.add_argument(
        "--variants",
        metavar="LIST",
        help="comma-separated subset of paper,rho,rho+escape,via (default all)",
    )
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")


def run(args: argparse.Namespace) -> int:
    import time

    from ..output import check_output_free, staged_directory, write_text
    from ..table2 import reproduce_table2, to_csv, to_markdown
    from ._progress import run_bar

    variants = tuple(v.strip() for v in args.variants.split(",")) if args.variants else None
    if args.out:
        check_output_free(args.out, args.force)  # before spending a minute computing
    t0 = time.perf_counter()
    check = getattr(args, "check_interrupt", None)
    with run_bar("Table 2", check) as progress:
        rows = reproduce_table2(
            runs=args.runs,
            seed=args.seed,
            variants=variants,
            progress=progress,
            workers=args.workers,
        )
    seconds = time.perf_counter() - t0
    n_runs = sum(r.result.stats.n_runs for r in rows)
    md = to_markdown(rows) + f"\n{len(rows)} experiments, {n_runs} runs in {seconds:.1f} s.\n"
    if args.out:
        with staged_directory(args.out, force=args.force, before_commit=check) as d:
            write_text(d / "table2.md", md)
            write_text(d / "table2.csv", to_csv(rows))
    print(md, end="")
    return 0
