"""The detection explorer as a student meets it in JupyterLab at 1400 px with the file browser
open, in Chromium: controls whose labels are not cut short, a scale nobody typed not applied,
a correlation plane that is not white, and the floor calibrated by four clicks on the picture.

The notebook is written here: it shows a tilted camera's picture of bundled map0 and prints
where the floor's corners fall on the figure (fractions of its width and height), so the test
clicks where a student would.
"""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest

from ._lab_driver import Console, open_notebook, run_all

NOTEBOOK = "detection_check.ipynb"

SETUP = """\
import json
import cv2
import numpy as np
from pbpf_lab.camera import CameraModel
from pbpf_lab.floor import FloorMap
from pbpf_lab.maps import paper_map
from pbpf_lab.widgets import DetectionExplorer

# Bundled map0 (1.74 x 1.305 m) seen by a 640 x 480 camera pitched 12 degrees, 1.95 m away.
cam = CameraModel([[640.0, 0, 319.5], [0, 640.0, 239.5], [0, 0, 1]], [0] * 5, (640, 480))
r = cv2.Rodrigues(np.array([np.deg2rad(12.0), 0.0, 0.0]))[0]
centre = np.array([0.87, 0.6525, 0.0]) - 1.95 * (r.T @ [0, 0, 1.0])
truth = FloorMap.from_pose(cam, cv2.Rodrigues(r)[0], -r @ centre)
floor = np.pad(paper_map("map0").scene().image, 40, mode="edge")
tilted = truth.render_floor(floor, 1.74 / 640, origin_m=(-40 * 1.74 / 640,) * 2, fill=0.62)
corners_px = truth.to_pixels([[0, 0], [1.74, 0], [1.74, 1.305], [0, 1.305]])
x = DetectionExplorer("map0")
x.show_image(tilted, "tilted camera")
x
"""

WHERE = """\
def figure_fractions(px):
    w, h = x.figure.canvas.get_width_height()
    d = x._ax_scene.transData.transform(px)
    return [[float(a / w), float(1 - b / h)] for a, b in d]

plane = x._ax_plane.get_position()
print("WHERE", json.dumps({
    "corners": figure_fractions(corners_px),
    "plane": [plane.x0, 1 - plane.y1, plane.x1, 1 - plane.y0],
}))
"""


def _notebook(cells) -> str:
    return json.dumps(
        {
            "cells": [
                {
                    "id": f"cell-{k}",
                    "cell_type": "code",
                    "metadata": {},
                    "source": src,
                    "outputs": [],
                    "execution_count": None,
                }
                for k, src in enumerate(cells)
            ],
            "metadata": {
                "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
                "language_info": {"name": "python"},
            },
            "nbformat": 4,
            "nbformat_minor": 5,
        }
    )


@pytest.fixture(scope="module")
def explorer(lab, browser, shots):
    (lab.folder / NOTEBOOK).write_text(_notebook([SETUP, WHERE]))
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.console = Console(page)
    open_notebook(page, lab, NOTEBOOK)
    run_all(page)
    text = page.locator(".jp-CodeCell").nth(1).locator(".jp-OutputArea").inner_text()
    page.where = json.loads(re.search(r"WHERE (\{.*\})", text).group(1))
    page.cell = page.locator(".jp-CodeCell").first
    page.picture = page.cell.locator("img.pbpf-picture")
    page.picture.wait_for(state="visible")
    yield page
    page.close()
    lab.shutdown_kernels()


def _status(page) -> str:
    return page.cell.locator(".widget-html-content").filter(has_text="·").last.inner_text()


def _wait_status(page, text: str, timeout_ms: float = 60_000) -> None:
    page.wait_for_function(
        "([cell, t]) => [...cell.querySelectorAll('.widget-html-content')]"
        ".some(e => e.innerText.includes(t))",
        arg=[page.cell.element_handle(), text],
        timeout=timeout_ms,
    )


def test_the_file_browser_is_open_and_no_label_is_cut(explorer, shots):
    page = explorer
    assert page.locator("#filebrowser").is_visible()  # the side panel takes its width
    page.cell.scroll_into_view_if_needed()
    page.cell.screenshot(path=str(shots / "detection_explorer_1400.png"))
    cut = page.evaluate(
        """cell => [...cell.querySelectorAll('.widget-toggle-button, .widget-label')]
             .filter(e => e.offsetParent !== null && e.scrollWidth > e.clientWidth + 1)
             .map(e => e.innerText)""",
        page.cell.element_handle(),
    )
    assert cut == []
    for label in ("area (eq. 10)", "obstacle diameter", "clicked points", "paper's camera"):
        assert page.cell.locator(".widget-toggle-button", has_text=label).first.is_visible()


