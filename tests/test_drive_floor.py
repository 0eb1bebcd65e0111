"""The drive on a calibrated floor: a tilted camera's frames, the robot's pose and the
obstacles in the floor's metres (``drive(to_floor=FloorMap)``, ``pbpf-lab drive
--floor-points``).
"""

import json

import cv2
import numpy as np
import pytest

from pbpf_lab.cli import main
from pbpf_lab.commands import path_to_commands
from pbpf_lab.drive import SimulatedCamera, drive
from pbpf_lab.driver import SimulatedRobot
from pbpf_lab.errors import InputError
from pbpf_lab.floor import FloorMap
from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
from pbpf_lab.markers import MarkerLayout, paint_marker
from pbpf_lab.pose import PoseSettings, find_robot
from pbpf_lab.robot import RobotSettings
from pbpf_lab.robot_scene import FrameRenderer, paint_robot
from pbpf_lab.workspace import METRES_PER_PX as S
from pbpf_lab.workspace import Workspace

FAR_WIDTH = 0.9  # the far (top) side of the floor seen 90 % as wide as the near side


def view(shape):
    """Floor pixels (the overhead frame) -> the tilted camera's pixels."""
    h, w = shape
    m = (1 - FAR_WIDTH) / 2 * w
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[m, h / 20], [w - m, h / 20], [w, h], [0, h]])
    return cv2.getPerspectiveTransform(src, dst)


