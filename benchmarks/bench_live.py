"""The live 3D view and the browser camera, as felt in Chromium (issue 9's targets).

    PYTHONPATH=. python benchmarks/bench_live.py               # 20 presses, 10 pictures
    PYTHONPATH=. python benchmarks/bench_live.py --presses 5 --pictures 3

Needs Debian's Chromium and Playwright (the ``test`` extra). Measured, in one run:
1. JupyterLab (``pbpf-lab lab``), the walk-through's FieldExplorer with its *3D view* ticked:
   from a key press on ``kr`` (its keydown event in the page) to the new 2D picture (its
   ``<img>``'s ``src``) and to the updated 3D scene (the view's ``data-frame``, set once the
   canvas is drawn with the new frame; target <= 300 ms), median of N, beside the baseline
   slider of ``bench_browser.py`` (a picture swapped, nothing computed) as ratios.
2. The same in ``pbpf-lab app`` (Voilà), the field tab's 2D and 3D views.
3. The browser camera (Chromium's fake camera playing a bundled map): from the button's click
   to the detected obstacles shown (the explorer's picture changes and its status line names
   the obstacles; target <= 1 s), the first picture (the camera starts) and then N more
   (each after the map menu is set back to map0, so each picture is new).
4. Kernel side, no browser: what one slider frame of the 3D view costs and sends, the
   widget's channel (SceneView.follow: heights and moving parts) beside meshcat's live server
   (the way not taken: its protocol can only replace the surface, so it sends it whole), in
   the same rounds, as a ratio.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "browser"))
sys.path.insert(0, str(HERE))

from _lab_driver import App, Lab, fake_camera_args, launch, open_notebook, run_all, write_y4m  # noqa: E402
from bench_browser import KEYDOWN, MARK, add_baseline, press_times  # noqa: E402

FIELD_CELL = "explorer = FieldExplorer"
CAMERA_MAP = "map5"

#: Marks the 3D view of a FieldExplorer's cell (or of the app's field tab) for timing.
MARK_3D = """([root, mark]) => {
  const scope = root ? [...document.querySelectorAll('.jp-CodeCell')]
      .find(c => c.querySelector('.jp-InputArea').textContent.includes(root)) : document;
  scope.querySelector('.pbpf-scene-view').setAttribute('data-bench', mark);
}"""

BOTH = (
    """([img, view]) => { window.__t2 = null; window.__t3 = null;
  new MutationObserver((m, o) => { window.__t2 = performance.now(); o.disconnect(); })
    .observe(document.querySelector(img), {attributes: true, attributeFilter: ['src']});
  new MutationObserver((m, o) => { window.__t3 = performance.now(); o.disconnect(); })
    .observe(document.querySelector(view), {attributes: true,
                                            attributeFilter: ['data-frame']}); """
    + KEYDOWN
    + "}"
)


def press_both(page, mark, key):
    """Key press on the marked slider -> (ms to the new picture, ms to the new 3D frame)."""
    page.evaluate(BOTH, [f"[data-bench={mark}-img]", f"[data-bench={mark}-3d]"])
    page.focus(f"[data-bench={mark}]")
    page.keyboard.press(key)
    page.wait_for_function("() => window.__t2 !== null && window.__t3 !== null", timeout=20_000)
    return tuple(
        page.evaluate("() => [window.__t2 - window.__keydown, window.__t3 - window.__keydown]")
    )


def field_rounds(page, presses, mark, echo, toggle=None):
    """N rounds of (the baseline press, a kr press timed to 2D and to 3D, and with
    ``toggle`` (the 3D view's checkbox) a kr press with the 3D view closed)."""
    felt2, felt3, base, closed = [], [], [], []
    keys = ("ArrowRight", "ArrowLeft")
    for k in (0, 1):  # warm-up
        press_both(page, mark, keys[k])
        if echo:
            press_times(page, "echo", 1, keys=keys[k:])
    for r in range(presses):
        if echo:
            page.locator("[data-bench=echo]").scroll_into_view_if_needed()
            base += press_times(page, "echo", 1, keys=keys[r % 2 :])[0]
        page.locator(f"[data-bench={mark}]").scroll_into_view_if_needed()
        page.locator(f"[data-bench={mark}-3d]").scroll_into_view_if_needed()
        page.wait_for_timeout(300)  # the scroll's repaint over before the press
        t2, t3 = press_both(page, mark, keys[r % 2])
        felt2.append(t2)
        felt3.append(t3)
        page.wait_for_timeout(150)
        if toggle is not None:
            toggle.uncheck()
            page.wait_for_timeout(300)
            closed += press_times(page, mark, 1, keys=keys[(r + 1) % 2 :])[0]
            toggle.check()
            page.wait_for_timeout(300)
    return felt2, felt3, base, closed


def kernel_side(rounds: int = 3) -> None:
    import meshcat

    from pbpf_lab.field import FieldParams
    from pbpf_lab.maps import paper_map
    from pbpf_lab.optimal import optimal_path
    from pbpf_lab.rollout import rollout
    from pbpf_lab.viewer import SceneView
    from pbpf_lab.viewer.geometry import field_scene
    from pbpf_lab.viewer.live import LiveServer
    from pbpf_lab.viewer.scene import ROOT, CommandList, draw, draw_moving, surface_object

    m = paper_map("map0")
    ws = m.workspace()
    best = optimal_path(ws, m.start_m, m.goal_m, 0.03)

    def scene(kr):
        p = FieldParams(ka=1.0, kr=kr, rho0_m=0.2)
        path = rollout(ws, m.start_m, m.goal_m, p)
        return field_scene(
            ws,
            m.start_m,
            m.goal_m,
            p,
            0.03,
            path.path_m,
            reached=path.reached,
            optimal_m=best.path_m,
        )

    def send_to_server(vis, s):
        vis[ROOT]["surface"].set_object(surface_object(s))
        draw_moving(vis, s)

    scene(1e-5)  # numba's kernels loaded, the field's code warm
    t0 = time.perf_counter()
    scenes = [scene(1e-5 * (1 + i / 40)) for i in range(40)]
    build_ms = 1000 * (time.perf_counter() - t0) / len(scenes)
    view = SceneView(scenes[0])
    widget, server = [], []
    with LiveServer() as live:
        draw(live.visualizer, scenes[0])
        for _ in range(rounds):
            for s in scenes:
                t0 = time.perf_counter()
                view.follow(s)
                widget.append(1000 * (time.perf_counter() - t0))
                t0 = time.perf_counter()
                send_to_server(live.visualizer, s)
                server.append(1000 * (time.perf_counter() - t0))
    counted = meshcat.Visualizer(window=CommandList())
    send_to_server(counted, scenes[1])
    server_bytes = sum(len(c) for c in counted.window.commands)
    print(f"## 4. Kernel side: one 3D slider frame, map0, median of {len(widget)}\n")
    print(
        f"The scene's numbers (the rollout, then field_scene: field on 60 x 80, mesh, draped "
        f"paths): "
        f"{build_ms:.2f} ms a frame.\n"
    )
    print(
        "| sent by | ms (median) | bytes a frame | / widget's channel (median of per-frame "
        "ratios) |\n|---|---|---|---|"
    )
    print(
        f"| the widget's channel (SceneView.follow) | {statistics.median(widget):.2f} | "
        f"{view.sent_bytes} | 1.00 |"
    )
    print(
        f"| meshcat's live server (surface set_object + the same moving parts) | "
        f"{statistics.median(server):.2f} | {server_bytes} | "
        f"{statistics.median(b / a for a, b in zip(widget, server, strict=True)):.2f} |\n"
    )


def row(label, felt, base, target):
    med = statistics.median(felt)
    ratio = (
        f"{statistics.median(a / b for a, b in zip(felt, base, strict=True)):.2f}" if base else ""
    )
    if target is None:  # a figure beside the targets, not one of them
        print(f"| {label} | {med:.0f} | {min(felt):.0f}-{max(felt):.0f} | {ratio} | | |")
        return True
    verdict = "PASS" if med <= target else "FAIL"
    print(
        f"| {label} | {med:.0f} | {min(felt):.0f}-{max(felt):.0f} | {ratio} | "
        f"<= {target} | {verdict} |"
    )
    return med <= target


CAMERA_WATCH = """([take, img, status, n]) => {
  window.__camClick = null; window.__camShown = null;
  take.addEventListener('click', () => { window.__camClick = performance.now(); },
                        {capture: true, once: true});
  const before = img.getAttribute('src');
  const check = () => {
    if (window.__camClick !== null && window.__camShown === null
        && img.getAttribute('src') !== before
        && status.innerText.includes(n + ' obstacle(s)')) {
      window.__camShown = performance.now(); obs.disconnect(); }
  };
  const obs = new MutationObserver(check);
  obs.observe(img, {attributes: true, attributeFilter: ['src']});
  obs.observe(status, {childList: true, subtree: true, characterData: true});
}"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presses", type=int, default=20)
    ap.add_argument("--pictures", type=int, default=10)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    from pbpf_lab.maps import BUNDLED_SEEDS, paper_map
    from pbpf_lab.scene import to_uint8

    kernel_side()
    root = Path(tempfile.mkdtemp(prefix="bench-live-"))
    m = paper_map(CAMERA_MAP)
    video = write_y4m(root / "camera.y4m", to_uint8(m.render(rng=BUNDLED_SEEDS[m.name]).image))
    lab = Lab(root / "lab", notebooks=HERE.parent / "notebooks")
    add_baseline(lab.folder)
    lab.start()
    app = App(root / "app").start()
    ok = True
    header = (
        "| what | felt in the page, ms (median) | min-max | / baseline (median of "
        "per-round ratios) | target | |\n|---|---|---|---|---|---|"
    )
    try:
        with sync_playwright() as p:
            browser = launch(p, fake_camera_args(video))
            context = browser.new_context(
                viewport={"width": 1400, "height": 1000}, permissions=["camera"]
            )
            page = context.new_page()
            page.set_default_timeout(120_000)
            open_notebook(page, lab, "01_walkthrough.ipynb")
            run_all(page)
            cell = page.locator(".jp-CodeCell").filter(
                has=page.locator(".jp-InputArea", has_text=FIELD_CELL)
            )
            cell.scroll_into_view_if_needed()
            toggle = cell.locator(".widget-checkbox").filter(has_text="3D view").locator("input")
            toggle.check()
            cell.locator(".pbpf-scene-view[data-frame]").wait_for()
            page.evaluate(MARK, ["echo = FloatSlider", "echo", "echo"])
            page.evaluate(MARK, [FIELD_CELL, "kr", "kr"])
            page.evaluate(MARK_3D, [FIELD_CELL, "kr-3d"])
            felt2, felt3, base, closed = field_rounds(
                page, args.presses, "kr", echo=True, toggle=toggle
            )
            print(
                f"## 1. JupyterLab: FieldExplorer with its 3D view open, key press on kr, "
                f"median of {args.presses}\n"
            )
            print(header)
            print(
                f"| baseline (a picture swapped) | {statistics.median(base):.0f} | "
                f"{min(base):.0f}-{max(base):.0f} | 1.00 | | |"
            )
            ok &= row("kr, 3D view closed: the new 2D picture", closed, base, 100)
            # The 100 ms target is the explorer as it opens (3D closed); with the view open
            # the page's software WebGL shares the 2 cores, said beside it.
            ok &= row("kr, 3D view open: the new 2D picture", felt2, base, None)
            ok &= row("kr, 3D view open: the updated 3D scene", felt3, base, 300)
            print(
                f"\n2D picture with the 3D view open / closed (median of per-round ratios): "
                f"{statistics.median(a / b for a, b in zip(felt2, closed, strict=True)):.2f}"
            )

            # 3. The browser camera, in the same page (the walk-through's DetectionExplorer).
            cell = page.locator(".jp-CodeCell").filter(
                has=page.locator(".jp-InputArea", has_text='DetectionExplorer("map0")')
            )
            cell.scroll_into_view_if_needed()
            img = cell.locator(".jp-OutputArea img").first
            status = cell.locator(".widget-html-content").last
            menu = cell.locator("select").first
            n = len(m.truth_px)
            pictures, kernel = [], []
            for i in range(args.pictures + 1):
                if i:
                    before = img.get_attribute("src")
                    menu.select_option("map0")  # back to a map: the next picture is new
                    page.wait_for_function(
                        "([el, s]) => el.getAttribute('src') !== s",
                        arg=[img.element_handle(), before],
                    )
                take = cell.locator(".pbpf-camera-take")
                # Timed in the page: from the click's event to the new picture with the status
                # line naming the obstacles (Playwright's own latency left out).
                page.evaluate(
                    CAMERA_WATCH,
                    [take.element_handle(), img.element_handle(), status.element_handle(), n],
                )
                take.click()
                page.wait_for_function("() => window.__camShown !== null", timeout=20_000)
                pictures.append(page.evaluate("() => window.__camShown - window.__camClick"))
                found = re.search(r"detection (\d+) ms, drawing (\d+) ms", status.inner_text())
                box = cell.locator(".pbpf-camera")
                kernel.append(
                    (
                        *(int(g) for g in found.groups()),
                        float(box.get_attribute("data-encode-ms") or "nan"),
                    )
                )
                if not i:
                    started = float(box.get_attribute("data-start-ms") or "nan")
            print(
                f"\n## 3. The browser camera (Chromium's fake camera playing {CAMERA_MAP}, "
                f"{n} obstacles), click to the detected obstacles shown\n"
            )
            print(header)
            ok &= row("first picture (the camera starts)", pictures[:1], [], 1000)
            ok &= row(f"next {args.pictures} pictures (median)", pictures[1:], [], 1000)
            print(
                f"\nthe first picture's camera start (getUserMedia to its first frame): "
                f"{started:.0f} ms; medians: the frame made a PGM in the page "
                f"{statistics.median(k[2] for k in kernel):.1f} ms, the kernel's detection "
                f"{statistics.median(k[0] for k in kernel)} ms and drawing "
                f"{statistics.median(k[1] for k in kernel)} ms (its status line)"
            )
            context.close()

            # 2. The app (Voila): the field tab's 2D and 3D views.
            page = browser.new_page(viewport={"width": 1400, "height": 1100})
            page.set_default_timeout(120_000)
            page.goto(app.url(), timeout=120_000)
            page.click(".lm-TabBar-tab:has-text('2 · field')")
            page.wait_for_selector(".pbpf-scene-view[data-frame]")
            page.evaluate("""() => {
              const panel = document.querySelector(
                  '.widget-tab-contents > .lm-Widget:not(.lm-mod-hidden)');
              const slider = [...panel.querySelectorAll('.widget-slider')]
                  .find(s => s.querySelector('.widget-label').textContent.trim() === 'kr');
              slider.querySelector('.noUi-handle').setAttribute('data-bench', 'akr');
              panel.querySelector('img').setAttribute('data-bench', 'akr-img');
              panel.querySelector('.pbpf-scene-view').setAttribute('data-bench', 'akr-3d');
            }""")
            felt2, felt3, _, _ = field_rounds(page, args.presses, "akr", echo=False)
            print(
                f"\n## 2. pbpf-lab app (Voila): the field tab, key press on kr, median of "
                f"{args.presses}\n"
            )
            print(header)
            ok &= row("kr: the new 2D picture", felt2, [], 100)
            ok &= row("kr: the updated 3D scene", felt3, [], 300)
            browser.close()
    finally:
        app.stop()
        lab.stop()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
