"""Figures of the vision stage: scenes with circles, the template and its rotations, the
correlation plane with its peaks.

Each function takes a result object (:class:`~pbpf_lab.scene.Scene`,
:class:`~pbpf_lab.template.Template`, :class:`~pbpf_lab.detection.Detection`,
:class:`~pbpf_lab.floor_detection.FloorDetection`) and an optional
matplotlib ``ax``, and returns the ``Figure`` it drew on. Figures are made without pyplot
(no global figure state) unless an ``ax`` is given.
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.patches import Circle, Rectangle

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


#: The correlation plane's colour scale is linear within this of 0, logarithmic beyond: on a
#: linear scale spanning the peaks (±1.2 or more) the floor's answer and the sidelobes, a few
#: hundredths to a few tenths, are all but white.
PLANE_LINEAR_WIDTH = 0.05
#: Ticks of the plane's colour bar (those within its range).
PLANE_TICKS = (-1.0, -0.3, -0.1, 0.0, 0.1, 0.3, 1.0)


def plane_norm(peak: float):
    """The plane's colour scale: symmetric about 0 out to ``±max(peak, 1)``, linear within
    :data:`PLANE_LINEAR_WIDTH` of 0 and logarithmic beyond (matplotlib's ``AsinhNorm``).
    """
    from matplotlib.colors import AsinhNorm

    lim = max(float(peak), 1.0)
    return AsinhNorm(linear_width=PLANE_LINEAR_WIDTH, vmin=-lim, vmax=lim)


def plain_plane_ticks(colorbar) -> None:
    """The colour bar of a plane ticked at :data:`PLANE_TICKS` in plain numbers."""
    from matplotlib.ticker import FormatStrFormatter, NullLocator

    lim = colorbar.mappable.norm.vmax
    colorbar.set_ticks([t for t in PLANE_TICKS if abs(t) <= lim])
    colorbar.ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    colorbar.ax.yaxis.set_minor_locator(NullLocator())


def plot_correlation(detection, ax=None, title=None):
    """The correlation plane ``c`` (eq. 7, normalised: a clean obstacle answers 1) with the
    peaks that passed the threshold, on an asinh colour scale (:func:`plane_norm`) so that
    the floor's answer and the sidelobes show; the threshold is the black mark on the colour
    bar.
    """
    fig, ax = _axes(ax)
    c = detection.plane
    im = ax.imshow(c, cmap="RdBu_r", norm=plane_norm(float(np.abs(c).max())))
    bar = fig.colorbar(im, ax=ax, shrink=0.8, label="c (clean obstacle = 1, asinh scale)")
    plain_plane_ticks(bar)
    bar.ax.axhline(detection.peaks.threshold, color="k", lw=2)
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
    for a, i in zip(axes[2:], idx, strict=False):
        a.imshow(template.rotations[i], cmap="gray", vmin=0, vmax=vmax)
        a.set_title(f"{template.angles_deg[i]:g}°", fontsize=8)
    for a in axes:
        a.set_axis_off()
    return fig


def _floor_panel(located, ax, frame) -> None:
    fm = located.floor
    w, h = located.bounds_m
    pad = 0.1 * max(w, h)
    floor, extent = fm.rectify(frame, region_m=(-pad, w + pad, -pad, h + pad))
    cmap = matplotlib.colormaps["gray"].with_extremes(bad="#d8d8e8")
    ax.imshow(np.ma.masked_invalid(floor), cmap=cmap, vmin=0, vmax=1, extent=extent)
    ax.add_patch(
        Rectangle(
            (0, 0),
            w,
            h,
            fill=False,
            ec="#1f77b4",
            lw=1.2,
            ls="--",
            label=f"workspace {w:.2f} x {h:.2f} m",
        )
    )
    _circles(ax, located.obstacles_m, FOUND_STYLE, "obstacles (on the floor)")
    if len(fm.points):
        ax.plot(*fm.points[:, 2:].T, "x", color="#ff7f0e", ms=6, label="points fitted")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    _legend_below(ax)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _camera_panel(located, ax, frame) -> None:
    fm = located.floor
    ax.imshow(frame, cmap="gray", vmin=0, vmax=1)
    w, h = located.bounds_m
    t = np.linspace(0, 1, 40)
    edge = np.concatenate(
        [
            np.column_stack([t * w, 0 * t]),
            np.column_stack([w + 0 * t, t * h]),
            np.column_stack([w - t * w, h + 0 * t]),
            np.column_stack([0 * t, h - t * h]),
        ]
    )
    ax.plot(*fm.to_pixels(edge).T, "--", color="#1f77b4", lw=1.2, label="workspace")
    _circles(ax, located.obstacles_px, FOUND_STYLE, "detected")
    dropped = np.asarray(located.detection.obstacles_px)[~located.kept]
    if len(dropped):
        _circles(ax, dropped, dict(fill=False, ec="#888888", lw=1.0), "on a marker (no obstacle)")
    for quad in fm.marker_quads_px:
        ax.plot(*np.vstack([quad, quad[:1]]).T, "-", color="#ff7f0e", lw=1.0)
    if len(fm.points):
        ax.plot(*fm.points[:, :2].T, "x", color="#ff7f0e", ms=6, label="points fitted")
    hgt, wid = frame.shape[:2]
    ax.set_xlim(-0.5, wid - 0.5)
    ax.set_ylim(hgt - 0.5, -0.5)
    _legend_below(ax)


def _legend_below(ax) -> None:
    # Below the picture: over it, a legend hides the markers in the corners.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=2, frameon=False)
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")


def plot_floor(located, ax=None, title=None):
    """The camera's view beside the floor seen from above: a
    :class:`~pbpf_lab.floor_detection.FloorDetection` (obstacles, workspace, floor points or markers).

    With ``ax`` only the rectified floor is drawn on it.
    """
    frame = np.asarray(located.detection.image, dtype=np.float32)
    if ax is not None:
        _floor_panel(located, ax, frame)
        ax.set_title(title or "the floor from above", fontsize=9)
        return ax.figure
    fig = new_figure((11.0, 5.6))
    a, b = fig.subplots(1, 2)
    _camera_panel(located, a, frame)
    a.set_title(f"the camera's view: {located.n_obstacles} obstacle(s)", fontsize=9)
    _floor_panel(located, b, frame)
    b.set_title(title or f"the floor from above ({located.floor.source})", fontsize=9)
    return fig
