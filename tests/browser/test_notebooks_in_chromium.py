"""Every notebook as a student sees it: Run All in JupyterLab, in Chromium.

A figure, a widget or a page counts as working when it shows up here: the kernel-side tests
cannot see a figure that reaches the page as text, or a widget the page fails to display.
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from ._lab_driver import (
    Console,
    canvas_picture,
    code_cells,
    is_a_scene,
    open_notebook,
    run_all,
    screenshot_notebook,
)

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
DRAWS = re.compile(r"(\.plot\w*\(|\bplot_\w+\()")
WIDGET = re.compile(r"^(explorer|\w+Explorer\(|EvolutionPlayer\(|LabApp\()")


class Ran:
    def __init__(self, page, console, seconds):
        self.page, self.console, self.seconds = page, console, seconds
        self.cells = code_cells(page)

    def cell(self, text: str):
        """The code cell whose source contains ``text`` (a Playwright locator)."""
        return self.page.locator(".jp-CodeCell").filter(
            has=self.page.locator(".jp-InputArea", has_text=text)
        )


@pytest.fixture(scope="module", params=NOTEBOOKS)
def ran(request, lab, browser, shots):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    console = Console(page)
    open_notebook(page, lab, request.param)
    r = Ran(page, console, run_all(page))
    screenshot_notebook(page, shots / f"{Path(request.param).stem}.png")
    yield r
    page.close()
    lab.shutdown_kernels()


def _last_line(source: str) -> str:
    lines = [s for s in source.strip().splitlines() if s.strip()]
    return lines[-1] if lines else ""


def test_every_cell_runs_without_an_error(ran):
    assert ran.cells and all(c["errors"] == 0 for c in ran.cells), [
        c["source"] for c in ran.cells if c["errors"]
    ]


def test_every_figure_shows_a_picture(ran):
    for c in ran.cells:
        if DRAWS.search(_last_line(c["source"])):
            assert c["images"], c["source"]
            assert all(i["w"] > 0 and i["h"] > 0 and i["shown"] > 0 for i in c["images"]), c
            assert "<LabFigure size" not in c["text"] and "<Figure size" not in c["text"]


def test_every_widget_renders(ran):
    for c in ran.cells:
        assert "Error displaying widget" not in c["text"], c["source"]
        if WIDGET.search(_last_line(c["source"])):
            assert c["widgets"] > 0 and c["images"], c["source"]


def test_no_console_errors(ran):
    assert ran.console.errors == []


# -- the walk-through's sliders and 3D view --------------------------------------------------


@pytest.fixture(scope="module")
def walkthrough(lab, browser, shots):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    console = Console(page)
    open_notebook(page, lab, "01_walkthrough.ipynb")
    r = Ran(page, console, run_all(page))
    yield r
    assert console.errors == []
    page.close()
    lab.shutdown_kernels()


def _press(page, cell, label: str, key: str = "ArrowRight", timeout_ms: float = 20_000):
    """Press ``key`` on the slider ``label`` of ``cell``; return (old, new) image src."""
    slider = cell.locator(".widget-slider").filter(
        has=page.locator(".widget-label", has_text=re.compile(f"^{re.escape(label)}$"))
    )
    img = cell.locator(".jp-OutputArea img").first
    before = img.get_attribute("src")
    readout = slider.locator(".widget-readout").inner_text()
    slider.locator(".noUi-handle").focus()
    page.keyboard.press(key)
    page.wait_for_function(
        "([el, old]) => el.getAttribute('src') !== old",
        arg=[img.element_handle(), before],
        timeout=timeout_ms,
    )
    assert slider.locator(".widget-readout").inner_text() != readout
    return before, img.get_attribute("src")


@pytest.mark.parametrize(
    "cell_text, label",
    [("explorer = FieldExplorer", "kr"), ('DetectionExplorer("map0")', "threshold")],
)
def test_a_slider_move_changes_the_picture(walkthrough, cell_text, label):
    cell = walkthrough.cell(cell_text)
    cell.scroll_into_view_if_needed()
    status = cell.locator(".widget-html-content").last
    before = status.inner_text()
    old, new = _press(walkthrough.page, cell, label)
    assert old != new
    walkthrough.page.wait_for_function(
        "([el, t]) => el.innerText !== t", arg=[status.element_handle(), before]
    )


def test_the_field_explorers_3d_view_follows_its_slider(walkthrough, shots):
    # JupyterLab's side of the live 3D view (the app's is tests/browser/test_live_in_chromium).
    page = walkthrough.page
    cell = walkthrough.cell("explorer = FieldExplorer")
    cell.scroll_into_view_if_needed()
    cell.locator(".widget-checkbox").filter(has_text="3D view").locator("input").check()
    view = cell.locator(".pbpf-scene-view[data-frame]")
    view.wait_for(timeout=60_000)
    frame = view.get_attribute("data-frame")
    _press(page, cell, "kr", "ArrowLeft")
    page.wait_for_function(
        "([el, f]) => el.dataset.frame !== f", arg=[view.element_handle(), frame]
    )
    view.scroll_into_view_if_needed()
    img = canvas_picture(view, page)
    cv2.imwrite(str(shots / "walkthrough_field_3d.png"), img)
    assert is_a_scene(img)


def test_the_3d_view_is_not_blank(walkthrough, shots):
    cell = walkthrough.cell("PotentialViewer(best, trajectory)")
    cell.scroll_into_view_if_needed()
    frame = cell.frame_locator("iframe").first
    img = canvas_picture(frame, walkthrough.page)
    cv2.imwrite(str(shots / "walkthrough_3d.png"), img)
    assert is_a_scene(img)


def test_is_a_scene_tells_blank_from_a_scene():
    blank = np.full((200, 300, 3), 255, np.uint8)
    assert not is_a_scene(blank)
    rng = np.random.default_rng(0)
    assert is_a_scene(rng.integers(0, 255, (200, 300, 3), dtype=np.uint8))
