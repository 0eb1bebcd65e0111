"""Benchmark of the vision stage through a webcam over a lab floor (issue 18), peers beside it.

    PYTHONPATH=. python benchmarks/bench_webcam.py [--layouts N] [--rows NAME,...] [--speed-only]

Every row draws ``--layouts`` random floors (seeds 0, 1, ...; 10-13 obstacles of the
bundled obstacle's size, 90-100 %, a third of them touching another) through the camera model
of ``benchmarks/_webcam.py`` and detects them:

- **pbpf_lab** as a user would call it for that row (the call is in the row's name: no
  options, ``metres_per_px``, ``background``, ``polarity="bright"``, a colour template);
- **HoughCircles** and **match_template** (``benchmarks/_peers.py``: tuned once on the
  bundled maps and then fixed), told the obstacles' size at the frame's resolution (the
  radius range of the truth for HoughCircles, the bundled template scaled to the frame for
  match_template) and given the frame's luma.

Cells: missed/false, mean LE px (worst layout's). The targets: 0 missed and 0 false, LE at most
0.5 px (1 px at defocus 3 px and at 15 px of motion), fewer errors than both peers (or as few
and a smaller LE). The row of bright obstacles with the bundled (dark) template must find
none and say why (its hint is shown).

A whole run (every row, six layouts, the speed) writes its tables to
``benchmarks/results/bench_webcam.md``. ``--speed-only`` times the default per frame (the
designed filter kept) and one call that designs its filter, against ``cv2.matchTemplate``
(TM_CCORR_NORMED, a template of the obstacle's size at that resolution) at 640 x 480 and
1280 x 960, alternated in rounds.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _webcam as W  # noqa: E402
import cv2  # noqa: E402
from _results import record  # noqa: E402

from pbpf_lab.metrics import score  # noqa: E402
from pbpf_lab.template import bundled_template, make_template  # noqa: E402

R_M = W.OBSTACLE_R_M
ORANGE, BEIGE = (0.95, 0.55, 0.2), (0.80, 0.72, 0.56)


# --------------------------------------------------------------------------------------------
# Floors
# --------------------------------------------------------------------------------------------


def _things(seed: int, kinds: tuple) -> dict:
    """Tape, boxes, sheets and robots for a layout (what ``kinds`` names), in free floor."""
    gen = np.random.default_rng(1000 + seed)
    out: dict = {"tape": (), "boxes": (), "sheets": (), "robots": ()}
    keep: list[tuple] = []
    if "tape" in kinds:
        ys = gen.uniform(0.2, 1.1, 2)
        lanes = tuple(
            W.Tape(((0.0, y), (1.74, y + gen.uniform(-0.05, 0.05))), gen.uniform(0.019, 0.05))
            for y in ys
        )
        cx, cy = gen.uniform(0.25, 1.5), gen.uniform(0.2, 1.1)
        cross = (
            W.Tape(((cx - 0.12, cy), (cx + 0.12, cy)), 0.025),
            W.Tape(((cx, cy - 0.12), (cx, cy + 0.12)), 0.025),
        )
        out["tape"] = lanes + cross
    if "boxes" in kinds:
        boxes = []
        for _ in range(3):
            x, y = gen.uniform(0.12, 1.62), gen.uniform(0.12, 1.18)
            side = 2 * R_M * gen.uniform(0.9, 1.05)
            boxes.append(W.Box(x, y, side, gen.uniform(0, 90)))
            keep.append((x, y, 0.75 * side + 0.01))
        out["boxes"] = tuple(boxes)
    if "text" in kinds:
        sheets = []
        for k in range(2):
            x, y = gen.uniform(0.25, 1.5), gen.uniform(0.2, 1.1)
            lines = ("PBPF LAB", f"team {k + 1}", "do not move") if k == 0 else ("GOAL",)
            th = 0.03 if k == 0 else 0.07
            sheets.append(W.Sheet(x, y, lines, text_height_m=th, angle_deg=gen.uniform(-20, 20)))
            keep.append((x, y, 0.2))
        out["sheets"] = tuple(sheets)
    if "robots" in kinds:
        robots = []
        for _ in range(2):
            x, y = gen.uniform(0.15, 1.6), gen.uniform(0.15, 1.15)
            robots.append(W.Robot(x, y, gen.uniform(0, 360)))
            keep.append((x, y, 0.12))
        out["robots"] = tuple(robots)
    out["keep_out"] = tuple(keep)
    return out


def floor_scene(seed: int, kinds: tuple = (), **paint) -> W.FloorScene:
    """A layout: 10-13 obstacles (and the things ``kinds`` names) on the carpet."""
    things = _things(seed, kinds)
    keep = things.pop("keep_out")
    n = 10 + seed % 4
    obs = W.random_obstacles(seed, n, keep_out=keep)
    return W.FloorScene(obstacles_m=obs, marking_seed=seed, **things, **paint)


# --------------------------------------------------------------------------------------------
# Rows
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Row:
    name: str
    cond: W.WebcamConditions = W.WebcamConditions()
    kinds: tuple = ()
    paint: dict = field(default_factory=dict)
    call: str = "default"  # how pbpf_lab is called: see detect_row
    le_target: float = 0.5
    expect_none: bool = False


def rows() -> list[Row]:
    c = W.WebcamConditions()
    hi = dataclasses.replace(c, size_px=(1280, 960))
    fhd = dataclasses.replace(c, size_px=(1920, 1080), supersample=2)
    bright = {"obstacle": (0.85,), "marking": None, "floor": (0.22,)}
    colour = dataclasses.replace(c, colour=True)
    orange = {"obstacle": ORANGE, "floor": BEIGE, "marking": None}
    return [
        Row("640 x 480, the bundled camera", c),
        Row("640 x 480, `metres_per_px` given", c, call="scale"),
        Row("1280 x 960, no options", hi),
        Row("1280 x 960, `metres_per_px` given", hi, call="scale"),
        Row("1920 x 1080 (16:9, wider), no options", fhd),
        Row("1920 x 1080 (16:9, wider), `metres_per_px` given", fhd, call="scale"),
        Row("exposure x0.5", dataclasses.replace(c, exposure=0.5)),
        Row("exposure x0.4", dataclasses.replace(c, exposure=0.4)),
        Row("exposure x0.3, 1280 x 960", dataclasses.replace(hi, exposure=0.3)),
        Row("exposure x1.4 (marking saturated)", dataclasses.replace(c, exposure=1.4)),
        Row("exposure x1.6 (floor saturating)", dataclasses.replace(c, exposure=1.6)),
        Row("gamma 2.2 (an sRGB response)", dataclasses.replace(c, gamma=2.2)),
        Row("defocus sigma 2 px", dataclasses.replace(c, defocus_sigma_px=2.0)),
        Row("defocus sigma 3 px", dataclasses.replace(c, defocus_sigma_px=3.0), le_target=1.0),
        Row("defocus sigma 3 px, 1280 x 960", dataclasses.replace(hi, defocus_sigma_px=3.0)),
        Row("motion blur 9 px", dataclasses.replace(c, motion_px=9.0, motion_angle_deg=35)),
        Row(
            "motion blur 15 px",
            dataclasses.replace(c, motion_px=15.0, motion_angle_deg=-60),
            le_target=1.0,
        ),
        Row("JPEG quality 60", dataclasses.replace(c, jpeg_quality=60)),
        Row(
            "JPEG quality 30, noise 0.04", dataclasses.replace(c, jpeg_quality=30, noise_sigma=0.04)
        ),
        Row("floor tape (lane lines, a start cross)", c, kinds=("tape",)),
        Row("floor tape, with `background`", c, kinds=("tape",), call="background"),
        Row("square boxes of an obstacle's size", c, kinds=("boxes",)),
        Row("printed text", c, kinds=("text",)),
        Row("printed text, with `background`", c, kinds=("text",), call="background"),
        Row("robots", c, kinds=("robots",)),
        Row(
            "tape, boxes, text and robots, 1280 x 960",
            hi,
            kinds=("tape", "boxes", "text", "robots"),
        ),
        Row("colour: orange on beige, the bundled (gray) template", colour, paint=orange),
        Row("colour: orange on beige, a colour template", colour, paint=orange, call="colour"),
        Row(
            "bright obstacles on a dark floor, the bundled (dark) template",
            c,
            paint=bright,
            expect_none=True,
        ),
        Row(
            'bright obstacles on a dark floor, `polarity="bright"`', c, paint=bright, call="bright"
        ),
    ]


def colour_template(paint: dict) -> np.ndarray:
    """One obstacle photographed by the colour camera, cropped: as a user makes a template."""
    one = W.FloorScene(obstacles_m=((0.87, 0.6525, R_M),), **paint)
    f = W.render(one, W.WebcamConditions(colour=True), rng=99)
    return f.image[240 - 32 : 240 + 32, 320 - 32 : 320 + 32]


def detect_row(row: Row, frame: W.Frame, scene: W.FloorScene, seed: int):
    from pbpf_lab.detection import DetectionSettings, detect

    kw: dict = {}
    if row.call == "scale":
        kw["metres_per_px"] = frame.metres_per_px
    elif row.call == "background":
        empty = dataclasses.replace(scene, obstacles_m=())
        kw["background"] = W.render(empty, row.cond, rng=10_000 + seed).image
    elif row.call == "bright":
        kw["settings"] = DetectionSettings(polarity="bright")
    elif row.call == "colour":
        kw["template"] = make_template(colour_template(row.paint))
    return detect(frame.image, **kw)


def peers(frame: W.Frame):
    import _peers

    gray = frame.image
    if gray.ndim == 3:
        gray = cv2.cvtColor(gray, cv2.COLOR_RGB2GRAY)
    g = gray.astype(np.float32) / 255
    r = R_M / frame.metres_per_px
    tpl = bundled_template()
    z = r / tpl.radius_px
    return {
        "HoughCircles": _peers.hough(g, (0.85 * r, 1.1 * r)),
        "match_template": _peers.ncc(g, tpl.scaled(z) if abs(z - 1) > 1e-6 else tpl),
    }


def cell(scores) -> tuple[str, int, float]:
    missed = sum(s.missed for s in scores)
    false = sum(s.false for s in scores)
    les = [s.le_px for s in scores if np.isfinite(s.le_px)]
    le = float(np.mean(les)) if les else float("nan")
    worst = float(np.max(les)) if les else float("nan")
    return f"{missed}/{false}, {le:.2f} ({worst:.2f})", missed + false, worst


def run_rows(selected, n_layouts: int) -> None:
    print(
        f"## Through the webcam model ({n_layouts} layouts per row; cells: missed/false, "
        "mean LE px (worst layout's))\n"
    )
    print(
        "| condition | obstacles | pbpf_lab | HoughCircles | match_template | what pbpf_lab used |"
    )
    print("|---|---|---|---|---|---|")
    failing = []
    for row in selected:
        res: dict[str, list] = {"pbpf_lab": [], "HoughCircles": [], "match_template": []}
        n_true, said = 0, ""
        for seed in range(n_layouts):
            scene = floor_scene(seed, row.kinds, **row.paint)
            frame = W.render(scene, row.cond, rng=seed)
            n_true += len(frame.truth_px)
            d = detect_row(row, frame, scene, seed)
            if row.expect_none:
                res["pbpf_lab"].append(score(d.obstacles_px, np.zeros((0, 3))))
            else:
                res["pbpf_lab"].append(score(d.obstacles_px, frame.truth_px))
            said = said or _said(d, row)
            for k, v in peers(frame).items():
                res[k].append(score(v, frame.truth_px))
        cells = {k: cell(v) for k, v in res.items()}
        if row.expect_none:
            n_found = sum(s.n_detected for s in res["pbpf_lab"])
            cells["pbpf_lab"] = (f"{n_found} found", n_found, 0.0)
        print(
            f"| {row.name} | {n_true} | {cells['pbpf_lab'][0]} | {cells['HoughCircles'][0]} | "
            f"{cells['match_template'][0]} | {said} |",
            flush=True,
        )
        _, bad, worst = cells["pbpf_lab"]
        if bad or (not row.expect_none and not worst <= row.le_target):
            failing.append(row.name)
        elif not row.expect_none and not all(
            bad < cells[p][1] or (bad == cells[p][1] and worst < cells[p][2])
            for p in ("HoughCircles", "match_template")
        ):
            failing.append(row.name + " (a peer as good)")
    print()
    print(f"Rows off target: {', '.join(failing) if failing else 'none'}.\n")


def _said(d, row: Row) -> str:
    design = getattr(d, "design", None)
    if row.expect_none:
        return d.reason.replace("|", "/")
    return "" if design is None else design.summary().replace("|", "/")[:150]


# --------------------------------------------------------------------------------------------
# Speed
# --------------------------------------------------------------------------------------------


def interleaved_ms(fns: dict, repeats: int) -> dict:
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


def speed(repeats: int) -> None:
    from pbpf_lab.detection import Detector, detect

    print(
        f"## Speed (median of {repeats} rounds, each detector step alternated with the "
        "baseline in rounds of its own; the ratio is the median of the per-round ratios)\n"
    )
    print("| frame | step | ms (median) | / matchTemplate |")
    print("|---|---|---|---|")
    for size in ((640, 480), (1280, 960)):
        cond = dataclasses.replace(W.WebcamConditions(), size_px=size)
        frame = W.render(floor_scene(3), cond, rng=3)
        img = frame.image.astype(np.float32) / 255
        k = int(round(R_M / frame.metres_per_px))  # the obstacle's radius at this resolution
        (x, y, _), *_ = frame.truth_px
        tpl = np.ascontiguousarray(img[int(y) - k : int(y) + k, int(x) - k : int(x) + k])
        det = Detector()
        det.detect(img)
        parts = {p: [] for p in ("load", "correlate", "peaks", "radii", "dc")}

        def one_frame(det=det, img=img, parts=parts):
            d = det.detect(img)
            for p, v in parts.items():
                v.append(d.timings_s[p])

        def baseline(img=img, tpl=tpl):
            cv2.matchTemplate(img, tpl, cv2.TM_CCORR_NORMED)

        per = interleaved_ms({"matchTemplate": baseline, "frame": one_frame}, repeats)
        one = interleaved_ms(
            {"matchTemplate": baseline, "design": lambda img=img: detect(img)},
            max(5, repeats // 4),
        )
        w, h = size
        rows = [
            (f"cv2.matchTemplate TM_CCORR_NORMED {2 * k}x{2 * k} (baseline)", per, "matchTemplate"),
            ("pbpf_lab per frame, filter kept (`Detector.detect`)", per, "frame"),
            ("pbpf_lab one call that designs its filter (`detect`)", one, "design"),
        ]
        for name, res, key in rows:
            print(f"| {w} x {h} | {name} | {res[key]:.2f} | {res[key, 'ratio']:.2f} |")
        split = ", ".join(f"{p} {1e3 * np.median(v):.2f}" for p, v in parts.items())
        print(f"| {w} x {h} | &nbsp;&nbsp;of which {split} | | |")
    print()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=6)
    ap.add_argument("--rows", default="", help="comma-separated parts of row names to run")
    ap.add_argument("--repeats", type=int, default=40)
    ap.add_argument("--speed-only", action="store_true")
    ap.add_argument("--skip-speed", action="store_true")
    args = ap.parse_args()
    # Only a whole run (every row, six layouts, the speed) is written to benchmarks/results.
    whole = args.layouts == 6 and not args.rows and not (args.speed_only or args.skip_speed)
    with record("bench_webcam", save_it=whole):
        if not args.speed_only:
            sel = rows()
            if args.rows:
                keys = [k.strip() for k in args.rows.split(",")]
                sel = [r for r in sel if any(k in r.name for k in keys)]
            run_rows(sel, args.layouts)
        if not args.skip_speed:
            speed(args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
