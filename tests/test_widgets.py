"""The walk-through's widgets, driven from code as a student's drags would drive them."""

import numpy as np
import pytest

from pbpf_lab.errors import InputError, MissionError
from pbpf_lab.field import FieldParams, field_grid
from pbpf_lab.maps import paper_map
from pbpf_lab.pbga import PBGASettings
from pbpf_lab.pbpf import PBPFSettings, plan
from pbpf_lab.rollout import Outcome, RolloutSettings, rollout
from pbpf_lab.widgets import EvolutionPlayer, FieldExplorer

M0 = paper_map("map0")


def picture_of(widget) -> bytes:
    data = bytes(widget.picture.value)
    assert widget.picture.format == "jpeg" and data.startswith(b"\xff\xd8\xff")  # a JPEG
    return data


def test_sliders_drive_the_rollout_and_the_picture():
    x = FieldExplorer.for_map("map0")
    before = picture_of(x)
    x.kr.value = 3e-4
    x.rho0.value = 0.1
    p = FieldParams(ka=x.ka.value, kr=x.kr.value, rho0_m=x.rho0.value)
    assert x.params == p
    expected = rollout(M0.workspace(), M0.start_m, M0.goal_m, p)
    np.testing.assert_array_equal(x.path.path_m, expected.path_m)
    np.testing.assert_array_equal(x.view.path_line.get_xydata(), expected.path_m)
    grid = field_grid(M0.workspace(), M0.goal_m, p)
    np.testing.assert_array_equal(x.view.values, grid.clipped())
    assert picture_of(x) != before
    assert f"{expected.length_m:.3f} m" in x.status.value


def test_the_trap_is_shown_and_a_via_point_gets_out():
    x = FieldExplorer.for_map("map0")
    assert x.path.outcome is Outcome.STUCK  # the U of map0 catches the paper's field
    assert x.view._trap.get_visible() and "stuck" in x.status.value
    assert np.allclose(x.view._trap.center, x.path.path_m[-1])
    stuck = x.path
    x.via_x.value, x.via_y.value = 0.98, 0.37
    assert x.path is stuck  # unticked: moving it redraws nothing
    x.via.value = True
    assert x.path.reached and not x.view._trap.get_visible()
    np.testing.assert_array_equal(x.via_points_m, [[0.98, 0.37]])
    assert x.path.length_m >= x.optimal.length_m  # never shorter than the optimum
    assert "x the optimum" in x.status.value


def test_escape_and_components():
    x = FieldExplorer.for_map("map5", settings=RolloutSettings(max_steps=3000))
    x.escape.value = True
    assert x.rollout_settings().max_virtual == 30
    assert x.path.n_steps <= 3000 and len(x.path.virtual_obstacles_m) > 0
    x.component.value = "repulsive"
    g = x.grid
    np.testing.assert_array_equal(x.view.values, np.minimum(g.repulsive, g.attractive.max()))
    x.component.value = "attractive"
    np.testing.assert_array_equal(x.view.values, g.attractive)


def test_a_start_inside_an_obstacle_is_refused():
    x, y, r = M0.workspace().obstacles_m[0]
    with pytest.raises(MissionError):
        FieldExplorer(M0.workspace(), (x, y), M0.goal_m)


@pytest.fixture(scope="module")
def recorded():
    m = paper_map("map3")
    small = PBPFSettings(ga=PBGASettings(population=8, generations=5))
    return plan(m.workspace(), m.start_m, m.goal_m, small, rng=2)


def test_player_shows_each_generation(recorded):
    e = EvolutionPlayer(recorded)
    assert e.generation.max == e.play.max == len(recorded.history) - 1
    for k in (e.generation.max, 1, 0):
        e.play.value = k  # the Play button moves the slider
        g = recorded.history[k]
        assert e.generation.value == k and e.shown is g
        np.testing.assert_array_equal(e.path_line.get_xydata(), g.detail.path_m)
        names = list(recorded.genes)
        ratio = g.genes[:, names.index("kr")] / g.genes[:, names.index("ka")]
        np.testing.assert_allclose(e._pop.get_offsets()[:, 0], ratio)
        assert e._cursor.get_xdata()[0] == g.index
        assert f"generation {g.index}" in e.status.value
    picture_of(e)


def test_player_needs_a_recorded_plan():
    m = paper_map("map3")
    p = plan(
        m.workspace(),
        m.start_m,
        m.goal_m,
        PBPFSettings(ga=PBGASettings(population=4, generations=1)),
        rng=0,
        record=False,
    )
    with pytest.raises(InputError, match="record=True"):
        EvolutionPlayer(p)


def test_widgets_display_as_their_layout():
    bundle = FieldExplorer.for_map("map2")._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle


