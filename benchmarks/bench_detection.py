"""Benchmark of the vision stage: quality on the bundled maps, a robustness sweep, speed.

    PYTHONPATH=. python benchmarks/bench_detection.py [--repeats N]

1. The six bundled maps (``pbpf_lab/data/mapN.png``, truth = the table's (x, y, r)):
   missed / false obstacles, LE and RE (px), image DC (weakest obstacle, detected supports),
   next to the paper's LE 2.27 px, RE 2.31 px, DC 0.822.
2. A sweep, one factor at a time around the bundled camera: sensor noise (sigma as a fraction
   of the intensity range), illumination gradient (+- fraction), optical blur (px). Each row
   re-renders all six maps (seed 500 + map index) and detects with the bundled template.
3. Speed at 640 x 480 (map3): filter synthesis, detection per frame with the filter cached
   (the default bank of filters, and a single filter), against ``cv2.matchTemplate``
   (TM_CCORR_NORMED, 40 x 40 template) on the same image in the same run. Medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pbpf_lab.detection import DetectionSettings, detect  # noqa: E402
from pbpf_lab.maps import paper_detection_metrics, paper_maps  # noqa: E402
from pbpf_lab.metrics import score  # noqa: E402
from pbpf_lab.scene import SceneSettings  # noqa: E402
from pbpf_lab.template import bundled_template  # noqa: E402

PAPER = paper_detection_metrics()


def run_maps(images, settings=DetectionSettings()):
    rows = []
    for m, img in images:
        d = detect(img, settings=settings)
        s = score(d.obstacles_px, m.truth_px, d.plane)
        rows.append((m.name, s.n_true, s.missed, s.false, s.le_px, s.re_px, d.dc, s.dc))
    return rows


def bundled(settings=DetectionSettings()):
    print("## Bundled maps (truth: the table's x, y, r)\n")
    print("| map | obstacles | missed | false | LE px | RE px | DC (detected) "
          "| DC (true supports) |")
    print("|---|---|---|---|---|---|---|---|")
    rows = run_maps([(m, m.scene()) for m in paper_maps()], settings)
    for name, n, mi, fa, le, re, dc, dct in rows:
        print(f"| {name} | {n} | {mi} | {fa} | {le:.3f} | {re:.3f} | {dc:.3f} | {dct:.3f} |")
    r = np.array([row[2:] for row in rows], dtype=float)
    print(f"| all | {sum(row[1] for row in rows)} | {int(r[:, 0].sum())} | {int(r[:, 1].sum())} "
          f"| {r[:, 2].mean():.3f} (max {r[:, 2].max():.3f}) | {r[:, 3].mean():.3f} "
          f"(max {r[:, 3].max():.3f}) | {r[:, 4].mean():.3f} (min {r[:, 4].min():.3f}) "
          f"| {r[:, 5].mean():.3f} (min {r[:, 5].min():.3f}) |")
    print(f"| paper | | | | {PAPER['LE_px_mean']} ± {PAPER['LE_px_std']} | {PAPER['RE_px_mean']} ± "
          f"{PAPER['RE_px_std']} | {PAPER['DC_mean']} ± {PAPER['DC_std']} | |\n")


def sweep():
    base = SceneSettings()
    cases = ([("noise sigma", v, dict(noise_sigma=v)) for v in (0.02, 0.05, 0.10, 0.15)]
             + [("gradient +-", v, dict(gradient=v)) for v in (0.0, 0.10, 0.20)]
             + [("blur sigma px", v, dict(blur_sigma_px=v)) for v in (0.0, 0.7, 1.0, 1.5)])
    print("## Sweep (6 maps per row, 68 obstacles; bundled template; "
          "others at the bundled values)\n")
    print("| factor | value | missed | false | LE px mean (max) | RE px mean (max) "
          "| DC mean (min) |")
    print("|---|---|---|---|---|---|---|")
    for name, value, change in cases:
        st = dataclasses.replace(base, **change)
        images = [(m, m.render(rng=500 + k, settings=st)) for k, m in enumerate(paper_maps())]
        r = np.array([row[2:] for row in run_maps(images)], dtype=float)
        cells = []
        for col, worst in ((2, np.nanmax), (3, np.nanmax), (4, np.nanmin)):
            v = r[:, col][np.isfinite(r[:, col])]
            cells.append(f"{v.mean():.3f} ({worst(v):.3f})" if len(v) else "- (nothing matched)")
        print(f"| {name} | {value:g} | {int(r[:, 0].sum())} | {int(r[:, 1].sum())} | "
              + " | ".join(cells) + " |")
    print(f"| paper (real photos) | | | | {PAPER['LE_px_mean']} | {PAPER['RE_px_mean']} "
          f"| {PAPER['DC_mean']} |\n")


def interleaved_ms(fns: dict, repeats: int) -> dict:
    """Median wall time of each function, ms, the functions called in turn in every round.

    On a shared, noisy machine the speed drifts over seconds; calling the baseline and the
    candidates alternately keeps their ratio honest. Also returns the median of the per-round
    ratios to the first function (the baseline) under the key ``(name, "ratio")``."""
    for fn in fns.values():
        fn()  # warm caches
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    base = np.array(times[next(iter(fns))])
    out = {k: 1e3 * float(np.median(v)) for k, v in times.items()}
    out.update({(k, "ratio"): float(np.median(np.array(v) / base)) for k, v in times.items()})
    return out


def speed(repeats: int):
    m = paper_maps()[3]
    img = m.scene().image
    print(f"## Speed, 640 x 480 ({m.name}, {len(m.truth_px)} obstacles), median of {repeats} "
          f"rounds, each timing the baseline and every variant in turn\n")
    tpl40 = np.ascontiguousarray(img[143 - 20:143 + 20, 395 - 20:395 + 20])
    tpl = bundled_template()
    default = DetectionSettings()
    single = DetectionSettings(gmf=dataclasses.replace(default.gmf, scales=(1.0,)))
    variants = {f"bank of {len(default.gmf.scales)} (default)": default, "single filter": single}
    filters = {k: detect(img, tpl, settings=st).gmf for k, st in variants.items()}
    baseline = {"matchTemplate": lambda: cv2.matchTemplate(img, tpl40, cv2.TM_CCORR_NORMED)}
    # Frames and syntheses in separate rounds: a synthesis churns through tens of MB of
    # temporaries, and a frame timed right after it would pay for the cold caches.
    parts = {k: {p: [] for p in ("correlate", "peaks", "radii", "dc")} for k in variants}

    def one_frame(k, st):
        d = detect(img, gmf=filters[k], settings=st)
        for p, v in parts[k].items():
            v.append(d.timings_s[p])

    t = interleaved_ms({**baseline, **{
        f"{k}: frame": (lambda k=k, st=st: one_frame(k, st)) for k, st in variants.items()}},
        repeats)
    t.update(interleaved_ms({**baseline, **{
        f"{k}: synthesis": (lambda st=st: detect(img, tpl, settings=st))
        for k, st in variants.items()}}, max(5, repeats // 5)))
    print("| step | ms (median) | / matchTemplate (median of per-round ratios) |")
    print("|---|---|---|")
    print(f"| cv2.matchTemplate TM_CCORR_NORMED 40x40 (baseline) | {t['matchTemplate']:.2f} "
          "| 1.00 |")
    for k, st in variants.items():
        syn, frame = f"{k}: synthesis", f"{k}: frame"
        print(f"| {k}: filter synthesis + first detection | {t[syn]:.1f} | {t[syn, 'ratio']:.1f} |")
        print(f"| {k}: detection per frame, filter cached | {t[frame]:.2f} | "
              f"{t[frame, 'ratio']:.2f} |")
        print("| &nbsp;&nbsp;of which " + ", ".join(
            f"{p} {1e3 * np.median(v):.2f}" for p, v in parts[k].items()) + " | | |")
    print()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--skip-sweep", action="store_true")
    args = ap.parse_args()
    cv2.setRNGSeed(0)
    bundled()
    if not args.skip_sweep:
        sweep()
    speed(args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
