"""Figures of the labs (matplotlib, drawn without pyplot: each returns a figure that shows
itself in a notebook, :class:`pbpf_lab.figures.LabFigure`).
"""

from __future__ import annotations

import itertools

import numpy as np
from matplotlib.patches import Circle

from ..figures import new_figure
from ..figures.vision import FOUND_STYLE, TRUE_STYLE


def plot_filter_comparison(comparison):
    """The filters' planes side by side on one scene, each titled with DC, LE and RE; the
    true obstacles dashed, what each plane found solid.
    """
    n = len(comparison.results)
    fig = new_figure((4.2 * n, 3.6))
    axes = fig.subplots(1, n)
    for ax, r in zip(np.atleast_1d(axes), comparison.results, strict=True):
        c = r.plane
        lim = max(float(np.abs(c).max()), 1e-9)
        im = ax.imshow(c, cmap="RdBu_r", vmin=-lim, vmax=lim)
        for x, y, rad in comparison.scene.truth_px:
            ax.add_patch(Circle((x, y), rad, **TRUE_STYLE))
        for x, y, rad in r.obstacles_px:
            ax.add_patch(Circle((x, y), rad, **FOUND_STYLE))
        fig.colorbar(im, ax=ax, shrink=0.7)
        s = r.score
        le = "-" if not np.isfinite(s.le_px) else f"{s.le_px:.2f}"
        re = "-" if not np.isfinite(s.re_px) else f"{s.re_px:.2f}"
        ax.set_title(
            f"{r.name}\nDC {r.dc:.2f}, LE {le} px, RE {re} px\nmissed {s.missed}, false {s.false}",
            fontsize=9,
        )
        ax.set_axis_off()
    fig.suptitle(comparison.scene_name)
    return fig


def plot_rotation_rows(rows):
    """LE and DC of the detection against the number of rotations averaged."""
    fig = new_figure((6.4, 3.4))
    ax = fig.add_subplot()
    n = [r.n_angles for r in rows]
    ax.plot(n, [r.score.le_px for r in rows], "o-", color="tab:red", label="LE (px)")
    ax.set_xscale("log")
    ax.set_xticks(n, [str(k) for k in n])
    ax.set_xlabel("rotations averaged")
    ax.set_ylabel("location error LE (px)", color="tab:red")
    ax2 = ax.twinx()
    ax2.plot(n, [r.dc for r in rows], "s--", color="tab:blue", label="DC")
    ax2.set_ylabel("image DC", color="tab:blue")
    ax.set_title("map0: the template averaged over more rotations")
    return fig


def plot_templates(templates):
    """Templates side by side (e.g. averaged over 1, 2, ... 18 rotations)."""
    fig = new_figure((1.8 * len(templates), 2.2))
    axes = np.atleast_1d(fig.subplots(1, len(templates)))
    vmax = max(float(t.image.max()) for t in templates)
    for ax, t in zip(axes, templates, strict=True):
        ax.imshow(t.image, cmap="gray", vmin=0, vmax=vmax)
        ax.set_title(f"{len(t.angles_deg)} angle(s)", fontsize=8)
        ax.set_axis_off()
    return fig


def plot_walks(workspace, robot_radius_m: float = 0.03, **paths):
    """Paths over the workspace's (inflated) obstacles: ``name=array of points`` each, the
    first solid and the others dashed, each path's end marked.
    """
    from ..figures.planning import frame_workspace, plot_workspace

    fig = new_figure((7.0, 5.0))
    ax = fig.add_subplot()
    plot_workspace(workspace, robot_radius_m, ax=ax)
    styles = [("-", "tab:blue", 3.0), ("--", "tab:orange", 1.5), (":", "tab:green", 1.5)]
    for (name, pts), (ls, colour, lw) in zip(paths.items(), itertools.cycle(styles)):
        p = np.asarray(pts, dtype=float)
        ax.plot(p[:, 0], p[:, 1], ls, color=colour, lw=lw, label=name, zorder=4)
        ax.plot(*p[-1], "o", color=colour, mec="k", zorder=5)
    frame_workspace(ax, workspace)
    ax.legend(loc="lower right", fontsize=8)
    return fig


def plot_traces(experiment, cap_m: float = 2.5):
    """The best fitness after each generation, one line per run; failures (penalised far
    beyond any path) drawn at ``cap_m``.
    """
    fig = new_figure((6.4, 3.6))
    ax = fig.add_subplot()
    for r in experiment.runs:
        ax.plot(np.minimum(r.best_per_generation, cap_m), color="tab:blue", alpha=0.5, lw=1)
    ax.axhline(experiment.optimal_m, color="k", lw=1, ls="--", label="optimum")
    ax.axhline(experiment.paper_best_m, color="tab:red", lw=1, ls=":", label="paper's best")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"best fitness (m; failures at {cap_m:g})")
    ax.set_title(f"{experiment.map_name}: your operators, {len(experiment.runs)} runs")
    ax.legend(fontsize=8)
    return fig


def plot_executions(workspace, path_m, robot_radius_m: float = 0.03, **executions):
    """The planned path and executed trajectories (``name=Execution``) over the workspace."""
    from ..figures.planning import frame_workspace, plot_workspace

    fig = new_figure((7.0, 5.0))
    ax = fig.add_subplot()
    plot_workspace(workspace, robot_radius_m, ax=ax)
    p = np.asarray(path_m, dtype=float)
    ax.plot(p[:, 0], p[:, 1], "k--", lw=1.2, label="planned", zorder=4)
    for (name, ex), colour in zip(
        executions.items(), itertools.cycle(("tab:orange", "tab:green", "tab:red"))
    ):
        ax.plot(
            ex.poses[:, 0],
            ex.poses[:, 1],
            "-",
            color=colour,
            lw=1.5,
            zorder=4,
            label=f"{name}: ends {1000 * ex.final_error_m:.0f} mm from the goal",
        )
    ax.plot(*p[-1], "*", color="gold", ms=14, mec="k", zorder=5)
    frame_workspace(ax, workspace)
    ax.legend(loc="lower right", fontsize=8)
    return fig


def plot_errors(**errors_m):
    """Histograms of final errors (``name=array of metres``), in millimetres."""
    fig = new_figure((6.4, 3.2))
    ax = fig.add_subplot()
    top = max(float(np.max(e)) for e in errors_m.values()) * 1000
    bins = np.linspace(0, top, 25)
    for (name, e), colour in zip(
        errors_m.items(), itertools.cycle(("tab:orange", "tab:green", "tab:red"))
    ):
        ax.hist(
            np.asarray(e) * 1000,
            bins=bins,
            alpha=0.6,
            color=colour,
            label=f"{name}: median {1000 * float(np.median(e)):.0f} mm",
        )
    ax.set_xlabel("final error (mm)")
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    return fig
