"""Drive a mission: camera → obstacles → plan → commands → robot, the camera correcting each leg.

``pbpf-lab drive`` grabs a frame, finds the robot by its ArUco marker (``--robot-marker``,
``DICT_4X4_50``) and the obstacles around it (its chassis masked), plans with the PBPF from
where the robot stands to ``--goal``, makes the rotate-and-advance commands and drives them:
before each motion the robot's pose is measured on a fresh frame and the robot re-aimed at
its vertex (every 3 cm at most). By default the camera and the robot are simulated (the
bundled ``--map`` with its Table 2 mission, 2 % wheel noise), so it runs anywhere; with
``--camera DEVICE --port /dev/ttyUSB0`` it drives a real robot speaking the line protocol of
docs/robot.md.

With a calibration (docs/camera.md: ``--camera-model``, ``--floor-points`` or
``--floor-markers``, ``--floor-bounds``, as ``detect`` and ``run`` take them) the obstacles,
the robot's pose on every frame, the workspace and the goal are on the calibrated floor, in
its metres: the floor found on the first frame maps every frame after it (the camera is
taken to stay where it is). Without one, one scale (``--metres-per-px``) maps the frame.

The robot is stopped (``S``) when its marker is lost for more than ``--marker-lost-s``, when
it leaves the workspace or its disk would touch an obstacle, when the port goes away or a
motion is not acknowledged in time, and on Ctrl-C or SIGTERM. ``DIR`` (``--out``) then holds
``drive.log`` (every event, the stop and why), ``report.json`` (the measured and, simulated,
the true trajectory), ``commands.csv``, ``drive.png`` and ``report.html``, written whole.

Exit status: 0 when the robot reached the goal, 1 when no path reaches it (nothing was
driven), 2 when the robot was stopped or the input is bad (one line says why), 130 on Ctrl-C
or SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading

from .detect import add_calibration_options

DEFAULT_OUT = "pbpf-drive"
#: The simulated robot's wheel-speed error, as in the demo.
WHEEL_NOISE = 0.02


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``pbpf-lab drive``."""
    p.add_argument("--map", default="map0", help="simulated: the bundled map (default map0)")
    p.add_argument(
        "--start",
        metavar="X,Y",
        help="simulated: where the robot stands, m (default: the map's Table 2 start)",
    )
    p.add_argument(
        "--heading",
        type=float,
        default=0.0,
        metavar="DEG",
        help="simulated: the robot's heading at the start, deg CCW from +x",
    )
    p.add_argument("--goal", metavar="X,Y", help="the goal, m (simulated default: the map's)")
    p.add_argument(
        "--camera", metavar="DEVICE", help="a real camera (OpenCV index, file or URL); needs --port"
    )
    p.add_argument(
        "--port", metavar="PORT", help="the real robot's serial port (/dev/ttyUSB0); needs --camera"
    )
    p.add_argument("--baud", type=int, default=115200, help="the port's baud rate")
    p.add_argument(
        "--robot-marker",
        type=int,
        default=0,
        metavar="ID",
        help="the robot's ArUco marker, DICT_4X4_50 (default 0)",
    )
    p.add_argument(
        "--metres-per-px",
        type=float,
        default=None,
        metavar="S",
        help="the camera's scale, m/px (default 1.74/640, the paper's); a floor "
        "calibration gives it instead",
    )
    add_calibration_options(p)
    p.add_argument(
        "--robot-radius-m",
        type=float,
        default=0.03,
        metavar="R",
        help="the robot's radius, m (default 0.03)",
    )
    p.add_argument(
        "--wheel-noise",
        type=float,
        default=WHEEL_NOISE,
        metavar="SIGMA",
        help=f"simulated: relative wheel-speed error (default {WHEEL_NOISE:g})",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="simulated: take as long as the robot would (to watch it)",
    )
    p.add_argument(
        "--marker-lost-s",
        type=float,
        default=1.0,
        metavar="T",
        help="stop when the marker is not seen for T s (default 1)",
    )
    p.add_argument(
        "--ack-slack-s",
        type=float,
        default=1.0,
        metavar="T",
        help="stop when a motion is not acknowledged T s after it should have "
        "ended, at 1.5x its expected time (default 1)",
    )
    p.add_argument("--runs", type=int, default=30, help="PBPF runs (default 30)")
    p.add_argument("--seed", type=int, default=0, help="seed of the planner and simulation")
    p.add_argument("--workers", type=int, default=None, help="processes for the runs")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=DEFAULT_OUT,
        help=f"log and report folder (default {DEFAULT_OUT})",
    )
    p.add_argument("--force", action="store_true", help="replace DIR if it exists")


