"""Figures of each stage (matplotlib): a face over the core, imported only when drawing.

One module per stage (``vision``, ``planning``, ``tracking``); each function takes a result
object and an optional ``ax`` and returns the matplotlib ``Figure`` it drew on. The core never
imports this package; results' ``plot()`` methods import it when called.
"""

import io

from matplotlib.figure import Figure

#: Resolution of a figure shown in a notebook (a 6.4 x 4.8 in figure is 704 x 528 px).
NOTEBOOK_DPI = 110


class LabFigure(Figure):
    r"""A matplotlib :class:`~matplotlib.figure.Figure` that shows itself as a PNG in a notebook.

    Without pyplot (which the library never imports, to leave no global figure state behind),
    IPython has no image formatter for a bare ``Figure`` and shows ``<Figure size ...>`` text.
    ``_repr_png_`` is IPython's own protocol, so the picture reaches JupyterLab, nbconvert,
    nbval, Binder and Voilà alike; ``savefig`` works as on any Figure.

    Examples
    --------
    >>> fig = LabFigure(figsize=(2, 1))
    >>> fig._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"
    True
    """

    def _repr_png_(self) -> bytes:
        return figure_png(self, NOTEBOOK_DPI)


def new_figure(figsize=(6.4, 4.8), **kwargs) -> LabFigure:
    """A fresh :class:`LabFigure` with the constrained layout the static figures use."""
    return LabFigure(figsize=figsize, layout="constrained", **kwargs)


def new_axes(ax=None, figsize=(6.4, 4.8)):
    """``(figure, ax)``: the given axes and its figure, or a fresh figure with one axes.

    Fresh figures are :class:`LabFigure` objects, not pyplot's: nothing is left open behind
    the caller's back, and in a notebook the returned figure shows itself.
    """
    if ax is not None:
        return ax.figure, ax
    fig = new_figure(figsize)
    return fig, fig.add_subplot()


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render a matplotlib Figure to PNG bytes (Agg, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
