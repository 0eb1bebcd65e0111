"""``pbpf-lab app`` in Chromium with a (fake) camera: the live 3D view follows the field's
sliders, the browser camera's frame reaches detection, a refused camera is said, and a
kernel killed hard leaves nothing behind.

One Voilà server for the module and two pages: a student who lets the page use the camera
(Chromium's fake camera plays a video of a bundled map) and one who refuses. The tests run
in file order on the first page: the 3D view on map0's detection first, then the camera,
whose picture becomes the field's obstacles.
"""

from __future__ import annotations

import html
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from ._lab_driver import app_tab as tab
from ._lab_driver import descendants, fake_camera_args, launch, listening, open_app, write_y4m

CAMERA_MAP = "map5"  # 14 obstacles where the app starts on map0's 9


@pytest.fixture(scope="module")
def camera_browser(playwright, tmp_path_factory):
    from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
    from pbpf_lab.scene import to_uint8

    m = paper_map(CAMERA_MAP)
    video = write_y4m(
        tmp_path_factory.mktemp("camera") / f"{CAMERA_MAP}.y4m",
        to_uint8(m.render(rng=BUNDLED_SEEDS[m.name]).image),
    )
    b = launch(playwright, fake_camera_args(video))
    yield b
    b.close()


def _open(app, browser, permissions):
    context = browser.new_context(viewport={"width": 1400, "height": 1100}, permissions=permissions)
    return open_app(context.new_page(), app)


@pytest.fixture(scope="module")
def page(app, camera_browser):
    page = _open(app, camera_browser, ["camera"])
    yield page
    page.context.close()


@pytest.fixture(scope="module")
def refusing(app, camera_browser):
    page = _open(app, camera_browser, [])
    yield page
    page.context.close()


SCENE = """el => { const v = el.pbpfViewer;
  const find = p => v.scene_tree.find(['meshcat', 'pbpf', ...p]);
  const surface = find(['surface', '<object>']).object.geometry.attributes;
  const obstacles = Object.keys(find(['obstacles']).children).map(i => {
      const body = find(['obstacles', i, 'body']);
      return [...body.object.matrix.elements.slice(12, 14),
              body.children['<object>'].object.geometry.parameters.radiusTop]; });
  const path = find(['path', '<object>']).object;
  return {frame: el.dataset.frame, scene: el.dataset.scene, meta: el.pbpfMeta,
          position: Array.from(surface.position.array), color: Array.from(surface.color.array),
          obstacles, path: path && path.geometry ? path.geometry.attributes.position.count : 0};
}"""


def _scene(view):
    s = view.evaluate(SCENE)
    s["position"] = np.reshape(s["position"], (-1, 3))
    s["color"] = np.reshape(s["color"], (-1, 3))
    return s


def test_a_field_slider_moves_the_3d_scene_by_eq_4(page, shots):
    from pbpf_lab.field import FieldParams, potential
    from pbpf_lab.maps import paper_map
    from pbpf_lab.pbpf import PBPFSettings
    from pbpf_lab.viewer.geometry import colormap_rgb
    from pbpf_lab.widgets import DetectionExplorer

    field = tab(page, "2 · field")
    view = field.locator(".pbpf-scene-view[data-frame]")
    view.wait_for(timeout=120_000)
    before = _scene(view)
    slider = (
        field.locator(".widget-slider")
        .filter(has=page.locator(".widget-label", has_text="kr"))
        .first
    )
    slider.locator(".noUi-handle").focus()
    page.keyboard.press("ArrowRight")
    page.wait_for_function(
        "([el, f]) => el.dataset.frame !== f", arg=[view.element_handle(), before["frame"]]
    )
    after = _scene(view)
    assert after["scene"] == before["scene"]  # heights only, no new scene
    assert after["meta"]["kr"] > before["meta"]["kr"]
    assert not np.allclose(after["position"][:, 2], before["position"][:, 2])
    np.testing.assert_array_equal(after["position"][:, :2], before["position"][:, :2])
    assert after["path"] > 2
    page.screenshot(path=str(shots / "app_field_3d.png"), full_page=True)

    # The heights the page holds are U of eq. 4 at each vertex, capped and scaled, for the
    # gains of the frame and the obstacles tab 1 found (the app's mission: map0's).
    m = paper_map("map0")
    ws = DetectionExplorer("map0").detection.workspace()
    p = FieldParams(ka=after["meta"]["ka"], kr=after["meta"]["kr"], rho0_m=after["meta"]["rho0_m"])
    xy = after["position"][:, :2] * [1, -1]
    u = potential(xy, ws, m.goal_m, p, PBPFSettings().rollout.robot_radius_m)
    cap = 0.5 * p.ka * np.max(np.sum((xy - m.goal_m) ** 2, axis=1))
    top = 0.25 * max(ws.width_m, ws.height_m)
    z = after["position"][:, 2]
    # (to 0.03 mm of a 435 mm surface: the page holds float32, and U is steep at the walls)
    np.testing.assert_allclose(z, top / cap * np.minimum(u, cap), rtol=1e-5, atol=3e-5)
    # ... and coloured as the static surface is (viridis over [min, cap]).
    np.testing.assert_allclose(
        after["color"], colormap_rgb(z, z.min(), top, "viridis"), atol=2 / 255
    )


