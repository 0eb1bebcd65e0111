"""The 3D viewer (pbpf_lab.viewer): its numbers against eq. 4 and the trajectory, its static
page, its errors, and one live server that must listen on 127.0.0.1 only and leave nothing
behind."""

import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from pbpf_lab.commands import path_to_commands
from pbpf_lab.errors import InputError, ServerError, SettingsError
from pbpf_lab.field import FieldParams, field_grid, potential
from pbpf_lab.maps import paper_map
from pbpf_lab.pbpf import PBPFSettings, plan
from pbpf_lab.robot import RobotSettings, simulate
from pbpf_lab.viewer import PotentialViewer, ViewerSettings, build_scene
from pbpf_lab.viewer.geometry import grid_faces, keyframe_indices, pose_matrices, ribbon
from pbpf_lab.viewer.scene import robot_animation

SMALL = ViewerSettings(shape=(24, 32))


@pytest.fixture(scope="module")
def mission():
    m = paper_map("map0")
    best = plan(m.workspace(), m.start_m, m.goal_m, rng=0, record=False)
    traj = simulate(path_to_commands(best.path_m), RobotSettings(wheel_noise=0.02), rng=0)
    return m, best, traj


@pytest.fixture(scope="module")
def trapped():
    # The paper's gene set runs into map0's U whatever the gains (docs/planning.md).
    m = paper_map("map0")
    return plan(
        m.workspace(), m.start_m, m.goal_m, PBPFSettings(genes="paper"), rng=0, record=False
    )


def test_surface_heights_are_the_scaled_capped_potential(mission):
    _, best, _ = mission
    s = build_scene(best, settings=SMALL).surface
    ws, radius = best.workspace, best.settings.robot_radius_m
    grid = field_grid(ws, best.goal_m, best.params, radius, shape=SMALL.shape)
    cap = grid.attractive.max()  # FieldGrid.clipped's default cap
    assert s.cap == pytest.approx(cap)
    assert s.top_m == pytest.approx(0.25 * max(ws.width_m, ws.height_m))
    rows, cols = SMALL.shape
    xx, yy = np.meshgrid(grid.x_m, grid.y_m)
    np.testing.assert_allclose(s.vertices[:, 0], xx.ravel())
    np.testing.assert_allclose(s.vertices[:, 1], -yy.ravel())  # Y = -y: z up, right-handed
    u = potential(np.stack([xx, yy], axis=-1), ws, best.goal_m, best.params, radius)
    np.testing.assert_allclose(
        s.vertices[:, 2], s.scale * np.minimum(u, cap).ravel(), rtol=1e-9, atol=1e-12
    )
    assert np.all(np.isfinite(s.vertices))
    assert s.vertices[:, 2].max() == pytest.approx(s.top_m)  # inside obstacles: at the cap
    assert s.colors.shape == s.vertices.shape
    assert s.colors.min() >= 0.0 and s.colors.max() <= 1.0
    assert s.faces.shape == (2 * (rows - 1) * (cols - 1), 3)
    assert s.faces.min() == 0 and s.faces.max() == rows * cols - 1


def test_faces_turn_counter_clockwise_seen_from_above():
    v = np.array([[x, -y, 0.0] for y in range(3) for x in range(4)], dtype=float)
    f = grid_faces(3, 4)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal_z = np.cross(b - a, c - a)[:, 2]
    assert np.all(normal_z > 0)
    assert len(np.unique(np.sort(f, axis=1), axis=0)) == len(f)


def test_a_ribbon_follows_its_path_at_its_width(mission):
    _, best, _ = mission
    p = build_scene(best, settings=SMALL).path
    v, f = ribbon(p, 0.01)
    left, right = v[0::2], v[1::2]
    np.testing.assert_allclose((left + right) / 2, p)  # centred on the path
    moving = np.hypot(*np.gradient(p[:, :2], axis=0).T) > 0
    np.testing.assert_allclose(np.linalg.norm(left - right, axis=1)[moving], 0.01)
    np.testing.assert_allclose(left[:, 2], p[:, 2])  # at the path's heights
    tangent = np.gradient(p[:, :2], axis=0)
    across = (left - right)[:, :2]
    np.testing.assert_allclose(np.sum(tangent * across, axis=1), 0, atol=1e-12)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert f.shape == (2 * (len(p) - 1), 3) and f.max() == len(v) - 1
    assert np.all(np.cross(b - a, c - a)[:, 2] >= -1e-15)  # counter-clockwise from above
    assert ribbon(p[:1], 0.01)[0].shape == (0, 3)


def test_a_cap_and_a_height_fraction_scale_the_surface(mission):
    _, best, _ = mission
    s = build_scene(
        best, settings=ViewerSettings(shape=(8, 10), cap=0.05, height_fraction=0.5)
    ).surface
    assert s.cap == 0.05
    assert s.vertices[:, 2].max() == pytest.approx(0.5 * best.workspace.width_m)


