"""The vision stage under sliders: scene, template, GMF correlation plane, peaks (paper eq. 2-3,
7-14).

The template is the bundled obstacle averaged over 1 to 18 rotations (eq. 3): with one angle
its off-centre marking pulls every peak toward where the marking sat (LE about 0.3-0.5 px on
the maps, DC 0.82-0.87); averaged over 18 the marking becomes a ring (LE 0.06-0.08 px, DC
0.91). The scene is a bundled map re-rendered by the synthetic camera of eq. (2) with the
noise, light gradient and blur the sliders set (at their defaults it is the bundled image), or
an image the student loads, takes with the browser's camera (:class:`BrowserCamera`: the
student's own, on Binder and JupyterHub too) or grabs from a camera on the kernel's machine. A
change of the scene redesigns the filter for its floor (about 40 ms); a change of the threshold
only re-reads the plane's peaks (a cached filter: a few ms). With the bank on, a range slider
sets the radii looked for (a bank of as many filters as the range needs,
:attr:`DetectionSettings.radius_range_px`); the scale comes from the paper's camera, the
obstacles' known diameter or two points a known distance apart, clicked on the picture (a
change of scale reuses the filter); by default it is the paper's camera's field of view, 1.74 m
across the frame's width at any resolution. Nothing typed, no scale: a measurement whose
numbers were not entered is not applied. The floor row (:class:`FloorControls`) places the
obstacles on the floor instead: four or more points clicked on the picture with their floor
positions, or four printed ArUco markers, and a camera file for the lens (docs/camera.md);
the detector then looks for the radii the calibration implies, and the floor seen from above
is drawn under the picture. Detected circles are solid, true ones dashed; the line under the
picture gives LE, RE and DC beside the paper's, the scale or calibration used, and, when
nothing is found, what was looked for and what to try.

The correlation plane is drawn on an asinh colour scale
(:func:`~pbpf_lab.figures.vision.plane_norm`), linear within ±0.05 of 0 and logarithmic
beyond: on a linear scale spanning the peaks (±1.2 or more) the floor's answer and the
sidelobes, a few hundredths to a few tenths, are all but white. The threshold is
the black line on the plane and on its colour bar.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import cv2
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle

from ..detection import BANK_COVER, DetectionSettings, detect
from ..errors import PbpfLabError
from ..figures.vision import FOUND_STYLE, TRUE_STYLE, plain_plane_ticks, plane_norm
from ..floor import FloorMap
from ..floor_detection import bundled_obstacle_radius_m, floor_scale, locate, settings_for_floor
from ..maps import BUNDLED_SEEDS, MAP_NAMES, paper_detection_metrics, paper_map
from ..metrics import score
from ..scale import ImageScale, from_points, parse_points
from ..scene import SceneSettings, capture_frame, decode_image, load_image
from ..template import Template, bundled_template, make_template
from ..workspace import IMAGE_SIZE_PX, METRES_PER_PX, SCALE_RANGE_M_PER_PX

if TYPE_CHECKING:
    from ..camera import CameraModel
from ._base import FigureWidget
from .camera import BrowserCamera
from .floor_panel import FloorControls
from .picture import Picture

#: Rotation counts offered: the template averaged over k angles 360/k apart (18: the paper's).
ROTATION_COUNTS = (1, 2, 3, 6, 9, 18)

#: The map menu's value while a loaded or grabbed picture is shown.
PICTURE = "picture"

#: Image DC (eq. 12) below which a detection without truth is weak (amber) or poor (red).
#: With every obstacle found the bundled maps score 0.55-0.91 however bad the synthetic
#: camera; a missed obstacle is background that answers like one, which drags DC to about 0.1.
DC_WEAK, DC_POOR = 0.5, 0.25

#: The paper's camera's field of view across the frame's width, m: the default scale of a
#: frame of any resolution is this over its width (1.74 / 640 m/px for the bundled maps).
FIELD_WIDTH_M = IMAGE_SIZE_PX[0] * METRES_PER_PX
#: The scale row's choices.
SCALE_SOURCES = ("paper's camera", "obstacle diameter", "two points")


class DetectionExplorer(FigureWidget):
    """A scene, its correlation plane and the obstacles found, under sliders.

    Parameters
    ----------
    map_name : str
        The bundled map shown first.
    settings : DetectionSettings, optional
        The detector (default: its defaults); the threshold and the filter bank are also
        sliders.

    Attributes
    ----------
    widget : ipywidgets.VBox
        What a notebook displays (the explorer displays itself as this).
    map_name, noise, gradient, blur, rotations, threshold, bank, radius_range : ipywidgets
        The controls; setting a ``value`` from code redraws, as a drag does. At its first
        value ``radius_range`` (px) is the default bank's 90-102 % of the template's radius.
    radius_method : ipywidgets.ToggleButtons
        ``"edges"`` (the obstacle's edge along rays) or ``"area"`` (the paper's eq. 10):
        :attr:`DetectionSettings.radius_method`; the filter stays, only the radii change.
    scale_from, scale_m, scale_points : ipywidgets
        The scale: ``"paper's camera"`` (its field of view, 1.74 m across the frame),
        ``"obstacle diameter"`` (``scale_m`` m across) or ``"two points"`` (``scale_points``
        "X1,Y1,X2,Y2" px, typed or clicked on the picture, ``scale_m`` m apart). Both start
        empty: until they are filled in, the paper's camera's scale stays and the status line
        says what is missing.
    floor : FloorControls
        The floor calibration: one scale, clicked points or printed markers, and a camera
        file. When it is complete the obstacles are placed on the floor.
    picture : Picture
        The figure, clickable (floor points, scale points).
    floor_picture : ipywidgets.Image
        The camera's view beside the floor seen from above (shown with a floor calibration).
    upload : ipywidgets.FileUpload
        Load an image file instead of a map (no truth then: no LE, RE). The picture stays
        until a map is picked again; the synthetic camera's sliders are off meanwhile.
    browser_camera : BrowserCamera
        Take a picture with the browser's camera (the student's own, wherever the kernel
        runs); it enters as an upload does. What the browser refuses is said in the status
        line, and the last picture stays.
    camera : ipywidgets.Button
        Grab one frame from camera 0 of the kernel's machine (OpenCV; a message pointing to
        the browser camera and the upload if there is none).
    detection : Detection
        The current result; :attr:`truth_px` the true obstacles when known.
    located : FloorDetection
        The detection placed on the floor (one scale without a floor calibration): what
        :meth:`workspace` gives the planner.
    level : str
        The status line's verdict: ``"ok"``, ``"warn"`` or ``"bad"`` (every obstacle found
        and none false when the truth is known; otherwise from the image DC).

    Examples
    --------
    >>> x = DetectionExplorer("map4")
    >>> x.detection.n_obstacles, x.scored.missed, x.scored.false
    (12, 0, 0)
    >>> x.noise.value = 0.15                  # a much noisier camera
    >>> x.scored.missed, bool(x.scored.le_px < 0.5)
    (0, True)
    >>> x.workspace().n_obstacles             # in metres, for the planner
    12
    """

    def __init__(self, map_name: str = "map0", settings: DetectionSettings | None = None):
        import ipywidgets as w

        settings = DetectionSettings() if settings is None else settings
        self.settings = settings
        self.paper = paper_detection_metrics()
        self._make_scene_controls(map_name)
        self._make_detector_controls(settings)
        self._make_scale_controls()
        self.floor = FloorControls()
        self.upload = w.FileUpload(accept="image/*", multiple=False, description="load image")
        self.browser_camera = BrowserCamera()
        self.browser_camera.on_frame(lambda image: self._picture(image, "browser camera"))
        self.browser_camera.on_problem(lambda headline, detail: self._say("bad", headline, detail))
        self.camera = w.Button(
            description="camera 0",
            icon="camera",
            tooltip="grab one frame from camera 0 of the kernel's machine",
        )
        self._make_figure()
        self.picture = Picture(format="jpeg")  # the figure, its clicks back to the kernel
        self.picture.on_click(self._clicked)
        self.floor_picture = w.Image(format="png", layout=w.Layout(display="none"))
        self._floor_key: tuple | None = None
        self._floor_map_key = self._floor_map = None
        self._notes: list[str] = []
        self.widget = self._layout()
        self._observe()
        self._new_scene()

    # -- building ----------------------------------------------------------------------------

    def _make_scene_controls(self, map_name: str) -> None:
        import ipywidgets as w

        cam = SceneSettings()
        style = {"description_width": "7em"}
        wide = w.Layout(width="26em")
        self.map_name = w.Dropdown(
            options=list(MAP_NAMES), value=map_name, description="map", style=style
        )

        def slider(value, lo, hi, step, label, fmt=".2f"):
            return w.FloatSlider(
                value=value,
                min=lo,
                max=hi,
                step=step,
                description=label,
                readout_format=fmt,
                style=style,
                layout=wide,
                continuous_update=False,
            )

        self.noise = slider(cam.noise_sigma, 0.0, 0.15, 0.005, "noise σ", ".3f")
        self.gradient = slider(cam.gradient, 0.0, 0.2, 0.01, "light ±")
        self.blur = slider(cam.blur_sigma_px, 0.0, 1.5, 0.05, "blur σ (px)")

    def _make_detector_controls(self, settings: DetectionSettings) -> None:
        import ipywidgets as w

        style = {"description_width": "7em"}
        wide = w.Layout(width="26em")
        self.rotations = w.Dropdown(
            options=list(ROTATION_COUNTS), value=18, style=style, description="rotations"
        )
        self._templates: dict[int, Template] = {}
        self.threshold = w.FloatSlider(
            value=settings.threshold,
            min=0.2,
            max=0.95,
            step=0.01,
            description="threshold",
            style=style,
            layout=wide,
        )
        self.bank = w.Checkbox(
            value=len(settings.gmf.scales) > 1,
            indent=False,
            description=f"bank of filters {settings.gmf.scales}",
        )
        r0 = bundled_template().radius_px
        self._default_range = (round(0.9 * r0, 1), round(BANK_COVER[1] * r0, 1))
        self.radius_method = w.ToggleButtons(
            options=[("edges", "edges"), ("area (eq. 10)", "area")],
            value=settings.radius_method,
            style={"button_width": "auto"},  # a fixed width cut "area (eq. 10)" short
            tooltips=[
                "the obstacle's edge along 64 rays (robust to a floor's grain)",
                "the support's area, r = sqrt(A / π), as the paper",
            ],
        )
        self.radius_range = w.FloatRangeSlider(
            value=self._default_range,
            min=round(0.5 * r0, 1),
            max=round(2.0 * r0, 1),
            step=0.1,
            description="radii (px)",
            style=style,
            layout=wide,
            continuous_update=False,
            readout_format=".1f",
        )  # "17.8 – 20.2" fits the readout; ".2f" was cut off

    def _make_scale_controls(self) -> None:
        import ipywidgets as w

        style = {"description_width": "7em"}
        self.scale_from = w.ToggleButtons(
            options=list(SCALE_SOURCES), style={"button_width": "auto"}
        )
        self.scale_m = w.Text(
            value="",
            placeholder="metres",
            description="known (m)",
            style=style,
            layout=w.Layout(width="14em"),
        )
        self.scale_points = w.Text(
            value="",
            description="points (px)",
            style=style,
            layout=w.Layout(width="22em"),
            placeholder="X1,Y1,X2,Y2 (or click twice)",
        )

    def _make_figure(self) -> None:
        self.figure = self._new_figure((12.0, 4.3))
        self.figure.subplots_adjust(left=0.04, right=0.97, bottom=0.1, top=0.92, wspace=0.18)
        self._ax_tpl, self._ax_scene, self._ax_plane = self.figure.subplots(
            1, 3, width_ratios=(0.45, 1, 1)
        )
        self._tpl_im = self._ax_tpl.imshow(np.zeros((2, 2)), cmap="gray", vmin=0, vmax=1)
        self._ax_tpl.set_axis_off()
        self._scene_im = self._ax_scene.imshow(np.zeros((2, 2)), cmap="gray", vmin=0, vmax=1)
        self._plane_im = self._ax_plane.imshow(
            np.zeros((2, 2)), cmap="RdBu_r", norm=plane_norm(1.0)
        )
        self._colorbar = self.figure.colorbar(
            self._plane_im, ax=self._ax_plane, shrink=0.85, label="c (clean obstacle = 1)"
        )
        self._frame_key: tuple | None = None
        (self._peaks,) = self._ax_plane.plot([], [], "k+", ms=6)
        (self._clicks,) = self._ax_scene.plot([], [], "x", color="#ff7f0e", ms=8, mew=2, zorder=5)
        self._threshold_mark = self._colorbar.ax.axhline(0.5, color="k", lw=2)
        self._patches: list = []
        self._level_line = None
        self._listeners: list = []
        self._quiet = False
        for ax in (self._ax_scene, self._ax_plane):
            ax.set_xlabel("x (px)")
            ax.set_ylabel("y (px)")

    def _layout(self):
        import ipywidgets as w

        def wrap():  # a Layout of its own per box (a shared one is one widget model)
            return w.Layout(flex_flow="row wrap", align_items="center")

        scene_box = w.VBox([self.map_name, self.noise, self.gradient, self.blur])

        # A ToggleButtons' own description sits on a line of its own: a label beside it
        # instead, right-aligned as the sliders' are.
        def label(text):
            return w.HTML(
                f'<div style="text-align: right; padding-right: 8px">{text}</div>',
                layout=w.Layout(width="7em"),
            )

        detector_box = w.VBox(
            [
                self.rotations,
                self.threshold,
                self.bank,
                self.radius_range,
                w.HBox([label("radius from"), self.radius_method], layout=wrap()),
                w.HBox([self.upload, self.camera], layout=wrap()),
                self.browser_camera,
            ]
        )
        # Rows wrap rather than squeeze: in a narrow notebook (JupyterLab's file browser open
        # at 1400 px) squeezed buttons cut their labels short.
        scale_box = w.HBox(
            [label("scale"), self.scale_from, self.scale_m, self.scale_points], layout=wrap()
        )
        return w.VBox(
            [
                w.HBox([scene_box, detector_box], layout=wrap()),
                scale_box,
                self.floor.widget,
                self.picture,
                self.status,
                self.floor_picture,
            ]
        )

    def _observe(self) -> None:
        for c in (self.noise, self.gradient, self.blur):
            c.observe(self._new_scene, names="value")
        self.map_name.observe(self._map_picked, names="value")
        self.bank.observe(self._redetect, names="value")
        self.radius_range.observe(self._redetect, names="value")
        for c in (self.scale_from, self.scale_m, self.scale_points, self.radius_method):
            c.observe(self._new_threshold, names="value")  # the filter stays: not the radii
        self.rotations.observe(self._redetect, names="value")
        self.threshold.observe(self._new_threshold, names="value")
        self.upload.observe(self._uploaded, names="value")
        self.camera.on_click(self._grab)
        self.floor.on_change(self._floor_changed)

    # -- sources -----------------------------------------------------------------------------

    def detector_settings(self) -> DetectionSettings:
        """The detector's settings with the sliders applied."""
        scales = self.settings.gmf.scales if self.bank.value else (1.0,)
        self.radius_range.disabled = not self.bank.value
        rr = tuple(self.radius_range.value)
        wide = self.bank.value and rr != self._default_range
        return dataclasses.replace(
            self.settings,
            threshold=self.threshold.value,
            radius_method=self.radius_method.value,
            radius_range_px=rr if wide else self.settings.radius_range_px,
            gmf=dataclasses.replace(self.settings.gmf, scales=scales),
        )

    def scale_kwargs(self) -> dict:
        """The scale :func:`~pbpf_lab.detection.detect` is given by the scale controls.

        A measurement not entered yet (an empty distance, fewer than two points) gives the
        paper's camera's scale, and a note the status line says; one entered wrongly raises.
        """
        src = self.scale_from.value
        if src == "obstacle diameter" and self.scale_m.value.strip():
            return {"obstacle_diameter_m": float(_number("obstacle diameter (m)", self.scale_m))}
        if src == "two points" and self.scale_m.value.strip() and self.scale_points.value.strip():
            pts = parse_points(self.scale_points.value)
            return {"metres_per_px": from_points(*pts, _number("known distance", self.scale_m))}
        if src == "obstacle diameter":
            self._notes.append("obstacle diameter: type it in metres to measure the scale")
        elif src == "two points":
            have = len([v for v in self.scale_points.value.split(",") if v.strip()]) // 2
            self._notes.append(
                f"two points: {have} of 2 given (type or click them) and "
                + ("their distance" if not self.scale_m.value.strip() else "the distance given")
                + " to measure the scale"
            )
        return {"metres_per_px": self._field_scale()}

    def _field_scale(self) -> ImageScale:
        w = self.image.shape[1]
        if not SCALE_RANGE_M_PER_PX[0] <= FIELD_WIDTH_M / w <= SCALE_RANGE_M_PER_PX[1]:
            # A frame a pixel or two wide: the detector's own refusal (smaller than the
            # template) says more than a scale out of range would.
            return ImageScale(METRES_PER_PX, "default")
        return ImageScale(
            FIELD_WIDTH_M / w,
            "default",
            f"the paper's camera's field of view, {FIELD_WIDTH_M:g} m across the frame's {w} px",
        )

    @property
    def template(self) -> Template:
        """The bundled obstacle averaged over :attr:`rotations` angles (made once per count)."""
        k = self.rotations.value
        if k not in self._templates:
            from ..maps import data_path

            self._templates[k] = make_template(
                data_path("template.png"), angles_deg=tuple(np.arange(k) * 360.0 / k)
            )
        return self._templates[k]

    def on_detection(self, callback) -> None:
        """Call ``callback(detection)`` after every new detection (a new scene, picture,
        filter or threshold): how :class:`LabApp` knows its later tabs are out of date.
        """
        self._listeners.append(callback)

    def workspace(self):
        """The obstacles found, placed on the floor (one scale without a calibration), as a
        :class:`~pbpf_lab.workspace.Workspace` in metres.
        """
        return self.located.workspace()

    @property
    def source(self) -> str:
        """``"map"`` (a bundled map through the synthetic camera) or ``"picture"``."""
        return "picture" if self.map_name.value == PICTURE else "map"

    def show_image(self, image, label: str, truth_px=None) -> None:
        """Detect in a picture (path, array or Scene) and show it; ``truth_px`` when known.

        The picture stays until a map is picked from the menu, which then names it. A picture
        the detector cannot take (smaller than the template ...) is refused with a message,
        and the last one stays.
        """
        image = load_image(image) if not hasattr(image, "image") else image.image
        if not self._show_source(image, label, truth_px):
            return
        self._quiet = True
        try:
            self.map_name.options = [(f"{label} (picture)", PICTURE), *((n, n) for n in MAP_NAMES)]
            self.map_name.value = PICTURE
        finally:
            self._quiet = False
        for c in (self.noise, self.gradient, self.blur):
            c.disabled = True  # the synthetic camera's settings: not a picture's

    def _show_source(self, image, label: str, truth_px) -> bool:
        last: tuple = (
            getattr(self, "image", None),
            getattr(self, "label", None),
            getattr(self, "truth_px", None),
        )
        self.image, self.label, self.truth_px = image, label, truth_px
        if (
            self._detect(images=True, template=self.template, headline=f"cannot detect in {label}")
            or last[0] is None
        ):
            return True
        self.image, self.label, self.truth_px = last  # the last picture and its result stay
        return False

    def _redetect(self, change=None) -> bool:
        # A new template or bank: a new filter for the same image.
        return self._detect(images=True, template=self.template)

    def _floor_changed(self) -> None:
        # A new floor calibration moves the radii searched: a new filter.
        self._redetect()

    # -- detection ---------------------------------------------------------------------------

    def _floor_for_frame(self):
        """The floor map of the current picture, or None (one scale); cached per picture
        and calibration, so a threshold does not look for the markers again.
        """
        cal, note = self.floor.calibration()
        if note:
            self._notes.append(note)
        if cal is None or not cal.calibrates_floor:
            return cal, None
        key = (id(self.image), self.floor.key())
        if key != self._floor_map_key:
            self._floor_map = cal.floor_map(self.image)
            self._floor_map_key = key
        return cal, self._floor_map

    def _calibrated_kwargs(self, fm, kept: bool) -> tuple[DetectionSettings, dict]:
        if fm is None and getattr(self, "_range_from_floor", False):
            self._show_range(self._default_range)  # the floor's range leaves with the floor
            self._range_from_floor = False
        settings = self.detector_settings()
        if fm is None:
            return settings, self.scale_kwargs()
        if not kept:  # a new filter: for the radii the floor implies
            settings = settings_for_floor(
                fm,
                dataclasses.replace(settings, radius_range_px=None),
                bundled_obstacle_radius_m(),
                fm.bounds_m(),
            )
            self._show_range(settings.radius_range_px)
            self._range_from_floor = True
        return settings, {"metres_per_px": floor_scale(fm)}

    def _show_range(self, rr) -> None:
        # The radius slider shows what the floor implies, and is not the student's meanwhile.
        self.radius_range.unobserve(self._redetect, names="value")
        try:
            lo, hi = rr
            self.radius_range.min = min(self.radius_range.min, round(lo, 1))
            self.radius_range.max = max(self.radius_range.max, round(hi, 1))
            self.radius_range.value = (round(lo, 1), round(hi, 1))
        finally:
            self.radius_range.observe(self._redetect, names="value")

    def _detect(
        self,
        images: bool,
        headline: str = "cannot detect with these settings",
        detector=None,
        **kwargs,
    ) -> bool:
        self._notes = []
        try:
            cal, fm = self._floor_for_frame()
        except PbpfLabError as exc:  # markers not found, points that fix no plane: say so
            self._notes.append(f"the floor is not calibrated: {exc}")
            cal, fm = None, None
        try:
            frame, lens = self._frame_seen(cal)
            if fm is not None and lens is not None:
                fm = fm.undistorted()
            settings, scale = self._calibrated_kwargs(fm, kept=detector is not None)
            if detector is not None:  # the last detection's filter, kept by its detector
                d = detector.detect(frame, settings=settings, **scale)
            else:
                d = detect(frame, settings=settings, **scale, **kwargs)
            h, w = d.image_shape
            floor = fm or FloorMap.from_scale(d.metres_per_px, (w, h), lens).undistorted()
            located = locate(d, floor)
        except PbpfLabError as exc:  # a bad scale, range or picture: say so, keep the last
            self._say(False, headline, str(exc))
            return False
        self.detection, self.located = d, located
        self.radius_range.disabled = not self.bank.value or fm is not None
        for c in (self.scale_from, self.scale_m, self.scale_points):
            c.disabled = fm is not None  # the floor gives the scale
        self._draw(images=images)
        return True

    def _frame_seen(self, cal) -> tuple[np.ndarray, CameraModel | None]:
        """The picture the detector sees: the lens undone when a camera file says it has
        distortion (cached per picture), and that lens (None when nothing was undone).
        """
        lens = None if cal is None or cal.camera is None else cal.camera
        if lens is None or not lens.has_distortion:
            return self.image, None
        h, w = self.image.shape[:2]
        lens = lens.for_image_size((w, h))
        key = (id(self.image), id(cal.camera))
        if getattr(self, "_seen_key", None) != key:
            self._seen, self._seen_key = lens.undistort_image(self.image), key
        return self._seen, lens

    def _clicked(self, fx: float, fy: float) -> None:
        """A click on the picture at fractions ``(fx, fy)`` of its width and height: a floor
        point, or a scale point, where it fell on the scene.
        """
        wpx, hpx = self.figure.canvas.get_width_height()
        u, v = self._ax_scene.transData.inverted().transform((fx * wpx, (1 - fy) * hpx))
        h, w = self.image.shape[:2]
        if not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
            return  # not on the scene
        undone = self.located.floor.undone
        if undone is not None:  # the scene shows the lens undone; points are as taken
            u, v = undone.distort_points([[u, v]])[0]
        if self.floor.clicking:
            self.floor.add_point(u, v)
        elif self.scale_from.value == "two points":
            vals = [p for p in self.scale_points.value.split(",") if p.strip()]
            vals = (vals if len(vals) < 4 else [])[:2] + [f"{u:.1f}", f"{v:.1f}"]
            self.scale_points.value = ",".join(vals)

    def _map_picked(self, change) -> None:
        if self._quiet or change["new"] == PICTURE:
            return
        self._quiet = True
        try:  # back to the maps: the picture leaves the menu
            self.map_name.options = list(MAP_NAMES)
            self.map_name.value = change["new"]
        finally:
            self._quiet = False
        for c in (self.noise, self.gradient, self.blur):
            c.disabled = False
        self._new_scene()

    def _new_scene(self, change=None) -> None:
        if self.source == "picture":
            return  # a disabled slider set from code: the picture stays
        m = paper_map(self.map_name.value)
        cam = dataclasses.replace(
            SceneSettings(),
            noise_sigma=self.noise.value,
            gradient=self.gradient.value,
            blur_sigma_px=self.blur.value,
        )
        scene = m.render(rng=BUNDLED_SEEDS[m.name], settings=cam)
        self._show_source(scene.image, f"{m.name} (synthetic camera)", m.truth_px)

    def _new_threshold(self, change=None) -> None:
        # The filter is the scene's: reuse it, only the peaks (or the scale) change.
        self._detect(images=False, detector=self.detection.detector)

    def _uploaded(self, change) -> None:
        files = change["new"]
        if not files:
            return
        f = files[0]
        try:
            # As a file would be read: the size checked before decoding, colour to gray.
            self.show_image(decode_image(bytes(f["content"]), f["name"]), f["name"])
        except PbpfLabError as exc:
            self._say(False, "could not use this image", str(exc))

    def _picture(self, image, label: str) -> None:
        # A camera's frame, as an upload: shown and detected, or refused with the reason.
        try:
            self.show_image(image, label)
        except PbpfLabError as exc:
            self._say(False, "could not use this picture", str(exc))

    def _grab(self, button=None) -> None:
        try:
            image = capture_frame(0)
        except PbpfLabError as exc:
            # On Binder or a JupyterHub the kernel's machine is a server: never the student's.
            self._say(
                False,
                "no camera on the kernel's machine",
                f"{exc}; use the browser camera button to take a picture with this "
                "browser's camera, or load an image file",
            )
            return
        self._picture(image, "camera 0")

    # -- drawing -----------------------------------------------------------------------------

    def _dynamic_artists(self) -> list:
        # A threshold moves only the circles, the level line, the peaks and the mark on the
        # colour bar; the three images, the colour bar, the axes and the titles (5 ms each to
        # draw; the counts are in the status line) stay in the kept background.
        marks = [*self._patches, self._peaks, self._clicks, self._threshold_mark]
        return marks + ([self._level_line] if self._level_line is not None else [])

    def _picture_artists(self) -> list:
        # A new picture of the same size redraws the three images and the colour bar (its
        # scale follows the plane) over the kept axes: 40 ms where the whole figure is 160.
        return [self._tpl_im, self._scene_im, self._plane_im, self._colorbar.ax]

    def _draw(self, images: bool = True) -> None:
        t0 = time.perf_counter()
        d = self.detection
        if images:
            self._draw_images(d)
        for p in self._patches:
            p.remove()
        self._patches = []
        # add_artist, not add_patch: the limits are the image's, and add_patch's update of
        # them (Bezier extrema of every circle) was 17 ms of a 40 ms threshold frame.
        if self.truth_px is not None:
            self._patches += [
                self._ax_scene.add_artist(Circle((x, y), r, **TRUE_STYLE))
                for x, y, r in self.truth_px
            ]
        self._patches += [
            self._ax_scene.add_artist(Circle((x, y), r, **FOUND_STYLE))
            for x, y, r in self.located.obstacles_px
        ]
        if self._level_line is not None:
            self._level_line.remove()
        self._level_line = self._ax_plane.add_collection(
            LineCollection(level_lines(d.plane, self.threshold.value), colors="k", linewidths=0.5)
        )
        self._peaks.set_data(*d.peaks.xy_px.T if len(d.peaks) else ([], []))
        self._clicks.set_data(*self._click_marks().T)
        # The page sends clicks (and shows a cross) only while one means something.
        self.picture.clickable = self.floor.clicking or (
            self.scale_from.value == "two points" and not self.scale_from.disabled
        )
        self._threshold_mark.set_ydata([self.threshold.value] * 2)
        self._show()
        self._draw_floor()
        self.seconds = time.perf_counter() - t0
        self._report()
        for callback in self._listeners:
            callback(d)

    def _click_marks(self) -> np.ndarray:
        if self.floor.clicking:
            px = self.floor.clicked_px()
            undone = self.located.floor.undone
            return px if undone is None or not len(px) else undone.undistort_points(px)
        if self.scale_from.value == "two points" and not self.scale_from.disabled:
            try:
                vals = [float(p) for p in self.scale_points.value.split(",") if p.strip()]
            except ValueError:
                vals = []
            return np.array(vals[: len(vals) // 2 * 2]).reshape(-1, 2)
        return np.zeros((0, 2))

    def _draw_floor(self) -> None:
        # The floor from above, under the picture: drawn when the obstacles or the
        # calibration change (a figure of its own, 0.2-0.3 s), hidden at one scale.
        loc = self.located
        if not loc.calibrated or loc.floor.source == "scale":
            self.floor_picture.layout.display = "none"
            return
        key = (id(loc.floor), id(self.image), loc.obstacles_m.tobytes())
        if key != self._floor_key:
            from ..figures import figure_png

            self.floor_picture.value = figure_png(loc.plot(), self.dpi)
            self._floor_key = key
        self.floor_picture.layout.display = ""

    def _draw_images(self, d) -> None:
        # The template, the scene and the plane: the background of the threshold's frames.
        tpl = d.template
        self._tpl_im.set_data(tpl.image)
        self._tpl_im.set_clim(0, max(float(tpl.image.max()), 1e-9))
        self._tpl_im.set_extent((-0.5, tpl.size_px - 0.5, tpl.size_px - 0.5, -0.5))
        self._ax_tpl.set_title(
            f"template averaged over\n{len(tpl.angles_deg)} rotation(s)", fontsize=9
        )
        undone = ", lens undone" if self.located.floor.undone is not None else ""
        self._ax_scene.set_title(
            f"{self.label}{undone}: found solid"
            + (", true dashed" if self.truth_px is not None else ""),
            fontsize=9,
        )
        self._ax_plane.set_title("correlation plane (asinh scale); threshold in black", fontsize=9)
        h, w = d.image.shape
        self._scene_im.set_data(d.image)
        lim = max(float(np.abs(d.plane).max()), 1.0)
        self._plane_im.set_data(d.plane)
        if self._plane_im.norm.vmax != lim:
            self._plane_im.set_norm(plane_norm(lim))
            self._colorbar.update_normal(self._plane_im)
            plain_plane_ticks(self._colorbar)
        for im in (self._scene_im, self._plane_im):  # the images were made 2 x 2
            im.set_extent((-0.5, w - 0.5, h - 0.5, -0.5))
        # The frame moves with the sizes (the axes' limits) and the titles; else only the
        # pictures are redrawn.
        key = (
            tpl.size_px,
            d.image.shape,
            *(ax.get_title() for ax in (self._ax_tpl, self._ax_scene, self._ax_plane)),
        )
        if key != self._frame_key:
            self._frame_key = key
            self._invalidate()
        else:
            self._invalidate_pictures()

    def _where(self) -> str:
        d, loc = self.detection, self.located
        if loc.calibrated:
            return f"calibrated: {loc.describe()}"
        return f"scale {d.metres_per_px:.5g} m/px, {d.scale.detail}"

    def _report(self) -> None:
        d, paper = self.detection, self.paper
        timing = f"detection {1e3 * d.seconds:.0f} ms, drawing {1e3 * self.seconds:.0f} ms"
        dc = f"image DC {d.dc:.3f} (paper {paper['DC_mean']:.3f})" if np.isfinite(d.dc) else ""
        notes = "".join(f"; {n}" for n in self._notes)
        timing = f"{self._where()}{notes}; {timing}"
        n = self.located.n_obstacles
        if n == 0:
            self.scored = (
                None if self.truth_px is None else score(d.obstacles_px, self.truth_px, d.plane)
            )
            self._say("bad", "no obstacle found", f"{self._nothing_found()}; {timing}")
            return
        if self.truth_px is None:
            self.scored = None
            level = "ok" if d.dc >= DC_WEAK else "warn" if d.dc >= DC_POOR else "bad"
            if level == "ok" and self._notes:
                level = "warn"
            verdict = {
                "ok": "",
                "warn": " (weak: check the circles)" if d.dc < DC_WEAK else "",
                "bad": " (poor: something outside the circles answers like an obstacle;"
                " obstacles are probably missed)",
            }[level]
            self._say(
                level,
                f"{n} obstacle(s), {dc}{verdict}",
                f"no truth to score against; {timing}",
            )
            return
        s = self.scored = score(self.located.obstacles_px, self.truth_px, d.plane)
        good = s.missed == 0 and s.false == 0
        self._say(
            ("warn" if self._notes else "ok") if good else "bad",
            f"{s.n_true - s.missed} of {s.n_true} found, {s.missed} missed, {s.false} false",
            f"LE {s.le_px:.3f} px (paper {paper['LE_px_mean']:.2f}), RE {s.re_px:.3f} px "
            f"(paper {paper['RE_px_mean']:.2f}), {dc}; {timing}",
        )

    def _nothing_found(self) -> str:
        """What was looked for, why nothing answered, and what to try: in plain words."""
        d = self.detection
        r0 = d.template.radius_px
        lo, hi = r0 * min(d.gmf.scales), r0 * max(d.gmf.scales)
        best = float(d.plane.max()) if d.plane.size else 0.0
        tips = []
        if best > 0.2:
            tips.append(f"a threshold under {best:.2f} (now {self.threshold.value:.2f})")
        tips.append(
            "a wider radius range (the bank's slider)"
            if not self.located.calibrated
            else "a check of the floor calibration"
        )
        tips.append("obstacles of the other polarity (bright on dark?)")
        return (
            f"looked for obstacles {lo:.1f}-{hi:.1f} px in radius like the template; the "
            f"strongest answer is {best:.2f} of a clean obstacle's, under the threshold "
            f"{self.threshold.value:.2f}; try {', '.join(tips)}"
        )


def _number(what: str, text_widget) -> float:
    from .. import checks

    return checks.positive(what, text_widget.value.strip())


def level_lines(plane: np.ndarray, level: float) -> list[np.ndarray]:
    """The boundaries of ``plane >= level`` as closed polylines ``(x, y)`` in px.

    The threshold's level line, traced by OpenCV on the binarised plane (0.2 ms) instead of
    matplotlib's contour (9 ms on 640 x 480): the line a slider moves must be cheap.

    Examples
    --------
    >>> c = np.zeros((9, 9)); c[3:6, 2:7] = 1.0
    >>> [line.tolist() for line in level_lines(c, 0.5)]
    [[[2, 3], [2, 5], [6, 5], [6, 3], [2, 3]]]
    """
    mask = (np.asarray(plane) >= level).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    return [np.vstack([c[:, 0], c[:1, 0]]) for c in contours if len(c) > 1]
