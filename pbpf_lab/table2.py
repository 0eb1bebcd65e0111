"""The paper's Table 2, reproduced: 30-run experiments on the six maps, for several variants.

Variants (:data:`VARIANTS`), all with the default robot (3 cm), step (5 mm) and GA budget:

- ``paper``: the method as written, genes ``(ka, kr)``, ``rho0`` fixed at 0.20 m.
- ``rho``: genes ``(ka, kr, rho0)``.
- ``rho+escape``: ``rho`` with up to 30 virtual obstacles to escape traps.
- ``via``: genes ``(ka, kr, rho0)`` and one via-point; the planner's default.

Each row compares a variant's statistics with the paper's figures and with the optimal
path (:mod:`pbpf_lab.optimal`). The paper's maps were photos; the bundled maps rebuild them
from Table 1 (map4 partly, map5 approximately: see ``tables.json``), so paper comparisons
on map5 are approximate. The paper's gains are not comparable with ours: it does not give
the units of ``rho`` (here metres), and only ``kr/ka`` matters with a normalised step.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from concurrent.futures import Executor
from dataclasses import dataclass
from types import MappingProxyType

from .experiment import ExperimentResult, Mission, Progress, run_experiments
from .maps import MAP_NAMES, PaperResult, paper_map
from .pbpf import PBPFSettings
from .rollout import RolloutSettings

#: The variants Table 2 is reproduced with, by name, in order (read-only).
VARIANTS: Mapping[str, PBPFSettings] = MappingProxyType(
    {
        "paper": PBPFSettings(genes="paper"),
        "rho": PBPFSettings(genes="rho"),
        "rho+escape": PBPFSettings(genes="rho", rollout=RolloutSettings(max_virtual=30)),
        "via": PBPFSettings(),
    }
)


@dataclass(frozen=True, eq=False)
class Row:
    """One map and one variant: our experiment and the paper's Table 2 column."""

    map: str
    variant: str
    result: ExperimentResult
    paper: PaperResult

    def values(self) -> dict:
        """The row as flat numbers (``nan`` where undefined), for CSV and Markdown."""
        s = self.result.stats
        best = self.result.best_run
        opt = self.result.optimal.length_m
        g = best.genes if best.reached else {}
        nan = float("nan")
        return {
            "map": self.map,
            "variant": self.variant,
            "runs": s.n_runs,
            "success_rate": s.success_rate,
            "best_m": s.best_m,
            "mean_m": s.mean_m,
            "worst_m": s.worst_m,
            "std_m": s.std_m,
            "optimal_m": opt,
            "best_over_optimal": s.best_m / opt,
            "mean_over_optimal": s.mean_m / opt,
            "paper_best_m": self.paper.best_m,
            "paper_mean_m": self.paper.mean_m,
            "paper_worst_m": self.paper.worst_m,
            "paper_std_m": self.paper.std_m,
            "best_over_paper": s.best_m / self.paper.best_m,
            "mean_over_paper": s.mean_m / self.paper.mean_m,
            "best_seed": best.seed if best.reached else None,
            "ka": g.get("ka", nan),
            "kr": g.get("kr", nan),
            "kr_over_ka": g["kr"] / g["ka"] if g else nan,
            "rho0_m": g.get("rho0_m", self.result.settings.rho0_m if g else nan),
            "via_m": (f"{g['via1_x_m']:.3f};{g['via1_y_m']:.3f}" if "via1_x_m" in g else ""),
            "failures": ",".join(
                sorted({r.outcome.value for r in self.result.runs if not r.reached})
            ),
        }


