"""Lab 4, tracking: a path becomes rotate-and-advance commands (paper §3.3); the robot
executes them open-loop with wheel noise, then in a closed loop that corrects from the pose
the camera sees.

The student writes:

- ``path_to_commands(path_m, initial_heading_deg)``: a list of ``("rotate", deg)`` and
  ``("advance", m)``; checked on hand-made paths and by replaying the commands on the
  library's ideal robot (:func:`pbpf_lab.tracking.replay`), which must stop on every vertex.
- ``command_to(pose, target_m)``: the rotation and advance that take a robot at ``pose``
  (x, y, heading) to ``target_m``; checked against :func:`pbpf_lab.tracking.heading_deg` and
  :func:`pbpf_lab.tracking.wrap_deg`.

:func:`open_loop` and :func:`closed_loop` run the library's differential-drive robot
(:func:`pbpf_lab.tracking.simulate`) with wheel noise, many times, and measure the final
error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..commands import Command, Commands, CommandSettings, heading_deg, replay, wrap_deg
from ..robot import RobotSettings, simulate
from .grading import Case, Report, case, close, run_check


def as_commands(pairs, start_m, initial_heading_deg: float = 0.0) -> Commands:
    """The library's :class:`~pbpf_lab.tracking.Commands` from a list of ``(op, value)``."""
    cmds = tuple(Command(str(op), float(v)) for op, v in pairs)
    return Commands(
        cmds,
        (float(start_m[0]), float(start_m[1])),
        CommandSettings(initial_heading_deg=float(initial_heading_deg)),
        np.asarray([start_m], dtype=float),
    )


def _pairs(got):
    return [(str(op), float(v)) for op, v in got]


def _same_commands(expected):
    def judge(got):
        try:
            g = _pairs(got)
        except (TypeError, ValueError):
            return f"expected a list of (op, value) pairs, got {got!r}"
        if [op for op, _ in g] != [op for op, _ in expected]:
            return (
                f"expected the operations {[op for op, _ in expected]}, got {[op for op, _ in g]}"
            )
        for k, ((op, v), (_, e)) in enumerate(zip(g, expected)):
            if not math.isclose(v, e, rel_tol=1e-6, abs_tol=1e-6):
                return f"command {k} ({op}): expected {e:g}, got {v:g}"
        return None

    return judge


def _visits(path, heading):
    def judge(got):
        try:
            stops = replay(as_commands(_pairs(got), path[0], heading))
        except (TypeError, ValueError) as exc:
            return f"the commands could not be replayed: {exc}"
        if len(stops) != len(path):
            return f"expected the robot to stop at {len(path)} points, it stops at {len(stops)}"
        err = np.hypot(*(stops - path).T)
        k = int(np.argmax(err))
        return (
            None
            if err[k] < 1e-6
            else (
                f"replayed, the robot stops {err[k]:.3g} m from vertex {k} "
                f"{tuple(np.round(path[k], 3))}"
            )
        )

    return judge


HINT_HEADING = (
    "the image's y axis points down: a segment (dx, dy) has heading "
    "atan2(-dy, dx); turn by the difference wrapped to (-180, 180]"
)