# --- the vision stage ---------------------------------------------------------------------


def test_detection_explorer_at_the_defaults_sees_the_bundled_image():
    from pbpf_lab.detection import detect
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map4")
    alone = detect(paper_map("map4").image_path)  # the bundled PNG of the same render

    # Row by row in x order: two peaks of one strength may come in either order.
    def rows(d):
        return d.obstacles_px[np.argsort(d.obstacles_px[:, 0])]

    np.testing.assert_allclose(rows(x.detection), rows(alone), atol=0.05)
    assert (x.scored.missed, x.scored.false) == (0, 0)
    np.testing.assert_array_equal(x._plane_im.get_array(), x.detection.plane)
    assert len(x._patches) == 2 * 12  # true (dashed) and found (solid)
    assert "12 of 12 found" in x.status.value and "paper 2.27" in x.status.value


def test_detection_explorer_threshold_reuses_the_filter_and_noise_redesigns_it():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map1")
    gmf, image, n = x.detection.gmf, x.image, x.detection.n_obstacles
    x.threshold.value = 0.95
    assert x.detection.gmf is gmf and x.image is image
    assert x.detection.n_obstacles <= n and np.all(x.detection.peaks.values > 0.95)
    x.threshold.value = 0.5
    x.noise.value = 0.1
    assert x.detection.gmf is not gmf and np.std(x.image - image) > 0.05
    assert x.scored.missed == 0
    x.bank.value = False
    assert x.detector_settings().gmf.scales == (1.0,)


def test_detection_explorer_radius_range_and_scale_from_the_picture():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map4")
    assert x.detection.gmf.scales == (0.92, 1.0)  # the first range: the default bank
    x.radius_range.value = (15.0, 32.0)
    assert len(x.detection.gmf.scales) > 5 and x.scored.missed == x.scored.false == 0
    gmf = x.detection.gmf
    x.scale_from.value = "obstacle diameter"  # nothing typed: nothing measured
    assert x.detection.metres_per_px == 1.74 / 640 and x.level == "warn"
    assert "obstacle diameter: type it" in x.status.value
    x.scale_m.value = "0.108"
    radii = x.detection.obstacles_px[:, 2]
    assert x.detection.gmf is gmf  # a scale is no new filter
    assert x.detection.metres_per_px == pytest.approx(0.108 / (2 * np.median(radii)))
    assert "known diameter, 0.108 m" in x.status.value
    x.scale_from.value = "two points"  # no points yet: the default, said
    assert x.detection.metres_per_px == 1.74 / 640 and "two points: 0 of 2 given" in x.status.value
    x.scale_points.value = "0,0,300,400"
    assert x.detection.metres_per_px == pytest.approx(0.108 / 500)
    x.scale_points.value = "5,5,5,5"  # refused, the last result kept
    assert x.level == "bad" and "same point" in x.status.value
    assert x.detection.metres_per_px == pytest.approx(0.108 / 500)
    x.scale_m.value = "far"
    assert x.level == "bad" and "known distance must be a number" in x.status.value
    x.scale_from.value = "paper's camera"
    assert x.level == "ok" and "the paper&#x27;s camera" in x.status.value
    x.bank.value = False
    assert x.detection.gmf.scales == (1.0,) and x.radius_range.disabled


def test_detection_explorer_measures_radii_at_the_edges_or_by_the_area():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map2")
    gmf, edges = x.detection.gmf, x.detection.obstacles_px[:, 2].copy()
    assert x.radius_method.value == "edges" and np.all(x.detection.radii.edge_rays > 0)
    x.radius_method.value = "area"
    assert x.detection.gmf is gmf  # the same filter, other radii
    area = x.detection.obstacles_px[:, 2]
    np.testing.assert_array_equal(area, x.detection.radii.area_radius_px)
    assert not np.array_equal(area, edges) and np.abs(area - edges).max() < 0.5
    assert x.scored.re_px < 0.2 and x.level == "ok"


