"""Lab 4 (tracking), the instructor's side: the reference command from a pose, the mistakes
the cases name, and the hidden cases of both exercises.
"""

from __future__ import annotations

import math

import numpy as np

from pbpf_lab.commands import heading_deg, wrap_deg
from pbpf_lab.course import tracking as lab
from pbpf_lab.course.grading import Call, Case, Spec, close, direct

from ._values import Lab


def reference_command_to(pose, target_m) -> tuple[float, float]:
    """The rotation and advance from ``pose`` (x, y, heading°) to ``target_m``."""
    turn = wrap_deg(heading_deg(pose[:2], target_m) - pose[2])
    return turn, math.hypot(target_m[0] - pose[0], target_m[1] - pose[1])


def _raw(pose, target):
    return heading_deg(pose[:2], target) - pose[2], math.hypot(*(np.subtract(target, pose[:2])))


#: Each mistake of :data:`pbpf_lab.course.tracking.COMMAND_MISTAKES`.
COMMAND_MISTAKES = {
    "no_wrap": _raw,
    "radians": lambda p, t: (
        math.radians(reference_command_to(p, t)[0]),
        reference_command_to(p, t)[1],
    ),
    "y_up": lambda p, t: (
        wrap_deg(math.degrees(math.atan2(t[1] - p[1], t[0] - p[0])) - p[2]),
        reference_command_to(p, t)[1],
    ),
    "millimetres": lambda p, t: (
        reference_command_to(p, t)[0],
        1000 * reference_command_to(p, t)[1],
    ),
    "swapped": lambda p, t: reference_command_to(p, t)[::-1],
}


def command_hidden() -> list[Spec]:
    """Random poses and targets."""
    rng = np.random.default_rng(8)
    return [
        Spec(
            f"command_to/hidden/{k}",
            f"hidden: random pose {k}",
            (
                np.array([*rng.uniform(0, 1.5, 2), float(rng.uniform(-180, 180))]),
                rng.uniform(0, 1.5, 2),
            ),
            close(atol=1e-6, rtol=1e-9),
            lab.HINT_COMMAND,
            lab.COMMAND_MISTAKES,
        )
        for k in range(6)
    ]


def path_to_commands_hidden() -> list[Case]:
    """The short way round from two start headings, and random paths replayed on the
    library's ideal robot.
    """
    cases = [
        lab.commands_case(
            "hidden: start heading 170°, a path along +x (turn -170°, the short way)",
            [[0, 0], [1, 0]],
            170.0,
            [("rotate", -170.0), ("advance", 1.0)],
        ),
        lab.commands_case(
            "hidden: start heading -170°, a path heading 170° (turn -20°)",
            [[0, 0], [-1, -0.17632698]],
            -170.0,
            [("rotate", -20.0), ("advance", float(np.hypot(1, 0.17632698)))],
        ),
    ]
    rng = np.random.default_rng(31)
    for _ in range(3):
        path = np.cumsum(np.vstack([[0.3, 0.3], rng.normal(0, 0.1, (12, 2))]), axis=0)
        h = float(rng.uniform(-180, 180))
        cases.append(
            Case(
                f"hidden: a random 12-segment path from heading {h:.0f}°, replayed",
                Call(direct, (path,), {"initial_heading_deg": h}),
                lab.visits(path, h),
                lab.HINT_HEADING,
            )
        )
    return cases


LAB = Lab(
    "05_lab_tracking",
    {"command_to": (lab.command_specs, command_hidden, reference_command_to, COMMAND_MISTAKES)},
)
