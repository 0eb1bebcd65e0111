"""Benchmark: detection on photographed floors, with and without the empty floor, beside peers.

    PYTHONPATH=. python benchmarks/bench_floors.py [--patterns DIR]

Needs the ``bench`` extra (``pip install -e '.[bench]'``: scikit-image, whose wheel bundles
three photographed textures and whose ``match_template`` is a peer).

Floors (real photographs, gray):

- **brick** (periodic), **grass**, **gravel** (random): scikit-image's ``data.brick()``,
  ``data.grass()``, ``data.gravel()``, 512 x 512, bundled in its wheel.
- **parquet** (periodic; GIMP's *Parque #1* and *#3*, 64 x 64), **burlap** (a coarse woven
  jute, periodic, 96 x 96), **tiles** (GIMP's *Terra*: interlocking pavers with dark joints,
  periodic, 64 x 64), **flagstones** (*Stone 33*: irregular stones and their joints,
  156 x 156), **granite** (*Granite #1*, polished, veined, 100 x 100) and **marble**
  (*Marble #1*, 128 x 128): patterns of Debian's ``gimp-data`` (``apt-get install
  gimp-data``), tiled; read from ``/usr/share/gimp/2.0/patterns`` or ``--patterns``. Left
  out, and said so, when absent.
- **carpet**: none is to be had here (scikit-image downloads its other textures from the
  network at run time, which this machine cannot reach; GIMP has no carpet).

Each photo becomes the floor's reflectance at two contrasts: ``std 0.06`` (mean 0.62,
standard deviation 0.06, 1.5x the bundled carpet's) and ``photo`` (the photo's own relative
contrast, mean 0.62: brick 23 %, grass 33 %, gravel 31 %, tiles 18 %, flagstones 41 %, granite
56 %, marble 3.5 % of the mean). The six maps' obstacles
that fit a 480 x 512 px frame are composited over it as the bundled scenes are (eq. 2:
markings at random rotations, light +-10 %, blur 0.7 px, noise 0.02), and the empty floor
rendered apart with another noise seed. The table's centres are moved by a fraction of a pixel
(they are whole pixels). Each row is six layouts; missed and false are summed,
LE and RE are the worst layout's (px).

Detectors: pbpf_lab with the floor's statistics from the scene or from the empty floor, as it
was (a plain Hann lag window of 30 px, the mask decided after a 2-px smoothing, no overlap
test, no opening of the supports, the radius from the area) and as it is; as it is with
the radius from the area (a table of its own); OpenCV's ``HoughCircles`` and scikit-image's
``match_template`` + ``peak_local_max`` with the settings of ``benchmarks/_peers.py`` (fixed
on the bundled maps).
"""

from __future__ import annotations

import argparse
import dataclasses
import struct
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _peers import hough, ncc  # noqa: E402

from pbpf_lab.detection import DetectionSettings, detect  # noqa: E402
from pbpf_lab.maps import paper_maps  # noqa: E402
from pbpf_lab.metrics import score  # noqa: E402
from pbpf_lab.scene import synthesize_scene  # noqa: E402
from pbpf_lab.template import bundled_template  # noqa: E402

SHAPE = (480, 512)
GIMP = Path("/usr/share/gimp/2.0/patterns")
#: (name, kind, where): scikit-image's photos, then GIMP's patterns (sub-folder/file).
FLOORS = [
    ("brick", "periodic", "skimage"),
    ("grass", "random", "skimage"),
    ("gravel", "random", "skimage"),
    ("parquet #1", "periodic", "Wood/parque1.pat"),
    ("parquet #3", "periodic", "Wood/parque3.pat"),
    ("burlap", "periodic", "Fabric/burlap.pat"),
    ("tiles", "periodic", "Stone/terra.pat"),
    ("flagstones", "random", "Stone/stone33.pat"),
    ("granite", "random", "Stone/granite1.pat"),
    ("marble", "random", "Stone/marble1.pat"),
]
# As it was: a plain Hann lag window of 30 px, the mask decided after a 2-px smoothing and
# grown by 3 px (1 + the smoothing's 2), no overlap test, no opening of the supports, the
# radius from the support's area.
AREA = DetectionSettings(radius_method="area")
BEFORE = dataclasses.replace(
    DetectionSettings(),
    max_overlap=1.0,
    opening_frac=0.0,
    radius_method="area",
    gmf=dataclasses.replace(
        DetectionSettings().gmf,
        lag_window="hann",
        max_lag_px=30.0,
        mask_smooth_frac=0.0,
        mask_dilation_px=1,
    ),
)


def read_gimp_pattern(path: Path) -> np.ndarray:
    """A GIMP ``.pat`` file (a big-endian header, then 8-bit pixels) as gray in [0, 1]."""
    data = path.read_bytes()
    header, _, w, h, depth = struct.unpack(">5I", data[:20])
    if data[20:24] != b"GPAT":
        raise ValueError(f"{path} is not a GIMP pattern")
    px = np.frombuffer(data[header : header + w * h * depth], np.uint8).reshape(h, w, depth)
    px = px.astype(float) / 255
    return px[..., :3] @ [0.299, 0.587, 0.114] if depth >= 3 else px[..., 0]


def photo(where: str, name: str, patterns: Path) -> np.ndarray | None:
    if where == "skimage":
        from skimage import data

        return getattr(data, name)().astype(float) / 255
    path = patterns / where
    return read_gimp_pattern(path) if path.exists() else None


