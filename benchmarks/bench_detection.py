"""Benchmark of the vision stage: quality on the bundled maps, a robustness sweep, speed.

    PYTHONPATH=. python benchmarks/bench_detection.py [--repeats N] [--speed-only] [--memory-load]

1. The six bundled maps (``pbpf_lab/data/mapN.png``, truth = the table's (x, y, r)):
   missed / false obstacles, LE and RE (px), image DC (weakest obstacle, detected supports),
   next to the paper's LE 2.27 px, RE 2.31 px, DC 0.822.
2. A sweep, one factor at a time around the bundled camera: sensor noise (sigma as a fraction
   of the intensity range), illumination gradient (+- fraction), optical blur (px). Each row
   re-renders all six maps (seed 500 + map index) and detects with the bundled template.
3. Side by side on the bundled maps: OpenCV's ``HoughCircles`` and scikit-image's
   ``match_template`` + ``peak_local_max`` (``benchmarks/_peers.py``; the ``bench`` extra).
4. Walls: a straight wall, an L, a diagonal wall and a 3 x 3 block of touching obstacles
   (its middle walled in, four pockets of floor), gaps 0-1 px, swept over noise, light and
   blur (72 scenes, 32 obstacles each); pbpf_lab with and without its overlap test, peers.
5. Sizes: 20 random layouts of 12 obstacles of 0.8x-1.6x the template's radius (40 % touching
   another): the default bank, ``radius_range_px`` (``--radius-range``) over 0.8x-1.6x, peers
   (HoughCircles told the range; match_template has one size).
6. Speed at 640 x 480 (map3): filter synthesis, detection per frame with the filter cached
   (the default bank of filters, a single filter, banks for three radius ranges) and the two
   peers, against ``cv2.matchTemplate`` (TM_CCORR_NORMED, 40 x 40 template) on the same image
   in the same run: each detector alternated with the baseline in rounds of its own. Medians.
   ``--speed-only`` runs this section alone; ``--memory-load`` runs it with another process
   streaming a 64 MB array through memory, as a neighbour on a shared machine would.
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pbpf_lab.detection import DetectionSettings, Detector, detect  # noqa: E402
from pbpf_lab.maps import paper_detection_metrics, paper_maps  # noqa: E402
from pbpf_lab.metrics import score  # noqa: E402
from pbpf_lab.scene import SceneSettings, synthesize_scene  # noqa: E402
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
    print(
        "| map | obstacles | missed | false | LE px | RE px | DC (detected) | DC (true supports) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    rows = run_maps([(m, m.scene()) for m in paper_maps()], settings)
    for name, n, mi, fa, le, re, dc, dct in rows:
        print(f"| {name} | {n} | {mi} | {fa} | {le:.3f} | {re:.3f} | {dc:.3f} | {dct:.3f} |")
    r = np.array([row[2:] for row in rows], dtype=float)
    print(
        f"| all | {sum(row[1] for row in rows)} | {int(r[:, 0].sum())} | {int(r[:, 1].sum())} "
        f"| {r[:, 2].mean():.3f} (max {r[:, 2].max():.3f}) | {r[:, 3].mean():.3f} "
        f"(max {r[:, 3].max():.3f}) | {r[:, 4].mean():.3f} (min {r[:, 4].min():.3f}) "
        f"| {r[:, 5].mean():.3f} (min {r[:, 5].min():.3f}) |"
    )
    print(
        f"| paper | | | | {PAPER['LE_px_mean']} ± {PAPER['LE_px_std']} | {PAPER['RE_px_mean']} ± "
        f"{PAPER['RE_px_std']} | {PAPER['DC_mean']} ± {PAPER['DC_std']} | |\n"
    )


def sweep():
    base = SceneSettings()
    cases = (
        [("noise sigma", v, dict(noise_sigma=v)) for v in (0.02, 0.05, 0.10, 0.15)]
        + [("gradient +-", v, dict(gradient=v)) for v in (0.0, 0.10, 0.20)]
        + [("blur sigma px", v, dict(blur_sigma_px=v)) for v in (0.0, 0.7, 1.0, 1.5)]
    )
    print(
        "## Sweep (6 maps per row, 68 obstacles; bundled template; others at the bundled values)\n"
    )
    print(
        "| factor | value | missed | false | LE px mean (max) | RE px mean (max) | DC mean (min) |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, value, change in cases:
        st = dataclasses.replace(base, **change)
        images = [(m, m.render(rng=500 + k, settings=st)) for k, m in enumerate(paper_maps())]
        r = np.array([row[2:] for row in run_maps(images)], dtype=float)
        cells = []
        for col, worst in ((2, np.nanmax), (3, np.nanmax), (4, np.nanmin)):
            v = r[:, col][np.isfinite(r[:, col])]
            cells.append(f"{v.mean():.3f} ({worst(v):.3f})" if len(v) else "- (nothing matched)")
        print(
            f"| {name} | {value:g} | {int(r[:, 0].sum())} | {int(r[:, 1].sum())} | "
            + " | ".join(cells)
            + " |"
        )
    print(
        f"| paper (real photos) | | | | {PAPER['LE_px_mean']} | {PAPER['RE_px_mean']} "
        f"| {PAPER['DC_mean']} |\n"
    )


def _peers():
    """The peers' detectors, or None without scikit-image (the ``bench`` extra)."""
    try:
        import skimage  # noqa: F401
    except ImportError:
        print("(scikit-image is not installed: `pip install -e '.[bench]'` for the peers)\n")
        return None
    from _peers import hough, ncc

    tpl = bundled_template()
    return {
        "HoughCircles": lambda img, rr=None: hough(
            img, rr or (0.85 * tpl.radius_px, 1.1 * tpl.radius_px)
        ),
        "match_template": lambda img, rr=None: ncc(img, tpl),
    }


