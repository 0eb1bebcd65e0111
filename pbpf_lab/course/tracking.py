"""Lab 4, tracking: a path becomes rotate-and-advance commands (paper §3.3); the robot
executes them open-loop with wheel noise, then in a closed loop that corrects from the pose
the camera sees.

The student writes:

- ``path_to_commands(path_m, initial_heading_deg)``: a list of ``("rotate", deg)`` and
  ``("advance", m)``; checked on hand-made paths and by replaying the commands on the
  library's ideal robot (:func:`pbpf_lab.commands.replay`), which must stop on every vertex.
- ``command_to(pose, target_m)``: the rotation and advance that take a robot at ``pose``
  (x, y, heading) to ``target_m``; the expected values are :func:`pbpf_lab.commands.heading_deg`
  and :func:`pbpf_lab.commands.wrap_deg`'s (stored).

:func:`open_loop` and :func:`closed_loop` run the library's differential-drive robot
(:func:`pbpf_lab.robot.simulate`) with wheel noise, many times, and measure the final
error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..commands import Command, Commands, CommandSettings, replay, wrap_deg
from ..errors import InputError
from ..robot import RobotSettings, simulate
from . import shown_values
from .grading import Call, Case, Report, Spec, close, direct, run_check, show_value
from .limits import Limits, guarded


def as_commands(pairs, start_m, initial_heading_deg: float = 0.0) -> Commands:
    """The library's :class:`~pbpf_lab.commands.Commands` from a list of ``(op, value)``."""
    cmds = tuple(Command(_op(op), float(v)) for op, v in pairs)
    return Commands(
        cmds,
        (float(start_m[0]), float(start_m[1])),
        CommandSettings(initial_heading_deg=float(initial_heading_deg)),
        np.asarray([start_m], dtype=float),
    )


def _op(op) -> Literal["rotate", "advance"]:
    if op == "rotate" or op == "advance":
        return op
    raise InputError(f"a command is ('rotate', deg) or ('advance', m), not {op!r}")


def _pairs(got):
    return [(str(op), float(v)) for op, v in got]


HINT_HEADING = (
    "the image's y axis points down: a segment (dx, dy) has heading "
    "atan2(-dy, dx); turn by the difference wrapped to (-180, 180]"
)


def commands_diagnosis(got, expected, initial_heading_deg: float = 0.0) -> str | None:
    """The mistake a wrong command list shows against the right one: turns of the wrong
    sign, in radians, not wrapped, absolute headings for turns, a rotation of 0° kept.
    """
    try:
        g = _pairs(got)
    except (TypeError, ValueError):
        return None
    ops, want = [op for op, _ in g], [op for op, _ in expected]
    if ops != want:
        bare = [(op, v) for op, v in g if not (op == "rotate" and abs(v) < 1e-9)]
        if [op for op, _ in bare] == want:
            return "a rotation of 0° is a command too many: leave it out when the heading is right"
        return None
    turns = np.array([v for op, v in g if op == "rotate"])
    right = np.array([v for op, v in expected if op == "rotate"])
    if not len(right):
        return None
    headings = np.array([wrap_deg(h) for h in initial_heading_deg + np.cumsum(right)])
    for answer, hint in (
        (
            -right,
            "every turn has the wrong sign: the image's y axis points down, so a "
            "segment (dx, dy) has heading atan2(-dy, dx)",
        ),
        (np.radians(right), "the turns are in radians: return degrees (math.degrees)"),
        (
            headings,
            "those are the headings, not the turns: rotate by the difference "
            "between the new heading and the current one",
        ),
    ):
        if np.allclose(turns, answer, atol=1e-6):
            return hint
    off = turns - right
    if np.allclose(np.round(off / 360.0) * 360.0, off, atol=1e-6) and np.any(np.abs(off) > 1):
        return "a turn is not wrapped: take the short way, (turn + 180) % 360 - 180"
    return None


