"""Find the circular obstacles in an overhead image with the GMF (paper eq. 3, 7-12).

Without ``--template`` or ``--radius`` the bundled obstacle template is used, so
``pbpf-lab detect images/map0.png`` works from the repository. ``--json`` prints the result
(obstacles in px and m, DC, timing) on stdout in the shape ``pbpf-lab plan`` reads back.
``--camera 0`` grabs one frame from the first camera instead of reading a file.

With a calibration (docs/camera.md) the obstacles are placed on the floor in metres:
``--camera-model`` undoes the lens (``pbpf-lab calibrate``), ``--floor-points`` or
``--floor-markers`` give the floor's plane, and the detector searches the radii at which the
camera sees the obstacles across the workspace. The output says which calibration was used.
"""

from __future__ import annotations

import argparse


def add_detector_options(parser: argparse.ArgumentParser) -> None:
    """The image and the options that shape the detector (shared with ``pbpf-lab run``)."""
    parser.add_argument("image", nargs="?", help="the overhead image (PNG, JPEG, TIFF, BMP)")
    parser.add_argument(
        "--camera",
        metavar="DEVICE",
        help="grab one frame from a camera instead of reading IMAGE: an OpenCV "
        "device index (0 is the first camera) or a video file or URL",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--template",
        metavar="T.png",
        help="an image of one obstacle on its floor (default: the bundled one)",
    )
    which.add_argument(
        "--radius",
        type=float,
        metavar="PX",
        help="use a uniform disk of this radius (px) as the template",
    )
    parser.add_argument(
        "--background",
        metavar="EMPTY.png",
        help="an image of the empty workspace, for the floor's statistics",
    )
    parser.add_argument(
        "--radius-range",
        metavar="RMIN:RMAX",
        help="look for obstacles with radii from RMIN to RMAX px: a bank of as "
        "many filters as the range needs (default: 90-102 %% of the "
        "template's radius)",
    )
    # radius.RADIUS_METHODS, written out: importing it would load numba for every --help.
    parser.add_argument(
        "--radius-method",
        choices=("edges", "area"),
        default="edges",
        help="measure each radius at the obstacle's edge along 64 rays "
        "(default; robust to a floor's grain) or from its support's area "
        "as the paper does (eq. 10)",
    )
    scale = parser.add_mutually_exclusive_group()
    scale.add_argument(
        "--metres-per-px",
        type=float,
        default=None,
        metavar="S",
        help="scale in m/px (default: 1.74/640, the paper's camera)",
    )
    scale.add_argument(
        "--obstacle-diameter-m",
        type=float,
        default=None,
        metavar="D",
        help="measure the scale from the picture: the obstacles are D m across",
    )
    scale.add_argument(
        "--scale-points",
        metavar="X1,Y1,X2,Y2",
        help="measure the scale from two image points (px) that lie --scale-distance-m apart",
    )
    parser.add_argument(
        "--scale-distance-m",
        type=float,
        default=None,
        metavar="D",
        help="the distance between the two --scale-points, m",
    )
    parser.add_argument(
        "--robot-marker",
        type=int,
        default=None,
        metavar="ID",
        help="the robot carries ArUco marker ID (DICT_4X4_50, 0-49): report its pose and "
        "never take its chassis for an obstacle",
    )
    add_calibration_options(parser)


def add_calibration_options(parser: argparse.ArgumentParser) -> None:
    """The camera's lens and the floor's plane (docs/camera.md)."""
    cal = parser.add_argument_group("camera calibration (docs/camera.md)")
    cal.add_argument(
        "--camera-model",
        metavar="CAMERA.json",
        help="the lens, as `pbpf-lab calibrate` measured it: its distortion is undone",
    )
    floor = cal.add_mutually_exclusive_group()
    floor.add_argument(
        "--floor-points",
        metavar="POINTS.json",
        help="four or more [u_px, v_px, x_m, y_m]: pixels of the frame as taken and their "
        "floor positions; obstacles are then placed on the floor",
    )
    floor.add_argument(
        "--floor-markers",
        metavar="LAYOUT.json",
        help="printed ArUco markers at known floor positions, found in the frame",
    )
    cal.add_argument(
        "--floor-bounds",
        metavar="W,H",
        help="the workspace [0, W] x [0, H] on the floor, m (default: the largest the "
        "camera sees from the floor's origin)",
    )


def calibration_from(args: argparse.Namespace):
    """The :class:`~pbpf_lab.floor_detection.FloorCalibration` the options give, or None."""
    if not any(
        getattr(args, k, None) is not None
        for k in ("camera_model", "floor_points", "floor_markers", "floor_bounds")
    ):
        return None
    from ..camera import load_camera_model
    from ..errors import CalibrationError
    from ..floor import read_floor_points
    from ..floor_detection import FloorCalibration
    from ..markers import read_marker_layout

    points = None if args.floor_points is None else read_floor_points(args.floor_points)
    markers = None if args.floor_markers is None else read_marker_layout(args.floor_markers)
    if args.floor_bounds is not None and points is None and markers is None:
        raise CalibrationError("--floor-bounds needs --floor-points or --floor-markers")
    if (points is not None or markers is not None) and (
        args.metres_per_px is not None or getattr(args, "scale_points", None) is not None
    ):
        raise CalibrationError(
            "the floor calibration gives the scale: drop --metres-per-px / --scale-points"
        )
    return FloorCalibration(
        camera=None if args.camera_model is None else load_camera_model(args.camera_model),
        points=points,
        markers=markers,
        bounds_m=args.floor_bounds,
    )


