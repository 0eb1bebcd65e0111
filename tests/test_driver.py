"""The robot drivers: the simulator against robot.simulate, the serial driver against a fake
robot on a pseudo-terminal pair, and every way a drive stops (an S the last thing sent).
"""

import math

import numpy as np
import pytest
from fake_robot import FakeCamera, FakeRobot

from pbpf_lab.commands import path_to_commands
from pbpf_lab.drive import DriveSettings, SimulatedCamera, StopReason, drive
from pbpf_lab.driver import NoAnswer, PortLost, Refused, SerialRobot, SerialSettings, SimulatedRobot
from pbpf_lab.errors import RobotError
from pbpf_lab.robot import RobotSettings, simulate
from pbpf_lab.robot_scene import FrameRenderer
from pbpf_lab.workspace import METRES_PER_PX, Workspace

S = METRES_PER_PX
SHAPE = (240, 320)  # a quarter of the paper's frame: 0.87 x 0.65 m
WS = Workspace([], width_m=SHAPE[1] * S, height_m=SHAPE[0] * S)
# Motions ten times faster than real time; deadlines scaled with them.
FAST = SerialSettings(speed_m_s=1.0, turn_deg_s=2000.0, connect_timeout_s=2.0)


def test_simulator_moves_as_simulate_does():
    # The same seed draws the same wheel errors: the driver's robot ends where simulate's does.
    cmds = path_to_commands([(0.1, 0.1), (0.5, 0.1), (0.5, 0.4)])
    rs = RobotSettings(wheel_noise=0.03)
    bot = SimulatedRobot((0.1, 0.1, 0.0), rs, rng=7)
    for c in cmds.commands:
        (bot.rotate if c.op == "rotate" else bot.advance)(c.value)
        while not bot.wait_done(0.05):
            pass
    ref = simulate(cmds, rs, rng=7).poses[-1]
    np.testing.assert_allclose(bot.pose_m, ref, atol=1e-9)
    assert bot.sent == ["A 0.4000", "R -90.000", "A 0.3000"]


def test_simulator_part_way_through_a_motion_and_stopped():
    bot = SimulatedRobot((0.1, 0.1, 90.0))
    bot.advance(0.1)  # 1 s at 0.1 m/s
    assert not bot.wait_done(0.25)
    assert bot.pose_m[1] == pytest.approx(0.1 - 0.025)
    bot.stop()
    assert not bot.moving and bot.sent[-1] == "S"
    with pytest.raises(RobotError):
        bot.advance(0.1)
        bot.advance(0.1)


@pytest.fixture
def fake():
    robots = []

    def make(*args, **kwargs):
        robots.append(FakeRobot(*args, **kwargs))
        return robots[-1]

    yield make
    for r in robots:
        r.close()


def test_serial_protocol_on_a_pty(fake):
    f = fake((0.2, 0.2, 0.0), boot_lines=2)  # the first two S are lost, as on a booting board
    with SerialRobot(f.port, FAST) as bot:
        assert f.received[:3] == ["S", "S", "S"] and bot.received[-1] == "OK"
        bot.advance(0.05)
        assert not bot.wait_done(0.0) or True  # may or may not be done at once
        deadline = bot.now() + 2
        while not bot.wait_done(0.05):
            assert bot.now() < deadline
        bot.rotate(-30)
        assert bot.wait_done(2.0)
        assert f.received[-2:] == ["A 0.0500", "R -30.000"]
        assert f.sim.pose_m == pytest.approx((0.25, 0.2, -30.0))


def test_serial_refusal_and_stop(fake):
    f = fake((0.2, 0.2, 0.0), fault="refuse", fault_after=0)
    bot = SerialRobot(f.port, FAST)
    bot.advance(0.05)
    with pytest.raises(Refused, match="motor fault"):
        bot.wait_done(2.0)
    bot.stop()
    assert f.received[-1] == "S" and bot.sent[-1] == "S"
    bot.close()


def test_serial_nobody_answers(fake):
    f = fake((0.2, 0.2, 0.0), boot_lines=1000)
    with pytest.raises(NoAnswer, match="did not answer S"):
        SerialRobot(f.port, SerialSettings(connect_timeout_s=0.3))
    with pytest.raises(PortLost, match="cannot open"):
        SerialRobot("/dev/nonexistent-robot-port")


def test_serial_port_goes_away(fake):
    f = fake((0.2, 0.2, 0.0), fault="unplug", fault_after=0)
    bot = SerialRobot(f.port, FAST)
    bot.advance(0.05)
    with pytest.raises(PortLost):
        for _ in range(40):
            bot.wait_done(0.05)
    bot.stop()  # never raises
    assert bot.sent[-1] == "S"


# --------------------------------------------------------------------------------------------
# drive(): every stop
# --------------------------------------------------------------------------------------------

MISSION = [(0.15, 0.3), (0.55, 0.3)]


def serial_drive(fake, *, workspace=WS, camera_hide=None, settings=None, **fault):
    f = fake((*MISSION[0], 0.0), noise=0.02, seed=1, **fault)
    bot = SerialRobot(f.port, FAST)
    cam = FakeCamera(FrameRenderer([], shape=SHAPE), f, hide_after=camera_hide)
    st = settings or DriveSettings(marker_lost_s=0.3, ack_slack_s=0.3)
    r = drive(path_to_commands(MISSION), cam, bot, workspace, settings=st)
    bot.close()
    return r, f, bot


