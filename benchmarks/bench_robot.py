"""The robot's pose from the frame, and tracking closed from the frames (issue 22's targets).

1. **Pose**: ``POSES`` random poses of the robot (marker 0, 3.6 cm, on a 3 cm disk) among
   map0's obstacles, rendered at 640 x 480 (``pbpf_lab.robot_scene``: the demo camera's
   light, 0.7 px blur and 2 % noise), measured by ``pbpf_lab.pose.find_robot`` and, on the
   same frames, from ``cv2.aruco``'s corners as it gives them (no refinement, and its own
   sub-pixel and contour refinements): centre as the mean of the corners, heading from the
   bottom edge's middle to the top edge's. Then the same on a tilted camera (the floor seen
   in perspective, the far side at 75 % of the near side's width), mapped to the floor by
   the homography a calibration gives (here the true one). Errors in mm and deg: median,
   95th percentile and worst; the time per frame, median, with raw ``detectMarkers`` as the
   baseline in the same run.
2. **Closed loop** (``--loop``, or the whole script): the six Table 2 missions (best of 30
   PBPF runs), ``ROBOT_SEEDS`` runs each with 2 % wheel noise, executed open loop, with the
   pose fed from the simulator (1 mm, 1 deg of noise: ``RobotSettings.relocalize_every_m``),
   and from rendered frames (``pbpf_lab.drive``: each leg's pose measured on the frame the
   camera would see). Columns: runs that touched an obstacle, executed clearance (median and
   worst, mm), final error (median and worst, mm); for frames also the measured pose's
   error against the true one (RMS, mm).

Run: ``PYTHONPATH=. python benchmarks/bench_robot.py [--pose | --loop] [--poses N]``.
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
from pbpf_lab.maps import MAP_NAMES, paper_map
from pbpf_lab.pose import PoseSettings, find_robot, marker_corners_m, pose_from_corners
from pbpf_lab.robot import RobotSettings, simulate
from pbpf_lab.robot_scene import ARUCO_DICTIONARY, FrameRenderer, RobotLook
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


def _ours(frame, pose, to_floor, prior, res) -> None:
    t0 = time.perf_counter()
    sight = find_robot(frame, 0, to_floor=to_floor, settings=PoseSettings())
    res["times"][REFINED].append(time.perf_counter() - t0)
    for name, s in (
        (REFINED, sight),
        (TRACKED, find_robot(frame, 0, to_floor=to_floor, prior=prior)),
    ):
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


def pose_section(n: int, tilted: bool) -> dict:
    m = paper_map("map0")
    look = RobotLook()
    cam = FrameRenderer(m.truth_px, metres_per_px=METRES_PER_PX, look=look, seed=100)
    rng = np.random.default_rng(1)
    s = METRES_PER_PX
    H, Hinv = _tilt()

    def to_floor(p):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 1, 2)
        if tilted:
            p = cv2.perspectiveTransform(p, Hinv)
        return p.reshape(-1, 2) * s

    names = (REFINED, TRACKED, *PEERS)
    res = {
        "errs": {k: [] for k in names},
        "found": dict.fromkeys(names, 0),
        "n": n,
        "times": {REFINED: [], "cv2.aruco raw corners": []},
    }
    for pose in _random_poses(rng, n, m.workspace(), look):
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
    t_ref = np.median(res["times"][REFINED])
    t_raw = np.median(res["times"]["cv2.aruco raw corners"])
    print(
        f"\ntime per frame, median: find_robot {1000 * t_ref:.1f} ms, cv2.aruco "
        f"detectMarkers {1000 * t_raw:.1f} ms ({t_ref / t_raw:.2f}x)"
    )


ROBOT_SEEDS = 20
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


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pose", action="store_true", help="only the pose section")
    ap.add_argument("--loop", action="store_true", help="only the closed-loop section")
    ap.add_argument("--poses", type=int, default=POSES)
    ap.add_argument("--seeds", type=int, default=ROBOT_SEEDS)
    args = ap.parse_args()
    both = not (args.pose or args.loop)
    if args.pose or both:
        flat = pose_section(args.poses, tilted=False)
        print_pose(flat, "Overhead camera (the image's scale)")
        tilt = pose_section(args.poses, tilted=True)
        print_pose(
            tilt,
            f"Tilted camera (far side {100 * TILT_FAR_WIDTH:g} % wide), "
            "mapped by its floor homography",
        )
    if args.loop or both:
        loop_section(args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
