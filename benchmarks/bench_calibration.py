"""Benchmark: obstacles placed on the floor by a tilted camera and a barrel lens, with and without
calibration, beside HoughCircles and match_template.

    PYTHONPATH=. python benchmarks/bench_calibration.py [--scenes 3]

Frames are drawn through a camera model (``benchmarks/_camera_scenes.py``: 640 x 480 px, 56°
across, 1.64 m from the workspace's centre, the bundled obstacles and carpet on the floor, the
paper's blur and noise), pitched by 5, 10, 15° with a distortion-free lens, or straight down
through a barrel lens of k1 = -0.1, -0.2, -0.3; each condition is ``--scenes`` layouts of 10
obstacles in a 1.5 x 1.05 m workspace. Frames for the ArUco rows carry four printed markers
(8 cm, ids 0-3 of DICT_4X4_50) inside the workspace's corners; the others none.

Calibrations, each placing the detections on the floor (:func:`pbpf_lab.floor_detection.locate`):

- **one scale**: today's single scale for the frame, with its origin, fitted (least squares) to
  the same four floor points the calibrations get: the best one scale can do with them;
- **points**: the workspace's four corners, clicked to 0.5 px (1 sigma) and taped to 1 mm
  (:meth:`pbpf_lab.floor.FloorMap.from_points`), without a lens model, then with the true lens;
- **ArUco**: the markers found in the frame (:func:`pbpf_lab.markers.floor_from_markers`),
  with the true lens;
- **checkerboard**: a camera file from 10 photos of a 9 x 6 board of 3 cm squares through the
  same lens (:func:`pbpf_lab.camera.calibrate_lens`: rendered at 0.45-0.75 m, turned up to
  35°, blurred and noisy as the frames), then points or ArUco.

Each calibrated row runs the library's path, :func:`pbpf_lab.floor_detection.detect_on_floor`: the
markers found, a known lens undone in the frame, the detector searching the radius range the
calibration implies over the workspace (:meth:`pbpf_lab.floor.FloorMap.radius_range_px`), the
circles placed on the floor; "one scale" places the "points, no lens" detections by its scale.
Floor error: the distance between each matched obstacle's floor position and its true one,
cm, mean / max over every obstacle of the condition; radius error likewise, mm. The pixel
table: the library's default bank on the frame as taken, then the "points + lens" detection
(the implied range, on the frame the detector saw: the lens undone when there is one) with
the peers beside it on that frame: ``HoughCircles`` with the implied radius range,
``match_template`` (its template's radius), both with the settings of
``benchmarks/_peers.py``; LE against each true centre's image in that frame.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _camera_scenes as cs  # noqa: E402
from _peers import hough, ncc  # noqa: E402
from _results import fragment, record  # noqa: E402

from pbpf_lab.camera import calibrate_lens  # noqa: E402
from pbpf_lab.detection import detect  # noqa: E402
from pbpf_lab.floor import FloorMap, locate  # noqa: E402
from pbpf_lab.floor_detection import FloorCalibration, detect_on_floor
from pbpf_lab.markers import floor_from_markers  # noqa: E402
from pbpf_lab.metrics import match_obstacles, score  # noqa: E402
from pbpf_lab.template import bundled_template  # noqa: E402

CONDITIONS = [
    ("tilt 5°", 5.0, 0.0),
    ("tilt 10°", 10.0, 0.0),
    ("tilt 15°", 15.0, 0.0),
    ("k1 -0.1", 0.0, -0.1),
    ("k1 -0.2", 0.0, -0.2),
    ("k1 -0.3", 0.0, -0.3),
    ("tilt 15°, k1 -0.3", 15.0, -0.3),
]
METHODS = (
    "one scale",
    "points, no lens",
    "points + lens",
    "ArUco + lens",
    "checkerboard + points",
    "checkerboard + ArUco",
)


def one_scale(points) -> FloorMap:
    """Today's single scale and an origin, least squares on the floor points."""
    p = np.asarray(points, float)
    n = len(p)
    a = np.zeros((2 * n, 3))
    a[:n, 0], a[:n, 1] = p[:, 0], 1
    a[n:, 0], a[n:, 2] = p[:, 1], 1
    s, ox, oy = np.linalg.lstsq(a, np.concatenate([p[:, 2], p[:, 3]]), rcond=None)[0]
    return FloorMap(np.array([[s, 0, ox], [0, s, oy], [0, 0, 1]]), cs.SIZE, source="scale")


