"""The robot driving, as the camera sees it: its measured pose and trail over the camera's
picture and in the 3D view, a stop button (docs/robot.md).

:class:`DriveView` runs :func:`pbpf_lab.drive.drive` on a simulated camera and robot (the
bundled map, 2 % wheel noise, paced as the robot would move) in a thread of the kernel, so
the page stays live and *stop* reaches the loop: the robot is stopped (``S``) and the reason
shown. The first frame gives the robot's pose (its ArUco marker) and the obstacles (its
chassis masked); one PBPF run plans from there; every pose the camera measures is drawn:
the trail (blue), the robot (a circle and its heading) and the commanded polyline (green)
over the latest frame, and the robot on the field in 3D, its trail the ribbon behind
it. A real camera and robot plug in the same way (``camera``, ``robot``).
"""

from __future__ import annotations

import dataclasses
import html
import math
import threading
import time

import cv2
import numpy as np

from .. import palette
from ..errors import PbpfLabError
from ._base import JPEG, LEVEL_COLOURS

#: Least wall time between two pictures sent to the page, s.
FRAME_EVERY_S = 0.15


def _bgr(colour: str) -> tuple[int, int, int]:
    r, g, b = (int(colour.lstrip("#")[i : i + 2], 16) for i in (0, 2, 4))
    return (b, g, r)


class _Watched:
    # The camera the drive grabs from, keeping the last frame for the picture.
    def __init__(self, inner) -> None:
        self.inner, self.last = inner, None

    @property
    def truth(self):
        return self.inner.truth

    def grab(self):
        self.last = self.inner.grab()
        return self.last


