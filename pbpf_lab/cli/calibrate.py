"""Calibrate the camera's lens from checkerboard photos, or print the board and floor markers.

``pbpf-lab calibrate PHOTOS... --pattern 9x6 --square-m 0.025 --out camera.json`` finds the
board's inner corners in every photo (COLSxROWS inner corners: a board of 10 x 7 squares is
9x6), fits OpenCV's lens model to them and writes the camera file that ``detect``, ``run`` and
the widgets take with ``--camera-model``. A photo without the whole board is named and left
out; fewer than three usable photos is an error. ``--print-board FILE.png`` writes the board
to print (at ``--dpi``, to scale), ``--print-markers FILE.png`` the four ArUco markers whose
floor positions ``--floor-markers`` reads (docs/camera.md says where they go).
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The photos, the board, the output, the sheets to print."""
    p.add_argument("photos", nargs="*", metavar="PHOTO", help="photos of the checkerboard")
    p.add_argument(
        "--pattern",
        metavar="COLSxROWS",
        help="the board's inner corners, e.g. 9x6 for a board of 10 x 7 squares",
    )
    p.add_argument("--square-m", type=float, metavar="S", help="the side of one printed square, m")
    p.add_argument("--out", metavar="FILE.json", help="the camera file to write")
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--print-board", metavar="FILE.png", help="write the checkerboard to print, and stop"
    )
    what.add_argument(
        "--print-markers",
        metavar="FILE.png",
        help="write ArUco markers 0-3 (DICT_4X4_50) to print, and stop",
    )
    p.add_argument(
        "--marker-side-m",
        type=float,
        default=None,
        metavar="S",
        help="the printed markers' side, m (default 0.08)",
    )
    p.add_argument(
        "--dpi", type=int, default=300, help="print resolution of the sheets (default 300)"
    )


def _sheet(path: str, image, dpi: int) -> None:
    from ..camera import png_bytes
    from ..output import check_output_file, printable, write_bytes

    check_output_file(path)
    write_bytes(path, png_bytes(image, dpi))
    h, w = image.shape[:2]
    print(
        f"wrote {printable(path)}: {w} x {h} px at {dpi} dpi "
        f"({25.4 * w / dpi:.0f} x {25.4 * h / dpi:.0f} mm); print it at 100 % (actual size)"
    )


def _needs(args, *names: str) -> None:
    from ..errors import CalibrationError

    missing = [f"--{n.replace('_', '-')}" for n in names if getattr(args, n) is None]
    if missing:
        raise CalibrationError(f"give {' and '.join(missing)}")


def run(args: argparse.Namespace) -> int:
    """Write a sheet, or calibrate the lens and write the camera file."""
    from ..camera import board_sheet, calibrate_lens, parse_pattern
    from ..errors import CalibrationError
    from ..markers import DEFAULT_SIDE_M, MarkerLayout, marker_sheet

    if args.print_markers is not None:
        side = DEFAULT_SIDE_M if args.marker_side_m is None else args.marker_side_m
        layout = MarkerLayout.at_corners(1.0, 1.0, side)  # only the ids and side matter here
        _sheet(args.print_markers, marker_sheet(layout, args.dpi), args.dpi)
        return 0
    _needs(args, "pattern", "square_m")
    pattern = parse_pattern(args.pattern)
    if args.print_board is not None:
        _sheet(args.print_board, board_sheet(pattern, args.square_m, args.dpi), args.dpi)
        return 0
    _needs(args, "out")
    if not args.photos:
        raise CalibrationError("give the photos of the checkerboard")
    from ..output import check_output_file, printable

    check_output_file(args.out)  # before the work
    cal = calibrate_lens(args.photos, pattern, args.square_m)
    for name, why in cal.rejected:
        print(f"left out {printable(name)}: {why}")
    cal.camera.save(args.out)
    print(f"{cal.reason}; {cal.camera.describe()}")
    print(f"camera file: {printable(args.out)}")
    return 0