def test_paths_are_draped_on_the_potential(mission):
    _, best, traj = mission
    scene = build_scene(best, traj, SMALL)
    ws, radius, cap, scale = (
        best.workspace,
        best.settings.robot_radius_m,
        scene.surface.cap,
        scene.surface.scale,
    )

    def height(points):
        return scale * np.minimum(potential(points, ws, best.goal_m, best.params, radius), cap)

    np.testing.assert_allclose(scene.path[:, :2], best.path_m * [1, -1])
    np.testing.assert_allclose(scene.path[:, 2], height(best.path_m) + SMALL.lift_m)
    np.testing.assert_allclose(scene.optimal[:, 2], height(best.optimal.path_m) + SMALL.lift_m)
    np.testing.assert_allclose(scene.executed[:, 2], height(traj.poses[:, :2]) + SMALL.lift_m)
    np.testing.assert_allclose(
        scene.goal, [best.goal_m[0], -best.goal_m[1], height([best.goal_m])[0] + SMALL.lift_m]
    )
    assert scene.goal[2] == pytest.approx(SMALL.lift_m)  # the bottom of the bowl: U(goal) = 0
    assert len(scene.via_points) == len(best.via_points_m) == 1


def test_keyframes_are_the_trajectory_poses(mission):
    _, best, traj = mission
    scene = build_scene(best, traj, SMALL)
    assert len(traj.t_s) <= SMALL.max_keyframes
    np.testing.assert_array_equal(scene.key_indices, np.arange(len(traj.t_s)))
    anim = robot_animation(scene, PotentialViewer(best, traj, settings=SMALL)._static)
    (clip,) = anim.clips.values()
    pos, quat = clip.tracks["position"], clip.tracks["quaternion"]
    times = np.array(pos.frames) / clip.fps
    np.testing.assert_allclose(times, traj.t_s)  # real time at speed 1
    x, y, h = traj.poses.T
    p = np.array(pos.values)
    np.testing.assert_allclose(p[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(p[:, 1], -y, atol=1e-12)
    z = scene.surface.scale * np.minimum(
        potential(
            traj.poses[:, :2],
            best.workspace,
            best.goal_m,
            best.params,
            best.settings.robot_radius_m,
        ),
        scene.surface.cap,
    )
    np.testing.assert_allclose(p[:, 2], z, atol=1e-12)  # the robot rides on the surface
    # three.js order (x, y, z, w): a rotation by +heading about +Z (CCW seen from above,
    # which is CCW as seen from the camera), up to the quaternion's sign.
    q = np.array(quat.values)
    half = np.radians(h) / 2
    expected = np.column_stack([0 * h, 0 * h, np.sin(half), np.cos(half)])
    sign = np.sign(np.sum(q * expected, axis=1))[:, None]
    np.testing.assert_allclose(q * sign, expected, atol=1e-9)


def test_a_heading_of_90_degrees_points_up_the_image():
    # tracking: heading h points along (cos h, -sin h) in the image; up the image is -y.
    m = pose_matrices([(0.2, 0.3, 90.0)], z=0.0)[0]
    forward_scene = m[:3, 0]
    np.testing.assert_allclose(forward_scene, [0, 1, 0], atol=1e-12)  # +Y = image up


def test_keyframes_thin_out_long_trajectories_and_keep_the_ends():
    t = np.linspace(0, 10, 5001)
    idx = keyframe_indices(t, 100)
    assert len(idx) <= 100 and idx[0] == 0 and idx[-1] == 5000
    assert np.all(np.diff(t[idx]) > 0)
    assert keyframe_indices([0.0, 0.0, 1.0], 10).tolist() == [0, 2]


def test_speed_scales_the_animation_time(mission):
    _, best, traj = mission
    scene = build_scene(best, traj, ViewerSettings(shape=(8, 10), speed=2.0))
    np.testing.assert_allclose(scene.key_times_s, traj.t_s / 2)


def test_the_static_page_is_self_contained_and_holds_the_scene(mission):
    _, best, traj = mission
    t0 = time.perf_counter()
    v = PotentialViewer(best, traj)  # the default 60 x 80 grid
    html = v.static_html()
    seconds = time.perf_counter() - t0
    assert html.startswith("<!DOCTYPE html>")
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.I)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?https?://", html, re.I)
    assert "new MeshCat.Viewer" in html and "handle_command_bytearray" in html
    commands = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html, re.M)
    assert len(commands) > 20  # surface, obstacles, paths, robot, animation
    import base64

    blob = b"".join(base64.b64decode(c) for c in commands)
    for name in (
        b"/meshcat/pbpf/surface",
        b"/meshcat/pbpf/path",
        b"/meshcat/pbpf/robot",
        b"/meshcat/pbpf/obstacles/0/inflated",
        b"set_animation",
    ):
        assert name in blob
    assert len(html) < 1.6e6  # meshcat's JavaScript is 0.85 MB of it
    assert seconds < 5
    shown = v._repr_html_()
    (srcdoc,) = re.findall(r'<iframe srcdoc="([^"]*)"', shown)  # one attribute, escaped
    import html as html_lib

    assert html_lib.unescape(srcdoc) == html


