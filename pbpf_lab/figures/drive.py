"""Figures of a drive: the measured and the true trajectory over the frame or the obstacles."""

from __future__ import annotations

import numpy as np

from ..palette import EXECUTED, PATH
from . import new_axes
from .planning import frame_workspace, plot_workspace


def plot_drive(
    result, ax=None, workspace=None, image=None, metres_per_px=None, robot_radius_m=0.03
):
    """The commanded vertices (dashed), the poses the camera measured (dots), the true
    trajectory where known (solid), over the first frame (``image`` with ``metres_per_px``)
    or the obstacles of ``workspace``. Returns the matplotlib Figure.
    """
    fig, ax = new_axes(ax, (7.0, 5.4))
    if image is not None and metres_per_px:
        h, w = np.asarray(image).shape[:2]
        s = metres_per_px
        ax.imshow(
            image,
            cmap="gray",
            vmin=0,
            vmax=1,
            extent=(-s / 2, (w - 0.5) * s, (h - 0.5) * s, -s / 2),
        )
    elif workspace is not None:
        plot_workspace(workspace, robot_radius_m, ax=ax)
    else:
        ax.invert_yaxis()
    ax.set_aspect("equal")
    v = result.vertices_m
    ax.plot(v[:, 0], v[:, 1], "--", color=PATH, lw=1.5, zorder=4, label="commanded")
    if result.true_poses_m is not None:
        t = result.true_poses_m
        ax.plot(t[:, 0], t[:, 1], "-", color=EXECUTED, lw=1.5, zorder=4, label="true")
    m = result.poses_m
    if len(m):
        ax.plot(m[:, 0], m[:, 1], ".", color="tab:blue", ms=3, zorder=5, label="measured")
    ax.plot(*v[0], "o", color="tab:green", ms=8, mec="k", zorder=6, label="start")
    ax.plot(*result.goal_m, "*", color="gold", ms=14, mec="k", zorder=6, label="goal")
    if workspace is not None and image is None:
        frame_workspace(ax, workspace)
    title = f"{result.outcome.value}: {result.reason}"
    err = result.measurement_errors()
    if err is not None:
        title += (
            f"\nmeasured vs true: {1000 * np.sqrt(np.mean(err[0] ** 2)):.2f} mm RMS, "
            f"{1000 * err[0].max():.2f} mm at most"
        )
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    return fig