def test_detection_explorer_loads_an_image_and_reports_a_bad_one(monkeypatch):
    import datetime

    import cv2

    NOW = datetime.datetime.now(datetime.timezone.utc)

    from pbpf_lab.errors import CameraError
    from pbpf_lab.widgets import DetectionExplorer
    from pbpf_lab.widgets import detection as module

    x = DetectionExplorer("map0")
    png = cv2.imencode(".png", cv2.imread(str(paper_map("map2").image_path)))[1].tobytes()
    x.upload.value = (
        {
            "name": "mine.png",
            "type": "image/png",
            "size": len(png),
            "content": memoryview(png),
            "last_modified": NOW,
        },
    )
    assert x.label == "mine.png" and x.truth_px is None and x.scored is None
    assert x.detection.n_obstacles == 12 and "12 obstacle(s)" in x.status.value
    x.upload.value = (
        {
            "name": "junk.png",
            "type": "image/png",
            "size": 12,
            "content": memoryview(b"not an image"),
            "last_modified": NOW,
        },
    )
    assert "could not use this image" in x.status.value and x.label == "mine.png"
    huge = png[:16] + (10**5).to_bytes(4, "big") * 2 + png[24:]  # a header of 1e10 px
    x.upload.value = (
        {
            "name": "huge.png",
            "type": "image/png",
            "size": len(huge),
            "content": memoryview(huge),
            "last_modified": NOW,
        },
    )
    assert "too large" in x.status.value and x.label == "mine.png"

    def no_camera(device):
        raise CameraError(f"no camera at {device!r}: OpenCV could not open it")

    monkeypatch.setattr(module, "capture_frame", no_camera)
    x.camera.click()
    assert "no camera at 0" in x.status.value and x.label == "mine.png"
    monkeypatch.setattr(module, "capture_frame", lambda device: x.image * 0.5 + 0.2)
    x.camera.click()
    assert x.label == "camera 0" and x.detection.n_obstacles == 12


def _upload(x, name, data):
    import datetime

    x.upload.value = (
        {
            "name": name,
            "type": "image/png",
            "size": len(data),
            "content": memoryview(data),
            "last_modified": datetime.datetime.now(datetime.timezone.utc),
        },
    )


def test_an_upload_stays_until_a_map_is_picked():
    import cv2

    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map0")
    png = cv2.imencode(".png", cv2.imread(str(paper_map("map2").image_path)))[1].tobytes()
    _upload(x, "mine.png", png)
    shown = x.image
    assert x.source == "picture" and x.map_name.label == "mine.png (picture)"
    assert all(c.disabled for c in (x.noise, x.gradient, x.blur))
    x.noise.value = 0.1  # a synthetic camera's slider, set from code
    assert x.image is shown and x.label == "mine.png"
    x.threshold.value = 0.6  # the detector still works on the picture
    assert x.image is shown and x.detection.n_obstacles == 12
    x.map_name.value = "map3"  # picking a map brings the camera back
    assert x.source == "map" and x.truth_px is not None and x.label.startswith("map3")
    assert "picture" not in x.map_name.options and not x.noise.disabled
    assert np.std(x.image - paper_map("map3").scene().image) > 0.05  # noise 0.1 applies


@pytest.mark.parametrize("rotations, threshold, level", [(18, 0.5, "ok"), (1, 0.76, "bad")])
def test_the_status_colour_follows_the_truth(rotations, threshold, level):
    from pbpf_lab.widgets import DetectionExplorer
    from pbpf_lab.widgets._base import LEVEL_COLOURS

    x = DetectionExplorer("map0")
    x.rotations.value, x.threshold.value = rotations, threshold
    assert x.level == level and LEVEL_COLOURS[level] in x.status.value
    assert (x.scored.missed > 0) == (level == "bad")


def test_without_truth_the_status_colour_follows_the_image_dc():
    import cv2

    from pbpf_lab.widgets import DetectionExplorer
    from pbpf_lab.widgets.detection import DC_POOR, DC_WEAK

    x = DetectionExplorer("map0")
    _upload(x, "map0.png", paper_map("map0").image_path.read_bytes())
    assert x.truth_px is None and x.detection.dc >= DC_WEAK and x.level == "ok"
    x.rotations.value, x.threshold.value = 1, 0.76  # half of map0 missed (seen with truth)
    assert x.detection.dc < DC_POOR and x.level == "bad" and "probably missed" in x.status.value
    flat = cv2.imencode(".png", np.full((120, 160), 128, np.uint8))[1].tobytes()
    _upload(x, "flat.png", flat)  # an empty floor: nothing to find
    assert x.detection.n_obstacles == 0 and x.level == "bad"
    assert "no obstacle" in x.status.value


@pytest.mark.parametrize("make", ["field", "detection", "evolution"])
def test_a_blitted_frame_is_the_full_draw(make, recorded):
    # The kept background plus the redrawn artists must give the picture a full draw gives.
    from pbpf_lab.widgets import DetectionExplorer

    x, control, values = {
        "field": lambda: (x := FieldExplorer.for_map("map3"), x.kr, (2e-5, 1e-5)),
        "detection": lambda: (x := DetectionExplorer("map1"), x.threshold, (0.8, 0.5)),
        "evolution": lambda: (x := EvolutionPlayer(recorded), x.generation, (3, 1)),
    }[make]()
    control.value = values[0]  # a frame from the cache
    blitted = x._render().copy()
    assert x._background is not None
    x._invalidate()
    full = x._render().copy()
    differ = np.any(blitted != full, axis=-1).mean()
    assert differ < 0.001, differ
    control.value = values[1]
    assert not np.array_equal(x._render(), full)
    if make == "detection":  # a new scene must not blit onto the old one
        x.noise.value = 0.06
        blitted = x._render().copy()
        x._invalidate()
        assert np.any(blitted != x._render(), axis=-1).mean() < 0.001


