"""The detection explorer on a real lab's camera: its floor calibrated by four clicks or by
printed markers, a camera file, the scale it applies by default, what it says when nothing is
found, and the correlation plane's colour scale."""

import datetime
import json

import cv2
import numpy as np
import pytest
from matplotlib.colors import AsinhNorm
from test_floor import tilted

from pbpf_lab.camera import CameraModel
from pbpf_lab.floor_detection import bundled_obstacle_radius_m
from pbpf_lab.maps import paper_map
from pbpf_lab.markers import MarkerLayout, paint_marker
from pbpf_lab.scene import SceneSettings, synthesize_scene

R_M = bundled_obstacle_radius_m()
OBSTACLES_M = np.array([[0.2, 0.17, R_M], [0.55, 0.2, R_M], [0.42, 0.42, R_M]])
SIZE_M = (0.8, 0.6)


def tilted_picture(markers=None, k1=0.0):
    """A 320 x 240 picture of three bundled obstacles on the carpet, from a camera pitched 15°
    (44° across, 1.4 m away: the frame's near and far sides see the obstacles 13-17 px in
    radius)."""
    truth = tilted(15, k1=k1, distance=1.4, f=400.0)
    s = 0.001
    flat = SceneSettings(noise_sigma=0.0, blur_sigma_px=0.0, gradient=0.0)
    drawing = synthesize_scene(
        OBSTACLES_M / s + [100, 100, 0], (800, 900), rng=1, settings=flat
    ).image
    refl = np.array(drawing)
    if markers is not None:
        for i in markers.centres_m:
            paint_marker(refl, markers, i, s, (-0.1, -0.1))
    frame = truth.render_floor(refl, s, origin_m=(-0.1, -0.1), fill=0.62)
    frame = cv2.GaussianBlur(frame, (0, 0), 0.7)
    frame = frame + np.random.default_rng(2).normal(0, 0.01, frame.shape)
    return np.clip(frame, 0, 1).astype(np.float32), truth


def click(x, u, v):
    """A click at frame pixel (u, v), as the page sends it: fractions of the picture."""
    wpx, hpx = x.figure.canvas.get_width_height()
    dx, dy = x._ax_scene.transData.transform((u, v))
    x.picture.receive({"type": "click", "x": dx / wpx, "y": 1 - dy / hpx})


def on_floor_error(located) -> float:
    got = located.obstacles_m[np.argsort(located.obstacles_m[:, 0])]
    return float(np.abs(got - OBSTACLES_M[np.argsort(OBSTACLES_M[:, 0])]).max())


def test_four_clicks_and_a_rectangle_put_the_obstacles_on_the_floor():
    from pbpf_lab.widgets import DetectionExplorer

    frame, truth = tilted_picture()
    x = DetectionExplorer("map0")
    x.show_image(frame, "tilted.png")
    one_scale = x.located
    assert not one_scale.calibrated and x.floor_picture.layout.display == "none"
    assert not x.picture.clickable  # a click means nothing yet
    x.floor.mode.value = "clicked points"
    assert x.picture.clickable
    corners = truth.to_pixels([[0, 0], [SIZE_M[0], 0], [*SIZE_M], [0, SIZE_M[1]]])
    for u, v in corners[:3]:
        click(x, u, v)
    assert not x.located.calibrated and x.level == "warn"
    assert "3 of 4 clicked; click the lower left corner next" in x.status.value
    click(x, *corners[3])
    assert "give the floor position" in x.status.value  # no rectangle typed yet: no floor
    x.floor.size.value = "0.8,0.6"
    loc = x.located
    assert loc.calibrated and loc.floor.source == "clicked points" and loc.n_obstacles == 3
    assert on_floor_error(loc) < 0.004  # clicks to a tenth of a pixel
    assert "calibrated: clicked points" in x.status.value and x.level == "ok"
    # The detector looked for the radii the calibration implies, shown on the slider.
    lo, hi = loc.floor.radius_range_px(R_M, loc.bounds_m)
    assert x.radius_range.value == (round(lo, 1), round(hi, 1)) and x.radius_range.disabled
    assert x.scale_from.disabled
    assert x.floor_picture.layout.display == "" and x.floor_picture.value[:4] == b"\x89PNG"
    # One scale for the frame puts them centimetres off.
    assert on_floor_error(one_scale) > 0.02
    np.testing.assert_array_equal(x.workspace().obstacles_m, loc.obstacles_m)
    # Clicked points are drawn where they were clicked.
    np.testing.assert_allclose(np.column_stack(x._clicks.get_data()), corners, atol=0.06)
    x.floor.clear.click()
    assert not x.located.calibrated and not x.scale_from.disabled
    assert x.radius_range.value == x._default_range and not x.radius_range.disabled


def test_clicks_outside_the_scene_or_nonsense_are_ignored():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map0")
    x.floor.mode.value = "clicked points"
    x.picture.receive({"type": "click", "x": 0.01, "y": 0.5})  # on the template's panel
    x.picture.receive({"type": "click", "x": float("nan"), "y": 0.5})
    x.picture.receive({"type": "hover"})
    assert x.floor.points.value == ""


