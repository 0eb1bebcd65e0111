"""The robot's pose from the frame, and tracking closed from the frames (issue 22's targets).

1. **Pose**: ``POSES`` random poses of the robot (marker 0, 3.6 cm, on a 3 cm disk) among
   map0's obstacles, rendered at 640 x 480 (``pbpf_lab.robot_scene``: the demo camera's
   light, 0.7 px blur and 2 % noise), measured by ``pbpf_lab.pose.find_robot`` and, on the
   same frames, from ``cv2.aruco``'s corners as it gives them (no refinement, and its own
   sub-pixel and contour refinements): centre as the mean of the corners, heading from the
   bottom edge's middle to the top edge's. Then the same on a tilted camera (the floor seen
   in perspective, the far side at 85 % of the near side's width), mapped to the floor by
   the true homography, then by a floor calibrated from what the tilted frame shows: four
   tape marks 5 cm inside the workspace's corners, read off the frame to 0.5 px and
   measured to 1 mm (``FloorMap.from_points``), or four printed ArUco markers (ids 10-13,
   8 cm, 3 cm inside the corners, on the floor in every frame) found in a frame of the empty
   floor (``floor_from_markers``); each calibration's own error against the true
   homography over the frame is printed under its table. Errors in mm and deg: median,
   95th percentile and worst; the time per frame, median, with raw ``detectMarkers`` as the
   baseline in the same run; *bits decoded only* is ``find_robot`` without identifying the
   undecoded squares by the marker's pattern (``PoseSettings(match_undecoded=False)``).
2. **Closed loop** (``--loop``, or the whole script): the six Table 2 missions (best of 30
   PBPF runs), ``ROBOT_SEEDS`` runs each with 2 % wheel noise, executed open loop, with the
   pose fed from the simulator (1 mm, 1 deg of noise: ``RobotSettings.relocalize_every_m``),
   and from rendered frames (``pbpf_lab.drive``: each leg's pose measured on the frame the
   camera would see). Columns: runs that touched an obstacle, executed clearance (median and
   worst, mm), final error (median and worst, mm); for frames also the measured pose's
   error against the true one (RMS, mm).
3. **Closed loop from the tilted camera** (``--tilted-loop``): the same missions,
   ``TILTED_SEEDS`` runs each, driven from the tilted camera's frames with the pose on the
   true homography and on the floor calibrated from four points; *start decoded* counts the
   runs where ``find_robot`` found the marker afresh (its bits decoded, or its pattern
   matched among the decoder's squares) on one of 30 frames at the start (as
   ``pbpf-lab drive`` needs before it plans); in the others the drive tracks from the start
   3 mm and 3 deg off.

Run: ``PYTHONPATH=. python benchmarks/bench_robot.py [--pose | --loop | --tilted-loop]
[--poses N]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import cv2
import numpy as np

from pbpf_lab.commands import CommandSettings, path_to_commands
from pbpf_lab.drive import SimulatedCamera, drive
from pbpf_lab.driver import SimulatedRobot
from pbpf_lab.experiment import run_experiment
from pbpf_lab.floor import FloorMap
from pbpf_lab.maps import MAP_NAMES, paper_map
from pbpf_lab.markers import MarkerLayout, floor_from_markers, paint_marker
from pbpf_lab.pose import PoseSettings, find_robot, marker_corners_m, pose_from_corners
from pbpf_lab.robot import RobotSettings, simulate
from pbpf_lab.robot_scene import ARUCO_DICTIONARY, FrameRenderer, RobotLook, paint_robot
from pbpf_lab.workspace import METRES_PER_PX

POSES = 200
TRACKED = "pbpf_lab.pose tracked (from a pose 4 mm, 3 deg off)"
TILT_FAR_WIDTH = 0.85  # the far side's width over the near side's, on the tilted camera


def _aruco(method: int) -> cv2.aruco.ArucoDetector:
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = method
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTIONARY))
    return cv2.aruco.ArucoDetector(d, p)


PEERS = {
    "cv2.aruco raw corners": _aruco(cv2.aruco.CORNER_REFINE_NONE),
    "cv2.aruco subpix": _aruco(cv2.aruco.CORNER_REFINE_SUBPIX),
    "cv2.aruco contour": _aruco(cv2.aruco.CORNER_REFINE_CONTOUR),
}


def _raw_pose(corners: np.ndarray, to_floor) -> tuple[float, float, float]:
    # As a caller of cv2.aruco would: the corners' mean, the heading from bottom to top.
    q = np.asarray(to_floor(corners.reshape(4, 2)), dtype=float)
    c = q.mean(axis=0)
    top, bottom = (q[0] + q[1]) / 2, (q[2] + q[3]) / 2
    return c[0], c[1], math.degrees(math.atan2(-(top - bottom)[1], (top - bottom)[0]))


def _random_poses(rng, n: int, ws, look: RobotLook) -> list[tuple[float, float, float]]:
    out = []
    while len(out) < n:
        x, y = rng.uniform(0.06, ws.width_m - 0.06), rng.uniform(0.06, ws.height_m - 0.06)
        if ws.clearance_m((x, y), look.chassis_radius_m) > 0.005:
            out.append((x, y, rng.uniform(-180, 180)))
    return out


def _tilt() -> tuple[np.ndarray, np.ndarray]:
    # Floor px (the orthographic frame) -> camera px: the far (top) side narrower.
    w, h = 640, 480
    m = (1 - TILT_FAR_WIDTH) / 2 * w
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[m, 24], [w - m, 24], [w, h], [0, h]])
    return cv2.getPerspectiveTransform(src, dst), cv2.getPerspectiveTransform(dst, src)


def _err(est, true) -> tuple[float, float]:
    d = 1000 * math.hypot(est[0] - true[0], est[1] - true[1])
    return d, abs((est[2] - true[2] + 180) % 360 - 180)


REFINED = "pbpf_lab.pose (ECC refined)"
DECODER_ONLY = "pbpf_lab.pose, bits decoded only (match_undecoded=False)"


def _ours(frame, pose, to_floor, prior, res) -> None:
    sights = {}
    for name, settings in (
        (REFINED, PoseSettings()),
        (DECODER_ONLY, PoseSettings(match_undecoded=False)),
    ):
        t0 = time.perf_counter()
        sights[name] = find_robot(frame, 0, to_floor=to_floor, settings=settings)
        res["times"][name].append(time.perf_counter() - t0)
    sights[TRACKED] = find_robot(frame, 0, to_floor=to_floor, prior=prior)
    for name, s in sights.items():
        if s.found:
            res["found"][name] += 1
            res["errs"][name].append(_err(s.pose.pose_m, pose))


def _peers(frame8, pose, to_floor, res) -> None:
    for name, det in PEERS.items():
        t0 = time.perf_counter()
        corners, ids, _ = det.detectMarkers(frame8)
        if name == "cv2.aruco raw corners":
            res["times"][name].append(time.perf_counter() - t0)
        if ids is not None and 0 in ids.ravel():
            res["found"][name] += 1
            q = corners[list(ids.ravel()).index(0)]
            res["errs"][name].append(_err(_raw_pose(q, to_floor), pose))


#: The floor markers of the "ArUco" calibration: ids the robot's marker (0) is not among.
FLOOR_MARKERS = MarkerLayout(
    {10: (0.07, 0.07), 11: (1.67, 0.07), 12: (1.67, 1.235), 13: (0.07, 1.235)}, side_m=0.08
)
CLICK_SIGMA_PX, TAPE_SIGMA_M = 0.5, 0.001  # as benchmarks/bench_calibration.py's points


def _paint_floor_markers(refl: np.ndarray) -> np.ndarray:
    for i in FLOOR_MARKERS.centres_m:
        paint_marker(refl, FLOOR_MARKERS, i, METRES_PER_PX)
    return refl


def _calibrated(floor: str, cam: FrameRenderer, H: np.ndarray, rng) -> FloorMap:
    """The tilted camera's floor calibrated as a lab would, from what its frame shows:
    four tape marks 5 cm inside the workspace's corners, read off the frame to
    ``CLICK_SIGMA_PX`` and measured to ``TAPE_SIGMA_M`` (``FloorMap.from_points``), or the
    four printed markers found in a frame of the empty floor (``floor_from_markers``).
    """
    s, (w, h) = METRES_PER_PX, (640, 480)
    if floor == "points":
        ws_w, ws_h = w * s, h * s
        xy = np.array(
            [[0.05, 0.05], [ws_w - 0.05, 0.05], [ws_w - 0.05, ws_h - 0.05], [0.05, ws_h - 0.05]]
        )
        px = cv2.perspectiveTransform((xy / s)[None], H)[0]
        px = px + rng.normal(0, CLICK_SIGMA_PX, px.shape)
        return FloorMap.from_points(
            np.column_stack([px, xy + rng.normal(0, TAPE_SIGMA_M, xy.shape)]), (w, h)
        )
    refl = _paint_floor_markers(cam.reflectance(None))
    frame = cam.finish(cv2.warpPerspective(refl, H, (w, h), flags=cv2.INTER_LINEAR), rng)
    return floor_from_markers(frame, FLOOR_MARKERS)


def _map_error_mm(fm: FloorMap, Hinv: np.ndarray) -> tuple[float, float]:
    # The calibrated map against the true one over the workspace seen: mean, max mm.
    g = np.stack(np.meshgrid(np.linspace(40, 600, 15), np.linspace(40, 460, 12)), -1).reshape(-1, 2)
    true = cv2.perspectiveTransform(g[None], Hinv)[0] * METRES_PER_PX
    d = 1000 * np.hypot(*(fm.to_floor(g) - true).T)
    return float(d.mean()), float(d.max())


def pose_section(n: int, floor: str | None) -> dict:
    """Poses on the overhead camera (``floor`` None) or the tilted one, mapped by the true
    homography (``"true"``) or by a floor calibrated from the frame (``"points"``,
    ``"markers"``).
    """
    m = paper_map("map0")
    look = RobotLook()
    cam = FrameRenderer(m.truth_px, metres_per_px=METRES_PER_PX, look=look, seed=100)
    rng = np.random.default_rng(1)
    s = METRES_PER_PX
    tilted = floor is not None
    H, Hinv = _tilt()
    fm = None if floor in (None, "true") else _calibrated(floor, cam, H, rng)

    def to_floor(p):
        if fm is not None:
            return fm.to_floor(np.asarray(p, dtype=np.float64).reshape(-1, 2))
        p = np.asarray(p, dtype=np.float64).reshape(-1, 1, 2)
        if tilted:
            p = cv2.perspectiveTransform(p, Hinv)
        return p.reshape(-1, 2) * s

    names = (REFINED, DECODER_ONLY, TRACKED, *PEERS)
    res = {
        "errs": {k: [] for k in names},
        "found": dict.fromkeys(names, 0),
        "n": n,
        "times": {REFINED: [], DECODER_ONLY: [], "cv2.aruco raw corners": []},
        "map_error_mm": None if fm is None else _map_error_mm(fm, Hinv),
    }
    for pose in _random_poses(rng, n, m.workspace(), look):
        if floor == "markers":  # the markers stay on the floor, the robot over them
            refl = _paint_floor_markers(cam.reflectance(None))
            paint_robot(
                refl, (pose[0] / s, pose[1] / s, pose[2]), look, 1 / s, cam.settings.supersample
            )
        else:
            refl = cam.reflectance(pose)
        if tilted:
            refl = cv2.warpPerspective(refl, H, (640, 480), flags=cv2.INTER_LINEAR)
        frame = cam.finish(refl, rng)
        # The tracked estimate starts from a pose 3 mm off along each axis and 3 deg round.
        signs = rng.choice([-1, 1], 3)
        off = (pose[0] + 0.003 * signs[0], pose[1] + 0.003 * signs[1], pose[2] + 3 * signs[2])
        q = marker_corners_m(off, look.marker_side_m) / s
        if tilted:
            q = cv2.perspectiveTransform(q[None], H)[0]
        _ours(frame, pose, to_floor, pose_from_corners(q, 0, to_floor), res)
        _peers(np.rint(frame * 255).astype(np.uint8), pose, to_floor, res)
    return res


def print_pose(res: dict, title: str) -> None:
    n = res["n"]
    print(
        f"\n{title}: {n} poses, 640 x 480, marker 3.6 cm "
        f"({0.036 / METRES_PER_PX:.1f} px across on the floor)\n"
    )
    print(
        "| estimate | found | position median / p95 / worst, mm | heading median / p95 / "
        "worst, deg |"
    )
    print("|---|---|---|---|")
    for name, e in res["errs"].items():
        a = np.array(e) if e else np.full((1, 2), np.nan)
        print(
            f"| {name} | {res['found'][name]}/{n} | {np.median(a[:, 0]):.2f} / "
            f"{np.percentile(a[:, 0], 95):.2f} / {a[:, 0].max():.2f} | "
            f"{np.median(a[:, 1]):.2f} / {np.percentile(a[:, 1], 95):.2f} / "
            f"{a[:, 1].max():.2f} |"
        )
    if res.get("map_error_mm") is not None:
        mean, worst = res["map_error_mm"]
        print(
            f"\nthe calibrated floor against the true homography over the frame: {mean:.2f} mm "
            f"mean, {worst:.2f} mm at worst"
        )
    t_ref = np.median(res["times"][REFINED])
    t_dec = np.median(res["times"][DECODER_ONLY])
    t_raw = np.median(res["times"]["cv2.aruco raw corners"])
    print(
        f"\ntime per frame, median: find_robot {1000 * t_ref:.1f} ms, its bits decoded only "
        f"{1000 * t_dec:.1f} ms ({t_ref / t_dec:.2f}x), cv2.aruco detectMarkers "
        f"{1000 * t_raw:.1f} ms ({t_ref / t_raw:.2f}x)"
    )


ROBOT_SEEDS = 20
TILTED_SEEDS = 5  # runs per mission from the tilted camera
WHEEL_NOISE = 0.02
RELOCALIZE_EVERY_M = 0.03  # pbpf_lab.cli.run.RELOCALIZE_EVERY_M


def _runs(name: str, seeds: int) -> dict:
    m = paper_map(name)
    ws = m.workspace()
    ex = run_experiment(ws, m.start_m, m.goal_m, runs=30, seed=0, workers=1)
    cmds = path_to_commands(ex.best_run.path_m, CommandSettings(), ws, 0.03)
    renderer = FrameRenderer(m.truth_px, seed=100)
    out: dict[str, list] = {"open loop": [], "pose-fed": [], "frames": []}
    meas = []
    for k in range(seeds):
        for key, every in (("open loop", 0.0), ("pose-fed", RELOCALIZE_EVERY_M)):
            rs = RobotSettings(wheel_noise=WHEEL_NOISE, relocalize_every_m=every)
            t = simulate(cmds, rs, rng=k)
            out[key].append((t.clearance_m(ws, 0.03), t.final_error_m, True))
        bot = SimulatedRobot(
            (*cmds.start_m, cmds.initial_heading_deg), RobotSettings(wheel_noise=WHEEL_NOISE), rng=k
        )
        r = drive(cmds, SimulatedCamera(renderer, bot, rng=1000 + k), bot, ws)
        out["frames"].append((r.clearance_m(ws, 0.03), r.true_final_error_m, r.reached))
        e = r.measurement_errors()
        meas.append(float(np.sqrt(np.mean(e[0] ** 2))))
    return {"runs": out, "meas_rms_m": meas}


def loop_section(seeds: int) -> None:
    print(
        f"\nClosed loop, the six Table 2 missions (best of 30 PBPF runs), {seeds} runs each, "
        f"{100 * WHEEL_NOISE:g} % wheel noise, robot radius 3 cm; mm\n"
    )
    print(
        "| map | execution | reached | touched | clearance median / worst | final error "
        "median / worst | measured vs true, RMS (median of runs) |"
    )
    print("|---|---|---|---|---|---|---|")
    ok = True
    for name in MAP_NAMES:
        res = _runs(name, seeds)
        for key, rows in res["runs"].items():
            a = np.array(rows, dtype=float)
            touched = int((a[:, 0] < 0).sum())
            reached = int(a[:, 2].sum()) if key == "frames" else "-"
            extra = f"{1000 * np.median(res['meas_rms_m']):.2f}" if key == "frames" else "-"
            print(
                f"| {name} | {key} | {reached} | {touched}/{seeds} | "
                f"{1000 * np.median(a[:, 0]):.1f} / {1000 * a[:, 0].min():.1f} | "
                f"{1000 * np.median(a[:, 1]):.1f} / {1000 * a[:, 1].max():.1f} | {extra} |"
            )
            if key == "frames":
                ok &= reached == seeds and touched == 0
    print(f"\ntarget (every mission from frames: {seeds}/{seeds} reached, none touched): {ok}")


class _TiltedRenderer:
    """The simulated world's frames as the tilted camera sees them."""

    def __init__(self, renderer: FrameRenderer, H: np.ndarray):
        self.renderer, self.H = renderer, H

    def render(self, pose, rng=None) -> np.ndarray:
        refl = cv2.warpPerspective(
            self.renderer.reflectance(pose), self.H, (640, 480), flags=cv2.INTER_LINEAR
        )
        return self.renderer.finish(refl, rng)