def test_two_points_with_nothing_typed_sets_no_scale(explorer):
    page = explorer
    page.cell.locator(".widget-toggle-button", has_text="two points").click()
    _wait_status(page, "two points: 0 of 2 given")
    assert re.search(r"scale 0\.002718\d m/px", _status(page))  # 1.74 m / 640 px
    assert "8.45e-05" not in _status(page)
    page.cell.locator(".widget-toggle-button", has_text="paper's camera").click()
    page.wait_for_function(
        "cell => ![...cell.querySelectorAll('.widget-html-content')]"
        ".some(e => e.innerText.includes('two points: 0 of 2'))",
        arg=page.cell.element_handle(),
    )


def _picture(page) -> np.ndarray:
    png = page.picture.screenshot()
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def test_the_correlation_plane_is_not_white(explorer, shots):
    page = explorer
    img = _picture(page)
    h, w = img.shape[:2]
    x0, y0, x1, y1 = page.where["plane"]
    plane = img[int(y0 * h) + 3 : int(y1 * h) - 3, int(x0 * w) + 3 : int(x1 * w) - 3]
    cv2.imwrite(str(shots / "detection_plane.png"), plane)
    white = (plane.min(axis=2) > 235).mean()
    # On the linear scale it had, 0.98 of the plane was white; the floor's answer and the
    # sidelobes now show, and the peaks stand out.
    assert white < 0.6, white
    assert plane.reshape(-1, 3).std(axis=0).max() > 12


def test_four_clicks_calibrate_the_floor(explorer, shots):
    page = explorer
    page.cell.locator(".widget-toggle-button", has_text="clicked points").click()
    size = (
        page.cell.locator(".widget-text")
        .filter(has=page.locator(".widget-label", has_text="rectangle (m)"))
        .locator("input")
    )
    size.fill("1.74,1.305")
    size.press("Enter")
    _wait_status(page, "0 of 4 clicked")
    for k, (fx, fy) in enumerate(page.where["corners"]):
        page.picture.scroll_into_view_if_needed()
        box = page.picture.bounding_box()  # where the page shows it, at whatever size
        page.mouse.click(box["x"] + fx * box["width"], box["y"] + fy * box["height"])
        if k < 3:
            _wait_status(page, f"{k + 1} of 4 clicked")
    _wait_status(page, "calibrated: clicked points")
    status = _status(page)
    assert "9 of 9 found" not in status  # the truth is the untilted map's: not scored here
    assert re.search(r"9 obstacle\(s\)", status), status
    floor = page.cell.locator(".widget-image").last
    floor.wait_for(state="visible")
    page.cell.scroll_into_view_if_needed()
    page.cell.screenshot(path=str(shots / "detection_floor_clicked.png"))
    floor.scroll_into_view_if_needed()
    img = cv2.imdecode(np.frombuffer(floor.screenshot(), np.uint8), cv2.IMREAD_COLOR)
    cv2.imwrite(str(shots / "detection_floor_from_above.png"), img)
    assert img.shape[1] > 600 and img.reshape(-1, 3).std(axis=0).max() > 20


def test_no_console_errors(explorer):
    assert explorer.console.errors == [], "\n".join(explorer.console.errors)


def test_the_apps_obstacles_tab_at_1400_px(app, browser, shots):
    # LabApp under Voila: the same explorer in its first tab.
    from ._lab_driver import app_tab, open_app

    page = open_app(browser.new_page(viewport={"width": 1400, "height": 1100}), app)
    try:
        first = app_tab(page, "1 · obstacles")
        picture = first.locator("img.pbpf-picture")
        picture.wait_for(state="visible")
        page.wait_for_function("() => document.body.innerText.includes('9 of 9 found')")
        page.screenshot(path=str(shots / "app_obstacles_tab_1400.png"))
        cut = page.evaluate(
            """() => [...document.querySelectorAll('.widget-toggle-button, .widget-label')]
                 .filter(e => e.offsetParent !== null && e.scrollWidth > e.clientWidth + 1)
                 .map(e => e.innerText)"""
        )
        assert cut == []
        img = cv2.imdecode(np.frombuffer(picture.screenshot(), np.uint8), cv2.IMREAD_COLOR)
        right = img[
            int(0.2 * img.shape[0]) : int(0.77 * img.shape[0]),
            int(0.64 * img.shape[1]) : int(0.9 * img.shape[1]),
        ]
        assert (right.min(axis=2) > 235).mean() < 0.6
        assert page.console.errors == [], "\n".join(page.console.errors)
    finally:
        page.close()
