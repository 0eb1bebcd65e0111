"""``pbpf-lab drive`` and ``detect --robot-marker``: exit codes, one line, the folder whole."""

import json
import os
import select
import signal
import subprocess
import sys
import time

import cv2
import pytest
from fake_robot import FakeCamera, FakeRobot

from pbpf_lab.cli import main
from pbpf_lab.driver import SerialRobot, SerialSettings
from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
from pbpf_lab.robot_scene import FrameRenderer
from pbpf_lab.scene import to_uint8

FAST = SerialSettings(speed_m_s=1.0, turn_deg_s=2000.0, connect_timeout_s=2.0)


def test_detect_reports_the_robot(tmp_path, capsys):
    m = paper_map("map4")
    frame = FrameRenderer(m.truth_px, seed=1).render((0.3, 0.7, 45.0), rng=0)
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), to_uint8(frame))
    assert main(["detect", str(path), "--robot-marker", "0", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["robot"]["marker_id"] == 0 and d["image"]["path"] == str(path)
    assert abs(d["robot"]["x_m"] - 0.3) < 0.003 and abs(d["robot"]["heading_deg"] - 45) < 2
    assert len(d["obstacles"]) == len(m.truth_px)  # the chassis is not among them
    assert main(["detect", str(path), "--robot-marker", "9"]) == 0
    out = capsys.readouterr().out
    assert "no robot: marker 9 (DICT_4X4_50) is not in the frame; marker 0 is" in out
    assert main(["detect", str(path), "--robot-marker", "50"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "marker_id" in err[0]


def test_drive_simulated_reaches_the_goal(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["drive", "--map", "map4", "--runs", "2", "--workers", "1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "reached the goal" in text and "report.html" in text
    rep = json.loads((out / "report.json").read_text())
    assert rep["drive"]["outcome"] == "reached"
    assert rep["drive"]["measured_vs_true"]["max_position_m"] < 0.003
    assert rep["robot_at_start"]["marker_id"] == 0
    assert (out / "drive.log").read_text().splitlines()[-1].split()[2] == "reached"
    assert {p.name for p in out.iterdir()} >= {"report.html", "drive.png", "commands.csv"}


def test_drive_refuses_half_a_real_setup(tmp_path, capsys):
    assert main(["drive", "--port", "/dev/ttyUSB9", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--camera and --port go together" in err[0]
    assert not (tmp_path / "x").exists()


@pytest.fixture
def fake_world(monkeypatch):
    """``pbpf-lab drive`` with a fake robot on a pty in front of a simulated camera."""
    made = []

    def install(**kw):
        m = paper_map("map4")
        hide = kw.pop("camera_hide", None)
        fake = FakeRobot((*m.start_m, 0.0), noise=0.02, seed=1, **kw)
        made.append(fake)
        renderer = FrameRenderer(m.truth_px, seed=BUNDLED_SEEDS["map4"])

        def open_world(args):
            return (
                FakeCamera(renderer, fake, hide_after=hide),
                SerialRobot(fake.port, FAST),
                m.goal_m,
            )

        monkeypatch.setattr("pbpf_lab.cli.drive.open_world", open_world)
        return fake

    yield install
    for f in made:
        f.close()


@pytest.mark.parametrize(
    "kw, why",
    [
        (dict(fault="unplug", fault_after=3), "port lost"),
        (dict(camera_hide=8), "marker lost"),
        (dict(fault="silent", fault_after=3), "not acknowledged"),
    ],
    ids=["port lost", "marker lost", "no answer"],
)
def test_drive_stops_with_one_line_and_exit_2(tmp_path, capsys, fake_world, kw, why):
    fake = fake_world(**kw)
    out = tmp_path / "d"
    args = [
        "drive",
        "--runs",
        "2",
        "--workers",
        "1",
        "--out",
        str(out),
        "--marker-lost-s",
        "0.3",
        "--ack-slack-s",
        "0.3",
    ]
    assert main(args) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pbpf-lab drive: error: stopped ({why})")
    assert str(out) in err[0]
    sent = (out / "sent.txt").read_text().splitlines()
    assert sent[-1] == "S"
    if why != "port lost":
        assert fake.received[-1] == "S"
    log = (out / "drive.log").read_text().splitlines()
    assert f"stop     {why}" in log[-1]
    rep = json.loads((out / "report.json").read_text())
    assert rep["drive"]["stop"] == why and rep["drive"]["sent"][-1] == "S"


def test_drive_sigterm_stops_the_robot_and_keeps_the_log(tmp_path):
    # A person at a terminal: stderr is a pty, so the command says when it starts driving.
    out = tmp_path / "d"
    master, slave = os.openpty()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pbpf_lab",
            "drive",
            "--map",
            "map4",
            "--runs",
            "2",
            "--workers",
            "1",
            "--realtime",
            "--out",
            str(out),
        ],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=slave,
        env=env,
    )
    os.close(slave)
    seen, deadline = b"", time.monotonic() + 120
    try:
        while b"driving" not in seen and time.monotonic() < deadline:
            if select.select([master], [], [], 1.0)[0]:
                seen += os.read(master, 1024)
        assert b"driving" in seen, seen
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) == 130
        while select.select([master], [], [], 0.5)[0]:
            try:
                seen += os.read(master, 1024)
            except OSError:
                break
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    assert seen.decode().strip().splitlines()[-1].strip() == "pbpf-lab drive: interrupted"
    rep = json.loads((out / "report.json").read_text())
    assert rep["drive"]["stop"] == "interrupted" and rep["drive"]["sent"][-1] == "S"
    assert "interrupted" in (out / "drive.log").read_text().splitlines()[-1]


def test_run_reports_the_robot_and_plans_round_it(tmp_path, capsys):
    m = paper_map("map4")
    frame = FrameRenderer(m.truth_px, seed=1).render((0.25, 0.3, 0.0), rng=0)
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), to_uint8(frame))
    out = tmp_path / "r"
    start, goal = f"{m.start_m[0]},{m.start_m[1]}", f"{m.goal_m[0]},{m.goal_m[1]}"
    args = [
        "run",
        str(path),
        "--start",
        start,
        "--goal",
        goal,
        "--runs",
        "2",
        "--workers",
        "1",
        "--robot-marker",
        "0",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    rep = json.loads((out / "report.json").read_text())
    assert abs(rep["robot"]["x_m"] - 0.25) < 0.003 and rep["robot_reason"].startswith("robot")
    assert len(rep["detect"]["obstacles"]) == len(m.truth_px)
