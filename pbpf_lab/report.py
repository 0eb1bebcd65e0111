"""The report of a run: ``report.json``, one PNG per figure and one ``report.html``.

A face over the core (it draws with matplotlib). The HTML embeds its figures as data URIs so
the one file reads offline, mailed or moved on its own; the PNGs beside it are the same
figures for slides. The folder is staged and moved into place whole
(:func:`pbpf_lab.output.staged_directory`): an error or Ctrl-C leaves no half report.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .figures import figure_png
from .output import (
    check_output_free,
    json_text,
    printable,
    staged_directory,
    write_bytes,
    write_json,
    write_text,
)


@dataclass(frozen=True)
class Section:
    """One part of the report: a heading, a paragraph, an optional figure and key numbers.

    ``filename`` is where the figure's PNG goes in the report folder.
    """

    title: str
    text: str = ""
    png: bytes | None = field(default=None, repr=False)
    filename: str | None = None
    rows: Sequence[tuple[str, str]] = ()


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 980px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
h1 { margin-bottom: 0.2em; } .sub { color: #666; margin-top: 0; }
section { border-top: 1px solid #ddd; padding-top: 0.8em; margin-top: 1.4em; }
table { border-collapse: collapse; margin: 0.6em 0; }
td, th { padding: 0.2em 0.8em; border-bottom: 1px solid #eee; text-align: left; }
td.v { font-variant-numeric: tabular-nums; }
img { max-width: 100%; border: 1px solid #eee; }
.bad { color: #b00; font-weight: bold; } .good { color: #070; font-weight: bold; }
"""


def _rows_html(rows: Sequence[tuple[str, str]]) -> str:
    if not rows:
        return ""
    body = "".join(
        f"<tr><th>{html.escape(k)}</th><td class='v'>{html.escape(v)}</td></tr>" for k, v in rows
    )
    return f"<table>{body}</table>"


def render_html(
    title: str, subtitle: str, summary: Sequence[tuple[str, str]], sections: Sequence[Section]
) -> str:
    """A self-contained HTML page: summary table, then each section with its figure inline."""
    parts = [
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p class='sub'>{html.escape(subtitle)}</p>",
        _rows_html(summary),
    ]
    for s in sections:
        parts.append(f"<section><h2>{html.escape(s.title)}</h2>")
        if s.text:
            parts.append(f"<p>{html.escape(s.text)}</p>")
        parts.append(_rows_html(s.rows))
        if s.png is not None:
            uri = base64.b64encode(s.png).decode("ascii")
            parts.append(f"<img alt='{html.escape(s.title)}' src='data:image/png;base64,{uri}'>")
        parts.append("</section>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_report(
    out_dir: str | Path,
    report: dict,
    title: str,
    subtitle: str,
    summary: Sequence[tuple[str, str]],
    sections: Sequence[Section],
    extra_files: dict[str, str] | None = None,
    force: bool = False,
    before_commit=None,
) -> Path:
    """Write ``report.json``, the figures, ``report.html`` and ``extra_files`` to ``out_dir``.

    Everything is written to a temporary folder first and moved into place at the end,
    after ``before_commit()`` (if given) returns; an exception from it leaves nothing.

    Raises
    ------
    OutputExistsError
        If ``out_dir`` exists and ``force`` is false.
    """
    out_dir = Path(out_dir)
    with staged_directory(out_dir, force=force, before_commit=before_commit) as tmp:
        write_json(tmp / "report.json", report)
        for s in sections:
            if s.png is not None and s.filename:
                write_bytes(tmp / s.filename, s.png)
        for name, text in (extra_files or {}).items():
            write_text(tmp / name, text)
        write_text(tmp / "report.html", render_html(title, subtitle, summary, sections))
    return out_dir


def read_report(out_dir: str | Path) -> dict:
    """Read a report folder's ``report.json`` back."""
    return json.loads((Path(out_dir) / "report.json").read_text())


def _fmt(x: float, unit: str = "", digits: int = 3) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}{unit}"


