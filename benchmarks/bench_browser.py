"""What a student feels in the browser: JupyterLab in Chromium, driven by Playwright.

    PYTHONPATH=. python benchmarks/bench_browser.py            # 20 presses per slider
    PYTHONPATH=. python benchmarks/bench_browser.py --presses 5

Needs Debian's Chromium (``apt-get install chromium``) and Playwright (the ``test`` extra).
Measured, in one run:
1. ``pbpf-lab lab`` until it prints its URL, and until the walk-through's page has loaded
   with an idle kernel (target <= 20 s).
2. The walk-through's Run All with warm caches (target <= 30 s).
3. Key press on a slider to the new picture, both timed in the page: from the key's
   ``keydown`` event (Playwright's own latency in delivering it left out) until the ``src``
   of the widget's ``<img>`` changes (a MutationObserver), median of N presses: FieldExplorer's
   ``kr`` (target <= 100 ms) and DetectionExplorer's ``threshold`` (target <= 150 ms).
   Beside each, the kernel's own time for the same frame (the widget's status line), and
   the baseline measured in the same page: a slider whose observer only swaps two
   FieldExplorer pictures made beforehand (the widget protocol, the picture's transfer and the
   page's update, without any computing), as a ratio.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "browser"))

from _lab_driver import Lab, launch, open_notebook, run_all  # noqa: E402

#: Appended to the benchmark's copy of the walk-through: the baseline slider.
BASELINE_CELL = """from ipywidgets import FloatSlider, HTML, Image, VBox
_x = FieldExplorer.for_map("map0")
_frames = [bytes(_x.picture.value)]
_x.kr.value = 2 * _x.kr.value
_frames.append(bytes(_x.picture.value))
echo = FloatSlider(value=0, min=0, max=100, step=1, description="echo")
echo_picture = Image(value=_frames[0], format=_x.picture.format)
echo.observe(lambda ch: setattr(echo_picture, "value", _frames[int(ch["new"]) % 2]), names="value")
VBox([echo, echo_picture, HTML("baseline: a picture swapped, nothing computed")])"""


def add_baseline(folder: Path) -> None:
    import nbformat

    path = folder / "01_walkthrough.ipynb"
    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(BASELINE_CELL))
    nbformat.write(nb, path)


MARK = """([cellText, label, mark]) => {
  const cell = [...document.querySelectorAll('.jp-CodeCell')]
      .find(c => c.querySelector('.jp-InputArea').textContent.includes(cellText));
  const slider = [...cell.querySelectorAll('.widget-slider')]
      .find(s => s.querySelector('.widget-label').textContent.trim() === label);
  slider.querySelector('.noUi-handle').setAttribute('data-bench', mark);
  cell.querySelector('.jp-OutputArea img').setAttribute('data-bench', mark + '-img');
  const status = [...cell.querySelectorAll('.widget-html-content')].pop();
  if (status) status.setAttribute('data-bench', mark + '-status');
}"""

#: The time of the next key press, as the page receives it.
KEYDOWN = """window.__keydown = null;
  window.addEventListener('keydown', () => { window.__keydown = performance.now(); },
                          {capture: true, once: true});"""

WATCH = (
    """sel => { const img = document.querySelector(sel); window.__changed = null;
  const obs = new MutationObserver(() => { window.__changed = performance.now();
                                           obs.disconnect(); });
  obs.observe(img, {attributes: true, attributeFilter: ['src']}); """
    + KEYDOWN
    + "}"
)


def press_times(page, mark, presses, keys=("ArrowRight", "ArrowLeft")):
    """Key press -> new picture, ms, and the kernel's ms from the status line."""
    felt, kernel = [], []
    for i in range(presses):
        page.evaluate(WATCH, f"[data-bench={mark}-img]")
        page.focus(f"[data-bench={mark}]")
        page.keyboard.press(keys[i % 2])
        page.wait_for_function("() => window.__changed !== null", timeout=20_000)
        felt.append(page.evaluate("() => window.__changed - window.__keydown"))
        page.wait_for_timeout(150)  # let the status line arrive too
        text = page.text_content(f"[data-bench={mark}-status]") or ""
        m = re.search(r"(?:redrawn in|drawing) (\d+) ms", text)
        if m:
            kernel.append(float(m.group(1)))
    return felt, kernel


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presses", type=int, default=20)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    root = Path(tempfile.mkdtemp(prefix="bench-browser-"))
    top = Path(__file__).resolve().parents[1]
    lab = Lab(root, notebooks=[top / "notebooks", top / "instructor/pbpf_lab_instructor/notebooks"])
    add_baseline(lab.folder)
    lab.start()
    ok = True
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            t0 = time.perf_counter()
            open_notebook(page, lab, "01_walkthrough.ipynb")
            loaded = lab.ready_s + time.perf_counter() - t0
            print("## 1. pbpf-lab lab\n")
            print(
                f"URL printed after {lab.ready_s:.1f} s; walk-through loaded, kernel idle, "
                f"after {loaded:.1f} s (target <= 20 s): {'PASS' if loaded <= 20 else 'FAIL'}"
            )
            ok &= loaded <= 20
            first = run_all(page)
            page.reload()
            open_notebook(page, lab, "01_walkthrough.ipynb")
            page.click("div.lm-MenuBar-itemLabel:text-is('Kernel')")
            page.click("li[data-command='kernelmenu:restart']")
            page.click(".jp-Dialog-button.jp-mod-accept")
            warm = run_all(page)
            print("\n## 2. Run All of the walk-through\n")
            print(
                f"first {first:.1f} s (cold kernel caches), again after a kernel restart "
                f"{warm:.1f} s (target <= 30 s): {'PASS' if warm <= 30 else 'FAIL'}"
            )
            ok &= warm <= 30

            print(f"\n## 3. Key press to new picture, median of {args.presses}\n")
            print(
                "| slider | felt in the page, ms (median) | min-max | / baseline (median of "
                "per-round ratios) | kernel frame, ms (median) | target | |"
            )
            print("|---|---|---|---|---|---|---|")
            sliders = (
                ("echo = FloatSlider", "echo", "echo", None),
                ("explorer = FieldExplorer", "kr", "kr", 100),
                ('DetectionExplorer("map0")', "threshold", "thr", 150),
            )
            for cell, label, mark, _ in sliders:
                page.evaluate(MARK, [cell, label, mark])
                page.locator(f"[data-bench={mark}]").scroll_into_view_if_needed()
                press_times(page, mark, 2)  # warm-up
            felt = {mark: [] for _, _, mark, _ in sliders}
            kernel = {mark: [] for _, _, mark, _ in sliders}
            for r in range(args.presses):  # rounds: the baseline beside each candidate
                for _, _, mark, _ in sliders:
                    page.locator(f"[data-bench={mark}]").scroll_into_view_if_needed()
                    f, k = press_times(page, mark, 1, keys=("ArrowRight", "ArrowLeft")[r % 2 :])
                    felt[mark] += f
                    kernel[mark] += k
            base = felt["echo"]
            for _, label, mark, target in sliders:
                med = statistics.median(felt[mark])
                ratio = statistics.median(a / b for a, b in zip(felt[mark], base, strict=True))
                kmed = statistics.median(kernel[mark]) if kernel[mark] else float("nan")
                verdict = "" if target is None else "PASS" if med <= target else "FAIL"
                ok &= target is None or med <= target
                print(
                    f"| {label} | {med:.0f} | {min(felt[mark]):.0f}-{max(felt[mark]):.0f} | "
                    f"{ratio:.2f} | {kmed:.0f} | {'' if target is None else f'<= {target:d}'}"
                    f" | {verdict} |"
                )
            browser.close()
    finally:
        lab.stop()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