class TiltedRenderer:
    """The simulated world's frames as a tilted camera sees them (printed floor markers on
    the floor, under the robot, when a layout is given).
    """

    def __init__(self, renderer, markers=None):
        self.renderer, self.markers = renderer, markers
        self.view = view(renderer.shape)

    def reflectance(self, pose):
        if self.markers is None:
            return self.renderer.reflectance(pose)
        refl = self.renderer.reflectance(None)
        for i in self.markers.centres_m:
            paint_marker(refl, self.markers, i, S)
        if pose is not None:
            paint_robot(refl, (pose[0] / S, pose[1] / S, pose[2]), self.renderer.look, 1 / S)
        return refl

    def render(self, pose, rng=None):
        h, w = self.renderer.shape
        refl = cv2.warpPerspective(
            self.reflectance(pose),
            self.view,
            (w, h),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        return self.renderer.finish(refl, rng)


def floor_points(shape, inset_m=0.05):
    """Four tape marks ``inset_m`` inside the floor's corners, as ``[u_px, v_px, x_m, y_m]``
    of the tilted frame (what a lab measures and reads off the frame).
    """
    h, w = shape
    x1, y1 = w * S - inset_m, h * S - inset_m
    xy = np.array([[inset_m, inset_m], [x1, inset_m], [x1, y1], [inset_m, y1]])
    px = cv2.perspectiveTransform((xy / S)[None], view(shape))[0]
    return np.column_stack([px, xy])


SHAPE = (240, 320)
MISSION = [(0.15, 0.3), (0.55, 0.3)]


def test_drive_on_a_tilted_camera_measures_the_truth_on_the_floor_map():
    renderer = TiltedRenderer(FrameRenderer([], shape=SHAPE))
    ws = Workspace([], width_m=SHAPE[1] * S, height_m=SHAPE[0] * S)
    floor = FloorMap.from_points(floor_points(SHAPE), (SHAPE[1], SHAPE[0]))
    start = (*MISSION[0], 0.0)
    # One scale puts the robot centimetres from where it stands on this frame ...
    frame = renderer.render(start, rng=0)
    one = find_robot(frame, 0, to_floor=S).pose
    assert np.hypot(one.x_m - start[0], one.y_m - start[1]) > 0.01
    # ... the floor map within a millimetre, and every leg of the drive within 5 mm.
    on_floor = find_robot(frame, 0, to_floor=floor).pose
    assert np.hypot(on_floor.x_m - start[0], on_floor.y_m - start[1]) < 0.001
    bot = SimulatedRobot(start, RobotSettings(wheel_noise=0.02), rng=3)
    r = drive(
        path_to_commands(MISSION), SimulatedCamera(renderer, bot, rng=3), bot, ws, to_floor=floor
    )
    assert r.reached and r.true_final_error_m < 0.006
    pos, head = r.measurement_errors()
    assert pos.max() < 0.005 and head.max() < 2.0


#: Floor markers inside map4's corners, ids the robot's marker (0) is not among.
FLOOR_MARKERS = MarkerLayout(
    {10: (0.07, 0.07), 11: (1.67, 0.07), 12: (1.67, 1.235), 13: (0.07, 1.235)}, side_m=0.08
)


@pytest.fixture
def tilted_world(monkeypatch):
    """``pbpf-lab drive`` simulated on map4 as a tilted camera sees it; ``markers`` (the
    last item, a dict) puts ``FLOOR_MARKERS`` on its floor.
    """
    m = paper_map("map4")
    calls: list = []
    floor = {"markers": None}

    def open_world(args):
        calls.append(args)
        base = FrameRenderer(m.truth_px, seed=BUNDLED_SEEDS["map4"])
        renderer = TiltedRenderer(base, floor["markers"])
        bot = SimulatedRobot((*m.start_m, 0.0), RobotSettings(wheel_noise=0.02), rng=0)
        return SimulatedCamera(renderer, bot, rng=1), bot, m.goal_m

    monkeypatch.setattr("pbpf_lab.cli.drive.open_world", open_world)
    return m, calls, floor


@pytest.mark.parametrize("how", ["floor points", "markers"])
def test_drive_command_on_the_calibrated_floor(tmp_path, capsys, tilted_world, how):
    m, _, floor = tilted_world
    out = tmp_path / "d"
    args = ["drive", "--runs", "2", "--workers", "1", "--out", str(out)]
    if how == "floor points":
        calibration = ["--floor-points", _points(tmp_path)]
    else:  # printed markers on the floor, found in the first frame
        floor["markers"] = FLOOR_MARKERS
        calibration = ["--floor-markers", _layout(tmp_path, FLOOR_MARKERS)]
    code = main([*args, *calibration, "--floor-bounds", "1.74,1.305"])
    assert code == 0, capsys.readouterr().err
    rep = json.loads((out / "report.json").read_text())
    cal = rep["detect"]["calibration"]
    assert cal["source"] == how and how in cal["summary"]
    # Every obstacle found, each where it stands on the floor.
    got = np.array([(o["x_m"], o["y_m"]) for o in rep["detect"]["obstacles"]])
    true = m.workspace().obstacles_m[:, :2]
    assert len(got) == len(true)
    assert np.hypot(*(got[:, None] - true[None]).transpose(2, 0, 1)).min(axis=0).max() < 0.005
    # The robot's start and every pose of the drive on the floor, within 5 mm of the truth.
    start = rep["robot_at_start"]
    assert np.hypot(start["x_m"] - m.start_m[0], start["y_m"] - m.start_m[1]) < 0.005
    assert rep["drive"]["outcome"] == "reached"
    assert rep["drive"]["measured_vs_true"]["max_position_m"] < 0.005
    assert rep["drive"]["true_final_error_m"] < 0.006
    assert how in (out / "report.html").read_text()


@pytest.mark.parametrize(
    "extra, message",
    [
        (
            lambda t: ["--floor-markers", _layout(t)],
            "the robot's marker 0 is also a floor marker",
        ),
        (
            lambda t: ["--floor-points", _points(t), "--metres-per-px", "0.003"],
            "drop --metres-per-px",
        ),
        (lambda t: ["--floor-points", str(t / "none.json")], "floor points not found"),
        (lambda t: ["--floor-bounds", "1,1"], "--floor-bounds needs"),
    ],
    ids=["marker clash", "scale too", "no file", "bounds alone"],
)
def test_drive_refuses_a_bad_calibration_before_anything(
    tmp_path, capsys, tilted_world, extra, message
):
    _, calls, _ = tilted_world
    out = tmp_path / "d"
    assert main(["drive", "--out", str(out), *extra(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not calls and not out.exists()  # no camera opened, no robot connected


def _layout(tmp_path, layout=None):
    p = tmp_path / "layout.json"
    layout = MarkerLayout.at_corners(1.74, 1.305) if layout is None else layout
    p.write_text(json.dumps(layout.to_dict()))
    return str(p)


def _points(tmp_path):
    p = tmp_path / "points.json"
    p.write_text(json.dumps(floor_points((480, 640)).tolist()))
    return str(p)


def test_drive_tracks_from_the_start_pose_it_is_given():
    renderer = TiltedRenderer(FrameRenderer([], shape=SHAPE))
    ws = Workspace([], width_m=SHAPE[1] * S, height_m=SHAPE[0] * S)
    floor = FloorMap.from_points(floor_points(SHAPE), (SHAPE[1], SHAPE[0]))
    start = (*MISSION[0], 0.0)
    seen = find_robot(renderer.render(start, rng=0), 0, to_floor=floor).pose
    cmds = path_to_commands(MISSION)

    def run(**kw):
        bot = SimulatedRobot(start, RobotSettings(wheel_noise=0.02), rng=1)
        cam = SimulatedCamera(renderer, bot, rng=1)
        return drive(cmds, cam, bot, ws, to_floor=floor, **kw), cam, bot

    # Read by the decoder alone, this seed's first tilted frame loses the marker; tracked
    # from the start pose, it does not; and the marker's pattern finds it afresh too.
    decoder = PoseSettings(match_undecoded=False)
    assert "lost" in {e.event for e in run(pose_settings=decoder)[0].log}
    r, cam, bot = run(start_pose=seen, pose_settings=decoder)
    assert r.reached and r.measurement_errors()[0].max() < 0.005
    assert "lost" not in {e.event for e in r.log}
    fresh = run()[0]
    assert fresh.reached and "lost" not in {e.event for e in fresh.log}
    assert fresh.measurement_errors()[0].max() < 0.005
    with pytest.raises(InputError, match="start_pose must be a RobotPose"):
        drive(cmds, cam, bot, ws, to_floor=floor, start_pose=start)
