"""Figures of the planning stage: the field, paths and their traps, evolution, experiments.

Each function takes a result object (or a workspace and field) and an optional ``ax`` and
returns the matplotlib ``Figure`` it drew on. Fresh figures are
:class:`pbpf_lab.figures.LabFigure` objects, not pyplot's, so nothing is left open behind the
caller's back; in a notebook the returned figure shows itself as a PNG.

The image frame is kept: x right, y **down**, origin top-left, metres, like the camera's
view of the workspace.
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import Normalize
from matplotlib.patches import Circle, PathPatch, Rectangle
from matplotlib.path import Path

from ..errors import InputError, SettingsError
from ..field import FieldParams, field_grid
from ..palette import OBSTACLE, OPTIMAL, PATH, TRAP  # noqa: F401  (widgets import them here)
from ..workspace import Workspace
from . import new_axes, new_figure


def _axes(ax, size=(7.0, 5.4)):
    return new_axes(ax, size)


#: The margin shown around a workspace, m.
MARGIN_M = 0.02


def frame_workspace(ax, workspace: Workspace) -> None:
    """Limits, aspect and labels of a workspace in the image frame (y down), metres."""
    ax.set_xlim(-MARGIN_M, workspace.width_m + MARGIN_M)
    ax.set_ylim(workspace.height_m + MARGIN_M, -MARGIN_M)  # y down, as in the image
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m, down)")


def plot_workspace(workspace: Workspace, robot_radius_m: float = 0.03, ax=None):
    """The workspace: its bounds, the obstacles, and (dashed) the obstacles inflated by
    the robot's radius, which is what the planner avoids.
    """
    fig, ax = _axes(ax)
    ax.add_patch(
        Rectangle((0, 0), workspace.width_m, workspace.height_m, fill=False, ec="0.6", lw=1)
    )
    # Two collections, not a patch per circle: a widget redraws them every frame, and a
    # collection draws in one go (a patch per circle costs ~0.25 ms each).
    obstacles = workspace.obstacles_m
    bodies = PatchCollection(
        [Circle((x, y), r) for x, y, r in obstacles],
        fc=OBSTACLE,
        ec=OBSTACLE,
        zorder=3,
        label="obstacles",
    )
    ax.add_collection(bodies, autolim=False)
    if robot_radius_m > 0:
        ax.add_collection(
            PatchCollection(
                [Circle((x, y), r + robot_radius_m) for x, y, r in obstacles],
                fc="none",
                ec=OBSTACLE,
                lw=0.6,
                ls="--",
                zorder=3,
                label="inflated by the robot",
            ),
            autolim=False,
        )
    frame_workspace(ax, workspace)
    return fig


COMPONENTS = ("potential", "attractive", "repulsive")


def field_image(grid, component: str = "potential") -> tuple[np.ndarray, str]:
    """The array to show for one ``component`` of a :class:`~pbpf_lab.field.FieldGrid`, capped
    for display (``U`` is infinite inside the inflated obstacles), and its label.
    """
    if component == "potential":
        return grid.clipped(), "U (capped)"
    if component == "attractive":
        return grid.attractive, "U attractive"
    if component == "repulsive":
        return np.minimum(grid.repulsive, grid.attractive.max()), "U repulsive (capped)"
    raise SettingsError(f"component must be one of {', '.join(COMPONENTS)}, got {component!r}")


class FieldView:
    """The field of eq. 4-5 and one path on an axes, redrawn in place.

    The artists are made once; :meth:`show_field` and :meth:`show_path` change their data
    (the image, the arrows' directions, the level lines, the path's vertices), so a slider
    can drive the view: a frame costs about 20 ms (FieldExplorer on map0), half of it
    matplotlib's draw.

    Parameters
    ----------
    ax : matplotlib Axes
    workspace : Workspace
    goal_m : (float, float)
    robot_radius_m : float
        The inflation drawn (dashed) around each obstacle.
    shape : (int, int)
        The display grid ``(rows, columns)``.
    arrows : int
        About this many columns of force arrows (``F/|F|``, the direction a path steps in).
    levels : int
        Level lines of the shown component (0 for none): a trap is a bowl of its own in front
        of a wall.
    contour_step : int
        Trace the level lines on every ``contour_step``-th sample of the grid: 2 halves their
        cost (5 -> 2.7 ms a frame on the 150 x 200 grid) for lines a slider redraws.
    """

    def __init__(
        self,
        ax,
        workspace: Workspace,
        goal_m,
        robot_radius_m: float = 0.03,
        shape: tuple[int, int] = (150, 200),
        arrows: int = 24,
        levels: int = 16,
        contour_step: int = 1,
    ):
        self.ax, self.workspace, self.goal_m = ax, workspace, tuple(goal_m)
        self.robot_radius_m, self.shape, self.levels = robot_radius_m, shape, levels
        self.contour_step = max(1, int(contour_step))
        w, h = workspace.width_m, workspace.height_m
        self.image = ax.imshow(
            np.zeros(shape),
            extent=(0, w, h, 0),
            origin="upper",
            cmap="viridis",
            interpolation="nearest",
        )
        self.values = np.zeros(shape)  # the component shown, before colouring
        self._step = max(1, shape[1] // max(1, arrows))
        # The arrows: one compound path (one draw; quiver makes and draws a path per arrow,
        # 8 ms a frame), arrows 0.6 of their spacing long, shafts 0.2 % of the axes wide.
        self._arrow_length_m = 0.6 * self._step * w / shape[1]
        self._arrow_width_m = 0.002 * (w + 2 * MARGIN_M)
        self._arrows = PathPatch(Path(np.zeros((1, 2))), fc="white", ec="none", alpha=0.7, zorder=2)
        ax.add_patch(self._arrows)
        self._contours = LineCollection([], colors="white", linewidths=0.4, alpha=0.6)
        ax.add_collection(self._contours, autolim=False)
        plot_workspace(workspace, robot_radius_m, ax=ax)
        ax.plot(*self.goal_m, marker="*", color="gold", ms=14, mec="k", zorder=5)
        (self.path_line,) = ax.plot([], [], color=PATH, lw=1.6, zorder=4)
        (self._start,) = ax.plot([], [], "o", color="tab:green", ms=8, mec="k", zorder=5)
        (self._via,) = ax.plot([], [], "D", color="tab:purple", ms=7, mec="k", zorder=5)
        (self._virtual,) = ax.plot([], [], "x", color=TRAP, ms=8, mew=2, zorder=5)
        self._trap = Circle((0, 0), 0.04, fill=False, ec=TRAP, lw=2, zorder=6, visible=False)
        ax.add_patch(self._trap)
        self._trap_label = ax.annotate(
            "",
            (0, 0),
            xytext=(8, -12),
            textcoords="offset points",
            color=TRAP,
            fontweight="bold",
            zorder=6,
        )

    def show_field(self, grid, component: str = "potential") -> str:
        """Show one component of ``grid`` (a :class:`~pbpf_lab.field.FieldGrid` on
        :attr:`shape`) and its force directions; returns the component's label.
        """
        img, label = field_image(grid, component)
        if img.shape != tuple(self.shape):
            raise SettingsError(f"grid is {img.shape}, the view was made for {self.shape}")
        lo, hi = float(img.min()), float(img.max())
        self.values = img
        self.image.set_clim(lo, hi)  # for a colour bar
        # Coloured here, once (uint8 RGBA): matplotlib would normalise and colour the float
        # grid again at every draw, 6 ms a frame.
        self.image.set_data(self.image.cmap(self.image.norm(img), bytes=True))
        self._contours.set_segments(
            contour_lines(grid.x_m, grid.y_m, img, self.levels, self.contour_step)
        )
        k = self._step
        # Sampled mid-cell, as the grid's centres: the first centre of each block of k.
        xs, ys = np.meshgrid(grid.x_m[::k], grid.y_m[::k])
        self._arrows.set_path(
            arrows_path(
                np.stack([xs, ys], axis=-1),
                grid.force[::k, ::k],
                self._arrow_length_m,
                self._arrow_width_m,
            )
        )
        return label

    def show_path(self, path) -> None:
        """Show a rollout (:class:`~pbpf_lab.rollout.PathResult`, or None for none): its
        vertices, via-points and virtual obstacles, and where it failed, circled.
        """
        empty = np.zeros((2, 0))
        p = path.path_m.T if path is not None else empty
        self.path_line.set_data(*p)
        self._start.set_data(*(p[:, :1] if p.size else empty))
        self._via.set_data(*(path.via_points_m.T if path is not None else empty))
        self._virtual.set_data(*(path.virtual_obstacles_m.T if path is not None else empty))
        failed = path is not None and not path.reached
        self._trap.set_visible(failed)
        self._trap_label.set_visible(failed)
        if failed:
            self._trap.center = tuple(path.path_m[-1])
            self._trap_label.xy = tuple(path.path_m[-1])
            self._trap_label.set_text(path.outcome.value.replace("_", " "))


#: One arrow, along +x from its tail at the origin, in units of its shaft's width (with
#: quiver's default head: 3 wide, 5 long, 4.5 along the shaft), closed.
_ARROW = np.array(
    [[0, -0.5], [-4.5, -0.5], [-5, -1.5], [0, 0], [-5, 1.5], [-4.5, 0.5], [0, 0.5], [0, 0]],
    dtype=float,
)
_ARROW_CODES = np.array([Path.MOVETO] + [Path.LINETO] * 6 + [Path.CLOSEPOLY], np.uint8)


def arrows_path(at_m: np.ndarray, direction: np.ndarray, length_m: float, width_m: float) -> Path:
    """Arrows of one length from ``at_m`` (``(..., 2)``) along ``direction`` (``(..., 2)``,
    any length; zero or non-finite ones are left out), as one compound
    :class:`~matplotlib.path.Path`: a field's ``F/|F|`` drawn in one go.

    Examples
    --------
    >>> p = arrows_path(np.array([[0.0, 0.0]]), np.array([[0.0, 2.0]]), 1.0, 0.1)
    >>> np.round(p.vertices[3], 6).tolist()         # the tip: 1 m along +y
    [0.0, 1.0]
    """
    at = np.asarray(at_m, dtype=float).reshape(-1, 2)
    d = np.asarray(direction, dtype=float).reshape(-1, 2)
    n = np.hypot(d[:, 0], d[:, 1])
    keep = np.isfinite(n) & (n > 0)
    at, u = at[keep], d[keep] / n[keep, None]
    if not len(at):
        return Path(np.zeros((1, 2)))
    # The arrow's outline, tip at 0, scaled by the width; its tail moved to `length` behind.
    shape = _ARROW * width_m
    shape[:, 0] += length_m
    shape[[0, 6, 7], 0] = 0.0
    along, across = shape[:, 0], shape[:, 1]
    x = at[:, :1] + along * u[:, :1] - across * u[:, 1:]
    y = at[:, 1:] + along * u[:, 1:] + across * u[:, :1]
    vertices = np.stack([x, y], axis=-1).reshape(-1, 2)
    return Path(vertices, np.tile(_ARROW_CODES, len(at)))


def contour_lines(x, y, z: np.ndarray, levels: int, step: int = 1) -> list[np.ndarray]:
    """The level lines of ``z`` on the grid ``x`` (columns), ``y`` (rows) at about ``levels``
    round values strictly inside its range (the levels ``ax.contour(..., levels=levels)``
    picks), traced on every ``step``-th sample; one ``(n, 2)`` array per line piece.

    Drawn as one :class:`~matplotlib.collections.LineCollection`, a slider's frame skips
    the ``ContourSet`` that ``ax.contour`` builds (7 of its 9 ms).

    Examples
    --------
    >>> x = y = np.linspace(-2, 2, 81)
    >>> z = np.hypot(*np.meshgrid(x, y))            # circles around the centre
    >>> [round(float(np.hypot(*line.T).mean()), 2) for line in contour_lines(x, y, z, 1)]
    [1.5]
    """
    from contourpy import LineType, contour_generator
    from matplotlib.ticker import MaxNLocator

    z = np.asarray(z, dtype=float)
    lo, hi = float(np.min(z)), float(np.max(z))
    if levels <= 0 or not hi > lo:
        return []
    values = MaxNLocator(levels + 1).tick_values(lo, hi)
    k = max(1, int(step))
    gen = contour_generator(
        np.asarray(x)[::k], np.asarray(y)[::k], z[::k, ::k], line_type=LineType.Separate
    )
    return [np.asarray(line) for v in values if lo < v < hi for line in gen.lines(v)]


def plot_field(
    workspace: Workspace,
    goal_m,
    params: FieldParams = FieldParams(),
    robot_radius_m: float = 0.03,
    ax=None,
    component: str = "potential",
    shape: tuple[int, int] = (150, 200),
    arrows: int = 24,
    colorbar: bool = True,
):
    """The field of eq. 4-5: ``U`` (or one component) as an image, ``F/|F|`` as arrows.

    ``component`` is ``"potential"``, ``"attractive"`` or ``"repulsive"``. The potential is
    capped for display (:meth:`pbpf_lab.field.FieldGrid.clipped`): it is infinite inside the
    inflated obstacles. Arrows show the direction a path would step in, on a coarse grid of
    about ``arrows`` columns. For a view that redraws in place, see :class:`FieldView`.
    """
    fig, ax = _axes(ax)
    view = FieldView(ax, workspace, goal_m, robot_radius_m, shape, arrows)
    label = view.show_field(field_grid(workspace, goal_m, params, robot_radius_m, shape), component)
    if colorbar:
        fig.colorbar(view.image, ax=ax, label=label, shrink=0.8)
    ax.set_title(f"field: ka={params.ka:.3g}, kr={params.kr:.3g}, rho0={params.rho0_m:.3g} m")
    return fig


def plot_path(
    path,
    workspace: Workspace | None = None,
    ax=None,
    color: str = PATH,
    label: str | None = None,
    annotate: bool = True,
):
    """A rollout (:class:`pbpf_lab.rollout.PathResult`): the path, its via-points, its
    virtual obstacles, and where it failed (a trap is circled: the lesson of the method).
    """
    fig, ax = _axes(ax)
    if workspace is not None:
        plot_workspace(workspace, path.settings.robot_radius_m, ax=ax)
    p = path.path_m
    ax.plot(
        p[:, 0],
        p[:, 1],
        color=color,
        lw=1.6,
        zorder=4,
        label=label or f"{path.outcome.value}, {path.length_m:.3f} m",
    )
    ax.plot(*p[0], "o", color="tab:green", ms=8, mec="k", zorder=5)
    ax.plot(*path.goal_m, "*", color="gold", ms=14, mec="k", zorder=5)
    if len(path.via_points_m):
        ax.plot(
            *path.via_points_m.T,
            "D",
            color="tab:purple",
            ms=7,
            mec="k",
            zorder=5,
            label="via-points",
        )
    if len(path.virtual_obstacles_m):
        ax.plot(
            *path.virtual_obstacles_m.T,
            "x",
            color=TRAP,
            ms=8,
            mew=2,
            zorder=5,
            label="virtual obstacles",
        )
    if annotate and not path.reached:
        ax.add_patch(Circle(p[-1], 0.04, fill=False, ec=TRAP, lw=2, zorder=6))
        ax.annotate(
            path.outcome.value.replace("_", " "),
            p[-1],
            xytext=(8, -12),
            textcoords="offset points",
            color=TRAP,
            fontweight="bold",
            zorder=6,
        )
    if workspace is not None:
        frame_workspace(ax, workspace)
    return fig


def plot_optimal(optimal, workspace: Workspace | None = None, ax=None):
    """The optimal reference path (dashed)."""
    fig, ax = _axes(ax)
    if workspace is not None:
        plot_workspace(workspace, optimal.robot_radius_m, ax=ax)
    if optimal.reached:
        ax.plot(
            *optimal.path_m.T,
            "--",
            color=OPTIMAL,
            lw=1.4,
            zorder=4,
            label=f"optimal, {optimal.length_m:.3f} m",
        )
    return fig


def plot_plan(plan, ax=None, field: bool = True, optimal: bool = True, legend: bool = True):
    """A :class:`pbpf_lab.pbpf.Plan`: the best field, its path, and the optimum."""
    fig, ax = _axes(ax)
    ws = plan.workspace
    if field:
        # The field toward the goal; via-points (diamonds) move the attraction in turn.
        plot_field(
            ws, plan.goal_m, plan.params, plan.settings.robot_radius_m, ax=ax, colorbar=False
        )
    else:
        plot_workspace(ws, plan.settings.robot_radius_m, ax=ax)
    if optimal:
        plot_optimal(plan.optimal, ax=ax)
    plot_path(plan.path, ax=ax)
    ratio = plan.ratio_to_optimal
    extra = f", {ratio:.3f} x optimal" if np.isfinite(ratio) else ""
    ax.set_title(
        f"PBPF ({plan.settings.genes} genes): {plan.outcome.value}, {plan.length_m:.3f} m{extra}"
    )
    frame_workspace(ax, ws)
    if legend:
        ax.legend(loc="lower right", fontsize=8)
    return fig


def population_plane(plan) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each recorded generation's bacteria in the ``(kr/ka, rho0)`` plane: with a normalised
    step only the ratio shapes a path (``rho0`` is the fixed setting when it is no gene).
    """
    names = list(plan.genes)
    out = []
    for g in plan.history:
        ratio = g.genes[:, names.index("kr")] / g.genes[:, names.index("ka")]
        rho0 = (
            g.genes[:, names.index("rho0_m")]
            if "rho0_m" in names
            else np.full(len(ratio), plan.settings.rho0_m)
        )
        out.append((ratio, rho0))
    return out