def reproduce_table2(
    runs: int = 30,
    seed: int = 0,
    variants: tuple[str, ...] | None = None,
    maps: tuple[str, ...] = MAP_NAMES,
    executor: Executor | None = None,
    progress: Progress | None = None,
    workers: int | None = None,
) -> list[Row]:
    """Run every variant on every map, ``runs`` runs each (seeds ``seed + i``).

    All runs share one executor queue (default: a local process pool).
    """
    names = tuple(VARIANTS) if variants is None else tuple(variants)
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        from .errors import SettingsError

        raise SettingsError(
            f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(VARIANTS)}"
        )
    jobs, keys = [], []
    for name in maps:
        m = paper_map(name)
        ws = m.workspace()
        for v in names:
            jobs.append(Mission(ws, m.start_m, m.goal_m, VARIANTS[v]))
            keys.append((m, v))
    results = run_experiments(jobs, runs, seed, executor, progress, workers)
    return [Row(m.name, v, r, m.paper) for (m, v), r in zip(keys, results, strict=True)]


def _f(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def to_csv(rows: list[Row]) -> str:
    """All rows and columns as CSV (empty cells where undefined)."""
    out = io.StringIO()
    fields = list(rows[0].values()) if rows else []
    w = csv.DictWriter(out, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(
            {
                k: (
                    ""
                    if isinstance(v, float) and math.isnan(v)
                    else (f"{v:.6g}" if isinstance(v, float) else v)
                )
                for k, v in r.values().items()
            }
        )
    return out.getvalue()


def to_markdown(rows: list[Row], main: str = "via") -> str:
    """Two tables: the default variant beside the paper and the optimum, then every variant."""
    by_map: dict[str, dict[str, dict]] = {}
    for r in rows:
        by_map.setdefault(r.map, {})[r.variant] = r.values()
    variants = list(dict.fromkeys(r.variant for r in rows))
    main = main if main in variants else variants[-1]
    n = rows[0].result.stats.n_runs if rows else 0
    lines = [
        f"Path lengths in metres over {n} runs per map and variant (statistics over "
        "the runs that reached the goal; std is the sample standard deviation).",
        "",
    ]
    lines += [
        f"### Table 2, variant `{main}`, beside the paper and the optimum",
        "",
        "| map | reached | best | mean | worst | std | paper best | paper mean | "
        "paper worst | paper std | optimal | best/optimal | mean/optimal | "
        "best/paper | mean/paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, vs in by_map.items():
        row = vs[main]
        lines.append(
            f"| {name} | {row['success_rate']:.0%} | {_f(row['best_m'])} | {_f(row['mean_m'])} | "
            f"{_f(row['worst_m'])} | {_f(row['std_m'])} | {_f(row['paper_best_m'])} | "
            f"{_f(row['paper_mean_m'])} | {_f(row['paper_worst_m'])} | "
            f"{_f(row['paper_std_m'])} | {_f(row['optimal_m'])} | "
            f"{_f(row['best_over_optimal'])} | {_f(row['mean_over_optimal'])} | "
            f"{_f(row['best_over_paper'])} | {_f(row['mean_over_paper'])} |"
        )
    lines += [
        "",
        "### Which variant reaches the goal, and how long its paths are",
        "",
        "| map | " + " | ".join(f"{v}: reached, best, mean" for v in variants) + " | optimal |",
        "|---|" + "---|" * len(variants) + "---|",
    ]
    for name, vs in by_map.items():
        cells = []
        for v in variants:
            x = vs[v]
            if x["success_rate"] > 0:
                cells.append(f"{x['success_rate']:.0%}, {_f(x['best_m'])}, {_f(x['mean_m'])}")
            else:
                cells.append(f"0% ({x['failures'] or '-'})")
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {_f(next(iter(vs.values()))['optimal_m'])} |"
        )
    lines += [
        "",
        "### Best gains found (variant, seed: ka, kr, kr/ka, rho0, via-point)",
        "",
        "| map | variant | seed | ka | kr | kr/ka | rho0 (m) | via-point (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, vs in by_map.items():
        for v in variants:
            x = vs[v]
            if x["best_seed"] is None:
                continue
            lines.append(
                f"| {name} | {v} | {x['best_seed']} | {x['ka']:.4g} | {x['kr']:.4g} | "
                f"{x['kr_over_ka']:.3g} | {x['rho0_m']:.3f} | "
                f"{x['via_m'].replace(';', ', ') or '-'} |"
            )
    return "\n".join(lines) + "\n"
