"""A fake robot on a pseudo-terminal pair, speaking pbpf_lab.driver's line protocol.

The fake holds the master side of ``os.openpty()``; the driver opens the slave by its name,
as it would /dev/ttyUSB0. Each ``R``/``A`` moves a :class:`~pbpf_lab.driver.SimulatedRobot`
(the physics) ``speedup`` times faster than real time and is answered ``OK`` when done; ``S``
stops it (``ERR stopped`` for a motion cut short, then ``OK``). A fault can be set to start
after ``fault_after`` motions: ``"silent"`` (no more answers), ``"refuse"`` (``ERR motor
fault``), ``"unplug"`` (the master closed: the port goes away). ``received`` is every line
the fake read; :class:`FakeCamera` renders the fake's true pose for the driver's camera.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty

from pbpf_lab.driver import SimulatedRobot
from pbpf_lab.robot import RobotSettings


class FakeRobot:
    def __init__(
        self, start_m, *, noise=0.0, seed=0, speedup=10.0, fault=None, fault_after=0, boot_lines=0
    ):
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.sim = SimulatedRobot(start_m, RobotSettings(wheel_noise=noise), rng=seed)
        self.lock = threading.Lock()
        self.speedup, self.fault, self.fault_after = speedup, fault, fault_after
        self.boot_lines = boot_lines  # first S lines ignored, as a booting board would
        self.received: list[str] = []
        self.motions = 0
        self._pending = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _say(self, text: str) -> None:
        try:
            os.write(self.master, (text + "\n").encode())
        except OSError:
            pass

    def _faulty(self) -> bool:
        return self.fault is not None and self.motions > self.fault_after

    def _handle(self, line: str) -> bool:
        self.received.append(line)
        if line == "S":
            if self.boot_lines > 0:
                self.boot_lines -= 1
                return True
            with self.lock:
                if self._pending:
                    self.sim.stop()
                    self._pending = False
                    self._say("ERR stopped")
            self._say("OK")
            return True
        op, _, value = line.partition(" ")
        if op not in ("R", "A"):
            self._say("ERR unknown command")
            return True
        self.motions += 1
        if self._faulty():
            if self.fault == "unplug":
                os.close(self.master)
                return False
            if self.fault == "refuse":
                self._say("ERR motor fault")
                return True
            if self.fault == "silent":
                return True
        with self.lock:
            (self.sim.rotate if op == "R" else self.sim.advance)(float(value))
            self._pending = True
        return True

    def _serve(self) -> None:
        buf, last = b"", time.monotonic()
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.005)
            now = time.monotonic()
            with self.lock:
                if self._pending:
                    self.sim.tick((now - last) * self.speedup)
                    if not self.sim.moving:
                        self._pending = False
                        self._say("OK")
            last = now
            if not r:
                continue
            try:
                chunk = os.read(self.master, 1024)
            except OSError:
                return
            buf += chunk
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                if raw.strip() and not self._handle(raw.decode().strip()):
                    return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class FakeCamera:
    """The overhead camera over the fake robot: renders its true pose (no clock of its own)."""

    def __init__(self, renderer, fake: FakeRobot, rng=0, hide_after=None):
        import numpy as np

        self.renderer, self.fake = renderer, fake
        self.rng = np.random.default_rng(rng)
        self.hide_after = hide_after
        self.truth: list = []

    def grab(self):
        with self.fake.lock:
            pose = self.fake.sim.pose_m
        self.truth.append(pose)
        time.sleep(0.002)
        hidden = self.hide_after is not None and len(self.truth) > self.hide_after
        return self.renderer.render(None if hidden else pose, self.rng)
