"""Figures of the tracking stage: the executed trajectory over the planned path."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle


def _axes(ax, figsize=(6.4, 4.8)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def plot_trajectory(trajectory, ax=None, workspace=None):
    """Planned path (dashed), executed trajectory (solid) and, if given, the obstacles.

    Returns the matplotlib Figure.
    """
    fig, ax = _axes(ax)
    if workspace is not None:
        for x, y, r in workspace.obstacles_m:
            ax.add_patch(Circle((x, y), r, color="0.35"))
        ax.set_xlim(0, workspace.width_m)
        ax.set_ylim(workspace.height_m, 0)
    else:
        ax.invert_yaxis()
    path = trajectory.path_m
    poses = trajectory.poses
    ax.plot(path[:, 0], path[:, 1], "--", color="tab:blue", lw=1.5, label="planned path")
    ax.plot(poses[:, 0], poses[:, 1], "-", color="tab:orange", lw=1.5, label="executed")
    ax.plot(*path[0], "o", color="tab:green", label="start")
    ax.plot(*path[-1], "*", color="tab:red", ms=12, label="goal")
    ax.plot(*poses[-1, :2], "x", color="k", label="robot at end")
    h = np.radians(poses[-1, 2])
    ax.annotate("", xy=(poses[-1, 0] + 0.05 * np.cos(h), poses[-1, 1] - 0.05 * np.sin(h)),
                xytext=tuple(poses[-1, :2]), arrowprops={"arrowstyle": "->"})
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Executed trajectory: end {1000 * trajectory.final_error_m:.1f} mm from the "
                 f"goal, max {1000 * trajectory.max_error_m:.1f} mm off the path")
    ax.legend(loc="best", fontsize="small")
    return fig
