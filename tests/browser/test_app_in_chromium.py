"""``pbpf-lab app``: the whole lab as one page (Voilà), used as a student uses it, in Chromium.

The four tabs after *plan*, a mission typed in, and the plan's tabs saying they are out of
date until it is planned again.
"""

from __future__ import annotations

import re

import cv2
import pytest

from ._lab_driver import app_tab as tab
from ._lab_driver import canvas_picture, is_a_scene, open_app


@pytest.fixture(scope="module")
def page(app, browser):
    page = open_app(browser.new_page(viewport={"width": 1400, "height": 1100}), app)
    yield page
    page.close()


def test_the_page_shows_no_code(page):
    text = page.inner_text("body")
    assert "pbpf_lab: from an overhead image" in text  # the markdown is there
    assert "import LabApp" not in text and page.locator(".cm-editor").count() == 0
    assert "Error displaying widget" not in text


def test_all_four_tabs_show_content_after_plan_and_follow_a_mission(page, shots):
    first = tab(page, "1 · obstacles")
    first.locator("img").first.wait_for(state="visible")
    assert "9 of 9 found" in first.inner_text()
    page.screenshot(path=str(shots / "app_obstacles_tab.png"))

    field = tab(page, "2 · field")
    field.locator("img").first.wait_for(state="visible")
    field_status = field.locator(".widget-html-content").last.inner_text()

    assert "Press plan (PBPF)" in tab(page, "3 · evolution").inner_text()
    assert "Press plan (PBPF)" in tab(page, "4 · robot in 3D").inner_text()
    page.click("button:has-text('plan (PBPF)')")
    evolution = tab(page, "3 · evolution")
    evolution.locator("img").first.wait_for(state="visible", timeout=120_000)
    assert re.search(r"generation \d+: best \d\.\d+ m", evolution.inner_text())
    assert "Out of date" not in evolution.inner_text()

    robot = tab(page, "4 · robot in 3D")
    img = canvas_picture(robot.frame_locator("iframe").first, page)
    cv2.imwrite(str(shots / "app_3d.png"), img)
    assert is_a_scene(img) and "mm from the goal" in robot.inner_text()
    page.screenshot(path=str(shots / "app_robot_tab.png"))

    goal = page.locator(".widget-text").filter(
        has=page.locator(".widget-label", has_text="goal (m)")
    )
    goal.locator("input").fill("0.50,0.60")
    goal.locator("input").press("Enter")
    page.wait_for_function("() => document.body.innerText.includes('Out of date')")
    assert "the goal changed" in tab(page, "3 · evolution").inner_text()
    assert "Out of date" in tab(page, "4 · robot in 3D").inner_text()
    tab(page, "2 · field")  # rebuilt for the new goal
    page.wait_for_function(  # the panel's content is new: query it afresh each time
        """old => { const p = document.querySelector(
                '.widget-tab-contents > .lm-Widget:not(.lm-mod-hidden)');
             const s = p && [...p.querySelectorAll('.widget-html-content')].pop();
             return s && s.innerText && s.innerText !== old; }""",
        arg=field_status,
    )

    page.click("button:has-text('plan (PBPF)')")
    evolution = tab(page, "3 · evolution")
    page.wait_for_function(
        "() => !document.body.innerText.includes('Out of date')", timeout=120_000
    )
    page.screenshot(path=str(shots / "app_evolution_tab.png"))


def test_bad_input_is_said_in_the_page_and_the_last_good_state_stays(page):
    first = tab(page, "1 · obstacles")
    scene = first.locator("img").first
    before = scene.get_attribute("src")
    with page.expect_file_chooser() as chooser:  # the upload button's file dialog
        first.locator("button:has-text('load image')").click()
    chooser.value.set_files(
        files=[{"name": "junk.png", "mimeType": "image/png", "buffer": b"not an image"}]
    )
    page.wait_for_function("() => document.body.innerText.includes('could not use this image')")
    assert scene.get_attribute("src") == before

    start = page.locator(".widget-text").filter(
        has=page.locator(".widget-label", has_text="start (m)")
    )
    start.locator("input").fill("here")
    start.locator("input").press("Enter")
    page.wait_for_function("() => document.body.innerText.includes('start must be X,Y in metres')")
    field = tab(page, "2 · field")
    assert field.locator("img").first.is_visible()  # the last good field stays

    start.locator("input").fill("1.305,0.653")
    start.locator("input").press("Enter")
    page.click("button:has-text('plan (PBPF)')")  # a map changed mid-plan:
    tab(page, "1 · obstacles")
    page.locator(".widget-dropdown").filter(
        has=page.locator(".widget-label", has_text="map")
    ).first.locator("select").select_option("map2")
    # (textContent: the note is in a tab not shown, which innerText leaves out)
    page.wait_for_function("() => document.body.textContent.includes('Out of date')")
    assert "the obstacles" in tab(page, "4 · robot in 3D").inner_text()


def test_no_console_errors(page):
    assert page.console.errors == [], "\n".join(page.console.errors)