def test_the_3d_scene_shows_the_term_the_picture_shows(page, shots):
    from pbpf_lab.field import FieldParams, potential_terms
    from pbpf_lab.maps import paper_map
    from pbpf_lab.pbpf import PBPFSettings
    from pbpf_lab.widgets import DetectionExplorer

    field = tab(page, "2 · field")
    view = field.locator(".pbpf-scene-view[data-frame]")
    view.wait_for(timeout=120_000)
    m = paper_map("map0")
    ws = DetectionExplorer("map0").detection.workspace()
    for button, term in (("repulsive", 1), ("attractive", 0), ("potential", None)):
        before = view.evaluate("el => el.dataset.frame")
        field.locator(f".widget-toggle-button:text-is('{button}')").click()
        page.wait_for_function(
            "([el, f]) => el.dataset.frame !== f", arg=[view.element_handle(), before]
        )
        s = _scene(view)
        assert s["meta"]["component"] == button
        caption = view.locator(".pbpf-scene-caption").inner_text()
        assert caption.startswith("U of" if term is None else f"U {button} of"), caption
        if button == "repulsive":
            page.screenshot(path=str(shots / "app_field_3d_repulsive.png"), full_page=True)
        p = FieldParams(ka=s["meta"]["ka"], kr=s["meta"]["kr"], rho0_m=s["meta"]["rho0_m"])
        xy = s["position"][:, :2] * [1, -1]
        terms = potential_terms(xy, ws, m.goal_m, p, PBPFSettings().rollout.robot_radius_m)
        u = sum(terms) if term is None else terms[term]
        cap = 0.5 * p.ka * np.max(np.sum((xy - m.goal_m) ** 2, axis=1))
        top = 0.25 * max(ws.width_m, ws.height_m)
        np.testing.assert_allclose(
            s["position"][:, 2], top / cap * np.minimum(u, cap), rtol=1e-5, atol=3e-5
        )


def test_the_browser_cameras_frame_finds_the_maps_obstacles(page, shots):
    from pbpf_lab.maps import paper_map

    first = tab(page, "1 · obstacles")
    first.locator(".pbpf-camera-take").click()
    truth = paper_map(CAMERA_MAP).workspace().obstacles_m
    page.wait_for_function(
        "([el, n]) => el.innerText.includes(n + ' obstacle(s)')",
        arg=[first.element_handle(), len(truth)],
    )
    assert (
        first.locator("select")
        .first.evaluate("s => s.options[s.selectedIndex].text")
        .replace("\xa0", " ")
        == "browser camera (picture)"
    )
    status = first.locator(".widget-html-content").last
    assert "color:#2ca02c" in status.inner_html()  # green: a confident detection
    page.screenshot(path=str(shots / "app_browser_camera.png"))

    # The field is built on what the camera found: its 3D obstacles are the map's.
    field = tab(page, "2 · field")
    view = field.locator(".pbpf-scene-view")
    # The same view (kept by LabApp across fields) gets the new obstacles' whole scene.
    page.wait_for_function("el => el.dataset.scene === '2'", arg=view.element_handle())
    found = np.array(_scene(view)["obstacles"]) * [1, -1, 1]  # scene (X, Y) -> image (x, y)
    assert len(found) == len(truth)
    for x, y, r in truth:
        d = np.hypot(found[:, 0] - x, found[:, 1] - y)
        assert d.min() < 0.004, (x, y, d.min())  # about 1.5 px
        assert abs(found[d.argmin(), 2] - r) < 0.004


def test_a_refused_camera_is_said_and_the_picture_stays(refusing):
    first = tab(refusing, "1 · obstacles")
    img = first.locator("img").first
    img.wait_for(state="visible")
    status = first.locator(".widget-html-content").last
    page_text = first.inner_text()
    assert "9 of 9 found" in page_text
    src = img.get_attribute("src")
    first.locator(".pbpf-camera-take").click()
    refusing.wait_for_function(
        "el => el.innerText.includes('the browser refused the camera')", arg=status.element_handle()
    )
    assert "allow the camera for this page" in html.unescape(status.inner_text())
    assert img.get_attribute("src") == src  # the last picture stays
    assert first.locator("select").first.input_value() == "map0"


def test_no_console_errors(page, refusing):
    assert page.console.errors == [] and refusing.console.errors == [], "\n".join(
        page.console.errors + refusing.console.errors
    )


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _loopback(address: str) -> bool:
    host = address.rsplit(":", 1)[0]
    return host.startswith("127.") or host == "00000000:00000000:00000000:00000001"


def test_a_kernel_killed_hard_leaves_no_process_and_nothing_beyond_loopback(app, page, refusing):
    tree = descendants(app.proc.pid)
    kernels = [p for p in tree if "ipykernel" in _cmdline(p)]
    assert len(kernels) >= 2  # one per page
    assert all(not descendants(k) for k in kernels)  # the 3D view runs no server
    assert listening(tree) and all(_loopback(a) for a in listening(tree)), listening(tree)
    for k in kernels:
        import os

        os.kill(k, signal.SIGKILL)
    deadline = time.monotonic() + 20
    while any(_alive(k) for k in kernels) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(k) for k in kernels)
    left = descendants(app.proc.pid)
    assert not [p for p in left if "meshcat" in _cmdline(p) or "_server.py" in _cmdline(p)]
    assert all(_loopback(a) for a in listening(left)), listening(left)
