"""The Table 2 notebook: the paper's 30-run experiment beside its table, and one exercise,
the statistics of a row (best, mean, worst and the sample standard deviation over the runs
that reached the goal), checked against :meth:`pbpf_lab.experiment.Stats.of`.
"""

from __future__ import annotations

import numpy as np

from ..experiment import RunResult, Stats
from ..rollout import Outcome
from .grading import Case, Report, close, run_check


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
        for i, (x, ok) in enumerate(zip(lengths, reached))
    ]


def check_run_stats(fn, hidden: bool = False) -> Report:
    """Check ``run_stats(lengths_m, reached)`` -> ``(best, mean, worst, std)``."""
    hint = (
        "over the runs that reached the goal only; std is the sample one (ddof=1, "
        "MATLAB's std); NaN where a statistic has too few runs"
    )
    if not hidden:
        specs = [
            ("five runs, all reached", [1.20, 1.18, 1.25, 1.19, 1.30], [True] * 5),
            (
                "two of four runs stuck: leave them out",
                [1.20, 0.41, 1.26, 0.38],
                [True, False, True, False],
            ),
        ]
    else:
        rng = np.random.default_rng(4)
        x = rng.uniform(1.1, 1.6, 30)
        specs = [
            ("hidden: 30 runs, 5 stuck", x, [k % 6 != 0 for k in range(30)]),
            ("hidden: one run reached: no std", [1.3, 0.2, 0.3], [True, False, False]),
            ("hidden: no run reached", [0.2, 0.3], [False, False]),
        ]
    cases = []
    for name, lengths, reached in specs:
        s = Stats.of(_runs(lengths, reached))
        expected = (s.best_m, s.mean_m, s.worst_m, s.std_m)
        cmp = close(atol=1e-12, rtol=1e-9)
        cases.append(
            Case(
                name,
                lambda f, a=np.array(lengths, float), b=np.array(reached, bool): tuple(
                    float(v) for v in f(a, b)
                ),
                lambda got, e=expected: cmp(np.array(got), np.array(e)),
                hint,
            )
        )
    return run_check("run_stats", fn, cases, hidden=hidden)


def plot_table2(rows, variant: str = "via"):
    """Best and mean path length per map for ``variant``, beside the paper's and the optimum."""
    from ..figures import new_figure

    rows = [r for r in rows if r.variant == variant]
    fig = new_figure((7.5, 3.6))
    ax = fig.add_subplot()
    x = np.arange(len(rows))
    v = [r.values() for r in rows]
    ax.bar(x - 0.3, [d["paper_best_m"] for d in v], 0.2, label="paper best", color="#bbbbbb")
    ax.bar(x - 0.1, [d["paper_mean_m"] for d in v], 0.2, label="paper mean", color="#888888")
    ax.bar(x + 0.1, [d["best_m"] for d in v], 0.2, label=f"{variant} best", color="tab:blue")
    ax.bar(x + 0.3, [d["mean_m"] for d in v], 0.2, label=f"{variant} mean", color="tab:cyan")
    ax.plot(x, [d["optimal_m"] for d in v], "k_", ms=28, mew=2, label="optimum")
    ax.set_xticks(x, [r.map for r in rows])
    ax.set_ylabel("path length (m)")
    lo = min(d["optimal_m"] for d in v)
    ax.set_ylim(0.9 * lo, None)
    ax.legend(fontsize=8, ncols=3, loc="upper left")
    n = rows[0].result.stats.n_runs if rows else 0
    ax.set_title(f"Table 2, {n} runs per map: variant '{variant}' against the paper")
    return fig
