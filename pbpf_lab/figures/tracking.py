"""Figures of the tracking stage: the executed trajectory over the planned path."""

from __future__ import annotations

import numpy as np

from ..palette import EXECUTED, PATH
from . import new_axes
from .planning import frame_workspace, plot_workspace


def plot_trajectory(trajectory, ax=None, workspace=None, robot_radius_m: float = 0.03):
    """Planned path (dashed), executed trajectory (solid), the robot's final heading and,
    if given, the workspace's obstacles. Returns the matplotlib Figure.
    """
    fig, ax = new_axes(ax, (7.0, 5.4))
    if workspace is not None:
        plot_workspace(workspace, robot_radius_m, ax=ax)
    else:
        ax.invert_yaxis()
        ax.set_aspect("equal")
    path, poses = trajectory.path_m, trajectory.poses
    ax.plot(path[:, 0], path[:, 1], "--", color=PATH, lw=1.5, zorder=4, label="commanded path")
    ax.plot(poses[:, 0], poses[:, 1], "-", color=EXECUTED, lw=1.5, zorder=4, label="executed")
    ax.plot(*path[0], "o", color="tab:green", ms=8, mec="k", zorder=5, label="start")
    ax.plot(*path[-1], "*", color="gold", ms=14, mec="k", zorder=5, label="goal")
    h = np.radians(poses[-1, 2])
    ax.annotate(
        "",
        xy=(poses[-1, 0] + 0.06 * np.cos(h), poses[-1, 1] - 0.06 * np.sin(h)),
        xytext=tuple(poses[-1, :2]),
        arrowprops={"arrowstyle": "->", "lw": 1.5},
        zorder=6,
    )
    if workspace is not None:
        frame_workspace(ax, workspace)
    title = (
        f"executed: ends {1000 * trajectory.final_error_m:.1f} mm from the goal, "
        f"at most {1000 * trajectory.max_error_m:.1f} mm off the path"
    )
    if workspace is not None and workspace.n_obstacles:
        clear = trajectory.clearance_m(workspace, robot_radius_m)
        title += (
            "\ntouched an obstacle"
            if clear < 0
            else f"\ntouched nothing; {1000 * clear:.1f} mm clear at the closest"
        )
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    return fig
