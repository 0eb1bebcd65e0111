"""Robot drivers: one small protocol (rotate, advance, wait for done, stop), two robots.

A :class:`Driver` sends one motion at a time and is asked whether it is done:

- :meth:`~Driver.rotate` ``(deg)`` turns in place, CCW positive as seen from the camera;
- :meth:`~Driver.advance` ``(m)`` drives straight ahead;
- :meth:`~Driver.wait_done` ``(timeout_s)`` waits up to ``timeout_s`` for the motion to
  end: True when it has, False while it goes on; a refusal or a lost port raises
  :class:`~pbpf_lab.errors.RobotError` (:class:`Refused`, :class:`PortLost`);
- :meth:`~Driver.stop` stops the robot now, whatever it is doing (never raises);
- :meth:`~Driver.now` is the driver's clock, s (simulated time for the simulator).

Two implementations:

- :class:`SimulatedRobot`: the differential-drive robot of :mod:`pbpf_lab.robot`, moving
  along the exact arcs of its noisy wheels in simulated time; its true pose is what a
  simulated camera renders (:mod:`pbpf_lab.robot_scene`).
- :class:`SerialRobot`: a robot on a serial line (``pyserial``), speaking the line protocol
  of docs/robot.md. Host to robot, one command a line (ending in a newline, ASCII)::

      R <deg>     rotate in place by <deg> degrees, counter-clockwise positive
      A <m>       advance <m> metres
      S           stop now

  Robot to host, one answer a command, in order: ``OK`` when the motion is done (for
  ``S``: once stopped), ``ERR <why>`` when refused or cut short (``ERR stopped`` for a
  motion ``S`` interrupted, then ``OK`` for the ``S``). Lines starting with ``#`` are the
  robot's own notes, kept in the log and otherwise ignored. On opening, ``S`` is sent every
  half second until the robot answers ``OK`` (a board that resets on opening its port, as
  an Arduino does, misses the first), or :class:`NoAnswer` after ``connect_timeout_s``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import checks
from .errors import RobotError, SettingsError
from .robot import RobotSettings, arc_pose, wheel_motion


class PortLost(RobotError):
    """The robot's port went away (unplugged, closed, I/O error)."""


class Refused(RobotError):
    """The robot answered ``ERR``."""


class NoAnswer(RobotError):
    """The robot did not answer in time."""