def test_serial_drive_reaches_the_goal(fake):
    r, f, bot = serial_drive(fake)
    assert r.reached, r.reason
    assert r.final_error_m <= 0.004
    assert math.hypot(f.sim.pose_m[0] - 0.55, f.sim.pose_m[1] - 0.3) < 0.006
    assert f.received[1:] == list(bot.sent[1:])  # every line arrived, in order


@pytest.mark.parametrize(
    "kwargs, why",
    [
        (dict(camera_hide=5), StopReason.MARKER_LOST),
        (dict(fault="silent", fault_after=2), StopReason.NOT_ACKNOWLEDGED),
        (dict(fault="refuse", fault_after=2), StopReason.REFUSED),
        (
            dict(workspace=Workspace([(0.4, 0.3, 0.03)], width_m=WS.width_m, height_m=WS.height_m)),
            StopReason.TOO_CLOSE,
        ),
        (
            dict(workspace=Workspace([], width_m=0.45, height_m=WS.height_m)),
            StopReason.LEFT_WORKSPACE,
        ),
    ],
    ids=["marker lost", "no answer", "refused", "unseen obstacle", "out of bounds"],
)
def test_every_failure_stops_the_robot(fake, kwargs, why):
    r, f, bot = serial_drive(fake, **kwargs)
    assert r.stop is why, r.reason
    assert f.received[-1] == "S" and bot.sent[-1] == "S"
    assert r.log[-1].event == "stop" and why.value in r.log[-1].message
    if why is StopReason.TOO_CLOSE:
        # Stopped before it touched the obstacle it did not plan for.
        assert r.clearance_m(kwargs["workspace"], 0.03) >= 0
    if why is StopReason.MARKER_LOST:
        lost = [e for e in r.log if e.event == "lost"][0]
        assert r.log[-1].t_s - lost.t_s >= 0.3


def test_port_lost_while_driving(fake):
    r, f, bot = serial_drive(fake, fault="unplug", fault_after=2)
    assert r.stop is StopReason.PORT_LOST, r.reason
    assert bot.sent[-1] == "S"  # tried: the port was gone


def test_stop_button_and_ctrl_c():
    for raise_interrupt, why in ((False, StopReason.STOP_PRESSED), (True, StopReason.INTERRUPTED)):
        bot = SimulatedRobot((*MISSION[0], 0.0), rng=0)
        cam = SimulatedCamera(FrameRenderer([], shape=SHAPE), bot, rng=0)

        def should_stop(calls=[], raise_interrupt=raise_interrupt):  # noqa: B006 (counter)
            calls.append(1)
            if len(calls) > 6:
                if raise_interrupt:
                    raise KeyboardInterrupt
                return True
            return False

        r = drive(path_to_commands(MISSION), cam, bot, WS, should_stop=should_stop)
        assert r.stop is why and bot.sent[-1] == "S" and not bot.moving


def test_simulated_drive_from_frames_measures_the_truth():
    bot = SimulatedRobot((*MISSION[0], 0.0), RobotSettings(wheel_noise=0.02), rng=3)
    cam = SimulatedCamera(FrameRenderer([], shape=SHAPE), bot, rng=3)
    r = drive(path_to_commands(MISSION), cam, bot, WS)
    assert r.reached and r.true_final_error_m < 0.006
    pos, head = r.measurement_errors()
    assert pos.max() < 0.003 and head.max() < 2.0
    d = r.to_dict()
    assert d["outcome"] == "reached" and d["measured_vs_true"]["max_position_m"] < 0.003
    # The same seeds drive the same way.
    bot2 = SimulatedRobot((*MISSION[0], 0.0), RobotSettings(wheel_noise=0.02), rng=3)
    r2 = drive(path_to_commands(MISSION), SimulatedCamera(cam.renderer, bot2, rng=3), bot2, WS)
    np.testing.assert_array_equal(r.poses_m, r2.poses_m)


def test_video_camera_reads_a_recording_then_says_it_ended(tmp_path):
    import cv2

    from pbpf_lab.drive import VideoCamera
    from pbpf_lab.errors import CameraError
    from pbpf_lab.pose import find_robot

    path = str(tmp_path / "drive.avi")
    out = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 10, (SHAPE[1], SHAPE[0]))
    renderer = FrameRenderer([], shape=SHAPE)
    for k in range(3):
        frame = renderer.render((0.2 + 0.05 * k, 0.3, 10.0 * k), rng=k)
        out.write(cv2.cvtColor((frame * 255).round().astype("uint8"), cv2.COLOR_GRAY2BGR))
    out.release()
    cam = VideoCamera(path)
    for k in range(3):
        s = find_robot(cam.grab(), 0, to_floor=S)
        assert s.found and abs(s.pose.x_m - (0.2 + 0.05 * k)) < 0.003
    with pytest.raises(CameraError, match="gave no frame"):
        cam.grab()
    cam.close()
    with pytest.raises(CameraError, match="cannot open"):
        VideoCamera(str(tmp_path / "none.avi"))
