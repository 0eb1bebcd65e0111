"""The student's own camera, through the browser: :class:`BrowserCamera`.

On Binder or a JupyterHub the kernel runs on a server, so OpenCV's camera 0
(:func:`pbpf_lab.scene.capture_frame`) is the server's, never the student's. This widget
takes the frame in the page instead (``getUserMedia``: the browser asks the student's
permission), writes it as a gray PGM file (no encoder: about 20 ms in the page for
640 x 480) and sends the bytes over the widget's channel; the kernel decodes them as it
decodes an upload
(:func:`pbpf_lab.image_input.decode_image`: size checked from the header), so a camera frame
and a loaded file enter detection the same way.

Browsers offer the camera only to a secure page: ``https://`` (Binder, a JupyterHub) or this
machine (``http://127.0.0.1``, ``http://localhost``: ``pbpf-lab lab``). What goes wrong in
the page (no permission, no camera, a busy one, an insecure page, an empty frame) comes
back by name and is said in one line; nothing is raised into the kernel's log.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import anywidget
import numpy as np
import traitlets

from ..errors import PbpfLabError
from ..image_input import decode_image

_JS = Path(__file__).with_name("camera.js")

#: What the student reads for each way the browser can refuse (DOMException names).
PROBLEMS = {
    "NotAllowedError": (
        "the browser refused the camera",
        "permission denied: allow the camera for this page (the camera icon in the address "
        "bar) and press again, or load an image file instead",
    ),
    "SecurityError": (
        "the browser refused the camera",
        "this page may not use a camera (a browser or site policy); load an image file instead",
    ),
    "NotFoundError": (
        "no camera in this browser",
        "the browser found no camera: plug one in and press again, or load an image file",
    ),
    "OverconstrainedError": (
        "no camera in this browser",
        "no camera can give a picture here; load an image file instead",
    ),
    "NotReadableError": (
        "the camera is busy",
        "another program or tab is using it: close that and press again",
    ),
    "AbortError": (
        "the camera stopped",
        "the browser stopped the camera before it gave a picture: press again",
    ),
    "InsecureContext": (
        "no camera on this page",
        "browsers offer the camera only to https:// pages and to this machine's own pages; "
        "this page is {origin}: open the lab over https (Binder and JupyterHub are) or with "
        "pbpf-lab lab on this machine, or load an image file",
    ),
    "EmptyFrame": (
        "the camera gave no picture",
        "{message}: wait until the preview shows a picture and press again",
    ),
}

#: How much of a message from the page is repeated (it is the page's text, not ours).
MAX_MESSAGE = 200


def _text(value) -> str:
    return str(value)[:MAX_MESSAGE] if value is not None else ""


class BrowserCamera(anywidget.AnyWidget):
    """A *browser camera* button: a frame from the student's own camera, in the kernel.

    Parameters
    ----------
    description : str
        The button's text.

    Attributes
    ----------
    image : ndarray or None
        The last frame received, float32 gray in [0, 1].
    problem : (str, str) or None
        The last thing that went wrong, as ``(headline, detail)``; None after a good frame.

    Examples
    --------
    >>> import cv2, numpy as np
    >>> cam = BrowserCamera()
    >>> got = []
    >>> cam.on_frame(got.append)
    >>> png = cv2.imencode(".png", np.full((4, 6), 255, np.uint8))[1].tobytes()
    >>> cam.receive({"type": "frame", "width": 6, "height": 4}, [png])   # as the page sends
    >>> got[0].shape
    (4, 6)
    >>> cam.receive({"type": "error", "name": "NotAllowedError"}, [])
    >>> cam.problem[0]
    'the browser refused the camera'
    """

    _esm = _JS.read_text(encoding="utf-8")
    description = traitlets.Unicode("browser camera").tag(sync=True)

    def __init__(self, description: str = "browser camera"):
        super().__init__(description=description)
        self.image: np.ndarray | None = None
        self.problem: tuple[str, str] | None = None
        self._on_frame: list[Callable[[np.ndarray], object]] = []
        self._on_problem: list[Callable[[str, str], object]] = []
        self.on_msg(lambda widget, content, buffers: self.receive(content, buffers))

    def on_frame(self, callback) -> None:
        """Call ``callback(image)`` with each good frame (float32 gray)."""
        self._on_frame.append(callback)

    def on_problem(self, callback) -> None:
        """Call ``callback(headline, detail)`` when the page could not give a frame."""
        self._on_problem.append(callback)

    def receive(self, content, buffers) -> None:
        """Handle one message from the page (a frame or a problem); never raises for what
        the page sent.
        """
        if not isinstance(content, dict):
            return self._fail(
                "the camera sent something unreadable",
                f"a message of type {type(content).__name__}",
            )
        kind = content.get("type")
        if kind == "error":
            name, message = _text(content.get("name")), _text(content.get("message"))
            if name not in PROBLEMS:  # the page's own words, never read as a template
                return self._fail("the camera failed", f"{name}: {message}")
            headline, detail = PROBLEMS[name]
            return self._fail(
                headline, detail.format(origin=_text(content.get("origin")), message=message)
            )
        if kind != "frame":
            return self._fail(
                "the camera sent something unreadable", f"a message of type {_text(kind)!r}"
            )
        if not buffers:
            return self._fail(
                "the camera gave no picture",
                "the frame arrived without its bytes (the page was closed "
                "while it was sent?): press again",
            )
        data = bytes(buffers[0])
        if not data:
            return self._fail("the camera gave no picture", "the frame was empty (0 bytes)")
        try:
            image = decode_image(data, "the browser camera's frame")
        except PbpfLabError as exc:
            return self._fail("the camera's frame is not a picture", str(exc))
        self.image, self.problem = image, None
        for callback in self._on_frame:
            callback(image)

    def _fail(self, headline: str, detail: str) -> None:
        self.problem = (headline, detail)
        for callback in self._on_problem:
            callback(headline, detail)