def _start(cam: SimulatedCamera, to_floor, H: np.ndarray):
    """The robot's start as ``pbpf-lab drive`` measures it before driving: frames until one
    decodes the marker (up to 1 s of them), else the marker where the commands start, 3 mm
    and 3 deg off (as the pose section's tracked estimate) for the drive to track from.
    """
    for _ in range(30):
        s = find_robot(cam.grab(), 0, to_floor=to_floor)
        if s.found:
            return s.pose, True
    x, y, h = cam.robot.pose_m
    q = marker_corners_m((x + 0.003, y - 0.003, h + 3), RobotLook().marker_side_m) / METRES_PER_PX
    return pose_from_corners(cv2.perspectiveTransform(q[None], H)[0], 0, to_floor), False


def tilted_loop_section(seeds: int) -> None:
    """The missions driven from the tilted camera's frames, the pose on the floor calibrated
    from four points read off the frame (as the pose section's), beside the true homography.
    """
    H, Hinv = _tilt()
    print(
        f"\nClosed loop from the tilted camera's frames (far side {100 * TILT_FAR_WIDTH:g} % "
        f"wide), {seeds} runs each, {100 * WHEEL_NOISE:g} % wheel noise; mm\n"
    )
    print(
        "| map | floor | start decoded | reached | touched | clearance median / worst | final "
        "error median / worst | measured vs true, worst |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in MAP_NAMES:
        m = paper_map(name)
        ws = m.workspace()
        ex = run_experiment(ws, m.start_m, m.goal_m, runs=30, seed=0, workers=1)
        cmds = path_to_commands(ex.best_run.path_m, CommandSettings(), ws, 0.03)
        base = FrameRenderer(m.truth_px, seed=100)
        renderer = _TiltedRenderer(base, H)
        points = _calibrated("points", base, H, np.random.default_rng(1))
        for label, to_floor in (
            (
                "true homography",
                lambda p: (
                    cv2.perspectiveTransform(
                        np.asarray(p, dtype=np.float64).reshape(-1, 1, 2), Hinv
                    ).reshape(-1, 2)
                    * METRES_PER_PX
                ),
            ),
            ("four points", points),
        ):
            rows, worst, decoded = [], [], 0
            for k in range(seeds):
                bot = SimulatedRobot(
                    (*cmds.start_m, cmds.initial_heading_deg),
                    RobotSettings(wheel_noise=WHEEL_NOISE),
                    rng=k,
                )
                cam = SimulatedCamera(renderer, bot, rng=1000 + k)
                start, was_decoded = _start(cam, to_floor, H)
                decoded += was_decoded
                r = drive(cmds, cam, bot, ws, to_floor=to_floor, start_pose=start)
                rows.append((r.clearance_m(ws, 0.03), r.true_final_error_m, r.reached))
                e = r.measurement_errors()
                worst.append(float(e[0].max()) if e is not None and len(e[0]) else np.nan)
            a = np.array(rows, dtype=float)
            print(
                f"| {name} | {label} | {decoded}/{seeds} | {int(a[:, 2].sum())}/{seeds} | "
                f"{int((a[:, 0] < 0).sum())}/{seeds} | "
                f"{1000 * np.median(a[:, 0]):.1f} / {1000 * np.nanmin(a[:, 0]):.1f} | "
                f"{1000 * np.median(a[:, 1]):.1f} / {1000 * np.nanmax(a[:, 1]):.1f} | "
                f"{1000 * np.nanmax(worst):.2f} |"
            )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pose", action="store_true", help="only the pose section")
    ap.add_argument("--loop", action="store_true", help="only the closed-loop section")
    ap.add_argument(
        "--tilted-loop",
        action="store_true",
        help="only the closed loop from the tilted camera on its calibrated floor",
    )
    ap.add_argument("--poses", type=int, default=POSES)
    ap.add_argument("--seeds", type=int, default=ROBOT_SEEDS)
    ap.add_argument("--tilted-seeds", type=int, default=TILTED_SEEDS)
    args = ap.parse_args()
    both = not (args.pose or args.loop or args.tilted_loop)
    if args.pose or both:
        print_pose(pose_section(args.poses, None), "Overhead camera (the image's scale)")
        tilt = f"Tilted camera (far side {100 * TILT_FAR_WIDTH:g} % wide)"
        for floor, how in (
            ("true", "mapped by its true floor homography"),
            (
                "points",
                "the floor calibrated from four points read off the frame "
                f"({CLICK_SIGMA_PX:g} px, {1000 * TAPE_SIGMA_M:g} mm)",
            ),
            ("markers", "the floor calibrated from four ArUco markers found in the frame"),
        ):
            print_pose(pose_section(args.poses, floor), f"{tilt}, {how}")
    if args.loop or both:
        loop_section(args.seeds)
    if args.tilted_loop or both:
        tilted_loop_section(args.tilted_seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
