"""The detection explorer's floor calibration: :class:`FloorControls`.

Three ways to put the obstacles on the floor, as the command line has them (docs/camera.md):

- **one scale** for the whole frame (the explorer's scale controls), the library's way without
  a calibration;
- **clicked points**: the student clicks four or more points of the floor on the picture (the
  corners of a taped rectangle, say) and gives their floor positions, typed per line as
  ``u_px, v_px, x_m, y_m`` or, for the first four, as the corners of a rectangle ``W,H``
  clicked in order (upper left, upper right, lower right, lower left);
- **markers**: four printed ArUco markers (``pbpf-lab calibrate --print-markers``) inside the
  corners of a ``W x H`` rectangle, found in every picture.

A camera file (``pbpf-lab calibrate``) can be loaded to undo the lens in any of them. Nothing
is applied that was not entered: until the points or the rectangle are complete the floor
stays at one scale and the status line says what is missing.
"""

from __future__ import annotations

import json

import numpy as np

from ..camera import CameraModel
from ..errors import CalibrationError
from ..floor import parse_bounds, parse_floor_points
from ..floor_detection import FloorCalibration
from ..markers import DEFAULT_SIDE_M, MarkerLayout

#: The floor modes, in the order of the toggle.
MODES = ("one scale", "clicked points", "markers")
#: The corners of a rectangle in the order a student clicks them.
CORNER_NAMES = ("upper left", "upper right", "lower right", "lower left")


def _corners(size: tuple[float, float]) -> list[tuple[float, float]]:
    w, h = size
    return [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]


def _fmt(v: float) -> str:
    return f"{v:.1f}" if abs(v) >= 10 else f"{v:.4g}"