def test_averaging_the_template_over_rotations_is_what_makes_it_accurate():
    from pbpf_lab.widgets import DetectionExplorer

    x = DetectionExplorer("map3")
    le18, dc18 = x.scored.le_px, x.detection.dc
    x.rotations.value = 1  # the marking, unaveraged, pulls every peak
    assert x.template.angles_deg == (0.0,) and x.detection.template is x.template
    assert x.scored.le_px > 3 * le18 and x.detection.dc < dc18
    np.testing.assert_array_equal(x._tpl_im.get_array(), x.template.image)


# --- the whole lab ------------------------------------------------------------------------


def test_the_lab_plans_on_what_the_camera_found():
    from pbpf_lab.widgets import LabApp

    app = LabApp("map4", planner=PBPFSettings(ga=PBGASettings(population=6, generations=3)))
    assert app.field is None  # built when its tab opens
    app.tabs.selected_index = 1
    detected = app.detection.detection.workspace()
    np.testing.assert_array_equal(app.field.workspace.obstacles_m, detected.obstacles_m)
    assert app.field.start_m == paper_map("map4").start_m
    first = app.field
    app.tabs.selected_index = 0
    app.detection.noise.value = 0.08  # a new detection ...
    app.tabs.selected_index = 1  # ... makes a new field
    assert app.field is not first
    np.testing.assert_array_equal(
        app.field.workspace.obstacles_m, app.detection.detection.workspace().obstacles_m
    )
    p = app.run_planner()
    assert p.reached and app.player.plan is p and app.seed == 1
    assert app.player.generation.value == len(p.history) - 1
    np.testing.assert_array_equal(p.workspace.obstacles_m, app.field.workspace.obstacles_m)
    # The fourth tab: the plan in 3D, a robot executing its commands with wheel noise.
    assert app.viewer3d.plan is p and app.trajectory is not None
    np.testing.assert_allclose(app.trajectory.path_m[-1], p.path_m[-1])
    assert 0 < app.trajectory.final_error_m < 0.2  # noisy, open-loop: drifts
    frame, note = app._view3d_box.children
    assert "srcdoc" in frame.value and "mm from the goal" in note.value


def test_the_later_tabs_say_when_their_plan_is_out_of_date():
    from pbpf_lab.widgets import LabApp

    app = LabApp("map4", planner=PBPFSettings(ga=PBGASettings(population=6, generations=3)))
    assert "Press <b>plan (PBPF)</b>" in app._view3d_box.children[0].value  # before a plan
    assert not app.stale
    app.run_planner()
    assert not app.stale and all(n.value == "" for n in app._stale_notes)
    app.goal.value = "0.5,0.6"
    assert app.stale and all("the goal changed" in n.value for n in app._stale_notes)
    app.run_planner()
    assert not app.stale and app.plan.goal_m == (0.5, 0.6)
    app.detection.threshold.value = 0.9  # new obstacles, same mission
    assert app.stale and "the obstacles changed" in app._stale_notes[1].value
    app.detection.threshold.value = 0.5
    assert app.stale  # a new detection, even if alike
    app.run_planner()
    assert not app.stale


def test_importing_the_widgets_leaves_meshcat_for_the_3d_tab():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", "import sys, pbpf_lab.widgets; print('meshcat' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_the_lab_says_why_a_mission_is_refused():
    from pbpf_lab.widgets import LabApp

    app = LabApp("map0")
    app.tabs.selected_index = 1
    good = app._field_2d.children
    x, y, _ = app.detection.detection.workspace().obstacles_m[0]
    app.start.value = f"{x},{y}"  # inside an obstacle
    assert "valid mission" in app.message.value
    assert app._field_2d.children == good  # the last good field stays
    assert app.run_planner() is None and "cannot plan" in app.message.value
    app.goal.value = "nowhere"
    assert "goal" in app.message.value
    built = []
    app._build_field = (lambda build: lambda: (built.append(1), build()))(app._build_field)
    app.detection.map_name.value = "map2"  # a map brings its mission back
    assert app.message.value == "" and app.field.start_m == paper_map("map2").start_m
    assert len(built) == 1  # rebuilt once, not per field
    app.tabs.selected_index = 0  # said whichever tab is open
    app.goal.value = "0.3,far"
    assert "mission cannot be used" in app.message.value and "goal" in app.message.value
