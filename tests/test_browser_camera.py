"""The browser camera's kernel side (pbpf_lab.widgets.BrowserCamera in DetectionExplorer):
each message the page can send, good and bad, through the widget's own message dispatch
(what a comm message from the page reaches). The page side is tested in Chromium
(tests/browser/test_live_in_chromium.py)."""

from __future__ import annotations

import html

import cv2
import numpy as np
import pytest

from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
from pbpf_lab.metrics import score
from pbpf_lab.scene import to_uint8
from pbpf_lab.widgets import BrowserCamera, DetectionExplorer


def _png(image, flags=()) -> bytes:
    ok, data = cv2.imencode(".png", image, list(flags))
    assert ok
    return data.tobytes()


def _map_frame(name="map3", colour=True) -> bytes:
    # As a browser's canvas gives it: the picture in colour (RGBA becomes BGR(A) here).
    m = paper_map(name)
    gray = to_uint8(m.render(rng=BUNDLED_SEEDS[m.name]).image)
    return _png(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGRA) if colour else gray)


def _pgm(gray: np.ndarray) -> bytes:
    # What camera.js's toPGM sends: a binary PGM, the header as it writes it.
    h, w = gray.shape
    return f"P5\n{w} {h}\n255\n".encode() + gray.astype(np.uint8).tobytes()


def _from_page(widget, content, buffers=()):
    # The dispatch a custom comm message goes through (ipywidgets' Widget._handle_custom_msg).
    widget._handle_custom_msg(content, list(buffers))


@pytest.fixture(scope="module")
def explorer():
    return DetectionExplorer("map0")


def test_a_frame_from_the_browser_enters_detection_as_an_upload_does(explorer):
    _from_page(
        explorer.browser_camera,
        {"type": "frame", "width": 640, "height": 480, "mime": "image/png"},
        [_map_frame("map3")],
    )
    assert explorer.source == "picture" and explorer.map_name.value == "picture"
    assert explorer.map_name.label == "browser camera (picture)"
    assert explorer.truth_px is None and explorer.level == "ok"
    s = score(explorer.detection.obstacles_px, paper_map("map3").truth_px, explorer.detection.plane)
    assert s.missed == 0 and s.false == 0 and s.le_px < 0.5
    assert explorer.browser_camera.problem is None
    assert explorer.browser_camera.image.shape == (480, 640)


def test_the_pages_gray_pgm_is_read_pixel_for_pixel():
    rng = np.random.default_rng(5)
    gray = rng.integers(0, 256, (37, 53), dtype=np.uint8)  # odd sizes: no row padding
    cam = BrowserCamera()
    _from_page(
        cam,
        {"type": "frame", "width": 53, "height": 37, "mime": "image/x-portable-graymap"},
        [_pgm(gray)],
    )
    assert cam.problem is None
    np.testing.assert_allclose(cam.image, gray / 255.0, atol=1e-6)


def test_a_pgm_frame_of_a_map_finds_its_obstacles(explorer):
    m = paper_map("map5")
    _from_page(
        explorer.browser_camera,
        {"type": "frame", "width": 640, "height": 480},
        [_pgm(to_uint8(m.render(rng=BUNDLED_SEEDS[m.name]).image))],
    )
    s = score(explorer.detection.obstacles_px, m.truth_px, explorer.detection.plane)
    assert s.missed == 0 and s.false == 0 and s.le_px < 0.5