def same_commands(expected, initial_heading_deg: float = 0.0):
    """A judge: the answer must be ``expected`` (ops equal, values within 1e-6)."""

    def judge(got):
        try:
            g = _pairs(got)
        except (TypeError, ValueError):
            return f"expected a list of (op, value) pairs, got {show_value(got)}"
        if [op for op, _ in g] != [op for op, _ in expected]:
            return (
                f"expected the operations {[op for op, _ in expected]}, got {[op for op, _ in g]}"
            )
        for k, ((op, v), (_, e)) in enumerate(zip(g, expected, strict=True)):
            if not math.isclose(v, e, rel_tol=1e-6, abs_tol=1e-6):
                return f"command {k} ({op}): expected {e:g}, got {v:g}"
        return None

    return judge


def commands_case(name, path, heading, expected) -> Case:
    """A case of ``path_to_commands`` whose answer is known by hand."""
    return Case(
        name,
        Call(direct, (np.asarray(path, dtype=float),), {"initial_heading_deg": float(heading)}),
        same_commands(expected, heading),
        HINT_HEADING,
        lambda a: commands_diagnosis(a.value, expected, heading) if a.kind == "answer" else None,
    )


def visits(path, heading):
    """A judge: the commands, replayed on the ideal robot from ``heading``, stop on every
    vertex of ``path``.
    """

    def judge(got):
        try:
            stops = replay(as_commands(_pairs(got), path[0], heading))
        except (TypeError, ValueError) as exc:
            return f"the commands could not be replayed: {exc}"
        if len(stops) != len(path):
            return f"expected the robot to stop at {len(path)} points, it stops at {len(stops)}"
        err = np.hypot(*(stops - path).T)
        k = int(np.argmax(err))
        if err[k] < 1e-6:
            return None
        return (
            f"replayed, the robot stops {err[k]:.3g} m from vertex {k} "
            f"{tuple(np.round(path[k], 3))}"
        )

    return judge


def path_to_commands_cases() -> list[Case]:
    """The shown cases of ``path_to_commands``: hand-made paths, answers worked out by hand."""
    return [
        commands_case(
            "right 1 m, then down 1 m in the image (a right turn)",
            [[0, 0], [1, 0], [1, 1]],
            0.0,
            [("advance", 1.0), ("rotate", -90.0), ("advance", 1.0)],
        ),
        commands_case(
            "straight up the image from heading 0 (a left turn of 90°)",
            [[0.5, 0.5], [0.5, 0.2]],
            0.0,
            [("rotate", 90.0), ("advance", 0.3)],
        ),
        commands_case(
            "facing +x, already: no rotation first; a U-turn path",
            [[0, 0], [1, 0], [1, 0.5], [0.2, 0.5]],
            0.0,
            [
                ("advance", 1.0),
                ("rotate", -90.0),
                ("advance", 0.5),
                ("rotate", -90.0),
                ("advance", 0.8),
            ],
        ),
        commands_case(
            "from heading 170°, a path heading -170° then back up (turn 20°, not -340°)",
            [[0, 0], [-1, 0.17632698], [-1, -0.82367302]],
            170.0,
            [
                ("rotate", 20.0),
                ("advance", float(np.hypot(1, 0.17632698))),
                ("rotate", -100.0),
                ("advance", 1.0),
            ],
        ),
    ]


def check_path_to_commands(fn) -> Report:
    """Check ``path_to_commands(path_m, initial_heading_deg=0.0)``."""
    return run_check("path_to_commands", fn, path_to_commands_cases())


HINT_COMMAND = (
    "rotate by wrap(heading to the target - the robot's heading), advance by the "
    "distance in metres; the image's y axis points down"
)

#: The mistakes a command from a pose is checked for.
COMMAND_MISTAKES = (
    ("no_wrap", "the turn is not wrapped: take the short way, (turn + 180) % 360 - 180"),
    ("radians", "the turn is in radians: return degrees (math.degrees)"),
    (
        "y_up",
        "the turn has the wrong sign: the image's y axis points down, so the heading "
        "to the target is atan2(-(y_t - y), x_t - x)",
    ),
    (
        "millimetres",
        "the advance is 1000 times the distance: positions and the advance are in metres",
    ),
    ("swapped", "rotation and advance swapped: return (rotate_deg, advance_m)"),
)


