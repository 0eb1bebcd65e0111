"""Run the whole method on an image: obstacles, path, motion commands, and a report.

``pbpf-lab run IMAGE --start X,Y --goal X,Y`` detects the obstacles (as ``pbpf-lab detect``),
plans with the PBPF over ``--runs`` seeds (as ``pbpf-lab plan --obstacles``), turns the best
path, simplified into shortcuts that keep clear of the obstacles, into rotate-and-advance
commands and executes them on a simulated differential-drive robot that the camera locates
every 3 cm (``--open-loop``: blind, as the paper issues them); the report says whether it
touched an obstacle. It writes ``DIR/report.html`` (figures and numbers, readable offline),
``DIR/report.json``, ``DIR/commands.csv`` and ``DIR/commands.json``, and one PNG per
figure. The folder is complete or absent: written aside and moved into place at the end.

Exit status: 0 when a path reached the goal, 1 when none did (the report says why), 2 on bad
input (the stage that refused it is named).
"""

from __future__ import annotations

import argparse
import sys

DEFAULT_OUT = "pbpf-report"
#: How often the camera locates the executing robot, m of advance (camera feedback).
RELOCALIZE_EVERY_M = 0.03


def add_common(p: argparse.ArgumentParser, default_out: str) -> None:
    """Options ``run`` and ``demo`` share."""
    p.add_argument(
        "--runs",
        type=int,
        default=30,
        help="PBPF runs, seeds S, S+1, ... (default 30, as in the paper)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first run (default 0)")
    p.add_argument(
        "--heading",
        type=float,
        default=0.0,
        metavar="DEG",
        help="the robot's initial heading, degrees CCW from +x as seen from the camera (default 0)",
    )
    p.add_argument(
        "--wheel-noise",
        type=float,
        default=None,
        metavar="SIGMA",
        help="relative wheel-speed error of the simulated robot, per motion",
    )
    p.add_argument(
        "--open-loop",
        action="store_true",
        help="execute the commands blind, without the camera locating the robot "
        f"every {100 * RELOCALIZE_EVERY_M:g} cm",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="processes for the runs (default: one per core)"
    )
    p.add_argument(
        "--out", metavar="DIR", default=default_out, help=f"report folder (default {default_out})"
    )
    p.add_argument("--force", action="store_true", help="replace DIR if it exists")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``pbpf-lab run``."""
    from .detect import add_detector_options

    add_detector_options(p)
    p.add_argument("--start", required=True, metavar="X,Y", help="start in metres")
    p.add_argument("--goal", required=True, metavar="X,Y", help="goal in metres")
    add_common(p, DEFAULT_OUT)


def settings_from(args, wheel_noise: float = 0.0, detection=None):
    """The :class:`~pbpf_lab.pipeline.PipelineSettings` the command line asks for."""
    from ..commands import CommandSettings
    from ..detection import DetectionSettings
    from ..pipeline import PipelineSettings
    from ..robot import RobotSettings

    noise = wheel_noise if args.wheel_noise is None else args.wheel_noise
    every = 0.0 if args.open_loop else RELOCALIZE_EVERY_M
    return PipelineSettings(
        runs=args.runs,
        seed=args.seed,
        detection=detection or DetectionSettings(),
        commands=CommandSettings(initial_heading_deg=args.heading),
        robot=RobotSettings(wheel_noise=noise, relocalize_every_m=every),
    )


def execute(
    args, image, start_m, goal_m, settings, *, truth_px=None, paper=None, **detect_kw
) -> int:
    """Run the pipeline with a progress bar, write the report, say where it is."""
    from ..output import check_output_free, printable
    from ..pipeline import run_pipeline
    from ..report import write_pipeline_report
    from ._progress import run_bar

    check_output_free(args.out, args.force)  # before any work
    # Detection shows no bar of its own; on a first run it also compiles the kernels (a few
    # seconds), so tell a person at a terminal what is happening. Only at a terminal: a
    # refused image must still give exactly one line on stderr.
    if sys.stderr.isatty():
        print("detecting obstacles ...", file=sys.stderr)
    check = getattr(args, "check_interrupt", None)
    with run_bar("planning", check) as progress:
        result = run_pipeline(
            image,
            start_m,
            goal_m,
            settings=settings,
            truth_px=truth_px,
            workers=args.workers,
            progress=progress,
            **detect_kw,
        )
    print("drawing the report ...", file=sys.stderr)
    write_pipeline_report(
        result,
        args.out,
        force=args.force,
        paper=paper,
        progress=None if check is None else lambda message: check(),
    )
    print(result.reason)
    print(f"report: {printable(args.out)}/report.html")
    return 0 if result.reached else 1


def run(args: argparse.Namespace) -> int:
    """``pbpf-lab run``: the whole method on one image, and its report."""
    from ..workspace import parse_point
    from .detect import detector_kwargs, image_source

    start, goal = parse_point(args.start, "start"), parse_point(args.goal, "goal")
    kwargs = detector_kwargs(args)
    settings = settings_from(args, detection=kwargs.pop("settings"))
    robot = {} if args.robot_marker is None else {"robot_marker": args.robot_marker}
    return execute(args, image_source(args), start, goal, settings, **kwargs, **robot)