class Driver(Protocol):
    """What drives a robot: one motion at a time, then wait for it, or stop; ``sent`` holds
    every command in the serial protocol's words.
    """

    sent: list[str]

    def rotate(self, deg: float) -> None:
        """Start turning in place by ``deg`` (CCW positive)."""

    def advance(self, m: float) -> None:
        """Start driving ``m`` metres straight ahead."""

    def wait_done(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the motion to end; True when it has."""

    def stop(self) -> None:
        """Stop the robot now (never raises)."""

    def now(self) -> float:
        """The driver's clock, s."""

    def expected_s(self, op: str, value: float) -> float:
        """How long a motion should take, s."""

    def close(self) -> None:
        """Release the robot (after stopping it)."""


# --------------------------------------------------------------------------------------------
# The simulator
# --------------------------------------------------------------------------------------------


class SimulatedRobot:
    """The differential-drive robot of :mod:`pbpf_lab.robot` behind the driver protocol.

    Each motion is an exact arc with the wheels' errors drawn for it (as :func:`simulate`
    draws them); :meth:`wait_done` advances simulated time, so a caller can look at the robot
    (:attr:`pose_m`) part way through a motion. ``realtime`` makes it wait as long as the
    motion takes (a person watching).

    Parameters
    ----------
    start_m : (float, float, float)
        ``(x_m, y_m, heading_deg)`` at the start.
    settings : RobotSettings, optional
        Wheel base, speed and noise (``relocalize_every_m`` is not used here).
    rng : Generator or int, optional
        The wheels' noise.
    realtime : bool
        Sleep as long as simulated time passes. Default False.

    Attributes
    ----------
    sent : list of str
        Every command as the serial protocol would write it (``"R 12.5"``, ``"A 0.03"``,
        ``"S"``).
    t_s, poses : list
        The true trajectory: times and ``(x_m, y_m, heading_deg)``.

    Examples
    --------
    >>> bot = SimulatedRobot((0.1, 0.1, 0.0))
    >>> bot.advance(0.05); bot.wait_done(10.0)
    True
    >>> [round(v, 6) for v in bot.pose_m]
    [0.15, 0.1, 0.0]
    """

    def __init__(
        self,
        start_m: tuple[float, float, float],
        settings: RobotSettings | None = None,
        rng=None,
        *,
        realtime: bool = False,
    ):
        settings = RobotSettings() if settings is None else settings
        if not isinstance(settings, RobotSettings):
            raise SettingsError("settings must be a RobotSettings")
        self.settings = settings
        self.rng = checks.generator(rng)
        self.realtime = bool(realtime)
        x, y, h = (float(v) for v in start_m)
        self._start = (x, y, math.radians(h))
        self._motion: tuple[float, float, float] | None = None  # (v, w, duration)
        self._elapsed = 0.0
        self._clock = 0.0
        self._x, self._y, self._h = self._start
        self.sent: list[str] = []
        self.t_s: list[float] = [0.0]
        self.poses: list[tuple[float, float, float]] = [(x, y, h)]

    @property
    def pose_m(self) -> tuple[float, float, float]:
        """The true pose now, ``(x_m, y_m, heading_deg)``."""
        return (self._x, self._y, math.degrees(self._h))

    @property
    def moving(self) -> bool:
        """Whether a motion is under way."""
        return self._motion is not None

    def now(self) -> float:
        """Simulated time, s."""
        return self._clock

    def expected_s(self, op: str, value: float) -> float:
        """How long the motion takes with ideal wheels, s."""
        s = self.settings
        if op == "rotate":
            return abs(math.radians(value)) * (s.wheel_base_m / 2) / s.wheel_speed_m_s
        return abs(value) / s.wheel_speed_m_s

    def _start_motion(self, op: str, value: float, line: str) -> None:
        self.sent.append(line)
        if self._motion is not None:
            raise RobotError("a motion is under way: wait for it or stop first")
        self._motion = wheel_motion(op, value, self.settings, self.rng)
        self._origin = (self._x, self._y, self._h)
        self._elapsed = 0.0

    def rotate(self, deg: float) -> None:
        """Start turning in place by ``deg`` (CCW positive)."""
        self._start_motion("rotate", float(deg), f"R {float(deg):.3f}")

    def advance(self, m: float) -> None:
        """Start driving ``m`` metres ahead."""
        if not m >= 0:
            raise SettingsError(f"an advance must be >= 0 m, got {m!r}")
        self._start_motion("advance", float(m), f"A {float(m):.4f}")

    def tick(self, dt_s: float) -> None:
        """Let ``dt_s`` of simulated time pass (the robot moves on if a motion is under way)."""
        if self.realtime and dt_s > 0:
            time.sleep(dt_s)
        self._clock += dt_s
        if self._motion is None:
            return
        v, w, duration = self._motion
        self._elapsed = min(duration, self._elapsed + dt_s)
        self._x, self._y, self._h = arc_pose(*self._origin, v, w, self._elapsed)
        self.t_s.append(self._clock)
        self.poses.append(self.pose_m)
        if self._elapsed >= duration:
            self._motion = None

    def wait_done(self, timeout_s: float) -> bool:
        """Advance simulated time to the motion's end or by ``timeout_s``, whichever first."""
        if self._motion is None:
            return True
        left = self._motion[2] - self._elapsed
        self.tick(min(left, max(0.0, timeout_s)))
        return self._motion is None

    def stop(self) -> None:
        """Stop where it is now."""
        self.sent.append("S")
        self._motion = None

    def close(self) -> None:
        """Nothing to release."""

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """The true trajectory so far: times (s) and poses ``(x_m, y_m, heading_deg)``."""
        return np.array(self.t_s), np.array(self.poses)


# --------------------------------------------------------------------------------------------
# A robot on a serial line
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SerialSettings:
    """The serial line and the robot's pace, for the acknowledgement deadlines.

    Attributes
    ----------
    baudrate : int
        Default 115200.
    speed_m_s : float
        The robot's forward speed, m/s: an advance of ``d`` should take ``d / speed``.
        Default 0.1.
    turn_deg_s : float
        Its turning speed, deg/s. Default 90.
    connect_timeout_s : float
        How long the robot may take to answer the first ``S`` (a board that resets on
        opening its port boots first), s. Default 5.
    stop_timeout_s : float
        How long :meth:`SerialRobot.stop` waits for the ``OK`` of its ``S``, s. Default 0.5.
    """

    baudrate: int = 115200
    speed_m_s: float = 0.1
    turn_deg_s: float = 90.0
    connect_timeout_s: float = 5.0
    stop_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        """Check every setting's range."""
        checks.setting(self, "baudrate", checks.integer, lo=300, hi=4_000_000)
        checks.setting(self, "speed_m_s", checks.in_range, 1e-3, 10.0)
        checks.setting(self, "turn_deg_s", checks.in_range, 1.0, 3600.0)
        checks.setting(self, "connect_timeout_s", checks.in_range, 0.01, 60.0)
        checks.setting(self, "stop_timeout_s", checks.in_range, 0.0, 10.0)


def _line(op: str, value: float) -> str:
    return f"R {value:.3f}" if op == "rotate" else f"A {value:.4f}"


class SerialRobot:
    """A robot on a serial line, speaking the protocol of this module's header.

    Parameters
    ----------
    port : str
        The serial device (``/dev/ttyUSB0``, ``/dev/ttyACM0``, ``COM3``) or a pyserial URL.
    settings : SerialSettings

    Attributes
    ----------
    sent : list of str
        Every line written (or tried: a lost port's last ``S`` is there too).
    received : list of str
        Every line read, the robot's notes included.

    Raises
    ------
    PortLost
        The port cannot be opened.
    NoAnswer
        The robot did not answer ``S`` within ``connect_timeout_s``.
    """

    def __init__(self, port: str, settings: SerialSettings = SerialSettings()):
        import serial  # pyserial: imported only for a real robot

        if not isinstance(settings, SerialSettings):
            raise SettingsError("settings must be a SerialSettings")
        self.port_name, self.settings = str(port), settings
        self.sent: list[str] = []
        self.received: list[str] = []
        self._buf = b""
        self._pending: str | None = None
        # What a port that went away raises: pyserial's error, the OS's, and (POSIX) the
        # termios error its flush raises on a vanished pseudo-terminal or USB adapter.
        self._errors: tuple[type[BaseException], ...] = (serial.SerialException, OSError)
        try:
            import termios

            self._errors += (termios.error,)
        except ImportError:  # Windows
            pass
        try:
            self._port = serial.serial_for_url(
                self.port_name, baudrate=settings.baudrate, timeout=0.05, write_timeout=1.0
            )
        except self._errors as exc:
            raise PortLost(f"cannot open the robot's port {self.port_name}: {exc}") from None
        self._hello()

    def _hello(self) -> None:
        deadline = time.monotonic() + self.settings.connect_timeout_s
        while time.monotonic() < deadline:
            self._write("S")
            answer = self._read_answer(min(0.5, max(0.0, deadline - time.monotonic())))
            if answer == "OK":
                return
        self.close()
        raise NoAnswer(
            f"the robot on {self.port_name} did not answer S within "
            f"{self.settings.connect_timeout_s:g} s: is it on, and speaking the protocol "
            "of docs/robot.md at this baud rate?"
        )

    def now(self) -> float:
        """Wall-clock time, s (monotonic)."""
        return time.monotonic()

    def expected_s(self, op: str, value: float) -> float:
        """How long the motion should take at the robot's speeds, s."""
        if op == "rotate":
            return abs(value) / self.settings.turn_deg_s
        return abs(value) / self.settings.speed_m_s

    def _write(self, line: str) -> None:
        self.sent.append(line)
        try:
            self._port.write((line + "\n").encode("ascii"))
            self._port.flush()
        except self._errors as exc:
            raise PortLost(f"the robot's port {self.port_name} went away: {exc}") from None

    def _read_answer(self, timeout_s: float) -> str | None:
        # The next answer line (OK or ERR ...), None at the timeout; notes are kept.
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            while b"\n" in self._buf:
                raw, self._buf = self._buf.split(b"\n", 1)
                text = raw.decode("ascii", "replace").strip()
                if not text:
                    continue
                self.received.append(text)
                if text == "OK" or text.startswith("ERR"):
                    return text
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                self._port.timeout = min(left, 0.05)
                chunk = self._port.read(256)
            except self._errors as exc:
                raise PortLost(f"the robot's port {self.port_name} went away: {exc}") from None
            if not chunk and not self._port.is_open:
                raise PortLost(f"the robot's port {self.port_name} closed")
            self._buf += chunk

    def _send_motion(self, op: str, value: float) -> None:
        if self._pending is not None:
            raise RobotError(f"{self._pending} is under way: wait for it or stop first")
        line = _line(op, float(value))
        self._write(line)
        self._pending = line

    def rotate(self, deg: float) -> None:
        """Send ``R <deg>``."""
        self._send_motion("rotate", deg)

    def advance(self, m: float) -> None:
        """Send ``A <m>``."""
        self._send_motion("advance", m)

    def wait_done(self, timeout_s: float) -> bool:
        """Read the answer to the motion under way for up to ``timeout_s``: True on ``OK``.

        Raises
        ------
        Refused
            The robot answered ``ERR <why>``.
        PortLost
            The port went away.
        """
        if self._pending is None:
            return True
        answer = self._read_answer(timeout_s)
        if answer is None:
            return False
        line, self._pending = self._pending, None
        if answer != "OK":
            raise Refused(f"the robot refused {line!r}: {answer[3:].strip() or 'no reason'}")
        return True

    def stop(self) -> None:
        """Send ``S`` and wait briefly for its ``OK`` (never raises: the port may be gone)."""
        self._pending = None
        try:
            self._write("S")
            deadline = time.monotonic() + self.settings.stop_timeout_s
            while time.monotonic() < deadline:
                answer = self._read_answer(deadline - time.monotonic())
                if answer in (None, "OK"):
                    break
        except RobotError:
            pass

    def close(self) -> None:
        """Close the port."""
        try:
            self._port.close()
        except self._errors:
            pass

    def __enter__(self) -> SerialRobot:
        """The robot, for ``with``."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the port."""
        self.close()