class DriveView:
    """A mission driven with the camera in the loop, live in the page.

    Parameters
    ----------
    map_name : str
        The bundled map whose obstacles the simulated camera sees. Default map0.
    start_m, goal_m : (float, float), optional
        Where the simulated robot stands and where it must go; default the map's Table 2
        mission.
    heading_deg : float
        The simulated robot's heading at the start.
    marker_id : int
        The robot's marker (``DICT_4X4_50``).
    wheel_noise : float
        The simulated wheels' error per motion. Default 0.02.
    realtime : bool
        Take as long as the robot would (default True: a person watches); False as fast as
        the machine goes.
    seed : int
        Seeds the planner, the wheels and the camera's noise.
    view3d : bool
        Show the 3D view beside the picture.

    Attributes
    ----------
    widget : ipywidgets.VBox
    picture : ipywidgets.Image
        The latest frame with the trail and the robot drawn (JPEG).
    scene3d : SceneView or None
    status : ipywidgets.HTML
    trail : list of (float, float, float)
        Every pose measured so far.
    result : DriveResult or None
        Once the drive ended.

    Examples
    --------
    >>> view = DriveView("map4", realtime=False, view3d=False)
    >>> view.picture.format, len(view.picture.value) > 1000   # the camera's first frame
    ('jpeg', True)
    >>> # view.run() drives here and now; the drive button does it in a thread
    """

    def __init__(
        self,
        map_name: str = "map0",
        start_m=None,
        goal_m=None,
        *,
        heading_deg: float = 0.0,
        marker_id: int = 0,
        wheel_noise: float = 0.02,
        realtime: bool = True,
        seed: int = 0,
        view3d: bool = True,
    ):
        import ipywidgets as w

        from ..maps import paper_map

        m = paper_map(map_name)
        self.map = m
        self.start_m = tuple(m.start_m if start_m is None else start_m)
        self.goal_m = tuple(m.goal_m if goal_m is None else goal_m)
        self.heading_deg, self.marker_id = float(heading_deg), int(marker_id)
        self.wheel_noise, self.realtime, self.seed = wheel_noise, bool(realtime), int(seed)
        self.trail: list[tuple[float, float, float]] = []
        self.result = None
        self.commands = self.detection = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._frame = None
        self._shown_at = 0.0
        self._base3d = None
        self.picture = w.Image(format="jpeg", layout=w.Layout(width="640px"))
        self.scene3d = None
        if view3d:
            from ..viewer import SceneView  # meshcat: imported when first needed

            self.scene3d = SceneView()
            self.scene3d.layout.width = "560px"
        self.status = w.HTML()
        self.drive_button = w.Button(description="drive", icon="play", button_style="primary")
        self.stop_button = w.Button(
            description="stop", icon="stop", button_style="danger", disabled=True
        )
        self.drive_button.on_click(lambda _: self.start())
        self.stop_button.on_click(lambda _: self.stop())
        pictures = [self.picture] + ([self.scene3d] if self.scene3d is not None else [])
        self.widget = w.VBox(
            [w.HBox([self.drive_button, self.stop_button, self.status]), w.HBox(pictures)]
        )
        self._say(
            f"Press <b>drive</b>: the camera finds the robot (marker {self.marker_id}) and the "
            "obstacles, the PBPF plans, and the robot drives, the camera correcting every leg.",
            "ok",
        )
        self._world()
        self._show(self._camera.grab(), force=True)

    # -- the world --------------------------------------------------------------------------

    def _world(self) -> None:
        from ..drive import SimulatedCamera
        from ..driver import SimulatedRobot
        from ..maps import BUNDLED_SEEDS
        from ..robot import RobotSettings
        from ..robot_scene import FrameRenderer, RobotLook

        renderer = FrameRenderer(
            self.map.truth_px,
            look=RobotLook(marker_id=self.marker_id),
            seed=BUNDLED_SEEDS[self.map.name],
        )
        self._robot = SimulatedRobot(
            (*self.start_m, self.heading_deg),
            RobotSettings(wheel_noise=self.wheel_noise),
            rng=self.seed,
            realtime=self.realtime,
        )
        self._camera = _Watched(SimulatedCamera(renderer, self._robot, rng=self.seed + 1))

    def _plan(self):
        from ..commands import path_to_commands
        from ..pbpf import plan
        from ..pose import detect_with_robot
        from ..workspace import check_mission

        frame = self._camera.grab()
        self.detection, sight = detect_with_robot(frame, self.marker_id)
        if not sight.found:
            raise PbpfLabError(sight.reason)
        ws, p = self.detection.workspace(), sight.pose
        start, goal = check_mission(ws, (p.x_m, p.y_m), self.goal_m, 0.03)
        self._plan_result = planned = plan(ws, start, goal, rng=self.seed, record=False)
        if not planned.reached:
            raise PbpfLabError(f"no path reaches the goal: {planned.reason}")
        from ..commands import CommandSettings

        self.commands = path_to_commands(
            planned.path_m, CommandSettings(initial_heading_deg=p.heading_deg), ws, 0.03
        )
        self._show(frame, force=True)
        return ws

    # -- running ----------------------------------------------------------------------------

    def run(self):
        """Plan and drive here and now (not in a thread); returns the DriveResult."""
        from ..drive import drive

        self._stop.clear()
        self.trail.clear()
        try:
            ws = self._plan()
        except PbpfLabError as exc:
            self._say(f"cannot drive: {exc}", "bad")
            return None
        self._say(f"driving {len(self.commands)} commands ...", "ok")
        self.result = drive(
            self.commands,
            self._camera,
            self._robot,
            ws,
            marker_id=self.marker_id,
            to_floor=self.detection.scale,
            should_stop=self._stop.is_set,
            on_pose=self._seen,
        )
        self._show(self._camera_frame(), force=True)
        r = self.result
        level = "ok" if r.reached else "bad"
        err = r.measurement_errors()
        extra = (
            ""
            if err is None
            else f"; measured vs true {1000 * float(np.sqrt(np.mean(err[0] ** 2))):.2f} mm RMS"
        )
        why = "" if r.stop is None else f" ({r.stop.value})"
        self._say(html.escape(f"{r.outcome.value}{why}: {r.reason}{extra}"), level)
        return r

    def start(self) -> None:
        """Drive in a thread of the kernel (the *drive* button): the page stays live."""
        if self._thread is not None and self._thread.is_alive():
            return
        if self.result is not None:
            self._world()  # a fresh robot at the start for a new drive
        self.drive_button.disabled, self.stop_button.disabled = True, False
        self._thread = threading.Thread(target=self._run_thread, daemon=True)
        self._thread.start()

    def _run_thread(self) -> None:
        try:
            self.run()
        finally:
            self.drive_button.disabled, self.stop_button.disabled = False, True

    def stop(self) -> None:
        """Stop the robot (the *stop* button): the drive ends with ``stop pressed``."""
        self._stop.set()

    def join(self, timeout_s: float | None = None) -> None:
        """Wait for the drive's thread to end."""
        if self._thread is not None:
            self._thread.join(timeout_s)

    # -- drawing ----------------------------------------------------------------------------

    def _camera_frame(self):
        return self._camera.last if self._camera.last is not None else self._frame

    def _seen(self, pose) -> None:
        self.trail.append(pose.pose_m)
        self._show(None)

    def _say(self, text: str, level: str) -> None:
        colour = LEVEL_COLOURS[level]
        self.status.value = f"<span style='color:{colour}'>{text}</span>"

    def _scale(self) -> float:
        if self.detection is not None:
            return self.detection.metres_per_px
        return self._camera.inner.renderer.metres_per_px

    def _px(self, points) -> np.ndarray:
        s = self._scale()
        return np.rint(np.asarray(points, dtype=float).reshape(-1, 2) / s * 4).astype(np.int32)

    def _show(self, frame, force: bool = False) -> None:
        if frame is not None:
            self._frame = frame
        now = time.monotonic()
        if not force and now - self._shown_at < FRAME_EVERY_S:
            return
        self._shown_at = now
        if frame is None and self._camera.last is not None:
            self._frame = self._camera.last  # the frame the pose was measured on
        if self._frame is None:
            return
        img = cv2.cvtColor(
            np.rint(np.clip(self._frame, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR
        )
        if self.commands is not None:
            v = self._px(self.commands.vertices_m)
            for a, b in zip(v[:-1], v[1:], strict=True):
                cv2.line(img, tuple(a), tuple(b), _bgr(palette.OPTIMAL), 2, cv2.LINE_AA, 2)
        if self.trail:
            t = self._px([p[:2] for p in self.trail])
            cv2.polylines(img, [t], False, _bgr(palette.PATH), 2, cv2.LINE_AA, 2)
            x, y, h = self.trail[-1]
            c = self._px([(x, y)])[0]
            r = int(0.03 / self._scale() * 4)
            a = math.radians(h)
            tip = self._px([(x + 0.05 * math.cos(a), y - 0.05 * math.sin(a))])[0]
            cv2.circle(img, tuple(c), r, (0, 0, 220), 2, cv2.LINE_AA, 2)
            cv2.line(img, tuple(c), tuple(tip), (0, 0, 220), 2, cv2.LINE_AA, 2)
        ok, buf = cv2.imencode(".jpg", img, JPEG)
        if ok:
            self.picture.value = buf.tobytes()
        self._follow3d()

    def _follow3d(self) -> None:
        if self.scene3d is None or self.commands is None:
            return
        from ..viewer.geometry import draped_heights, field_scene, pose_matrices, to_scene

        p = self._plan_result
        if self._base3d is None:
            self._base3d = field_scene(
                p.workspace,
                p.start_m,
                p.goal_m,
                p.params,
                0.03,
                self.commands.vertices_m,
                reached=True,
            )
        base = self._base3d

        def drape(points, lift=0.004):
            q = np.asarray(points, dtype=float).reshape(-1, 2)
            z = draped_heights(
                q, p.workspace, p.goal_m, p.params, 0.03, base.surface.cap, base.surface.scale
            )
            return to_scene(q, z + lift)

        pose = self.trail[-1] if self.trail else (*p.start_m, self.heading_deg)
        z = drape([pose[:2]], 0.0)[:, 2]
        trail = drape([q[:2] for q in self.trail]) if len(self.trail) >= 2 else np.zeros((0, 3))
        # The view's ribbons: the trail measured so far where the plan's path goes, the
        # commanded polyline where the optimum goes (the caption says which is which).
        scene = dataclasses.replace(
            base,
            path=trail,
            optimal=drape(self.commands.vertices_m),
            key_poses=pose_matrices([pose], z),
        )
        self.scene3d.follow(
            scene,
            caption=html.escape(
                f"robot at ({pose[0]:.3f}, {pose[1]:.3f}) m, {pose[2]:.0f}°: its trail as the "
                "camera measured it (blue ribbon), the commanded path (green)"
            ),
            meta={"poses": len(self.trail), "x_m": float(pose[0]), "y_m": float(pose[1])},
        )

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)
