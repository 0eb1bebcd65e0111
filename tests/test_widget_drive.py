"""The drive tab (pbpf_lab.widgets.drive): in the kernel; tests/browser sees it in Chromium."""

import cv2
import numpy as np

from pbpf_lab.widgets import LabApp
from pbpf_lab.widgets.drive import DriveView


def test_drive_view_draws_the_trail_and_reaches_the_goal():
    view = DriveView("map4", realtime=False)
    first = view.picture.value
    r = view.run()
    assert r.reached and len(view.trail) == len(r.poses_m) > 10
    assert "reached" in view.status.value and "measured vs true" in view.status.value
    img = cv2.imdecode(np.frombuffer(view.picture.value, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[:2] == (480 * 4 // 4, 640) and view.picture.value != first
    # The trail is drawn in the path's blue where the robot went.
    x, y = (np.array(view.trail[len(view.trail) // 2][:2]) / view.detection.metres_per_px).round()
    patch = img[int(y) - 3 : int(y) + 4, int(x) - 3 : int(x) + 4].reshape(-1, 3)
    assert any(b > 150 and r_ < 80 for b, g, r_ in patch)
    assert view.scene3d.frames > 0 and view.scene3d._frame["meta"]["poses"] == len(view.trail)


def test_stop_button_stops_the_robot_in_its_thread():
    view = DriveView("map4", realtime=True, view3d=False)
    view.start()
    for _ in range(400):
        if len(view.trail) > 3:
            break
        view.join(0.05)
    view.stop_button.click()
    view.join(30)
    assert view.result.stop.value == "stop pressed"
    assert view.result.sent[-1] == "S" and "stop pressed" in view.status.value
    assert not view.drive_button.disabled and view.stop_button.disabled


def test_lab_app_has_a_drive_tab_on_the_typed_mission():
    app = LabApp("map4")
    app.tabs.selected_index = 4
    assert app.drive is not None and app.drive.goal_m == app.mission()[1]
    kept = app.drive
    app.tabs.selected_index = 0
    app.tabs.selected_index = 4
    assert app.drive is kept  # the same mission: the same view