def _cell(rows) -> str:
    r = np.array(rows, dtype=float)
    fin = [r[:, c][np.isfinite(r[:, c])] for c in (2, 3)]
    worst = [f"{v.max():.3f}" if len(v) else "-" for v in fin]
    mean = [f"{v.mean():.3f}" if len(v) else "-" for v in fin]
    return (
        f"{int(r[:, 0].sum())} | {int(r[:, 1].sum())} | {mean[0]} ({worst[0]}) "
        f"| {mean[1]} ({worst[1]})"
    )


def side_by_side():
    peers = _peers()
    if peers is None:
        return
    print("## Side by side on the bundled maps (68 obstacles)\n")
    print("| detector | missed | false | LE px mean (max) | RE px mean (max) |")
    print("|---|---|---|---|---|")
    maps = [(m, m.scene().image) for m in paper_maps()]
    det = []
    for m, img in maps:
        s = score(detect(img).obstacles_px, m.truth_px)
        det.append((s.missed, s.false, s.le_px, s.re_px))
    print(f"| pbpf_lab | {_cell(det)} |")
    for name, fn in peers.items():
        rows = []
        for m, img in maps:
            s = score(fn(img), m.truth_px)
            rows.append((s.missed, s.false, s.le_px, s.re_px))
        print(f"| {name} | {_cell(rows)} |")
    print()


R0 = 19.8


def wall_layout(gap_px: float, r: float = R0) -> np.ndarray:
    """A straight wall of six, an L of four more, a 3 x 3 block, a diagonal wall of four."""
    d = 2 * r + gap_px
    obs = [(60 + d * i, 60, r) for i in range(6)] + [(60, 60 + d * j, r) for j in range(1, 5)]
    obs += [(200 + d * i, 160 + d * j, r) for i in range(3) for j in range(3)]
    obs += [(420 + d / np.sqrt(2) * i, 120 + d / np.sqrt(2) * i, r) for i in range(4)]
    return np.array(obs)