class Tally:
    """Missed, false and errors summed over a condition's scenes."""

    def __init__(self) -> None:
        self.missed = self.false = 0
        self.le: list = []
        self.xy: list = []
        self.r: list = []

    def pixels(self, found_px, truth_px) -> None:
        s = score(found_px, truth_px)
        self.missed += s.missed
        self.false += s.false
        self.le += list(s.matching.distance_px)

    def cell_floor(self) -> str:
        if not self.xy:
            return "–"
        return f"{100 * np.mean(self.xy):.2f} / {100 * np.max(self.xy):.2f}"

    def cell_pixels(self) -> str:
        le = f"{np.mean(self.le):.3f}" if self.le else "–"
        return f"{self.missed}/{self.false}, {le}"


def lens_files(k1_values) -> dict:
    """A checkerboard camera file per lens: 10 photos each."""
    out = {}
    for k1 in sorted(set(k1_values)):
        t0 = time.perf_counter()
        photos = cs.board_photos(k1, 10, seed=7)
        t1 = time.perf_counter()
        cal = calibrate_lens(photos, (9, 6), 0.03)
        out[k1] = (cal, time.perf_counter() - t1)
        k, d = cal.camera.camera_matrix, cal.camera.dist_coeffs
        print(
            f"lens k1 {k1:+.1f}: {cal.reason}; f {k[0, 0]:.1f} px (true "
            f"{cs.focal_px():.1f}), k1 {d[0]:+.4f}, k2 {d[1]:+.4f}, k3 {d[4]:+.4f} "
            f"(photos rendered in {t1 - t0:.1f} s, calibrated in {1e3 * out[k1][1]:.0f} ms)"
        )
    return out


def _calibrations(tape, marked, k1, lens_file) -> dict:
    """Each method's frame and calibration (the library's path: :func:`detect_on_floor`)."""
    true_lens = cs.lab_camera(k1)
    ws = cs.WORKSPACE_M
    return {
        "one scale": (tape, FloorCalibration(points=tape.points, bounds_m=ws)),
        "points, no lens": (tape, FloorCalibration(points=tape.points, bounds_m=ws)),
        "points + lens": (
            tape,
            FloorCalibration(camera=true_lens, points=tape.points, bounds_m=ws),
        ),
        "ArUco + lens": (
            marked,
            FloorCalibration(camera=true_lens, markers=marked.layout, bounds_m=ws),
        ),
        "checkerboard + points": (
            tape,
            FloorCalibration(camera=lens_file, points=tape.points, bounds_m=ws),
        ),
        "checkerboard + ArUco": (
            marked,
            FloorCalibration(camera=lens_file, markers=marked.layout, bounds_m=ws),
        ),
    }


def _truth_seen(loc, frame) -> np.ndarray:
    """The true circles in the pixels the detector saw (the lens undone, when it was)."""
    t = frame.truth_px.copy()
    if loc.floor.undone is not None:
        t[:, :2] = loc.floor.undone.undistort_points(t[:, :2])
    return t


def run_condition(tilt, k1, scenes, lens_file, timing) -> dict:
    tallies = {k: Tally() for k in (*METHODS, "default", "range", "hough", "ncc")}
    ranges = []
    tpl = bundled_template()
    for seed in range(scenes):
        tape = cs.frame(tilt, k1, seed=100 + seed, markers=False)
        marked = cs.frame(tilt, k1, seed=100 + seed, markers=True)
        t0 = time.perf_counter()
        floor_from_markers(marked.image, marked.layout, cs.lab_camera(k1))
        timing["markers"].append(time.perf_counter() - t0)
        d0 = detect(tape.image)
        tallies["default"].pixels(d0.obstacles_px, tape.truth_px)
        for name, (f, cal) in _calibrations(tape, marked, k1, lens_file).items():
            t0 = time.perf_counter()
            loc = detect_on_floor(f.image, cal)
            timing["detect_on_floor"].append(time.perf_counter() - t0)
            if name == "one scale":  # the same detections, placed by one scale
                loc = locate(loc.detection, one_scale(f.points), cal.bounds_m)
            truth = _truth_seen(loc, f)
            if name == "points + lens":
                seen, rr = loc.detection.image, loc.floor.radius_range_px(cs.RADIUS_M, cal.bounds_m)
                ranges.append(rr)
                tallies["range"].pixels(loc.obstacles_px, truth)
                tallies["hough"].pixels(hough(seen, rr), truth)
                tallies["ncc"].pixels(ncc(seen, tpl), truth)
            t = tallies[name]
            t.pixels(loc.obstacles_px, truth)
            m = match_obstacles(loc.obstacles_px, truth)
            got, true = loc.obstacles_m[m.pairs[:, 1]], f.obstacles_m[m.pairs[:, 0]]
            t.xy += list(np.hypot(*(got[:, :2] - true[:, :2]).T))
            t.r += list(np.abs(got[:, 2] - true[:, 2]))
    tallies["ranges"] = ranges
    return tallies


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def _radius_cell(t: Tally) -> str:
    if not t.r:
        return "–"
    return f"{1000 * np.mean(t.r):.2f} / {1000 * np.max(t.r):.2f} ({t.missed}/{t.false})"