def plot_history(plan, fig=None):
    """Evolution of a recorded plan: fitness per generation, the population in the
    ``(kr/ka, rho0)`` plane, and each generation's best path.
    """
    if not plan.history:
        raise InputError("this plan has no history: plan it with record=True")
    fig = fig or new_figure((13, 4.2))
    ax1, ax2, ax3 = fig.subplots(1, 3)
    gens = np.array([g.index for g in plan.history])
    penalty = plan.settings.rollout.max_length_m
    cmap = matplotlib.colormaps["plasma"]
    norm = Normalize(gens.min(), max(gens.max(), 1))
    for g in plan.history:
        ok = g.fitness < penalty
        ax1.scatter(np.full(ok.sum(), g.index), g.fitness[ok], s=8, color="0.6")
    best = np.array([g.best_fitness for g in plan.history])
    ok = best < penalty
    ax1.plot(gens[ok], best[ok], "o-", color=PATH, label="best")
    if plan.optimal.reached:
        ax1.axhline(plan.optimal.length_m, color=OPTIMAL, ls="--", label="optimal")
    ax1.set_xlabel("generation")
    ax1.set_ylabel("path length of successful bacteria (m)")
    ax1.legend(fontsize=8)
    for g, (ratio, rho0) in zip(plan.history, population_plane(plan), strict=True):
        ax2.scatter(ratio, rho0, s=10, color=cmap(norm(g.index)))
    ax2.set_xscale("log")
    ax2.set_xlabel("kr / ka (only the ratio shapes the path)")
    ax2.set_ylabel("rho0 (m)")
    fig.colorbar(matplotlib.cm.ScalarMappable(norm, cmap), ax=ax2, label="generation")
    plot_workspace(plan.workspace, plan.settings.robot_radius_m, ax=ax3)
    segs = [g.detail.path_m for g in plan.history if g.detail is not None]
    if segs:
        lc = LineCollection(segs, cmap=cmap, norm=norm, lw=1.2, zorder=4)
        lc.set_array(gens[: len(segs)])
        ax3.add_collection(lc)
    ax3.plot(*plan.start_m, "o", color="tab:green", ms=8, mec="k", zorder=5)
    ax3.plot(*plan.goal_m, "*", color="gold", ms=14, mec="k", zorder=5)
    ax3.set_title("best path of each generation")
    frame_workspace(ax3, plan.workspace)
    return fig


def plot_experiment(result, ax=None):
    """Every run's path of an :class:`pbpf_lab.experiment.ExperimentResult`, the best one
    bold, failures red, and the optimum dashed.
    """
    fig, ax = _axes(ax)
    ws = result.workspace
    plot_workspace(ws, result.settings.robot_radius_m, ax=ax)
    best = result.best_run
    for r in result.runs:
        ax.plot(*r.path_m.T, color=PATH if r.reached else TRAP, lw=0.6, alpha=0.5, zorder=4)
    ax.plot(
        *best.path_m.T,
        color=PATH,
        lw=2,
        zorder=4,
        label=f"best run (seed {best.seed}), {best.length_m:.3f} m",
    )
    plot_optimal(result.optimal, ax=ax)
    ax.plot(*result.start_m, "o", color="tab:green", ms=8, mec="k", zorder=5)
    ax.plot(*result.goal_m, "*", color="gold", ms=14, mec="k", zorder=5)
    s = result.stats
    ax.set_title(f"{s.n_runs} runs: {s.success_rate:.0%} reached, mean {s.mean_m:.3f} m")
    ax.legend(loc="lower right", fontsize=8)
    frame_workspace(ax, ws)
    return fig