def test_a_trapped_plan_still_shows_its_path(trapped):
    assert not trapped.reached
    v = PotentialViewer(trapped, shape=(10, 12))
    assert len(v.scene.path) == len(trapped.path_m) > 1
    assert not v.scene.reached
    assert "/meshcat/pbpf/trap" in _paths(v)
    np.testing.assert_allclose(v.scene.key_poses[0][:2, 3], np.multiply(trapped.start_m, [1, -1]))


def _paths(viewer):
    import umsgpack
    from meshcat.servers.tree import walk

    out = set()
    for node in walk(viewer._static.window.tree):
        if node.object is not None:
            out.add(umsgpack.unpackb(node.object)["path"])
    return out


def test_update_shows_other_gains(mission):
    _, best, _ = mission
    v = PotentialViewer(best, shape=(10, 12))
    before = v.scene.surface.vertices.copy()
    v.update(FieldParams(ka=1.0, kr=1e-2, rho0_m=0.3))
    assert v.params.kr == 1e-2
    assert not np.allclose(before[:, 2], v.scene.surface.vertices[:, 2])
    np.testing.assert_allclose(v.scene.path[:, :2], best.path_m * [1, -1])  # still the plan's
    with pytest.raises(InputError):
        v.update({"ka": 1.0})


@pytest.mark.parametrize(
    "changes, error",
    [
        ({"shape": (3, 40)}, SettingsError),
        ({"shape": (40,)}, SettingsError),
        ({"shape": (40, 1000)}, SettingsError),
        ({"height_fraction": 0}, SettingsError),
        ({"cap": float("nan")}, SettingsError),
        ({"colormap": "no-such-map"}, SettingsError),
        ({"speed": -1}, SettingsError),
        ({"grid": (10, 10)}, SettingsError),
    ],
)
def test_bad_settings_raise_settings_errors(mission, changes, error):
    _, best, _ = mission
    with pytest.raises(error):
        PotentialViewer(best, **changes)


def test_a_non_plan_is_an_input_error(mission):
    m, best, _ = mission
    with pytest.raises(InputError, match="Plan"):
        PotentialViewer(m.workspace())
    with pytest.raises(InputError, match="Trajectory"):
        PotentialViewer(best, best.path_m)
    assert issubclass(InputError, ValueError)


def test_neither_the_core_nor_the_2d_faces_import_meshcat():
    code = (
        "import sys, pbpf_lab.pbpf, pbpf_lab.robot, pbpf_lab.pipeline, pbpf_lab.widgets,"
        " pbpf_lab.figures.planning; print('meshcat' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def _listening(port: int) -> set[str]:
    """Local addresses in state LISTEN on ``port``, from /proc/net/tcp and tcp6."""
    found = set()
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if int(p, 16) == port and state == "0A":  # 0A: TCP_LISTEN
                if name == "tcp":
                    found.add(".".join(str(b) for b in reversed(bytes.fromhex(addr))))
                else:
                    found.add("v6:" + addr)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux's /proc/net")
def test_the_live_server_listens_on_loopback_only_and_leaves_nothing_behind(mission):
    _, best, _ = mission
    v = PotentialViewer(best, shape=(8, 10))
    try:
        try:
            url = v.serve(timeout_s=20)
        except ServerError as exc:
            pytest.skip(f"the meshcat server cannot start on this machine: {exc}")
        live = v._live
        pid, port = live.pid, int(re.match(r"http://127\.0\.0\.1:(\d+)/static/$", url)[1])
        zmq_port = int(re.match(r"tcp://127\.0\.0\.1:(\d+)$", live.zmq_url)[1])
        assert _listening(port) == {"127.0.0.1"}  # not 0.0.0.0, not [::]
        assert _listening(zmq_port) == {"127.0.0.1"}
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"main.min.js" in r.read()
        assert '<iframe src="http://127.0.0.1:' in v._repr_html_()
    finally:
        v.close()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and (Path(f"/proc/{pid}").exists() or _listening(port)):
        time.sleep(0.05)
    assert not Path(f"/proc/{pid}").exists()
    assert _listening(port) == set() and _listening(zmq_port) == set()
    assert v.url is None
    v.close()  # twice is fine