def check_path_to_commands(fn, hidden: bool = False) -> Report:
    """Check ``path_to_commands(path_m, initial_heading_deg=0.0)``."""
    cases = []
    if not hidden:
        sq = np.array([[0, 0], [1, 0], [1, 1]], dtype=float)
        cases.append(
            Case(
                "right 1 m, then down 1 m in the image (a right turn)",
                lambda f: f(sq, initial_heading_deg=0.0),
                _same_commands([("advance", 1.0), ("rotate", -90.0), ("advance", 1.0)]),
                HINT_HEADING,
            )
        )
        up = np.array([[0.5, 0.5], [0.5, 0.2]])
        cases.append(
            Case(
                "straight up the image from heading 0 (a left turn of 90°)",
                lambda f: f(up, initial_heading_deg=0.0),
                _same_commands([("rotate", 90.0), ("advance", 0.3)]),
                HINT_HEADING,
            )
        )
        back = np.array([[0, 0], [1, 0], [1, 0.5], [0.2, 0.5]])
        cases.append(
            Case(
                "facing +x, already: no rotation first; a U-turn path",
                lambda f: f(back, initial_heading_deg=0.0),
                _same_commands(
                    [
                        ("advance", 1.0),
                        ("rotate", -90.0),
                        ("advance", 0.5),
                        ("rotate", -90.0),
                        ("advance", 0.8),
                    ]
                ),
                HINT_HEADING,
            )
        )
        return run_check("path_to_commands", fn, cases)
    turn = np.array([[0, 0], [1, 0], [2, 0.1763]])  # heading -10° from +x
    cases.append(
        Case(
            "hidden: start heading 170°, a path along +x (turn -170°, the short way)",
            lambda f: f(turn[:2], initial_heading_deg=170.0),
            _same_commands([("rotate", -170.0), ("advance", 1.0)]),
            HINT_HEADING,
        )
    )
    cases.append(
        Case(
            "hidden: start heading -170°, a path heading 170° (turn -20°)",
            lambda f: f(np.array([[0, 0], [-1, -0.17632698]]), initial_heading_deg=-170.0),
            _same_commands([("rotate", -20.0), ("advance", float(np.hypot(1, 0.17632698)))]),
            HINT_HEADING,
        )
    )
    rng = np.random.default_rng(31)
    for k in range(3):
        path = np.cumsum(np.vstack([[0.3, 0.3], rng.normal(0, 0.1, (12, 2))]), axis=0)
        h = float(rng.uniform(-180, 180))
        cases.append(
            Case(
                f"hidden: a random 12-segment path from heading {h:.0f}°, replayed",
                lambda f, p=path, h=h: f(p, initial_heading_deg=h),
                _visits(path, h),
                HINT_HEADING,
            )
        )
    return run_check("path_to_commands", fn, cases, hidden=True)


def check_command_to(fn, hidden: bool = False) -> Report:
    """Check ``command_to(pose, target_m)`` -> ``(rotate_deg, advance_m)``."""
    hint = (
        "rotate by wrap(heading to the target - the robot's heading), advance by the "
        "distance; the image's y axis points down"
    )
    if not hidden:
        specs = [
            ("facing +x, target 1 m ahead", (0.0, 0.0, 0.0), (1.0, 0.0)),
            ("facing up the image (90°), target to the right", (0.0, 0.0, 90.0), (1.0, 0.0)),
            (
                "facing 170°, target at heading -170° (turn 20°, not -340°)",
                (0.0, 0.0, 170.0),
                (-1.0, 0.17632698),
            ),
        ]
    else:
        rng = np.random.default_rng(8)
        specs = [
            (
                f"hidden: random pose {k}",
                (*rng.uniform(0, 1.5, 2), float(rng.uniform(-180, 180))),
                tuple(rng.uniform(0, 1.5, 2)),
            )
            for k in range(6)
        ]
    cases = []
    for name, pose, target in specs:
        turn = wrap_deg(heading_deg(pose[:2], target) - pose[2])
        dist = math.hypot(target[0] - pose[0], target[1] - pose[1])
        cases.append(
            case(
                name,
                (np.array(pose), np.array(target)),
                (turn, dist),
                close(atol=1e-6, rtol=1e-9),
                hint=hint,
            )
        )
    return run_check("command_to", fn, cases, hidden=hidden)


# -------------------------------------------------------------------------------------------
# The robot, open-loop and closed-loop
# -------------------------------------------------------------------------------------------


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
        turn, dist = command_to(pose.copy(), target)
        pairs = ([("rotate", turn)] if abs(turn) > 1e-9 else []) + [("advance", dist)]
        traj = simulate(as_commands(pairs, pose[:2], pose[2]), robot, rng=rng)
        poses.extend(traj.poses[1:])
        pose = traj.poses[-1].copy()
    return Execution(np.array(poses), float(np.hypot(*(pose[:2] - v[-1]))))


def final_errors(run, n: int) -> np.ndarray:
    """``run(seed).final_error_m`` for seeds 0 .. n-1."""
    return np.array([run(s).final_error_m for s in range(n)])