def _simulated_world(args, marker_id: int):
    """The simulated robot on the bundled map and the camera that renders it."""
    from ..drive import SimulatedCamera
    from ..driver import SimulatedRobot
    from ..maps import BUNDLED_SEEDS, paper_map
    from ..robot import RobotSettings
    from ..robot_scene import FrameRenderer, RobotLook
    from ..workspace import parse_point

    m = paper_map(args.map)
    start = parse_point(args.start, "start") if args.start else m.start_m
    look = RobotLook(marker_id=marker_id, chassis_radius_m=args.robot_radius_m)
    renderer = FrameRenderer(m.truth_px, look=look, seed=BUNDLED_SEEDS[m.name])
    bot = SimulatedRobot(
        (start[0], start[1], args.heading),
        RobotSettings(wheel_noise=args.wheel_noise),
        rng=args.seed,
        realtime=args.realtime,
    )
    goal = parse_point(args.goal, "goal") if args.goal else m.goal_m
    return SimulatedCamera(renderer, bot, rng=args.seed + 1), bot, goal


def open_world(args):
    """``(camera, robot, goal_m)``: simulated, or the real camera and serial robot.

    Tests replace this to put a fake robot on a pseudo-terminal in front of a simulated
    camera.
    """
    from ..errors import SettingsError
    from ..workspace import parse_point

    if (args.camera is None) != (args.port is None):
        raise SettingsError(
            "--camera and --port go together: a real robot is seen by a real "
            "camera (leave both out to simulate both)"
        )
    if args.port is None:
        return _simulated_world(args, args.robot_marker)
    from ..drive import VideoCamera
    from ..driver import SerialRobot, SerialSettings

    if args.goal is None:
        raise SettingsError("--goal X,Y is needed with a real robot")
    goal = parse_point(args.goal, "goal")
    device = args.camera.strip()
    camera = VideoCamera(int(device) if device.isascii() and device.isdigit() else device)
    return camera, SerialRobot(args.port, SerialSettings(baudrate=args.baud)), goal


