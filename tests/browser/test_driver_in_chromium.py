"""The driver's waits, on hand-made pages: a dialog ends a wait at once, a timeout says what
the page shows, a canvas picture waits for a condition, not for a fixed time."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ._lab_driver import LabError, canvas_picture, handle_dialog, is_a_scene, wait_until

CHOOSER = """<div class="jp-Dialog"><div>Select Kernel</div>
<select><option>Python 3 (ipykernel)</option></select>
<button class="jp-mod-accept" onclick="this.parentNode.remove(); window.chose = 1">Select</button>
</div>"""
ERROR = """<div class="jp-Dialog"><div>Kernel Restarting</div><div>The kernel appears to have
died. It will restart automatically.</div><button class="jp-mod-accept">Ok</button></div>"""


@pytest.fixture
def page(browser):
    p = browser.new_page()
    yield p
    p.close()


def test_the_kernel_chooser_is_answered_and_the_wait_goes_on(page):
    page.set_content(CHOOSER + "<script>setTimeout(() => window.ready = 1, 300)</script>")
    assert wait_until(page, "() => window.ready === 1", timeout_ms=10_000, what="ready") is True
    assert page.evaluate("window.chose") == 1 and page.query_selector(".jp-Dialog") is None


def test_any_other_dialog_fails_at_once_with_its_text(page):
    page.set_content(ERROR)
    t0 = time.monotonic()
    with pytest.raises(LabError, match="Kernel Restarting.*died"):
        wait_until(page, "() => false", timeout_ms=60_000, what="never")
    assert time.monotonic() - t0 < 5  # not the minute the wait allowed
    assert handle_dialog.__doc__  # the same function the waits call
    with pytest.raises(LabError, match="appears to have died"):
        handle_dialog(page)


def test_a_timeout_says_what_it_waited_for_and_what_the_page_shows(page):
    page.set_content("<p>nothing here</p>")
    with pytest.raises(LabError, match=r"the answer: not done after 1 s; kernel: no indicator"):
        wait_until(page, "() => false", timeout_ms=1_000, what="the answer")


def test_a_canvas_picture_waits_until_the_scene_is_drawn(page):
    # The canvas stays blank for a while, then is drawn: the picture is taken after that.
    page.set_content(
        """<canvas width="200" height="120"></canvas><script>
        setTimeout(() => { const c = document.querySelector('canvas').getContext('2d');
          for (let i = 0; i < 200; i++) { c.fillStyle = `hsl(${i * 7}, 80%, ${20 + i % 60}%)`;
            c.fillRect(i, 0, 1, 120); } }, 700);</script>"""
    )
    t0 = time.monotonic()
    img = canvas_picture(page, page, timeout_ms=20_000)
    assert is_a_scene(img) and time.monotonic() - t0 >= 0.6
    blank = canvas_picture(page, page, until=lambda im: bool(np.all(im == 0)), timeout_ms=500)
    assert blank.shape[:2] == (120, 200)
