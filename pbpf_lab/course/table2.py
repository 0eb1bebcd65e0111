"""The Table 2 notebook: the paper's 30-run experiment beside its table, and one exercise,
the statistics of a row (best, mean, worst and the sample standard deviation over the runs
that reached the goal), its expected values :meth:`pbpf_lab.experiment.Stats.of`'s (stored).
"""

from __future__ import annotations

import numpy as np

from . import shown_values
from .grading import Report, Spec, close, run_check

HINT_STATS = (
    "over the runs that reached the goal only; std is the sample one (ddof=1, MATLAB's "
    "std); NaN where a statistic has too few runs"
)

#: The mistakes a row's statistics are checked for.
STATS_MISTAKES = (
    ("zero_std", "with one run there is no sample std: NaN, not 0"),
    (
        "population",
        "that std is the population's (numpy's default, ddof=0): the paper's is "
        "the sample std, x.std(ddof=1)",
    ),
    (
        "all_runs",
        "the runs that did not reach the goal were counted: keep only those that "
        "did (lengths_m[reached])",
    ),
)


def probe_stats(fn, lengths_m, reached) -> tuple:
    """What ``run_stats`` returned, as four floats."""
    return tuple(float(v) for v in fn(np.array(lengths_m, float), np.array(reached, bool)))


def stats_specs(specs=None, prefix: str = "run_stats") -> list[Spec]:
    """Cases of ``run_stats(lengths_m, reached)`` -> ``(best, mean, worst, std)``."""
    if specs is None:
        specs = [
            ("five runs, all reached", [1.20, 1.18, 1.25, 1.19, 1.30], [True] * 5),
            (
                "two of four runs stuck: leave them out",
                [1.20, 0.41, 1.26, 0.38],
                [True, False, True, False],
            ),
            ("one run of three reached: no std", [1.3, 0.2, 0.3], [True, False, False]),
        ]
    return [
        Spec(
            f"{prefix}/{k}",
            name,
            (np.array(lengths, float), np.array(reached, bool)),
            close(atol=1e-12, rtol=1e-9),
            HINT_STATS,
            STATS_MISTAKES,
            probe=probe_stats,
        )
        for k, (name, lengths, reached) in enumerate(specs)
    ]


def check_run_stats(fn) -> Report:
    """Check ``run_stats(lengths_m, reached)`` -> ``(best, mean, worst, std)``."""
    values = shown_values()
    return run_check("run_stats", fn, [s.case(values) for s in stats_specs()])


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