def walls():
    import itertools

    peers = _peers() or {}
    no_overlap = dataclasses.replace(DetectionSettings(), max_overlap=1.0)
    print(
        "## Walls of touching obstacles (per gap: 18 scenes, noise 0.02/0.05/0.1 x light "
        "0/0.1/0.2 x blur 0.7/1.0 px; 23 obstacles each)\n"
    )
    print("| gap px | detector | missed | false | LE px mean (max) | RE px mean (max) |")
    print("|---|---|---|---|---|---|")
    for gap in (0.0, 0.25, 0.5, 1.0):
        rows = {"pbpf_lab": [], "pbpf_lab without the overlap test": [], **{k: [] for k in peers}}
        obs = wall_layout(gap)
        for k, (noise, light, blur) in enumerate(
            itertools.product((0.02, 0.05, 0.1), (0.0, 0.1, 0.2), (0.7, 1.0))
        ):
            img = synthesize_scene(
                obs,
                (480, 640),
                rng=900 + k,
                settings=SceneSettings(noise_sigma=noise, gradient=light, blur_sigma_px=blur),
            ).image
            found = {
                "pbpf_lab": detect(img).obstacles_px,
                "pbpf_lab without the overlap test": detect(img, settings=no_overlap).obstacles_px,
                **{n: fn(img) for n, fn in peers.items()},
            }
            for n, f in found.items():
                s = score(f, obs)
                rows[n].append((s.missed, s.false, s.le_px, s.re_px))
        for n, r in rows.items():
            print(f"| {gap:g} | {n} | {_cell(r)} |")
    print()


def size_layout(seed: int, lo=0.8, hi=1.6, n=12, shape=(480, 640)) -> np.ndarray:
    """``n`` obstacles of radii lo-hi template radii, 40 % of them touching another."""
    g = np.random.default_rng(seed)
    obs = []
    for _ in range(5000):
        if len(obs) == n:
            break
        r = g.uniform(lo, hi) * R0
        if obs and g.random() < 0.4:
            x0, y0, q = obs[g.integers(len(obs))]
            a = g.uniform(0, 2 * np.pi)
            x, y = x0 + (q + r) * np.cos(a), y0 + (q + r) * np.sin(a)
        else:
            x, y = g.uniform(r + 5, shape[1] - r - 5), g.uniform(r + 5, shape[0] - r - 5)
        inside = r + 3 < x < shape[1] - r - 3 and r + 3 < y < shape[0] - r - 3
        if inside and all(np.hypot(x - u, y - v) >= r + q - 0.3 for u, v, q in obs):
            obs.append((x, y, r))
    return np.array(obs)