def floor_reflectance(gray: np.ndarray, contrast: str) -> np.ndarray:
    h, w = SHAPE
    tiled = np.tile(gray, (-(-h // gray.shape[0]), -(-w // gray.shape[1])))[:h, :w]
    if contrast == "photo":
        return np.clip(0.62 * tiled / tiled.mean(), 0, 1)
    return 0.62 + 0.06 * (tiled - tiled.mean()) / tiled.std()


def layouts():
    """The maps' obstacles that fit the frame, moved by a fraction of a pixel (the table's
    centres are whole pixels, which would flatter a detector without sub-pixel refinement)."""
    for k, m in enumerate(paper_maps()):
        o = m.truth_px + [0.37 + 0.11 * k, 0.61 - 0.07 * k, 0.0]
        yield m.name, o[(o[:, 0] + o[:, 2] < SHAPE[1] - 2) & (o[:, 1] + o[:, 2] < SHAPE[0] - 2)]


def cell(rows) -> str:
    r = np.array(rows, dtype=float)
    le = np.nanmax(r[:, 2]) if np.isfinite(r[:, 2]).any() else np.nan
    re = np.nanmax(r[:, 3]) if np.isfinite(r[:, 3]).any() else np.nan
    return f"{int(r[:, 0].sum())}/{int(r[:, 1].sum())}, {le:.2f}/{re:.2f}"


def main() -> int:  # noqa: C901 - one table per floor, its rows and the peers side by side
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--patterns", type=Path, default=GIMP, help="GIMP's patterns folder (Debian's gimp-data)"
    )
    args = ap.parse_args()
    tpl = bundled_template()
    r0 = tpl.radius_px
    print("## Photographed floors (six layouts per row; cells: missed/false, worst LE/RE px)\n")
    print(
        "| floor | kind | contrast | floor statistics | pbpf_lab before (Hann lag window) "
        "| pbpf_lab | DC min | HoughCircles | match_template |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    missing, seconds = [], {"pbpf_lab": [], "HoughCircles": [], "match_template": []}
    worse, by_radius = [], []
    for name, kind, where in FLOORS:
        gray = photo(where, name, args.patterns)
        if gray is None:
            missing.append(name)
            continue
        for contrast in ("std 0.06", "photo"):
            fl = floor_reflectance(gray, contrast)
            cases = []
            for k, (_, obs) in enumerate(layouts()):
                scene = synthesize_scene(obs, SHAPE, rng=700 + k, floor=fl)
                empty = synthesize_scene([], SHAPE, rng=800 + k, floor=fl).image
                cases.append((obs, scene.image, empty))
            peers = {}
            for peer, fn in (
                ("HoughCircles", lambda im: hough(im, (0.85 * r0, 1.1 * r0))),
                ("match_template", lambda im: ncc(im, tpl)),
            ):
                rows = []
                for obs, img, _ in cases:
                    t = time.perf_counter()
                    found = fn(img)
                    seconds[peer].append(time.perf_counter() - t)
                    s = score(found, obs)
                    rows.append((s.missed, s.false, s.le_px, s.re_px))
                peers[peer] = rows
            for stats in ("scene", "empty floor"):
                out = {}
                dcs = []
                for label, st in (
                    ("before", BEFORE),
                    ("now", DetectionSettings()),
                    ("by area", AREA),
                ):
                    rows = []
                    for obs, img, empty in cases:
                        t = time.perf_counter()
                        d = detect(
                            img, background=empty if stats == "empty floor" else None, settings=st
                        )
                        if label == "now":
                            seconds["pbpf_lab"].append(time.perf_counter() - t)
                            dcs.append(d.dc)
                        s = score(d.obstacles_px, obs)
                        rows.append((s.missed, s.false, s.le_px, s.re_px))
                    out[label] = rows
                now = np.array(out["now"], dtype=float)
                by_radius.append(
                    (
                        name,
                        contrast,
                        stats,
                        np.nanmax(np.array(out["by area"], float)[:, 3]),
                        np.nanmax(now[:, 3]),
                    )
                )
                for peer, rows in peers.items():
                    p = np.array(rows, dtype=float)
                    ours, theirs = now[:, :2].sum(), p[:, :2].sum()
                    if ours > theirs or (
                        ours == theirs
                        and (
                            np.nanmax(now[:, 2]) > np.nanmax(p[:, 2])
                            or np.nanmax(now[:, 3]) > np.nanmax(p[:, 3])
                        )
                    ):
                        worse.append(f"{name} {contrast} {stats} vs {peer}")
                print(
                    f"| {name} | {kind} | {contrast} | {stats} | {cell(out['before'])} "
                    f"| {cell(out['now'])} | {np.nanmin(dcs):.3f} "
                    f"| {cell(peers['HoughCircles'])} | {cell(peers['match_template'])} |"
                )
    print()
    if missing:
        print(f"Not run (GIMP's patterns not found in {args.patterns}): {', '.join(missing)}.")
    print("No photographed carpet could be had on this machine.")
    print(
        "Rows where pbpf_lab is not better than a peer (fewer missed + false, or as few and "
        f"neither worst LE nor worst RE larger): {', '.join(worse) if worse else 'none'}."
    )
    print(
        "Wall time per frame, median (ms; the GMF's includes designing its filter): "
        + ", ".join(f"{k} {1e3 * np.median(v):.1f}" for k, v in seconds.items())
        + "\n"
    )
    print("## The radius at the edges against the support's area (eq. 10), worst layout's RE px\n")
    print("| floor | contrast | floor statistics | by area | at the edges (default) |")
    print("|---|---|---|---|---|")
    for name, contrast, stats, area, edges in by_radius:
        print(f"| {name} | {contrast} | {stats} | {area:.2f} | {edges:.2f} |")
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