def _worst_cm(results, methods, labels=None) -> float:
    return 100 * max(
        np.max(t[m].xy)
        for label, t in results
        if labels is None or label in labels
        for m in methods
    )


def report(results, files, timing, n: int, t_start: float) -> None:
    """The tables, each a fragment docs/camera.md quotes, and the targets' sentence."""
    true_f = cs.focal_px()
    rms = [v[0].camera.reprojection_error_px for v in files.values()]
    df = max(abs(v[0].camera.camera_matrix[0, 0] - true_f) for v in files.values())
    dk = max(abs(v[0].camera.dist_coeffs[0] - k1) for k1, v in files.items())
    print(
        "\nThe lens from the 10 board photos: "
        + fragment(
            "lens",
            f"RMS reprojection error {min(rms):.3f}-{max(rms):.3f} px, f within {df:.1f} px "
            f"of the true {true_f:.1f} px, k1 within {dk:.3f} of the true one",
        )
    )
    head = ["condition", *METHODS]
    floor = [[label, *(t[m].cell_floor() for m in METHODS)] for label, t in results]
    print(f"\n### Floor position error, cm (mean / max over {n} obstacles per condition)\n")
    print(fragment("floor_table", _table(head, floor)))
    radius = [[label, *(_radius_cell(t[m]) for m in METHODS)] for label, t in results]
    print("\n### Radius on the floor, error in mm (mean / max), and missed / false\n")
    print(fragment("radius_table", _table(head, radius)))
    pixels = []
    for label, t in results:
        lo, hi = min(r[0] for r in t["ranges"]), max(r[1] for r in t["ranges"])
        pixels.append(
            [
                label,
                f"{lo:.1f}-{hi:.1f}",
                *(t[k].cell_pixels() for k in ("default", "range", "hough", "ncc")),
            ]
        )
    print(f"\n### Detection in pixels: missed/false, LE px ({n} obstacles per condition)\n")
    ph = [
        "condition",
        "radius range implied, px",
        "pbpf_lab, default bank",
        "pbpf_lab, implied range",
        "HoughCircles, implied range",
        "match_template",
    ]
    print(fragment("pixel_table", _table(ph, pixels)))
    pts, aru = ("points + lens",), ("ArUco + lens",)
    board = ("checkerboard + points", "checkerboard + ArUco")
    print(
        "\nTargets: "
        + fragment(
            "targets",
            f"at 15° of tilt every obstacle is within {_worst_cm(results, pts, ['tilt 15°']):.2f}"
            f" cm (points) and {_worst_cm(results, aru, ['tilt 15°']):.2f} cm (markers), at "
            f"k1 = -0.3 within {_worst_cm(results, pts, ['k1 -0.3']):.2f} cm and "
            f"{_worst_cm(results, aru, ['k1 -0.3']):.2f} cm, both at once within "
            f"{_worst_cm(results, pts, ['tilt 15°, k1 -0.3']):.2f} cm and "
            f"{_worst_cm(results, aru, ['tilt 15°, k1 -0.3']):.2f} cm (the target was "
            f"0.5 cm); with a camera file from 10 checkerboard photos instead of the true "
            f"lens, within {_worst_cm(results, board[:1]):.2f} cm (points) and "
            f"{_worst_cm(results, board[1:]):.2f} cm (markers) at worst over every "
            "condition (the target was 1 cm)",
        )
    )
    print(
        "\nPer frame, median: "
        + fragment(
            "timing",
            f"a whole `detect_on_floor` (markers found, lens undone, a filter bank designed "
            f"for the range, detection, placement) took a median "
            f"{1e3 * statistics.median(timing['detect_on_floor']):.0f} ms on this shared 2-core "
            f"machine; a frame's markers alone "
            f"{1e3 * statistics.median(timing['markers']):.0f} ms; "
            f"the lens from 10 photos "
            f"{1e3 * statistics.median(v[1] for v in files.values()):.0f} ms",
        )
        + f"; whole benchmark {time.perf_counter() - t_start:.0f} s"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3, help="layouts per condition (default 3)")
    args = ap.parse_args()
    # The docs quote the default run's tables; a run of other size saves nothing.
    with record("bench_calibration", save_it=args.scenes == 3):
        t_start = time.perf_counter()
        files = lens_files(k1 for _, _, k1 in CONDITIONS)
        timing: dict[str, list] = {"markers": [], "detect_on_floor": []}
        results = []
        for label, tilt, k1 in CONDITIONS:
            cam = files[k1][0].camera
            results.append((label, run_condition(tilt, k1, args.scenes, cam, timing)))
            print(f"  {label}: done", file=sys.stderr)
        report(results, files, timing, 10 * args.scenes, t_start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