def sizes(layouts: int = 20):
    peers = _peers() or {}
    rr = (0.8 * R0, 1.6 * R0)
    wide = DetectionSettings(radius_range_px=rr)
    print(
        f"## Sizes 0.8x-1.6x the template's radius ({layouts} layouts of 12; the bundled camera)\n"
    )
    print("| detector | missed | false | LE px mean (max) | RE px mean (max) |")
    print("|---|---|---|---|---|")
    rows = {
        "pbpf_lab, default bank (90-102 %)": [],
        f"pbpf_lab --radius-range {rr[0]:.2f}:{rr[1]:.2f}": [],
        **{k: [] for k in peers},
    }
    for seed in range(layouts):
        obs = size_layout(seed)
        img = synthesize_scene(obs, (480, 640), rng=seed).image
        found = [detect(img).obstacles_px, detect(img, settings=wide).obstacles_px]
        found += [fn(img, rr) for fn in peers.values()]
        for n, f in zip(rows, found, strict=True):
            s = score(f, obs)
            rows[n].append((s.missed, s.false, s.le_px, s.re_px))
    for n, r in rows.items():
        print(f"| {n} | {_cell(r)} |")
    print()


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
    print(
        f"## Speed, 640 x 480 ({m.name}, {len(m.truth_px)} obstacles), median of {repeats} "
        f"rounds, each detector alternated with the baseline in rounds of its own\n"
    )
    tpl40 = np.ascontiguousarray(img[143 - 20 : 143 + 20, 395 - 20 : 395 + 20])
    tpl = bundled_template()
    default = DetectionSettings()
    single = DetectionSettings(gmf=dataclasses.replace(default.gmf, scales=(1.0,)))
    variants = {f"bank of {len(default.gmf.scales)} (default)": default, "single filter": single}
    r0 = tpl.radius_px
    for lo, hi in ((0.9, 1.2), (0.8, 1.6), (0.6, 1.8)):
        st = DetectionSettings(radius_range_px=(lo * r0, hi * r0))
        n = len(detect(img, tpl, settings=st).gmf.scales)
        variants[f"--radius-range {lo:g}x-{hi:g}x ({n} filters)"] = st
    detectors = {k: Detector(tpl, settings=st) for k, st in variants.items()}
    for det in detectors.values():
        det.detect(img)  # designs the filter: later frames reuse it
    baseline = {"matchTemplate": lambda: cv2.matchTemplate(img, tpl40, cv2.TM_CCORR_NORMED)}
    # Frames and syntheses in separate rounds: a synthesis churns through tens of MB of
    # temporaries, and a frame timed right after it would pay for the cold caches.
    parts = {k: {p: [] for p in ("load", "correlate", "peaks", "radii", "dc")} for k in variants}

    def one_frame(k, st):
        d = detectors[k].detect(img)
        for p, v in parts[k].items():
            v.append(d.timings_s[p])

    peers = _peers() or {}
    # Each detector alternated with the baseline in rounds of its own: a stream runs one
    # detector, and run in the same rounds the wider banks' scratch (10-20 MB) pushed the
    # default's out of the cache before each of its frames (2.8x then, 2.5x alone).
    t, base_ms = {}, []
    for k, st in variants.items():
        r = interleaved_ms(
            {**baseline, f"{k}: frame": lambda k=k, st=st: one_frame(k, st)}, repeats
        )
        t.update({key: v for key, v in r.items() if "frame" in str(key)})
        base_ms.append(r["matchTemplate"])
    for k, fn in peers.items():
        r = interleaved_ms({**baseline, f"peer {k}": lambda fn=fn: fn(img)}, repeats)
        t.update({key: v for key, v in r.items() if "peer" in str(key)})
    t.update(
        {
            key: v
            for key, v in interleaved_ms(
                {
                    **baseline,
                    **{
                        f"{k}: synthesis": (lambda st=st: detect(img, tpl, settings=st))
                        for k, st in variants.items()
                    },
                },
                max(5, repeats // 5),
            ).items()
            if "synthesis" in str(key)
        }
    )
    t["matchTemplate"] = float(np.median(base_ms))
    print("| step | ms (median) | / matchTemplate (median of per-round ratios) |")
    print("|---|---|---|")
    print(
        f"| cv2.matchTemplate TM_CCORR_NORMED 40x40 (baseline; {min(base_ms):.2f}-"
        f"{max(base_ms):.2f} ms over the variants' rounds) | {t['matchTemplate']:.2f} | 1.00 |"
    )
    for k in variants:
        syn, frame = f"{k}: synthesis", f"{k}: frame"
        print(f"| {k}: filter synthesis + first detection | {t[syn]:.1f} | {t[syn, 'ratio']:.1f} |")
        print(
            f"| {k}: detection per frame, filter cached | {t[frame]:.2f} | "
            f"{t[frame, 'ratio']:.2f} |"
        )
        print(
            "| &nbsp;&nbsp;of which "
            + ", ".join(f"{p} {1e3 * np.median(v):.2f}" for p, v in parts[k].items())
            + " | | |"
        )
    for k in peers:
        print(f"| peer: {k}, per frame | {t['peer ' + k]:.2f} | {t['peer ' + k, 'ratio']:.2f} |")
    print()


def memory_load():
    """A process that streams a 64 MB array through memory on the other core until stopped:
    a neighbour on a shared machine. The speed section under it shows how much of each
    detector's time is memory traffic (``matchTemplate``'s is mostly arithmetic)."""
    code = (
        "import numpy as np\n"
        "a = np.ones(8_000_000); b = np.empty_like(a)\n"
        "while True:\n    np.copyto(b, a)\n"
    )
    return subprocess.Popen([sys.executable, "-c", code])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--skip-sweep", action="store_true")
    ap.add_argument("--layouts", type=int, default=20, help="layouts of the sizes section")
    ap.add_argument("--speed-only", action="store_true", help="only the speed section")
    ap.add_argument(
        "--memory-load",
        action="store_true",
        help="time the speed section with another process streaming memory",
    )
    args = ap.parse_args()
    cv2.setRNGSeed(0)
    if not args.speed_only:
        bundled()
        if not args.skip_sweep:
            sweep()
        side_by_side()
        walls()
        sizes(args.layouts)
    load = memory_load() if args.memory_load else None
    try:
        if load is not None:
            time.sleep(1.0)  # let it start streaming
            print("(with another process streaming a 64 MB array through memory)\n")
        speed(args.repeats)
    finally:
        if load is not None:
            load.kill()
            load.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