@contextlib.contextmanager
def _sigterm_interrupts():
    # SIGTERM stops the robot as Ctrl-C does (a KeyboardInterrupt where the run is).
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def _signals_held():
    # While the log and report are written, Ctrl-C and SIGTERM wait: nothing is lost.
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    got: list[int] = []
    old = {
        s: signal.signal(s, lambda signum, frame: got.append(signum))
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield got
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _locate(args, calibration, frame):
    """The first frame's obstacles on the floor and the robot on it, and the robot's
    ``to_floor`` for the frames to come (pixels of the frame as taken).

    With ``--camera-model`` / ``--floor-points`` / ``--floor-markers`` the floor is the
    calibrated one (:func:`pbpf_lab.floor_detection.detect_on_floor`: markers found in this frame,
    the lens undone, the radii the tilt implies); the camera stays where it is, so the floor
    found on the first frame maps every later one.
    """
    from ..floor import FloorMap
    from ..floor_detection import detect_on_floor, locate
    from ..pose import detect_with_robot
    from ..scale import as_scale

    if calibration is None:
        d, sight = detect_with_robot(
            frame, args.robot_marker, metres_per_px=as_scale(args.metres_per_px)
        )
        h, w = d.image_shape
        located = locate(d, FloorMap.from_scale(d.metres_per_px, (w, h)))
        return located, sight, d.scale
    scale = None if calibration.calibrates_floor else as_scale(args.metres_per_px)
    located = detect_on_floor(
        frame, calibration, metres_per_px=scale, robot_marker=args.robot_marker
    )
    return located, located.robot, located.floor.as_taken()


def _first_frame(args, camera, robot):
    """A frame the robot's marker is decoded on, grabbing frames for up to
    ``--marker-lost-s`` (on the driver's clock), as the drive waits for a lost marker: a
    frame can miss it (blur, glare, a hand over it). The last frame when none did.
    """
    from ..pose import find_robot

    t0 = float(robot.now())
    while True:
        frame = camera.grab()
        if find_robot(frame, args.robot_marker, to_floor=1.0).found:
            return frame
        if float(robot.now()) - t0 >= args.marker_lost_s:
            return frame


def _plan(args, calibration, camera, robot, goal):
    """The first frame's robot and obstacles (on the floor), the plan and its commands."""
    from ..commands import CommandSettings, path_to_commands
    from ..errors import RobotError
    from ..experiment import run_experiment
    from ..pbpf import PBPFSettings
    from ..rollout import RolloutSettings
    from ..workspace import check_mission

    frame = _first_frame(args, camera, robot)
    located, sight, to_floor = _locate(args, calibration, frame)
    if not sight.found:
        raise RobotError(
            f"{sight.reason} (in {args.marker_lost_s:g} s of frames before the drive): "
            "nothing was driven"
        )
    ws = located.workspace()
    p = sight.pose
    planner = PBPFSettings(rollout=RolloutSettings(robot_radius_m=args.robot_radius_m))
    start, goal = check_mission(ws, (p.x_m, p.y_m), goal, args.robot_radius_m)
    ex = run_experiment(
        ws, start, goal, planner, runs=args.runs, seed=args.seed, workers=args.workers
    )
    best = ex.best_run
    plan = (frame, located, sight, to_floor)
    if not best.reached:
        return plan, ex, None
    cmds = path_to_commands(
        best.path_m, CommandSettings(initial_heading_deg=p.heading_deg), ws, args.robot_radius_m
    )
    return plan, ex, cmds


def _figure(result, located, frame):
    """The drive over the first frame: as taken at one scale, or the calibrated floor seen
    from above (the frame resampled on the floor's grid, its pixel centres on the scale's
    grid as ``plot_drive`` draws them).
    """
    ws = located.workspace()
    if not located.calibrated:
        d = located.detection
        return result.plot(workspace=ws, image=frame, metres_per_px=d.metres_per_px)
    floor = located.floor.as_taken()
    s = floor.median_metres_per_px()
    nx, ny = (int(v / s) + 2 for v in (ws.width_m, ws.height_m))
    region = (-s / 2, (nx - 0.5) * s, -s / 2, (ny - 0.5) * s)
    above, _ = floor.rectify(frame, s, region)
    return result.plot(workspace=ws, image=above, metres_per_px=s)


def _write(args, result, plan, cmds) -> None:
    from ..figures import figure_png
    from ..report import Section, write_report

    frame, located, sight, _ = plan
    ws = located.workspace()
    fig = _figure(result, located, frame)
    err = result.measurement_errors()
    rows = [
        ("outcome", result.outcome.value),
        ("stop", "-" if result.stop is None else result.stop.value),
        ("motions", str(result.n_moves)),
        ("final error, measured", f"{1000 * result.final_error_m:.1f} mm"),
    ]
    if result.true_poses_m is not None:
        rows += [
            ("final error, true", f"{1000 * result.true_final_error_m:.1f} mm"),
            (
                "clearance, true trajectory",
                f"{1000 * result.clearance_m(ws, args.robot_radius_m):.1f} mm",
            ),
        ]
    if err is not None:
        rows += [
            (
                "measured vs true position, RMS / max",
                f"{1000 * (err[0] ** 2).mean() ** 0.5:.2f} / {1000 * err[0].max():.2f} mm",
            ),
            (
                "measured vs true heading, RMS / max",
                f"{(err[1] ** 2).mean() ** 0.5:.2f} / {err[1].max():.2f} deg",
            ),
        ]
    rows.append(("floor", located.describe()))
    report = {
        "drive": result.to_dict(),
        "robot_at_start": sight.to_dict(),
        "detect": located.to_dict(),
        "commands": cmds.to_dict(),
        "settings": {
            k: v
            for k, v in vars(args).items()
            if not k.startswith("_") and isinstance(v, (str, int, float, bool, type(None)))
        },
    }
    sections = [
        Section("The drive", result.reason, figure_png(fig), "drive.png", rows),
        Section("Log", "drive.log holds every event, the stop and why."),
    ]
    write_report(
        args.out,
        report,
        "pbpf_lab drive",
        result.reason,
        rows[:3],
        sections,
        extra_files={
            "drive.log": result.log_text(),
            "commands.csv": cmds.to_csv(),
            "sent.txt": "".join(s + "\n" for s in result.sent),
        },
        force=args.force,
    )


def run(args: argparse.Namespace) -> int:
    """``pbpf-lab drive``."""
    from ..drive import DriveSettings, StopReason, drive
    from ..errors import RobotError
    from ..output import check_output_free, printable
    from .detect import calibration_from

    check_output_free(args.out, args.force)  # before any work
    calibration = calibration_from(args)  # its files read before the robot is connected
    if calibration is not None:
        calibration.check_robot_marker(args.robot_marker)
    settings = DriveSettings(
        marker_lost_s=args.marker_lost_s,
        ack_slack_s=args.ack_slack_s,
        robot_radius_m=args.robot_radius_m,
    )
    camera, robot, goal = open_world(args)
    try:
        with _sigterm_interrupts():
            try:
                plan, ex, cmds = _plan(args, calibration, camera, robot, goal)
            except BaseException:
                robot.stop()
                raise
            if cmds is None:
                print(f"no path reaches the goal: {ex.best_run.reason}; nothing was driven")
                return 1
            if sys.stderr.isatty():
                print(f"driving {len(cmds)} commands ...", file=sys.stderr)
            result = drive(
                cmds,
                camera,
                robot,
                plan[1].workspace(),
                marker_id=args.robot_marker,
                to_floor=plan[3],
                start_pose=plan[2].pose,
                settings=settings,
            )
        with _signals_held() as got:
            _write(args, result, plan, cmds)
    finally:
        robot.close()
        if hasattr(camera, "close"):
            camera.close()
    out = printable(args.out)
    if result.stop is StopReason.INTERRUPTED or got:
        raise KeyboardInterrupt
    if result.stop is not None:
        raise RobotError(f"stopped ({result.stop.value}): {result.reason}; log in {out}/drive.log")
    print(f"{result.reason}; {1000 * result.final_error_m:.1f} mm from the goal (measured)")
    print(f"report: {out}/report.html")
    return 0
