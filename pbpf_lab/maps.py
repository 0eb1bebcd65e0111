"""The paper's six maps (Tables 1 and 2), bundled with the package.

``data/tables.json`` holds the tables cleaned (see ``docs/method.md`` §9): obstacles in pixels
as the paper detected them, each map's mission in metres and the paper's planning results.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import UnknownMapError
from .workspace import IMAGE_SIZE_PX, METRES_PER_PX, Workspace

MAP_NAMES = ("map0", "map1", "map2", "map3", "map4", "map5")
#: Seeds of the bundled renderings ``data/<name>.png`` (``scripts/make_images.py``): each map's
#: frame (its markings' rotations and sensor noise), the empty floor and the template's photo.
#: The floor texture itself is fixed by ``SceneSettings.floor_seed``, shared by all of them.
BUNDLED_SEEDS = {**{n: 100 + k for k, n in enumerate(MAP_NAMES)}, "floor": 200, "template": 300}


def data_path(name: str) -> Path:
    """Path of a file bundled in ``pbpf_lab/data``."""
    return Path(str(resources.files("pbpf_lab") / "data" / name))


@dataclass(frozen=True)
class PaperResult:
    """The paper's Table 2 column for one map: best gains and path lengths over its runs (m)."""

    ka: float
    kr: float
    best_m: float
    mean_m: float
    worst_m: float
    std_m: float
    runs: int


@dataclass(frozen=True, eq=False)
class PaperMap:
    """One of the paper's maps: obstacles (px), mission (m), and the paper's result."""

    name: str
    obstacles_px: np.ndarray
    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    paper: PaperResult
    source: str
    metres_per_px: float = METRES_PER_PX
    image_size_px: tuple[int, int] = IMAGE_SIZE_PX

    def workspace(self) -> Workspace:
        """The map's workspace in metres (true obstacles, the paper's scale)."""
        return Workspace.from_px(self.obstacles_px, self.metres_per_px, self.image_size_px)

    @property
    def image_path(self) -> Path:
        """The bundled rendering of this map (``data/<name>.png``)."""
        return data_path(f"{self.name}.png")

    @property
    def truth_px(self) -> np.ndarray:
        """The true obstacles of the bundled rendering, ``(x_px, y_px, r_px)``: the table's."""
        return self.obstacles_px

    def render(self, rng=None, settings=None):
        """Render this map with the synthetic camera (:func:`pbpf_lab.scene.synthesize_scene`).

        ``render(rng=BUNDLED_SEEDS[name])`` with default settings is the bundled image.
        """
        from .scene import SceneSettings, synthesize_scene

        w, h = self.image_size_px
        return synthesize_scene(
            self.obstacles_px,
            (h, w),
            settings=settings or SceneSettings(),
            rng=rng,
            metres_per_px=self.metres_per_px,
        )

    def scene(self):
        """The bundled image (``data/<name>.png``) as a :class:`~pbpf_lab.scene.Scene` with its
        true obstacles.
        """
        from .scene import Scene, load_image

        return Scene(
            load_image(self.image_path),
            self.metres_per_px,
            self.obstacles_px,
            seed=BUNDLED_SEEDS[self.name],
        )


@lru_cache(maxsize=1)
def _tables() -> dict:
    return json.loads(data_path("tables.json").read_text())


def paper_map(name: str) -> PaperMap:
    """Return one of the paper's maps by name (``"map0"`` ... ``"map5"``).

    Examples
    --------
    >>> m = paper_map("map0")
    >>> m.obstacles_px.shape, m.start_m
    ((9, 3), (1.305, 0.653))
    """
    maps = _tables()["maps"]
    if name not in maps:
        raise UnknownMapError(f"unknown map {name!r}; bundled maps: {', '.join(MAP_NAMES)}")
    m = maps[name]
    obs = np.array([(o["x"], o["y"], o["r"]) for o in m["obstacles_px"]], dtype=float)
    obs.setflags(write=False)
    p = m["paper_result"]
    return PaperMap(
        name=name,
        obstacles_px=obs,
        start_m=tuple(m["mission_m"]["start"]),
        goal_m=tuple(m["mission_m"]["goal"]),
        paper=PaperResult(**{k: p[k] for k in PaperResult.__dataclass_fields__}),
        source=m["source"],
        metres_per_px=float(_tables()["metres_per_px"]),
        image_size_px=tuple(_tables()["image_size_px"]),
    )


def paper_maps() -> tuple[PaperMap, ...]:
    """All six maps, in order."""
    return tuple(paper_map(n) for n in MAP_NAMES)


def paper_detection_metrics() -> dict[str, float]:
    """The paper's detection figures: DC, LE and RE means and standard deviations."""
    return dict(_tables()["paper_detection_metrics"])
