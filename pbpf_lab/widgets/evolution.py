"""The PBGA's generations played back (paper eq. 6, 11): how evolution finds the gains.

A plan made with ``record=True`` keeps every generation (:class:`pbpf_lab.pbga.Generation`):
the whole population's genes and fitness and the best bacterium's path. The player steps
through them with a slider or a Play button and shows, for the generation on screen, its best
field and path beside the optimum, the population in the ``(kr/ka, rho0)`` plane (only the
ratio shapes a path with a normalised step) and the fitness so far.
"""

from __future__ import annotations

import time

import matplotlib
import numpy as np

from ..errors import InputError
from ..field import field_grid
from ..figures.planning import (
    OPTIMAL,
    PATH,
    FieldView,
    frame_workspace,
    plot_optimal,
    population_plane,
)
from ._base import FigureWidget, data_layer


class EvolutionPlayer(FigureWidget):
    """Play back the recorded generations of a :class:`~pbpf_lab.pbpf.Plan`.

    Parameters
    ----------
    plan : Plan
        Planned with ``record=True``.
    interval_ms : int
        Time per generation when playing.

    Attributes
    ----------
    widget : ipywidgets.VBox
        What a notebook displays (the player displays itself as this).
    generation : ipywidgets.IntSlider
        The generation shown; the Play button (:attr:`play`) drives it.
    shown : Generation
        The generation on screen.

    Raises
    ------
    InputError
        The plan has no recorded history.

    Examples
    --------
    >>> from pbpf_lab.maps import paper_map
    >>> from pbpf_lab.pbpf import plan
    >>> m = paper_map("map3")
    >>> p = plan(m.workspace(), m.start_m, m.goal_m, rng=0)     # record=True by default
    >>> player = EvolutionPlayer(p)
    >>> player.generation.value = player.generation.max         # the last generation
    >>> bool(np.allclose(player.path_line.get_xydata(), p.history[-1].detail.path_m))
    True
    """

    def __init__(self, plan, interval_ms: int = 400):
        import ipywidgets as w

        if not plan.history:
            raise InputError("this plan has no history: plan it with record=True")
        self.plan = plan
        n = len(plan.history)
        self.generation = w.IntSlider(
            value=0,
            min=0,
            max=n - 1,
            description="generation",
            continuous_update=True,
            layout=w.Layout(width="30em"),
        )
        self.play = w.Play(value=0, min=0, max=n - 1, interval=interval_ms)
        w.link((self.play, "value"), (self.generation, "value"))  # kernel-side: testable

        self.figure = self._new_figure((11.0, 4.2))
        self.figure.subplots_adjust(left=0.06, right=0.98, bottom=0.13, top=0.9, wspace=0.42)
        ax_path, ax_pop, ax_fit = self.figure.subplots(1, 3, width_ratios=(1.4, 1, 1))
        ws, rr = plan.workspace, plan.settings.robot_radius_m
        self.view = FieldView(ax_path, ws, plan.goal_m, rr, levels=12, contour_step=2)
        self.path_line = self.view.path_line
        plot_optimal(plan.optimal, ax=ax_path)
        frame_workspace(ax_path, ws)

        # The population: every generation faint, the one on screen in colour.
        penalty = plan.settings.rollout.max_length_m
        self._ratio, self._rho0 = map(list, zip(*population_plane(plan), strict=True))
        ax_pop.scatter(np.concatenate(self._ratio), np.concatenate(self._rho0), s=6, color="0.85")
        reached = np.concatenate([g.fitness[g.fitness < penalty] for g in plan.history])
        norm = (
            matplotlib.colors.Normalize(reached.min(), reached.max())
            if reached.size
            else matplotlib.colors.Normalize(0, 1)
        )
        self._pop = ax_pop.scatter(
            self._ratio[0],
            self._rho0[0],
            s=18,
            c=np.zeros(len(self._ratio[0])),
            cmap="viridis_r",
            norm=norm,
            edgecolors="k",
            linewidths=0.3,
        )
        self.figure.colorbar(self._pop, ax=ax_pop, label="path length (m)", shrink=0.85)
        ax_pop.set_xscale("log")
        ax_pop.set_xlabel("kr / ka")
        ax_pop.set_ylabel("rho0 (m)")
        ax_pop.set_title("population (grey: every generation)", fontsize=9)

        best = np.array([g.best_fitness for g in plan.history])
        gens = np.array([g.index for g in plan.history])
        ok = best < penalty
        ax_fit.plot(gens[ok], best[ok], "o-", ms=3, color=PATH, label="best")
        if plan.optimal.reached:
            ax_fit.axhline(plan.optimal.length_m, color=OPTIMAL, ls="--", label="optimal")
        self._cursor = ax_fit.axvline(0, color="k", lw=0.8)
        ax_fit.set_xlabel("generation")
        ax_fit.set_ylabel("best path length (m)")
        ax_fit.legend(fontsize=8)
        self._penalty = penalty

        self.widget = w.VBox([w.HBox([self.play, self.generation]), self.picture, self.status])
        self.generation.observe(self.update, names="value")
        self.update()

    def _dynamic_artists(self) -> list:
        # The generation's field and path, its population and the cursor; the grey cloud of
        # every generation, the fitness curve and all axes stay in the kept background.
        return [*data_layer(self.view.ax), self._pop, self._cursor]

    def update(self, change=None) -> None:
        """Show the generation the slider points at."""
        t0 = time.perf_counter()
        k = self.generation.value
        g = self.shown = self.plan.history[k]
        best = g.detail  # the generation's best path (a PathResult)
        if best is not None:
            self.view.show_field(
                field_grid(
                    self.plan.workspace,
                    self.plan.goal_m,
                    best.params,
                    self.plan.settings.robot_radius_m,
                    self.view.shape,
                )
            )
        self.view.show_path(best)
        self.view.ax.set_title(f"generation {g.index}: its best field and path", fontsize=9)
        fit = np.where(g.fitness < self._penalty, g.fitness, np.nan)
        self._pop.set_offsets(np.column_stack([self._ratio[k], self._rho0[k]]))
        self._pop.set_array(fit)
        self._cursor.set_xdata([g.index, g.index])
        self._show()
        self.seconds = time.perf_counter() - t0
        reached = int(np.isfinite(fit).sum())
        if best is not None and best.reached:
            headline = f"generation {g.index}: best {best.length_m:.3f} m"
            if self.plan.optimal.reached:
                headline += f" ({best.length_m / self.plan.optimal.length_m:.3f} x the optimum)"
        else:
            headline = f"generation {g.index}: no bacterium reaches the goal yet"
        self._say(
            best is not None and best.reached,
            headline,
            f"{reached} of {len(fit)} bacteria reach the goal "
            f"(redrawn in {1e3 * self.seconds:.0f} ms)",
        )
