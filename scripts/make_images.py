"""Render the bundled images: the six paper maps, the empty floor and the obstacle template.

Writes, to both ``images/`` (for the README and ``pbpf-lab detect images/map0.png``) and
``pbpf_lab/data/`` (package data, so an installed package has them):

- ``map0.png`` ... ``map5.png``: 640 x 480, 8-bit gray, each map of ``tables.json`` rendered by
  :func:`pbpf_lab.scene.synthesize_scene` with the table's (x, y, r) as the truth, and
  ``mapN.json`` beside it: true obstacles in px and m, the scale, the settings and the seed;
- ``floor.png``: the empty workspace, same floor and lighting (a ``--background`` for the maps);
- ``template.png``: one obstacle of the maps' size, centred in a 64 x 64 crop of a frame of
  the same floor, lighting and camera.

Everything is seeded (``pbpf_lab.maps.BUNDLED_SEEDS``): rerunning rewrites identical files.

    PYTHONPATH=. python scripts/make_images.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbpf_lab.maps import BUNDLED_SEEDS, MAP_NAMES, paper_map  # noqa: E402
from pbpf_lab.output import write_bytes, write_json  # noqa: E402
from pbpf_lab.scene import SceneSettings, synthesize_scene  # noqa: E402
from pbpf_lab.workspace import IMAGE_SIZE_PX, METRES_PER_PX  # noqa: E402

OUT_DIRS = (ROOT / "images", ROOT / "pbpf_lab" / "data")
#: The template's obstacle: the maps' true size (5.4 cm, 19.779 px), centred in its crop.
TEMPLATE_RADIUS_PX = 19.779
TEMPLATE_SIZE_PX = 64


def _png(image_u8: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image_u8)
    assert ok
    return buf.tobytes()


def _meta(
    kind: str,
    seed: int,
    obstacles_px: np.ndarray,
    settings: SceneSettings,
    size_px: tuple[int, int],
    **extra,
) -> dict:
    obs = np.asarray(obstacles_px, dtype=float).reshape(-1, 3)
    return {
        "kind": kind,
        "image_size_px": list(size_px),
        "metres_per_px": METRES_PER_PX,
        "seed": seed,
        "settings": settings.to_dict(),
        "obstacles_px": [{"x": x, "y": y, "r": r} for x, y, r in obs.tolist()],
        "obstacles_m": (obs * METRES_PER_PX).tolist(),
        **extra,
    }


def renders() -> dict[str, tuple[np.ndarray, dict]]:
    """Every bundled image (8-bit) with its metadata, by file stem."""
    st = SceneSettings()
    w, h = IMAGE_SIZE_PX
    out = {}
    for name in MAP_NAMES:
        m = paper_map(name)
        s = m.render(rng=BUNDLED_SEEDS[name], settings=st)
        out[name] = (
            s.to_uint8(),
            _meta(
                "map", BUNDLED_SEEDS[name], m.obstacles_px, st, (w, h), map=name, source=m.source
            ),
        )
    s = synthesize_scene([], (h, w), settings=st, rng=BUNDLED_SEEDS["floor"])
    out["floor"] = (
        s.to_uint8(),
        _meta("floor", BUNDLED_SEEDS["floor"], np.zeros((0, 3)), st, (w, h)),
    )
    cx, cy, k = w // 2, h // 2, TEMPLATE_SIZE_PX // 2
    s = synthesize_scene(
        [(cx, cy, TEMPLATE_RADIUS_PX)], (h, w), settings=st, rng=BUNDLED_SEEDS["template"]
    )
    crop = s.to_uint8()[cy - k : cy + k, cx - k : cx + k]
    out["template"] = (
        crop,
        _meta(
            "template",
            BUNDLED_SEEDS["template"],
            [(k, k, TEMPLATE_RADIUS_PX)],
            st,
            (TEMPLATE_SIZE_PX, TEMPLATE_SIZE_PX),
            crop_of_frame_px=[cx - k, cy - k],
        ),
    )
    return out


def main() -> int:
    for stem, (img, meta) in renders().items():
        for d in OUT_DIRS:
            d.mkdir(parents=True, exist_ok=True)
            write_bytes(d / f"{stem}.png", _png(img))
            write_json(d / f"{stem}.json", meta)
        print(f"{stem}: {img.shape[1]} x {img.shape[0]} px", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
