"""Figures of the vision stage: scenes with circles, the template and its rotations, the
correlation plane with its peaks.

Each function takes a result object (:class:`~pbpf_lab.scene.Scene`,
:class:`~pbpf_lab.template.Template`, :class:`~pbpf_lab.detection.Detection`) and an optional
matplotlib ``ax``, and returns the ``Figure`` it drew on. Figures are made without pyplot
(no global figure state) unless an ``ax`` is given.
"""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle

from . import new_axes as _axes
from . import new_figure

TRUE_STYLE = dict(fill=False, ec="#2ca02c", lw=1.2, ls="--")
FOUND_STYLE = dict(fill=False, ec="#d62728", lw=1.2)


def _circles(ax, obstacles_px, style, label=None):
    for k, (x, y, r) in enumerate(np.asarray(obstacles_px, dtype=float).reshape(-1, 3)):
        ax.add_patch(Circle((x, y), r, label=label if k == 0 else None, **style))


def plot_scene(scene, ax=None, title=None):
    """The scene's image with its true obstacles (when known) as dashed circles."""
    fig, ax = _axes(ax)
    ax.imshow(scene.image, cmap="gray", vmin=0, vmax=1)
    if scene.obstacles_px is not None and len(scene.obstacles_px):
        _circles(ax, scene.obstacles_px, TRUE_STYLE, "true")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or f"scene {scene.shape[1]} x {scene.shape[0]} px")
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    return fig


def plot_detection(detection, ax=None, truth_px=None, title=None):
    """The searched image with the detected circles (solid, numbered) and, if given, the true
    ones (dashed).
    """
    fig, ax = _axes(ax)
    ax.imshow(detection.image, cmap="gray", vmin=0, vmax=1)
    if truth_px is not None and len(truth_px):
        _circles(ax, truth_px, TRUE_STYLE, "true")
    _circles(ax, detection.obstacles_px, FOUND_STYLE, "detected")
    for k, (x, y, r) in enumerate(detection.obstacles_px):
        ax.plot(x, y, "+", color=FOUND_STYLE["ec"], ms=5)
        ax.annotate(str(k), (x + r * 0.7, y - r * 0.7), color=FOUND_STYLE["ec"], fontsize=7)
    if detection.n_obstacles or truth_px is not None:
        ax.legend(loc="upper right", fontsize=8)
    dc = f", image DC {detection.dc:.3f}" if np.isfinite(detection.dc) else ""
    ax.set_title(title or f"{detection.n_obstacles} obstacle(s){dc}")
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    return fig


def plot_correlation(detection, ax=None, title=None):
    """The correlation plane ``c`` (eq. 7, normalised: a clean obstacle answers 1) with the
    peaks that passed the threshold.
    """
    fig, ax = _axes(ax)
    c = detection.plane
    lim = max(float(np.abs(c).max()), 1e-9)
    im = ax.imshow(c, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax, shrink=0.8, label="c (clean obstacle = 1)")
    xy = detection.peaks.xy_px
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "k+", ms=6, label=f"peaks > {detection.peaks.threshold:g}")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "correlation plane")
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    return fig


def plot_template(template, ax=None, max_rotations=6):
    """The averaged template, its averaged support and some of its rotations, in one row
    (``ax`` is ignored: the figure needs several axes).
    """
    k = min(max_rotations, len(template.rotations))
    fig = new_figure((1.6 * (k + 2), 2.0))
    axes = fig.subplots(1, k + 2)
    vmax = max(float(template.rotations.max()), 1e-9)
    axes[0].imshow(template.image, cmap="gray", vmin=0, vmax=vmax)
    axes[0].set_title("average t̄", fontsize=8)
    axes[1].imshow(template.support, cmap="gray", vmin=0, vmax=1)
    axes[1].set_title(f"support w̄ (r={template.radius_px:.1f})", fontsize=8)
    idx = np.linspace(0, len(template.rotations) - 1, k).round().astype(int) if k else []
    for a, i in zip(axes[2:], idx):
        a.imshow(template.rotations[i], cmap="gray", vmin=0, vmax=vmax)
        a.set_title(f"{template.angles_deg[i]:g}°", fontsize=8)
    for a in axes:
        a.set_axis_off()
    return fig
