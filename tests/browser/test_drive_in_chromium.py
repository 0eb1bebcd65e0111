"""The app's drive tab in Chromium: the robot's measured pose and trail over the camera's
picture and in the 3D view while it drives, and the stop button stopping it.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from ._lab_driver import app_tab as tab
from ._lab_driver import canvas_picture, is_a_scene, open_app

ROBOT = """el => { const v = el.pbpfViewer;
  const robot = v.scene_tree.find(['meshcat', 'pbpf', 'robot']).object;
  const trail = v.scene_tree.find(['meshcat', 'pbpf', 'path', '<object>']).object;
  return {meta: el.pbpfMeta, xy: [robot.matrix.elements[12], robot.matrix.elements[13]],
          trail: trail && trail.geometry ? trail.geometry.attributes.position.count : 0};
}"""


@pytest.fixture(scope="module")
def page(app, browser):
    page = open_app(browser.new_page(viewport={"width": 1400, "height": 1100}), app)
    yield page
    page.close()


def _picture(panel) -> np.ndarray:
    # The camera's picture as the page shows it.
    png = panel.locator("img").first.screenshot()
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def test_the_robot_drives_in_the_page_and_stops_on_the_button(page, shots):
    panel = tab(page, "5 · drive")
    panel.locator("img").first.wait_for(state="visible")
    assert "Press drive" in panel.inner_text()
    first = panel.locator("img").first.get_attribute("src")
    panel.locator("button:has-text('drive')").click()
    view = panel.locator(".pbpf-scene-view[data-frame]")
    view.wait_for(timeout=120_000)
    page.wait_for_function(
        "el => el.pbpfMeta && el.pbpfMeta.poses >= 8",
        arg=view.element_handle(),
        timeout=120_000,
    )
    assert "driving" in panel.inner_text()
    # Stopped at once (a loaded machine must not let the drive end first), then looked at.
    panel.locator("button:has-text('stop')").click()
    page.wait_for_function("() => document.body.innerText.includes('stop pressed')", timeout=60_000)
    text = panel.inner_text()
    assert "stopped (stop pressed)" in text and "measured vs true" in text
    seen = view.evaluate(ROBOT)
    page.wait_for_timeout(1500)
    assert view.evaluate(ROBOT)["meta"]["poses"] == seen["meta"]["poses"]  # it stays
    # The 3D robot stands where the camera measured it (scene x = x_m, scene y = -y_m) and
    # its trail is a ribbon; the picture is a new frame with the trail drawn.
    assert seen["meta"]["poses"] >= 8
    assert seen["xy"] == pytest.approx([seen["meta"]["x_m"], -seen["meta"]["y_m"]], abs=1e-6)
    assert seen["trail"] > 0
    assert panel.locator("img").first.get_attribute("src") != first
    img = _picture(panel)
    blue = (img[..., 0] > 150) & (img[..., 1] < 140) & (img[..., 2] < 80)
    assert blue.sum() > 30  # the trail, in the path's blue
    page.screenshot(path=str(shots / "app_drive_tab.png"))
    scene = canvas_picture(panel, page)
    cv2.imwrite(str(shots / "app_drive_3d.png"), scene)
    assert is_a_scene(scene)


def test_no_console_errors(page):
    assert page.console.errors == [], "\n".join(page.console.errors)
