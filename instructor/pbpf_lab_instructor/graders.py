"""Which check cell grades which function, with which cases: the autograder's registry.

Each lab's check cells (nbgrader grade cells, by ``grade_id``) are graded by a
:class:`Grader`: the student's function it checks, the shown cases (the ones the student's
check runs, from :mod:`pbpf_lab.course`) and the hidden ones (from :mod:`.labs`). A check
cell whose ``grade_id`` is not here is left as the notebook's kernel graded it (and the
autograder says so in its log): add the grader here with the cell.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

from pbpf_lab.course import evolution, field, table2, tracking, vision
from pbpf_lab.course.grading import Case

from .labs import evolution as evolution_i
from .labs import field as field_i
from .labs import table2 as table2_i
from .labs import tracking as tracking_i
from .labs import vision as vision_i


@dataclass(frozen=True)
class Grader:
    """How one check cell is graded.

    Attributes
    ----------
    grade_id : str
        The check cell's nbgrader ``grade_id``.
    function : str
        The name of the student's function it checks (defined by a solution cell).
    shown : callable
        The cases the student's check shows (``() -> list[Case]``).
    hidden : callable
        The hidden cases (``() -> list[Case]``), or None.
    """

    grade_id: str
    function: str
    shown: Callable[[], list[Case]]
    hidden: Callable[[], list[Case]] | None = None

    def cases(self) -> list[Case]:
        """Every case, shown then hidden (worked out once per process)."""
        return list(_cases(self))


@functools.cache
def _cases(g: Grader) -> tuple[Case, ...]:
    return tuple(g.shown()) + tuple(g.hidden() if g.hidden else ())


def _valued(specs: Callable) -> Callable[[], list[Case]]:
    from pbpf_lab.course import shown_values

    return lambda: [s.case(shown_values()) for s in specs()]


def _hidden(lab, family: str) -> Callable[[], list[Case]]:
    return lambda: lab.hidden_cases(family)


GRADERS: dict[str, Grader] = {
    g.grade_id: g
    for g in (
        # 02_lab_vision
        Grader(
            "check-rotation-average",
            "rotation_average",
            vision.rotation_average_cases,
            _hidden(vision_i.LAB, "rotation_average"),
        ),
        Grader(
            "check-matched-filter",
            "matched_filter_plane",
            vision.matched_filter_cases,
            _hidden(vision_i.LAB, "matched_filter"),
        ),
        Grader(
            "check-dc", "discrimination_capability", vision.dc_cases, _hidden(vision_i.LAB, "dc")
        ),
        # 03_lab_field
        Grader(
            "check-attractive-force",
            "attractive_force",
            _valued(field.attractive_specs),
            _hidden(field_i.LAB, "attractive"),
        ),
        Grader(
            "check-repulsive-force",
            "repulsive_force",
            _valued(field.repulsive_specs),
            _hidden(field_i.LAB, "repulsive"),
        ),
        Grader(
            "check-is-stuck", "is_stuck", _valued(field.trap_specs), _hidden(field_i.LAB, "trap")
        ),
        Grader("check-gains-reach", "gains_for_map3", field.gains_reach_cases),
        Grader("check-gains-short", "gains_for_map3", field.gains_short_cases),
        # 04_lab_evolution
        Grader(
            "check-path-length",
            "path_length",
            _valued(evolution.path_length_specs),
            _hidden(evolution_i.LAB, "path_length"),
        ),
        Grader(
            "check-fitness",
            "fitness",
            _valued(evolution.fitness_specs),
            _hidden(evolution_i.LAB, "fitness"),
        ),
        Grader(
            "check-mutate-segment",
            "mutate_segment",
            evolution.mutate_cases,
            evolution_i.mutate_hidden,
        ),
        Grader(
            "check-bacterial-mutation",
            "bacterial_mutation",
            evolution.bacterial_cases,
            lambda: evolution_i.bacterial_hidden(evolution_i.LAB),
        ),
        Grader(
            "check-gene-transfer",
            "gene_transfer",
            lambda: evolution.gene_transfer_cases_for((6, 6, 6), 8, 4, 99),
            evolution_i.gene_transfer_hidden,
        ),
        # 05_lab_tracking
        Grader(
            "check-path-to-commands",
            "path_to_commands",
            tracking.path_to_commands_cases,
            tracking_i.path_to_commands_hidden,
        ),
        Grader(
            "check-command-to",
            "command_to",
            _valued(tracking.command_specs),
            _hidden(tracking_i.LAB, "command_to"),
        ),
        # 06_table2
        Grader(
            "check-run-stats",
            "run_stats",
            _valued(table2.stats_specs),
            _hidden(table2_i.LAB, "run_stats"),
        ),
    )
}