class FloorControls:
    """The floor row of :class:`~pbpf_lab.widgets.DetectionExplorer`.

    Attributes
    ----------
    mode : ipywidgets.ToggleButtons
        One of :data:`MODES`.
    size : ipywidgets.Text
        ``W,H`` m: the rectangle whose corners are clicked, or inside whose corners the
        markers lie. Empty until typed.
    points : ipywidgets.Textarea
        One ``u_px, v_px, x_m, y_m`` per line; a click adds ``u, v`` (and the next corner's
        ``x, y`` when the rectangle is typed, else ``?, ?`` to fill in).
    marker_side : ipywidgets.Text
        The printed markers' side, m (default: what ``pbpf-lab calibrate --print-markers``
        prints).
    camera_file : ipywidgets.FileUpload
        A camera file; :attr:`camera` the model read from it.
    widget : ipywidgets.VBox

    Examples
    --------
    >>> f = FloorControls()
    >>> f.mode.value = "clicked points"
    >>> f.size.value = "1.2,0.9"
    >>> for u, v in ((10, 12), (300, 15), (310, 230), (8, 220)):
    ...     f.add_point(u, v)
    >>> cal, note = f.calibration()
    >>> cal.points[:, 2:].tolist()
    [[0.0, 0.0], [1.2, 0.0], [1.2, 0.9], [0.0, 0.9]]
    """

    def __init__(self) -> None:
        import ipywidgets as w

        style = {"description_width": "7em"}
        self.mode = w.ToggleButtons(
            options=list(MODES),
            style={"button_width": "auto"},
            tooltips=[
                "one scale for the whole frame (the scale row above)",
                "click four or more points of the floor on the picture, give their positions",
                "four printed ArUco markers (ids 0-3) inside the rectangle's corners",
            ],
        )
        self.size = w.Text(
            value="",
            placeholder="W,H",
            description="rectangle (m)",
            style=style,
            layout=w.Layout(width="16em"),
        )
        self.marker_side = w.Text(
            value=f"{DEFAULT_SIDE_M:g}",
            description="marker side (m)",
            style=style,
            layout=w.Layout(width="14em"),
        )
        self.points = w.Textarea(
            value="",
            placeholder="click the picture; one u_px, v_px, x_m, y_m per line",
            description="points",
            style=style,
            layout=w.Layout(width="30em", height="7em"),
        )
        self.clear = w.Button(description="clear points", icon="times")
        self.camera_file = w.FileUpload(accept=".json", multiple=False, description="camera file")
        self.camera: CameraModel | None = None
        self.camera_problem = ""
        label = w.HTML(
            '<div style="text-align: right; padding-right: 8px">floor</div>',
            layout=w.Layout(width="7em"),
        )

        def wrap():  # a Layout of its own per box: one hidden must not hide the others
            return w.Layout(flex_flow="row wrap", align_items="center")

        self._points_box = w.HBox([self.points, self.clear], layout=wrap())
        self.widget = w.VBox(
            [
                w.HBox([label, self.mode, self.camera_file], layout=wrap()),
                w.HBox([self.size, self.marker_side], layout=wrap()),
                self._points_box,
            ]
        )
        self._listeners: list = []
        self._quiet = False
        for c in (self.mode, self.marker_side, self.points):
            c.observe(self._changed, names="value")
        self.size.observe(self._size_changed, names="value")
        self.camera_file.observe(self._camera_loaded, names="value")
        self.clear.on_click(lambda _: setattr(self.points, "value", ""))
        self._show()

    # -- what it says ------------------------------------------------------------------------

    def on_change(self, callback) -> None:
        """Call ``callback()`` whenever the calibration may have changed."""
        self._listeners.append(callback)

    @property
    def clicking(self) -> bool:
        """Whether a click on the picture adds a floor point."""
        return self.mode.value == "clicked points"

    def key(self) -> tuple:
        """What the calibration depends on: the same key, the same floor map."""
        return (
            self.mode.value,
            self.size.value,
            self.marker_side.value,
            self.points.value,
            id(self.camera),
        )

    def rows(self) -> list[list[str]]:
        """The points' lines, split at commas (blank lines left out)."""
        lines = (line.replace(";", ",") for line in self.points.value.splitlines())
        return [[p.strip() for p in line.split(",")] for line in lines if line.strip()]

    def clicked_px(self) -> np.ndarray:
        """The points' pixels ``(n, 2)``, to draw on the picture."""
        out = []
        for r in self.rows():
            try:
                out.append((float(r[0]), float(r[1])))
            except (ValueError, IndexError):
                continue
        return np.array(out).reshape(-1, 2)

    def calibration(self) -> tuple[FloorCalibration | None, str]:
        """The calibration entered, and a note on what is missing.

        Returns ``(None, note)`` while it is incomplete (one scale meanwhile), or in "one
        scale" mode without a camera file.

        Raises
        ------
        CalibrationError
            Something entered cannot be used (a line that is no four numbers, a bad size).
        """
        camera = self.camera
        lens = f"; {self.camera_problem}" if self.camera_problem else ""
        if self.mode.value == "one scale":
            cal = None if camera is None else FloorCalibration(camera=camera)
            return cal, lens.lstrip("; ")
        if self.mode.value == "markers":
            if not self.size.value.strip():
                return None, "markers: type the rectangle W,H (m) the four markers mark" + lens
            w, h = parse_bounds(self.size.value)
            side = float(self.marker_side.value) if self.marker_side.value.strip() else None
            layout = MarkerLayout.at_corners(w, h, side or DEFAULT_SIDE_M)
            return FloorCalibration(camera=camera, markers=layout), lens.lstrip("; ")
        return self._clicked(camera, lens)

    def _clicked(self, camera, lens: str) -> tuple[FloorCalibration | None, str]:
        rows = self.rows()
        missing = [k + 1 for k, r in enumerate(rows) if len(r) < 4 or "?" in r[2:4]]
        if len(rows) < 4:
            nxt = CORNER_NAMES[len(rows)] if len(rows) < 4 else "another"
            return None, (
                f"clicked points: {len(rows)} of 4 clicked; click the {nxt} corner next"
                + ("" if self.size.value.strip() else ", and type the rectangle W,H (m)")
                + lens
            )
        if missing:
            return None, (
                f"clicked points: give the floor position (x_m, y_m) of point(s) "
                f"{', '.join(map(str, missing))}, or type the rectangle W,H (m)" + lens
            )
        try:
            pts = np.array([[float(v) for v in r[:4]] for r in rows])
        except ValueError:
            raise CalibrationError(
                "clicked points: each line must be four numbers u_px, v_px, x_m, y_m"
            ) from None
        cal = FloorCalibration(
            camera=camera, points=parse_floor_points(pts), points_source="clicked points"
        )
        return cal, lens.lstrip("; ")

    # -- what the student does ---------------------------------------------------------------

    def add_point(self, u: float, v: float) -> None:
        """A click at pixel ``(u, v)``: a new line, with the next corner's floor position when
        the rectangle is known.
        """
        rows = self.rows()
        xy: tuple[str, ...] = ("?", "?")
        size = self._size()
        if size is not None and len(rows) < 4:
            xy = tuple(_fmt(c) for c in _corners(size)[len(rows)])
        line = f"{u:.1f}, {v:.1f}, {xy[0]}, {xy[1]}"
        text = self.points.value.rstrip("\n")
        self.points.value = f"{text}\n{line}" if text else line

    def _size(self) -> tuple[float, float] | None:
        try:
            return parse_bounds(self.size.value) if self.size.value.strip() else None
        except CalibrationError:
            return None

    def _size_changed(self, change=None) -> None:
        # The rectangle typed after (or changed since) the clicks: the first four points are
        # its corners, in the order they were clicked; then one change, the size's own.
        size = self._size()
        rows = self.rows()
        if size is not None and rows:
            for k, r in enumerate(rows[:4]):
                r[2:] = [_fmt(c) for c in _corners(size)[k]]
            self._quiet = True
            try:
                self.points.value = "\n".join(", ".join(r) for r in rows)
            finally:
                self._quiet = False
        self._changed()

    def _camera_loaded(self, change) -> None:
        files = change["new"]
        if not files:
            return
        f = files[0]
        try:
            data = json.loads(bytes(f["content"]).decode("utf-8"))
            self.camera = CameraModel.from_mapping(data, f"camera file {f['name']}")
            self.camera_problem = ""
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            self.camera_problem = f"camera file {f['name']} is not JSON ({exc})"
        except CalibrationError as exc:
            self.camera_problem = str(exc)
        self._changed()

    def _changed(self, change=None) -> None:
        if self._quiet:
            return
        self._show()
        for callback in self._listeners:
            callback()

    def _show(self) -> None:
        mode = self.mode.value
        self.size.layout.display = "none" if mode == "one scale" else ""
        self.marker_side.layout.display = "" if mode == "markers" else "none"
        self._points_box.layout.display = "" if mode == "clicked points" else "none"