@pytest.mark.parametrize(
    "content, buffers, headline, detail",
    [
        (
            {"type": "error", "name": "NotAllowedError", "message": "Permission denied"},
            [],
            "the browser refused the camera",
            "allow the camera for this page",
        ),
        (
            {"type": "error", "name": "NotFoundError", "message": "Requested device not found"},
            [],
            "no camera in this browser",
            "load an image file",
        ),
        (
            {"type": "error", "name": "InsecureContext", "origin": "http://10.1.2.3:8888"},
            [],
            "no camera on this page",
            "this page is http://10.1.2.3:8888",
        ),
        ({"type": "error", "name": "NotReadableError"}, [], "the camera is busy", "another"),
        (
            {"type": "error", "name": "EmptyFrame", "message": "the camera gave a 0 x 0 frame"},
            [],
            "the camera gave no picture",
            "0 x 0 frame",
        ),
        (
            {"type": "error", "name": "WeirdError", "message": "x" * 5000},
            [],
            "the camera failed",
            "WeirdError: xxx",
        ),
        (
            {"type": "error", "name": "Weird{0}{origin}", "message": "{message}"},
            [],  # braces
            "the camera failed",
            "Weird{0}{origin}: {message}",
        ),  # kept as sent
        (
            {"type": "frame", "width": 0, "height": 0},
            [b""],
            "the camera gave no picture",
            "0 bytes",
        ),
        (
            {"type": "frame", "width": 640, "height": 480},
            [],  # cut off with its page
            "the camera gave no picture",
            "without its bytes",
        ),
        (
            {"type": "frame"},
            [_map_frame()[:3000]],  # a truncated PNG
            "the camera's frame is not a picture",
            "corrupt or truncated",
        ),
        (
            {"type": "frame"},
            [b"\x00\x01 no picture at all"],  # an odd format
            "the camera's frame is not a picture",
            "not an image",
        ),
        (
            {"type": "frame"},
            [b"GIF89a not really"],  # a header of 840 Mpx
            "the camera's frame is not a picture",
            "too large",
        ),
        (
            {"type": "frame"},
            [_png(np.zeros((1, 1), np.uint8))],  # a 1 x 1 frame
            "cannot detect in browser camera",
            "larger than the image",
        ),
        ({"type": "what"}, [], "the camera sent something unreadable", "'what'"),
        (["not", "a", "dict"], [], "the camera sent something unreadable", "list"),
    ],
)
def test_what_goes_wrong_is_said_and_the_last_picture_stays(
    explorer, content, buffers, headline, detail
):
    _from_page(explorer.browser_camera, {"type": "frame"}, [_map_frame("map3")])
    before = explorer.detection, explorer.image, explorer.map_name.value, explorer.label
    png = explorer.picture.value
    _from_page(explorer.browser_camera, content, buffers)  # raises nothing
    assert explorer.level == "bad"
    shown = html.unescape(explorer.status.value)
    assert headline in shown and detail in shown
    assert len(explorer.status.value) < 600  # the page's text is cut short
    assert (explorer.detection, explorer.image, explorer.map_name.value, explorer.label) == before
    assert explorer.picture.value == png
    if not headline.startswith("cannot detect"):  # the frame itself was a picture
        assert explorer.browser_camera.problem[0] == headline


def test_a_16_bit_grey_frame_and_a_colour_one_give_the_same_picture():
    cam, got = BrowserCamera(), []
    cam.on_frame(got.append)
    m = paper_map("map1")
    gray = to_uint8(m.render(rng=BUNDLED_SEEDS[m.name]).image)
    _from_page(cam, {"type": "frame"}, [_png(gray.astype(np.uint16) * 257)])
    _from_page(cam, {"type": "frame"}, [_png(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))])
    assert len(got) == 2 and got[0].dtype == np.float32
    np.testing.assert_allclose(got[0], got[1], atol=1 / 255)


def test_no_camera_on_the_kernels_machine_points_to_the_browser_camera(explorer, monkeypatch):
    from pbpf_lab.errors import CameraError
    from pbpf_lab.widgets import detection

    def no_camera(device=0):
        raise CameraError("no camera at 0: OpenCV could not open it")

    monkeypatch.setattr(detection, "capture_frame", no_camera)
    before = explorer.detection
    explorer.camera.click()
    assert "no camera on the kernel" in explorer.status.value
    assert "browser camera" in explorer.status.value and "load an image" in explorer.status.value
    assert explorer.detection is before