def test_two_clicks_give_the_two_scale_points():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map0")
    x.scale_from.value = "two points"
    click(x, 100, 200)
    click(x, 400, 200)
    assert x.scale_points.value == "100.0,200.0,400.0,200.0"
    assert x.detection.metres_per_px == 1.74 / 640  # no distance typed: nothing applied
    x.scale_m.value = "0.9"
    assert x.detection.metres_per_px == pytest.approx(0.9 / 300)
    click(x, 10, 10)  # a third click starts a new pair
    assert x.scale_points.value == "10.0,10.0"


def test_printed_markers_calibrate_every_picture_and_are_no_obstacles():
    from pbpf_lab.widgets import DetectionExplorer

    layout = MarkerLayout.at_corners(*SIZE_M, side_m=0.09)  # 20-24 px across
    frame, truth = tilted_picture(layout)
    x = DetectionExplorer("map0")
    x.show_image(frame, "markers.png")
    x.floor.mode.value = "markers"
    assert "type the rectangle" in x.status.value and not x.located.calibrated
    x.floor.marker_side.value = "0.09"
    x.floor.size.value = "0.8,0.6"
    loc = x.located
    assert loc.floor.source == "markers" and len(loc.floor.marker_quads_px) == 4
    assert loc.n_obstacles == 3 and on_floor_error(loc) < 0.004
    x.floor.size.value = "0.8"  # a size that is none: said, one scale meanwhile
    assert "floor bounds must be W,H" in x.status.value


def _upload(widget, name, data):
    widget.value = (
        {
            "name": name,
            "type": "application/json",
            "size": len(data),
            "content": memoryview(data),
            "last_modified": datetime.datetime.now(datetime.timezone.utc),
        },
    )


def test_a_camera_file_undoes_the_lens():
    from pbpf_lab.widgets import DetectionExplorer

    frame, truth = tilted_picture(k1=-0.3)
    x = DetectionExplorer("map0")
    x.show_image(frame, "barrel.png")
    x.floor.mode.value = "clicked points"
    x.floor.size.value = "0.8,0.6"
    for u, v in truth.to_pixels([[0, 0], [0.8, 0], [0.8, 0.6], [0, 0.6]]):
        click(x, u, v)
    without = on_floor_error(x.located)
    _upload(x.floor.camera_file, "bad.json", b"{not json")
    assert "camera file bad.json is not JSON" in x.status.value
    lens = truth.camera.to_dict()
    _upload(x.floor.camera_file, "camera.json", json.dumps(lens).encode())
    assert isinstance(x.floor.camera, CameraModel) and "k1 = -0.3000" in x.status.value
    assert on_floor_error(x.located) < 0.005 < without


def test_the_lab_plans_on_the_floor():
    from pbpf_lab.pbga import PBGASettings
    from pbpf_lab.pbpf import PBPFSettings
    from pbpf_lab.widgets import LabApp

    frame, truth = tilted_picture()
    app = LabApp("map0", planner=PBPFSettings(ga=PBGASettings(population=4, generations=1)))
    x = app.detection
    x.show_image(frame, "tilted.png")
    x.floor.mode.value = "clicked points"
    x.floor.size.value = "0.8,0.6"
    for u, v in truth.to_pixels([[0, 0], [0.8, 0], [0.8, 0.6], [0, 0.6]]):
        click(x, u, v)
    app.start.value, app.goal.value = "0.05,0.05", "0.7,0.5"
    app.tabs.selected_index = 1
    np.testing.assert_array_equal(app.field.workspace.obstacles_m, x.located.obstacles_m)
    assert app.field.workspace.width_m == x.located.bounds_m[0]


def test_the_default_scale_is_the_paper_cameras_field_of_view_at_any_resolution():
    from pbpf_lab.widgets import DetectionExplorer

    big = cv2.resize(paper_map("map0").scene().image, (1280, 960), interpolation=cv2.INTER_CUBIC)
    x = DetectionExplorer("map0")
    assert x.detection.metres_per_px == 1.74 / 640
    x.show_image(big, "big.png")
    assert x.detection.metres_per_px == pytest.approx(1.74 / 1280)
    assert "1.74 m across the frame&#x27;s 1280 px" in x.status.value


def test_nothing_found_says_what_was_looked_for_and_what_to_try():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map0")
    x.show_image(np.full((240, 320), 0.6, np.float32), "empty floor")
    text = x.status.value
    assert x.level == "bad" and "no obstacle found" in text
    assert "looked for obstacles 18.2-19.8 px in radius" in text and "try" in text
    x.map_name.value = "map0"
    x.threshold.value = 0.95
    x.rotations.value = 1  # with truth: the same plain words
    if x.located.n_obstacles == 0:
        assert "looked for obstacles" in x.status.value


def test_the_plane_shows_the_floor_and_the_sidelobes_and_marks_the_threshold():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map0")
    norm = x._plane_im.norm
    assert isinstance(norm, AsinhNorm) and norm.vmin == -norm.vmax
    plane = x.detection.plane
    # The floor's answer (its middle half) spans a visible part of the colours: on the linear
    # scale it had (±|c|max) it spanned under 3 % of them.
    q = np.percentile(plane, [25, 75])
    linear = (q[1] - q[0]) / (2 * np.abs(plane).max())
    assert linear < 0.015 and norm(q[1]) - norm(q[0]) > 5 * linear
    x.threshold.value = 0.7
    assert list(x._threshold_mark.get_ydata()) == [0.7, 0.7]
