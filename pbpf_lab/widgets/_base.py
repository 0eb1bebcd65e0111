"""What the widgets share: a figure shown as a JPEG, and the line that says what happened."""

from __future__ import annotations

import html

import cv2
import numpy as np
from matplotlib.axis import Axis
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.spines import Spine

#: Colours of the status line's headline: what happened, at a glance.
LEVEL_COLOURS = {"ok": "#2ca02c", "warn": "#b86e00", "bad": "#d62728"}

#: How a frame is encoded: JPEG, quality 95, 4:4:4 (no chroma subsampling: thin coloured
#: lines keep their colour).
JPEG = [
    cv2.IMWRITE_JPEG_QUALITY,
    95,
    cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
    cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
]


def data_layer(ax) -> list:
    """Every artist of ``ax`` but its frame (background patch, spines, axes): the part of an
    axes that a new field or path redraws.
    """
    return [a for a in ax.get_children() if a is not ax.patch and not isinstance(a, (Axis, Spine))]


class FigureWidget:
    """A matplotlib figure drawn on Agg and shown in :attr:`picture` (an
    ``ipywidgets.Image``, JPEG).

    Subclasses build :attr:`widget` (the layout a notebook displays) and call :meth:`_show`
    after changing the figure's artists.

    A frame redraws only what changes (Agg blitting, :meth:`_render`). The frame (axes, tick
    labels, colour bars: 45 of 60 ms of a full draw of the field) is drawn once without the
    artists that :meth:`_picture_artists` and :meth:`_dynamic_artists` name, and kept; the
    pictures are drawn over it and kept too; each frame restores that and draws the dynamic
    artists on top. A change that moves the frame itself (new limits, titles) calls
    :meth:`_invalidate` first, a new picture :meth:`_invalidate_pictures`.
    """

    #: Resolution of the shown picture: about 510 x 380 px for a 6.4 x 4.8 in figure.
    dpi = 80
    #: The figure and its Agg canvas, made by :meth:`_new_figure` in the subclass's constructor.
    figure: Figure
    _canvas: FigureCanvasAgg

    def _new_figure(self, size: tuple[float, float]) -> Figure:
        import ipywidgets as w

        # Drawn at the resolution shown, with a fixed layout: a layout engine costs ~10 ms a
        # frame, and drawing at a higher dpi to downsample would cost the rest.
        fig = Figure(figsize=size, dpi=self.dpi)
        self._canvas = FigureCanvasAgg(fig)
        self.picture = w.Image(format="jpeg")
        self.status = w.HTML()
        self._frame = self._background = None
        return fig

    def _dynamic_artists(self) -> list | None:
        """The artists a frame redraws over the kept background; None: the whole figure."""
        return None

    def _picture_artists(self) -> list:
        """The artists a new picture changes without moving the frame (images, a colour bar's
        axes): drawn over the kept frame, under the dynamic ones, when
        :meth:`_invalidate_pictures` says they changed.
        """
        return []

    def _invalidate(self) -> None:
        """The next frame draws the whole figure again (the frame itself changed)."""
        self._frame = self._background = None

    def _invalidate_pictures(self) -> None:
        """The next frame redraws the picture artists over the kept frame."""
        self._background = None

    def _render(self) -> np.ndarray:
        """Draw the frame (blitting over the kept background) and return its RGBA pixels.

        Three layers: the frame (axes, ticks, titles: drawn whole only after
        :meth:`_invalidate`), the pictures over it (:meth:`_picture_artists`), the dynamic
        artists on top; each frame restores the deepest layer kept and draws the rest.
        """
        canvas = self._canvas
        dynamic = self._dynamic_artists()
        if dynamic is None:
            canvas.draw()
            return np.asarray(canvas.buffer_rgba())
        pictures = self._picture_artists()
        if self._frame is None:
            for a in (*pictures, *dynamic):
                a.set_animated(True)
            canvas.draw()  # the frame: everything but the pictures and the dynamic artists
            self._frame, self._background = canvas.copy_from_bbox(self.figure.bbox), None
        renderer = canvas.get_renderer()
        if self._background is None:
            canvas.restore_region(self._frame)
            self._draw_artists(pictures, renderer)
            self._background = canvas.copy_from_bbox(self.figure.bbox)
        else:
            canvas.restore_region(self._background)
        self._draw_artists(dynamic, renderer)
        return np.asarray(canvas.buffer_rgba())

    @staticmethod
    def _draw_artists(artists, renderer) -> None:
        # zorder, then the order they were added: as a full draw stacks them.
        for a in sorted(artists, key=lambda a: a.get_zorder()):
            a.set_animated(True)  # one made since the background (a new level line)
            if a.get_visible():
                a.draw(renderer)

    def _show(self) -> None:
        # The canvas's pixels as JPEG at quality 95 without chroma subsampling: 1.4 ms and
        # 110 kB a frame, where PNG costs 7 ms (130 kB) and savefig 20-25 ms; at that quality
        # the lines and labels show no ringing a student could see.
        bgr = cv2.cvtColor(self._render(), cv2.COLOR_RGBA2BGR)
        ok, data = cv2.imencode(".jpg", bgr, JPEG)
        self.picture.value = data.tobytes()

    def _say(self, level: bool | str, headline: str, detail: str) -> None:
        """The status line: a coloured headline (``"ok"``, ``"warn"``, ``"bad"``; True and
        False for ok and bad) and its detail.
        """
        if isinstance(level, (bool, np.bool_)):
            level = "ok" if level else "bad"
        self.status.value = (
            f"<b style='color:{LEVEL_COLOURS[level]}'>"
            f"{html.escape(headline)}</b> &middot; {html.escape(detail)}"
        )
        self.level = level

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)
