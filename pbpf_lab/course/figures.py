"""Figures of the labs (matplotlib, drawn without pyplot: each returns a figure that shows
itself in a notebook, :class:`pbpf_lab.figures.LabFigure`)."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle

from ..figures import new_figure
from ..figures.vision import FOUND_STYLE, TRUE_STYLE


def plot_filter_comparison(comparison):
    """The filters' planes side by side on one scene, each titled with DC, LE and RE; the
    true obstacles dashed, what each plane found solid."""
    n = len(comparison.results)
    fig = new_figure((4.2 * n, 3.6))
    axes = fig.subplots(1, n)
    for ax, r in zip(np.atleast_1d(axes), comparison.results):
        c = r.plane
        lim = max(float(np.abs(c).max()), 1e-9)
        im = ax.imshow(c, cmap="RdBu_r", vmin=-lim, vmax=lim)
        for x, y, rad in comparison.scene.truth_px:
            ax.add_patch(Circle((x, y), rad, **TRUE_STYLE))
        for x, y, rad in r.obstacles_px:
            ax.add_patch(Circle((x, y), rad, **FOUND_STYLE))
        fig.colorbar(im, ax=ax, shrink=0.7)
        le = "-" if not np.isfinite(r.le_px) else f"{r.le_px:.2f}"
        re = "-" if not np.isfinite(r.re_px) else f"{r.re_px:.2f}"
        ax.set_title(f"{r.name}\nDC {r.dc:.2f}, LE {le} px, RE {re} px\n"
                     f"missed {r.missed}, false {r.false}", fontsize=9)
        ax.set_axis_off()
    fig.suptitle(comparison.scene_name)
    return fig


def plot_rotation_rows(rows):
    """LE and DC of the detection against the number of rotations averaged."""
    fig = new_figure((6.4, 3.4))
    ax = fig.add_subplot()
    n = [r.n_angles for r in rows]
    ax.plot(n, [r.le_px for r in rows], "o-", color="tab:red", label="LE (px)")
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
    for ax, t in zip(axes, templates):
        ax.imshow(t.image, cmap="gray", vmin=0, vmax=vmax)
        ax.set_title(f"{len(t.angles_deg)} angle(s)", fontsize=8)
        ax.set_axis_off()
    return fig
