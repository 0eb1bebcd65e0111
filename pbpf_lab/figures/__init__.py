"""Figures of each stage (matplotlib): a face over the core, imported only when drawing.

One module per stage (``vision``, ``planning``, ``tracking``); each function takes a result
object and an optional ``ax`` and returns the matplotlib ``Figure`` it drew on. The core never
imports this package; results' ``plot()`` methods import it when called.
"""

import io

from matplotlib.figure import Figure


def new_axes(ax=None, figsize=(6.4, 4.8)):
    """``(figure, ax)``: the given axes and its figure, or a fresh Figure with one axes.

    Fresh figures are :class:`matplotlib.figure.Figure` objects, not pyplot's: nothing is
    left open behind the caller's back, and in a notebook the returned figure shows itself.
    """
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render a matplotlib Figure to PNG bytes (Agg, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