def command_specs() -> list[Spec]:
    """The shown cases of ``command_to``."""
    specs = [
        ("facing +x, target 1 m ahead", (0.0, 0.0, 0.0), (1.0, 0.0)),
        ("facing up the image (90°), target to the right", (0.0, 0.0, 90.0), (1.0, 0.0)),
        (
            "facing 170°, target at heading -170° (turn 20°, not -340°)",
            (0.0, 0.0, 170.0),
            (-1.0, 0.17632698),
        ),
        ("facing -30°, target up and to the left", (0.4, 0.6, -30.0), (0.1, 0.2)),
    ]
    return [
        Spec(
            f"command_to/{k}",
            name,
            (np.array(pose), np.array(target)),
            close(atol=1e-6, rtol=1e-9),
            HINT_COMMAND,
            COMMAND_MISTAKES,
        )
        for k, (name, pose, target) in enumerate(specs)
    ]


def check_command_to(fn) -> Report:
    """Check ``command_to(pose, target_m)`` -> ``(rotate_deg, advance_m)``."""
    values = shown_values()
    return run_check("command_to", fn, [s.case(values) for s in command_specs()])


# -------------------------------------------------------------------------------------------
# The robot, open-loop and closed-loop
# -------------------------------------------------------------------------------------------

#: The longest leg the closed loop drives, m (the maps' floors are 1.74 x 1.305 m).
MAX_ADVANCE_M = 10.0

#: Time and memory of the student's ``command_to`` per leg.
EXPERIMENT_LIMITS = Limits(seconds=10.0, memory_mb=1024)


@dataclass(frozen=True, eq=False)
class Execution:
    """One execution: the poses the robot went through and where it ended."""

    poses: np.ndarray
    final_error_m: float


def open_loop(
    pairs, path_m, robot: RobotSettings, seed: int, initial_heading_deg: float = 0.0
) -> Execution:
    """Execute the whole command list blind (no correction), as :func:`simulate` does."""
    traj = simulate(as_commands(pairs, path_m[0], initial_heading_deg), robot, rng=seed)
    return Execution(traj.poses, float(np.hypot(*(traj.poses[-1, :2] - path_m[-1]))))


def closed_loop(
    command_to, vertices_m, robot: RobotSettings, seed: int, initial_heading_deg: float = 0.0
) -> Execution:
    """Drive to each vertex in turn; before each leg, the camera gives the robot's true pose
    and ``command_to(pose, vertex)`` says how to rotate and advance from there.
    """
    rng = np.random.default_rng(seed)
    v = np.asarray(vertices_m, dtype=float)
    pose = np.array([v[0, 0], v[0, 1], initial_heading_deg])
    poses = [pose]
    for target in v[1:]:
        with guarded("command_to", EXPERIMENT_LIMITS):
            turn, dist = command_to(pose.copy(), target)
        turn, dist = _leg(turn, dist, pose, target)
        pairs = ([("rotate", turn)] if abs(turn) > 1e-9 else []) + [("advance", dist)]
        traj = simulate(as_commands(pairs, pose[:2], pose[2]), robot, rng=rng)
        poses.extend(traj.poses[1:])
        pose = traj.poses[-1].copy()
    return Execution(np.array(poses), float(np.hypot(*(pose[:2] - v[-1]))))


def _leg(turn, dist, pose, target) -> tuple[float, float]:
    """A leg ``command_to`` asked for, refused when the robot could not drive it: a
    distance 1000 times the floor's (millimetres for metres) would simulate for hours.
    """
    turn, dist = float(turn), float(dist)
    need = math.hypot(target[0] - pose[0], target[1] - pose[1])
    if not (math.isfinite(turn) and math.isfinite(dist)) or abs(dist) > MAX_ADVANCE_M:
        raise InputError(
            f"command_to asked to advance {dist:g} m for a target {need:.3f} m away: "
            f"an advance is in metres, at most {MAX_ADVANCE_M:g} m on this floor"
        )
    return turn, dist


def final_errors(run, n: int) -> np.ndarray:
    """``run(seed).final_error_m`` for seeds 0 .. n-1."""
    return np.array([run(s).final_error_m for s in range(n)])
