"""The live 3D view's kernel side (pbpf_lab.viewer.SceneView): what it sends, and that the
numbers it sends are the field of eq. 4. The page side is tested in Chromium
(tests/browser/test_live_in_chromium.py)."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import umsgpack

from pbpf_lab.errors import InputError, SettingsError
from pbpf_lab.field import FieldParams, potential
from pbpf_lab.maps import paper_map
from pbpf_lab.rollout import rollout
from pbpf_lab.viewer import SceneView
from pbpf_lab.viewer.geometry import ViewerSettings, colormap_rgb, field_scene
from pbpf_lab.viewer.widget import colormap_table, pack_commands
from pbpf_lab.workspace import Workspace

MAP = paper_map("map0")
SMALL = ViewerSettings(shape=(12, 16))


def _scene(kr=1e-5, ka=1.0, rho0=0.2, ws=None, via=(), settings=SMALL):
    ws = MAP.workspace() if ws is None else ws
    p = FieldParams(ka=ka, kr=kr, rho0_m=rho0)
    path = rollout(ws, MAP.start_m, MAP.goal_m, p, via_points_m=np.reshape(via, (-1, 2)))
    return field_scene(
        ws,
        MAP.start_m,
        MAP.goal_m,
        p,
        0.03,
        path.path_m,
        reached=path.reached,
        via_points_m=via,
        settings=settings,
    )


def _unpack(buffer: bytes) -> list[dict]:
    out, i = [], 0
    while i < len(buffer):
        (n,) = struct.unpack_from("<I", buffer, i)
        out.append(umsgpack.unpackb(buffer[i + 4 : i + 4 + n]))
        i += 4 + n
    assert i == len(buffer)
    return out


def _by_path(commands: list[dict]) -> dict:
    return {(c["type"], c["path"]): c for c in commands}


def test_pack_commands_prefixes_each_with_its_length():
    rng = np.random.default_rng(0)
    commands = [umsgpack.packb({"type": "x", "n": int(k)}) for k in rng.integers(0, 1e6, 7)]
    assert [umsgpack.packb(c) for c in _unpack(pack_commands(commands))] == commands


def test_the_whole_scene_goes_once_then_only_the_heights_and_the_moving_parts():
    view = SceneView(_scene(1e-5))
    whole = _by_path(_unpack(view._commands))
    assert ("set_object", "/meshcat/pbpf/surface") in whole
    assert ("set_object", "/meshcat/pbpf/obstacles/0/body") in whole
    assert view._scene_seq == 1 and view._frame == {}

    view.follow(_scene(4e-5), "caption", {"kr": 4e-5})
    assert view._scene_seq == 1  # no second whole scene
    frame = view._frame
    assert frame["seq"] == view.frames == 1 and frame["meta"] == {"kr": 4e-5}
    moved = _by_path(_unpack(frame["commands"]))
    assert not any("surface" in path or "obstacles" in path for _, path in moved)
    assert ("set_object", "/meshcat/pbpf/path") in moved
    assert ("set_transform", "/meshcat/pbpf/robot") in moved
    heights = np.frombuffer(frame["heights"], np.float32)
    assert heights.shape == (12 * 16,)
    assert view.sent_bytes == len(frame["heights"]) + len(frame["commands"])
    assert view.sent_bytes < 0.5 * len(view._commands)


def test_the_heights_sent_are_the_capped_potential_of_eq_4():
    # Against the equation itself, not against surface_mesh: U at each vertex's (x, -y),
    # capped at the largest attractive potential on the grid, scaled so the cap stands at
    # height_fraction of the larger side.
    rng = np.random.default_rng(1)
    view = SceneView(_scene(1e-5))
    ws = MAP.workspace()
    for _ in range(3):
        p = FieldParams(
            ka=float(rng.uniform(0.5, 3)),
            kr=float(10 ** rng.uniform(-6, -3)),
            rho0_m=float(rng.uniform(0.05, 0.4)),
        )
        scene = _scene(p.kr, p.ka, p.rho0_m)
        view.follow(scene)
        z = np.frombuffer(view._frame["heights"], np.float32)
        xy = scene.surface.vertices[:, :2] * [1, -1]
        u = potential(xy, ws, MAP.goal_m, p, 0.03)
        cap = 0.5 * p.ka * np.max(np.sum((xy - MAP.goal_m) ** 2, axis=1))
        top = SMALL.height_fraction * max(ws.width_m, ws.height_m)
        np.testing.assert_allclose(z, top / cap * np.minimum(u, cap), rtol=1e-6, atol=1e-7)
        assert view._frame["top"] == pytest.approx(top)


def test_the_colour_table_picks_the_colours_of_the_static_surface():
    # The page colours a height with table entry min(floor(t N), N - 1): the entry
    # matplotlib picks, so the live surface looks as the static one.
    table = np.frombuffer(colormap_table("viridis"), np.uint8).reshape(-1, 3) / 255
    rng = np.random.default_rng(2)
    z = np.concatenate([rng.uniform(0, 0.4, 500), [0.0, 0.4]])
    t = np.clip((z - z.min()) / (0.4 - z.min()), 0, 1)
    picked = table[np.minimum(np.floor(t * len(table)).astype(int), len(table) - 1)]
    np.testing.assert_allclose(picked, colormap_rgb(z, z.min(), 0.4, "viridis"), atol=0.5 / 255)


def test_markers_come_and_go_with_the_via_point_and_the_trap():
    view = SceneView(_scene(1e-5))  # map0's trap: stuck in the U
    stuck = _by_path(_unpack(view._commands))
    assert ("set_object", "/meshcat/pbpf/trap") in stuck
    view.follow(_scene(1e-5, via=[(0.98, 0.37)]))  # a via-point steers round it
    moved = _by_path(_unpack(view._frame["commands"]))
    assert ("set_object", "/meshcat/pbpf/via/0") in moved
    assert ("delete", "/meshcat/pbpf/trap") in moved and (
        "set_object",
        "/meshcat/pbpf/trap",
    ) not in moved
    view.follow(_scene(1e-5))
    moved = _by_path(_unpack(view._frame["commands"]))
    assert ("set_object", "/meshcat/pbpf/via/0") not in moved
    assert ("set_object", "/meshcat/pbpf/trap") in moved


def test_other_obstacles_send_the_whole_scene_again():
    view = SceneView(_scene(1e-5))
    view.follow(_scene(1e-5, ws=Workspace(MAP.workspace().obstacles_m[:4])))
    assert view._scene_seq == 2 and view.frames == 1
    assert view.sent_bytes > len(view._commands)


def test_the_page_gets_meshcats_viewer_when_it_asks(monkeypatch):
    view = SceneView()
    sent = []
    monkeypatch.setattr(view, "send", lambda content, buffers=None: sent.append((content, buffers)))
    view._message(view, {"type": "something else"}, [])
    assert sent == []
    view._message(view, {"type": "viewer_js"}, [])
    ((content, (script,)),) = sent
    assert content == {"type": "viewer_js"}
    assert script.startswith(b"(function (define, exports, module)")
    assert b"handle_command_bytearray" in script and len(script) > 500_000


def test_a_view_refuses_what_is_not_a_scene():
    with pytest.raises(InputError):
        SceneView().follow({"surface": None})


# -- the field's sliders in 3D ----------------------------------------------------------------


def test_the_field_explorer_sends_3d_frames_only_while_its_3d_view_is_open():
    from pbpf_lab.widgets import FieldExplorer

    x = FieldExplorer.for_map("map0")
    assert x.scene3d is None and x.show_3d.value is False
    x.show_3d.value = True
    assert x.scene3d is not None and x._box3d.children == (x.scene3d,)
    frames = x.scene3d.frames
    x.kr.value = 2e-5
    assert x.scene3d.frames == frames + 1 and x.scene3d._frame["meta"]["kr"] == 2e-5
    assert "last 3D frame" in x.status.value
    z = np.frombuffer(x.scene3d._frame["heights"], np.float32)
    np.testing.assert_allclose(z, x.scene_3d().surface.vertices[:, 2], rtol=1e-6)
    x.via_x.value, x.via_y.value = 0.98, 0.37
    x.via.value = True  # the via-point shows in 3D too
    moved = _by_path(_unpack(x.scene3d._frame["commands"]))
    assert ("set_object", "/meshcat/pbpf/via/0") in moved
    x.show_3d.value = False
    frames = x.scene3d.frames
    x.kr.value = 3e-5  # closed: nothing computed or sent
    assert x.scene3d.frames == frames and x.scene3d.layout.display == "none"
    x.show_3d.value = True  # open again: the same view, followed
    assert x._box3d.children == (x.scene3d,) and x.scene3d.layout.display is None
    assert x.scene3d.frames == frames + 1 and x.scene3d._frame["meta"]["kr"] == 3e-5


def test_the_3d_surface_shows_the_component_the_picture_shows():
    # Against eq. 4's two terms at each vertex, capped as the 2D picture caps them (at the
    # largest attractive potential on the grid); the path is draped on the same term.
    from pbpf_lab.field import potential_terms
    from pbpf_lab.widgets import FieldExplorer

    x = FieldExplorer.for_map("map0", view3d=True)
    ws, p = x.workspace, x.params
    for component, term in (("attractive", 0), ("repulsive", 1), ("potential", None)):
        x.component.value = component
        frame = x.scene3d._frame
        assert frame["meta"]["component"] == component
        assert frame["caption"].startswith(
            {"potential": "U of", "attractive": "U attractive", "repulsive": "U repulsive"}[
                component
            ]
        )
        scene = x.scene3d.scene
        xy = scene.surface.vertices[:, :2] * [1, -1]
        terms = potential_terms(xy, ws, x.goal_m, p, x.settings.robot_radius_m)
        u = sum(terms) if term is None else terms[term]
        cap = 0.5 * p.ka * np.max(np.sum((xy - x.goal_m) ** 2, axis=1))
        top = ViewerSettings().height_fraction * max(ws.width_m, ws.height_m)
        z = np.frombuffer(frame["heights"], np.float32)
        np.testing.assert_allclose(z, top / cap * np.minimum(u, cap), rtol=1e-5, atol=1e-6)
        path_xy = scene.path[:, :2] * [1, -1]
        terms = potential_terms(path_xy, ws, x.goal_m, p, x.settings.robot_radius_m)
        u = sum(terms) if term is None else terms[term]
        lift = ViewerSettings().lift_m
        np.testing.assert_allclose(
            scene.path[:, 2], top / cap * np.minimum(u, cap) + lift, rtol=1e-6, atol=1e-9
        )
    with pytest.raises(SettingsError, match="component must be one of"):
        ViewerSettings(component="U")


def test_the_lab_keeps_one_3d_view_that_follows_the_mission():
    from pbpf_lab.widgets import LabApp

    app = LabApp("map0")
    app.tabs.selected_index = 1
    view = app.field.scene3d
    assert view is not None and app.field.show_3d.value
    app.goal.value = "1.50,0.30"  # a new mission: a new field ...
    assert app.field.scene3d is view  # ... in the same 3D view
    goal = _by_path(_unpack(view._frame["commands"]))[("set_transform", "/meshcat/pbpf/goal")]
    np.testing.assert_allclose(
        np.reshape(goal["matrix"], (4, 4), order="F")[:2, 3], [1.5, -0.3], atol=1e-6
    )
    assert view._scene_seq == 1  # same obstacles: heights only
    # The page keeps the same view: the field's 2D panel is replaced, the 3D box is not.
    assert app._field_box.children == (app._field_2d, app._field_3d)
    assert app._field_2d.children == (app.field.panel,) and app._field_3d.children == (view,)
    app.start.value = "not,a number"  # a refused mission: the last good
    assert app._field_3d.children == (view,) and view.layout.display is None  # field stays
    app.start.value = "1.305,0.653"
    app.field.show_3d.value = False  # unticked by the student ...
    app.goal.value = "1.40,0.30"  # ... stays unticked for a new field
    assert app.field.scene3d is view and not app.field.show_3d.value
    assert view.layout.display == "none"


def test_in_a_kernel_the_3d_frame_follows_the_picture_and_coalesces():
    # In a kernel (a running event loop) the 3D frame is made after the slider's message has
    # been handled, so the picture and the status line leave first; two changes before it is
    # made give one frame, of the latest gains.
    import asyncio

    from pbpf_lab.widgets import FieldExplorer

    x = FieldExplorer.for_map("map0", view3d=True)
    frames = x.scene3d.frames

    async def drag():
        x.kr.value = 2e-5
        x.kr.value = 3e-5
        assert x.scene3d.frames == frames  # no 3D frame yet, but the
        assert x.params.kr == 3e-5 and "kr/ka = 3.00e-05" in x.status.value  # picture is
        await asyncio.sleep(0)
        return x.scene3d.frames

    assert asyncio.run(drag()) == frames + 1
    assert x.scene3d._frame["meta"]["kr"] == 3e-5

    async def build():  # as LabApp builds its field tab, in the kernel
        y = FieldExplorer.for_map("map0", view3d=True)
        assert y._box3d.children == (y.scene3d,) and y.scene3d.frames == 0
        await asyncio.sleep(0)
        return y.scene3d

    assert asyncio.run(build()).frames == 1
