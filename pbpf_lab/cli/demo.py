"""The whole pipeline on the bundled map0 with its Table 2 mission, and a report.

The same as ``pbpf-lab run <bundled map0.png> --start 1.305,0.653 --goal 0.326,0.653``, with
the map's true obstacles to score the detection (LE, RE) and the paper's Table 2 figures
beside the planner's. The simulated robot has 2 % wheel-speed noise (``--wheel-noise``), so
the report shows what executing a plan open-loop does.
"""

from __future__ import annotations

import argparse

from .run import add_common

DEFAULT_OUT = "pbpf-demo"
DEMO_WHEEL_NOISE = 0.02


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..maps import MAP_NAMES

    p.add_argument(
        "--map", choices=MAP_NAMES, default="map0", help="which bundled map (default map0)"
    )
    add_common(p, DEFAULT_OUT)


def run(args: argparse.Namespace) -> int:
    from ..maps import paper_map
    from .run import execute, settings_from

    m = paper_map(args.map)
    return execute(
        args,
        str(m.image_path),
        m.start_m,
        m.goal_m,
        settings_from(args, wheel_noise=DEMO_WHEEL_NOISE),
        truth_px=m.truth_px,
        paper=m.paper,
        metres_per_px=m.metres_per_px,
    )
