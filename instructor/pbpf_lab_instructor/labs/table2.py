"""The Table 2 notebook, the instructor's side: the reference statistics of a row, the
mistakes the cases name, and the hidden cases.
"""

from __future__ import annotations

import numpy as np

from pbpf_lab.course import table2 as lab
from pbpf_lab.experiment import RunResult, Stats
from pbpf_lab.rollout import Outcome

from ._values import Lab


def _runs(lengths, reached):
    return [
        RunResult(
            seed=i,
            genes={"ka": 1.0, "kr": 1.0},
            length_m=float(x),
            outcome=Outcome.REACHED if ok else Outcome.STUCK,
            reason="",
            path_m=np.zeros((1, 2)),
            remaining_m=0.0 if ok else 0.5,
            n_evaluations=0,
            seconds=0.0,
        )
        for i, (x, ok) in enumerate(zip(lengths, reached, strict=True))
    ]


def reference_run_stats(lengths_m, reached) -> tuple[float, float, float, float]:
    """The library's statistics of a row (:meth:`pbpf_lab.experiment.Stats.of`)."""
    s = Stats.of(_runs(lengths_m, reached))
    return s.best_m, s.mean_m, s.worst_m, s.std_m


def _stats(x, ddof=1, zero=False):
    nan = float("nan")
    if len(x) == 0:
        return nan, nan, nan, nan
    std = float(np.std(x, ddof=ddof)) if len(x) > ddof else (0.0 if zero else nan)
    return float(x.min()), float(x.mean()), float(x.max()), std


#: Each mistake of :data:`pbpf_lab.course.table2.STATS_MISTAKES`.
STATS_MISTAKES = {
    "population": lambda x, r: _stats(np.asarray(x, float)[np.asarray(r, bool)], ddof=0),
    "all_runs": lambda x, r: _stats(np.asarray(x, float)),
    "zero_std": lambda x, r: _stats(np.asarray(x, float)[np.asarray(r, bool)], zero=True),
}


def stats_hidden():
    """Thirty runs with five stuck, none reached, and two reached."""
    x = np.random.default_rng(4).uniform(1.1, 1.6, 30)
    return lab.stats_specs(
        [
            ("hidden: 30 runs, 5 stuck", x, [k % 6 != 0 for k in range(30)]),
            ("hidden: no run reached", [0.2, 0.3], [False, False]),
            ("hidden: two runs of three reached", [1.3, 0.2, 1.4], [True, False, True]),
        ],
        prefix="run_stats/hidden",
    )


LAB = Lab(
    "06_table2",
    {"run_stats": (lab.stats_specs, stats_hidden, reference_run_stats, STATS_MISTAKES)},
)