def image_source(args: argparse.Namespace):
    """The image the command works on: ``args.image`` (a path) or one frame grabbed from
    ``--camera``. Exactly one of the two must be given.
    """
    from ..errors import ImageError

    if (args.image is None) == (args.camera is None):
        raise ImageError("give an IMAGE or --camera DEVICE (one of the two)")
    if args.camera is None:
        return args.image
    from ..scene import capture_frame

    device = args.camera.strip()
    return capture_frame(int(device) if device.isascii() and device.isdigit() else device)


def detector_kwargs(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`~pbpf_lab.detection.detect` (and
    :func:`~pbpf_lab.pipeline.run_pipeline`) the detector options ask for, checked before any
    work: the template, background, scale and, in ``settings``, the radius range and
    method.
    """
    from ..detection import DetectionSettings, parse_radius_range
    from ..errors import SettingsError
    from ..scale import as_scale, from_points, parse_points

    if (args.scale_points is None) != (args.scale_distance_m is None):
        raise SettingsError("--scale-points and --scale-distance-m go together")
    if args.scale_points is not None:
        scale = from_points(*parse_points(args.scale_points), args.scale_distance_m)
    else:
        scale = as_scale(args.metres_per_px)
    radius_range = None if args.radius_range is None else parse_radius_range(args.radius_range)
    kwargs = dict(
        template=args.template,
        radius_px=args.radius,
        background=args.background,
        metres_per_px=scale,
        obstacle_diameter_m=args.obstacle_diameter_m,
        settings=DetectionSettings(radius_range_px=radius_range, radius_method=args.radius_method),
    )
    calibration = calibration_from(args)
    if calibration is not None:
        kwargs["calibration"] = calibration
        if calibration.calibrates_floor:
            kwargs["metres_per_px"] = None  # the floor gives it
    return kwargs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``pbpf-lab detect``: the detector's, the calibration's, ``--json``."""
    add_detector_options(parser)
    parser.add_argument("--json", action="store_true", help="print JSON on stdout")


def _table(located) -> str:
    from ..output import printable

    d = located.detection
    scale = (
        f"calibrated: {located.describe()}"
        if located.calibrated
        else f"{d.metres_per_px:.6g} m/px ({d.scale.detail})"
    )
    dropped = int((~located.kept).sum())
    lines = [
        f"{printable(d.image_path or 'camera frame')}: {d.image_shape[1]} x "
        f"{d.image_shape[0]} px, {scale}, template {d.template.source} "
        f"(r = {d.template.radius_px:.2f} px), floor from the {d.gmf.floor.source}",
        f"{located.n_obstacles} obstacle(s); {d.reason}"
        + (f"; {dropped} on a printed marker, left out" if dropped else ""),
    ]
    if located.n_obstacles:
        lines.append(
            f"{'#':>3} {'x_px':>8} {'y_px':>8} {'r_px':>7} {'x_m':>7} {'y_m':>7} "
            f"{'r_m':>7} {'dc':>6}"
            + ("  (px: the frame with the lens undone)" if located.floor.undone else "")
        )
        for k, ((x, y, r), (xm, ym, rm), dc) in enumerate(
            zip(
                located.obstacles_px,
                located.obstacles_m,
                d.dc_per_obstacle[located.kept],
                strict=True,
            )
        ):
            lines.append(
                f"{k:>3} {x:8.2f} {y:8.2f} {r:7.2f} {xm:7.4f} {ym:7.4f} {rm:7.4f} {dc:6.3f}"
            )
        lines.append(f"image DC (weakest obstacle): {d.dc:.3f}")
    lines.append(f"time: {d.seconds * 1e3:.1f} ms")
    return "\n".join(lines)


def detect_frame(args: argparse.Namespace, image, kwargs: dict):
    """The detection placed on the floor (:class:`~pbpf_lab.floor_detection.FloorDetection`: by the
    calibration, or one scale without one) and, with ``--robot-marker``, the robot's
    :class:`~pbpf_lab.pose.Sighting` (None without it).
    """
    from ..detection import detect
    from ..floor import FloorMap
    from ..floor_detection import detect_on_floor, locate

    kwargs = dict(kwargs)
    calibration = kwargs.pop("calibration", None)
    if calibration is not None:
        located = detect_on_floor(image, calibration, robot_marker=args.robot_marker, **kwargs)
        return located, located.robot
    if args.robot_marker is None:
        d, robot = detect(image, **kwargs), None
    else:
        from ..pose import detect_with_robot

        d, robot = detect_with_robot(image, args.robot_marker, **kwargs)
    h, w = d.image_shape
    return locate(d, FloorMap.from_scale(d.metres_per_px, (w, h))), robot


def run(args: argparse.Namespace) -> int:
    """``pbpf-lab detect``: the table, or ``--json``; with ``--robot-marker`` the robot too."""
    located, robot = detect_frame(args, image_source(args), detector_kwargs(args))
    if args.json:
        from ..output import json_text

        out = located.to_dict()
        if robot is not None:
            out["robot"] = robot.to_dict()
            out["robot_reason"] = robot.reason
        print(json_text(out))
    else:
        print(_table(located))
        if robot is not None:
            print(robot.reason)
    return 0