def pipeline_sections(result, paper=None, progress=None) -> tuple[list, list[Section]]:
    """The summary rows and the sections (with figures) of a pipeline run's report.

    ``paper`` (a :class:`pbpf_lab.maps.PaperResult`) adds the paper's Table 2 figures;
    ``progress(message)`` is called before each figure is drawn.
    """
    from .figures import vision
    from .maps import paper_detection_metrics

    say = progress or (lambda message: None)
    d, ex, plan = result.detection, result.experiment, result.plan
    located = result.floor
    calibrated = located is not None and located.calibrated
    st = ex.stats
    summary = [
        ("outcome", result.outcome.value),
        ("what happened", result.reason),
        (
            "image",
            f"{printable(d.image_path or 'array')} ({d.image_shape[1]} x "
            f"{d.image_shape[0]} px"
            + ("" if calibrated else f", {d.metres_per_px:.6g} m/px")
            + ")",
        ),
        (
            ("calibration", located.describe())
            if calibrated
            else ("scale", f"{d.metres_per_px:.6g} m/px, {d.scale.detail}")
        ),
        ("obstacles found", str(d.n_obstacles if located is None else located.n_obstacles)),
        ("image DC (weakest obstacle)", _fmt(d.dc)),
        ("best path", f"{_fmt(st.best_m, ' m')} (seed {ex.best_run.seed})"),
        ("optimal path", _fmt(ex.optimal.length_m, " m")),
        ("runs reaching the goal", f"{st.n_reached} of {st.n_runs}"),
        (
            "the robot touched an obstacle",
            "-" if result.touched is None else "yes" if result.touched else "no",
        ),
        ("its smallest clearance", _fmt(1000 * result.executed_clearance_m, " mm", 1)),
        ("time", f"{result.seconds:.1f} s"),
    ]
    sections = []
    paper_det = paper_detection_metrics()
    rows = [
        ("obstacles", str(d.n_obstacles)),
        ("image DC", _fmt(d.dc)),
        ("paper's DC", f"{paper_det['DC_mean']} ± {paper_det['DC_std']}"),
    ]
    if result.score is not None:
        s = result.score
        rows += [
            ("missed / false", f"{s.missed} / {s.false}"),
            ("LE (eq. 13)", _fmt(s.le_px, " px")),
            ("RE (eq. 14)", _fmt(s.re_px, " px")),
            ("paper's LE / RE", f"{paper_det['LE_px_mean']} / {paper_det['RE_px_mean']} px"),
        ]
    say("figure: detected obstacles")
    sections.append(
        Section(
            "1. Obstacle detection",
            "The image correlated with the generalized matched filter "
            "(eq. 3, 7); each peak over the threshold is an obstacle (eq. 8), its radius from the "
            "binarised support split between touching neighbours (eq. 9-10)."
            + (" Dashed: the true obstacles." if result.truth_px is not None else ""),
            figure_png(d.plot(truth_px=result.truth_px)),
            "detection.png",
            rows,
        )
    )
    if calibrated:
        say("figure: the floor")
        sections.append(
            Section(
                "1b. The floor, seen from above",
                "The camera's view beside the floor resampled from straight above through "
                "the calibration: the obstacles placed on the floor in metres (centre: the "
                "image of the detected centre; radius: the disk of the detected circle's "
                "footprint area), and the workspace the planner works in.",
                figure_png(located.plot()),
                "floor.png",
                [("calibration", located.describe())]
                + (
                    [("left out, on a printed marker", str(int((~located.kept).sum())))]
                    if (~located.kept).any()
                    else []
                ),
            )
        )
    say("figure: template")
    sections.append(
        Section(
            "2. The template, averaged over rotations",
            f"{d.template.source}: averaged over "
            f"{len(d.template.angles_deg)} rotations (0°, 20°, ..., 340°) so the marking's "
            "orientation does not matter; the support is averaged likewise.",
            figure_png(d.template.plot()),
            "template.png",
            [("template radius", _fmt(d.template.radius_px, " px", 2))],
        )
    )
    say("figure: correlation plane")
    sections.append(
        Section(
            "3. Correlation plane",
            "c = f ⊗ h (eq. 7), scaled so that a clean obstacle answers "
            "1; crosses mark the peaks over the threshold.",
            figure_png(vision.plot_correlation(d)),
            "correlation.png",
        )
    )
    g = plan.genes
    rows = [
        ("outcome", plan.outcome.value),
        ("length (eq. 11)", _fmt(plan.length_m, " m")),
        ("optimal", _fmt(ex.optimal.length_m, " m")),
        ("ratio to optimal", _fmt(plan.ratio_to_optimal)),
        ("gains", ", ".join(f"{k}={v:.4g}" for k, v in g.items())),
        ("robot radius", f"{ex.settings.robot_radius_m:g} m"),
    ]
    say("figure: potential field and path")
    sections.append(
        Section(
            "4. Potential field and the planned path",
            "The field of the best bacterium (eq. 4-5) "
            "with its path stepped along the force, and the shortest collision-free path "
            "(dashed) for the same robot.",
            figure_png(plan.plot()),
            "field_path.png",
            rows,
        )
    )
    say("figure: evolution")
    sections.append(
        Section(
            "5. Evolution of the pseudo-bacterial GA",
            "Best path length per generation (eq. 6), "
            "the population's gains, and each generation's best path.",
            figure_png(plan.plot_history()),
            "evolution.png",
            [("generations", str(len(plan.history))), ("paths evaluated", str(plan.n_evaluations))],
        )
    )
    rows = [
        ("runs", str(st.n_runs)),
        ("reached the goal", f"{st.success_rate:.0%}"),
        ("best / mean / worst", f"{_fmt(st.best_m)} / {_fmt(st.mean_m)} / {_fmt(st.worst_m)} m"),
        ("std", _fmt(st.std_m, " m")),
        ("mean / optimal", _fmt(ex.ratio_to_optimal("mean"))),
    ]
    if paper is not None:
        rows.append(
            (
                "paper, Table 2",
                f"best {paper.best_m} / mean {paper.mean_m} / worst "
                f"{paper.worst_m} m, std {paper.std_m} m",
            )
        )
    say("figure: all runs")
    sections.append(
        Section(
            f"6. All {st.n_runs} runs",
            f"Statistics over the runs that reached the goal; run i used seed {ex.seed} + i.",
            figure_png(ex.plot()),
            "runs.png",
            rows,
        )
    )
    if result.commands is not None:
        c, t = result.commands, result.trajectory
        first = ", ".join(f"{x.op} {x.value:.3f} {x.unit}" for x in c.commands[:6])
        rs = result.settings.robot
        how = (
            f"with camera feedback: located every {100 * rs.relocalize_every_m:g} cm and "
            "re-aimed at each vertex"
            if rs.feedback
            else "open loop, blind"
        )
        clear = result.executed_clearance_m
        touched = "yes, by " + _fmt(-1000 * clear, " mm", 1) if result.touched else "no"
        say("figure: executed trajectory")
        sections.append(
            Section(
                "7. Motion commands and the robot executing them",
                f"{len(c)} commands (rotate "
                "the shorter way, then advance), in commands.csv and commands.json, made from the "
                f"planned path pulled tight {1000 * c.settings.margin_m:g} mm clear of the "
                "obstacles where it leaves room (the planned path and its length are those of "
                f"section 4). First: {first}{', ...' if len(c) > 6 else ''}. The robot "
                f"({100 * rs.wheel_noise:g} % wheel noise) executed them {how}.",
                figure_png(
                    t.plot(workspace=ex.workspace, robot_radius_m=ex.settings.robot_radius_m)
                ),
                "trajectory.png",
                [
                    ("commands", str(len(c))),
                    ("rotation", _fmt(c.rotation_deg, "°", 1)),
                    ("planned path (eq. 11)", _fmt(c.path_length_m, " m")),
                    ("commanded distance", _fmt(c.distance_m, " m")),
                    (
                        "clearance of the commanded path",
                        _fmt(1000 * result.commanded_clearance_m, " mm", 1),
                    ),
                    ("executed", f"{how} ({t.n_moves} moves)"),
                    ("touched an obstacle", touched),
                    ("smallest clearance of the robot", _fmt(1000 * clear, " mm", 1)),
                    ("end to goal", _fmt(1000 * t.final_error_m, " mm", 2)),
                    ("max off the commanded path", _fmt(1000 * t.max_error_m, " mm", 2)),
                    ("duration", _fmt(t.duration_s, " s", 1)),
                ],
            )
        )
    else:
        sections.append(
            Section(
                "7. Motion commands",
                "None: no run reached the goal, and a "
                "failed path is never turned into a motion program.",
            )
        )
    return summary, sections


