"""What the widgets share: a figure shown as a PNG, and the line that says what happened."""

from __future__ import annotations

import html

import cv2
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


class FigureWidget:
    """A matplotlib figure drawn on Agg and shown in :attr:`png` (an ``ipywidgets.Image``).

    Subclasses build :attr:`widget` (the layout a notebook displays) and call :meth:`_show`
    after changing the figure's artists.
    """

    #: Resolution of the shown PNG: about 510 x 380 px for a 6.4 x 4.8 in figure.
    dpi = 80

    def _new_figure(self, size: tuple[float, float]) -> Figure:
        import ipywidgets as w

        # Drawn at the resolution shown, with a fixed layout: a layout engine costs ~10 ms a
        # frame, and drawing at a higher dpi to downsample would cost the rest.
        fig = Figure(figsize=size, dpi=self.dpi)
        FigureCanvasAgg(fig)
        self.png = w.Image(format="png")
        self.status = w.HTML()
        return fig

    def _show(self) -> None:
        # The canvas's pixels, encoded by OpenCV at low compression: about 5 ms, where
        # savefig (a second draw, then PIL) costs 15-20 ms more per frame.
        canvas = self.figure.canvas
        canvas.draw()
        bgr = cv2.cvtColor(np.asarray(canvas.buffer_rgba()), cv2.COLOR_RGBA2BGR)
        ok, png = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        self.png.value = png.tobytes()

    def _say(self, ok: bool, headline: str, detail: str) -> None:
        colour = "#2ca02c" if ok else "#d62728"
        self.status.value = (f"<b style='color:{colour}'>{html.escape(headline)}</b>"
                             f" &middot; {html.escape(detail)}")

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)