def write_pipeline_report(
    result, out_dir: str | Path, force: bool = False, paper=None, progress=None
) -> Path:
    """Write a pipeline run's report folder: ``report.json``, ``report.html``, one PNG per
    figure, ``commands.json`` and ``commands.csv`` (when a path reached the goal).

    The folder is complete or absent (see :func:`write_report`); ``progress(message)`` is
    called before each figure and before the folder moves into place, so a caller can stop
    there.
    """
    check_output_free(out_dir, force)  # before drawing anything
    summary, sections = pipeline_sections(result, paper=paper, progress=progress)
    report = result.to_dict()
    report["figures"] = [s.filename for s in sections if s.filename]
    if paper is not None:
        report["paper"] = {k: getattr(paper, k) for k in paper.__dataclass_fields__}
    extra = {}
    if result.commands is not None:
        extra = {
            "commands.json": json_text(result.commands.to_dict()) + "\n",
            "commands.csv": result.commands.to_csv(),
        }
    d = result.detection
    subtitle = (
        f"pbpf_lab {report['versions']['pbpf_lab']}: "
        f"{printable(d.image_path or 'image')}, start "
        f"{tuple(round(v, 3) for v in result.experiment.start_m)} m, goal "
        f"{tuple(round(v, 3) for v in result.experiment.goal_m)} m"
    )
    return write_report(
        out_dir,
        report,
        "pbpf_lab report",
        subtitle,
        summary,
        sections,
        extra_files=extra,
        force=force,
        before_commit=None if progress is None else lambda: progress("writing the report folder"),
    )
