"""Printed ArUco markers at known floor positions: the floor's homography found in every frame.

Four square markers (ids 0-3 of OpenCV's ``DICT_4X4_50`` by default) lie flat on the floor,
their edges along the floor's x and y axes, their centres measured with a tape
(:class:`MarkerLayout`). In a frame ``cv2.aruco.ArucoDetector`` finds each marker's four
corners to sub-pixel precision; the centre of a marker is where its diagonals cross, which a
homography keeps (a projective map preserves lines and their intersections), so the four
centres give the floor's homography whatever way each marker was turned
(:func:`floor_from_markers`). Each marker's corners, matched to the nearest corner of its
square on the floor through that first fit, are then added and the homography fitted again
over all of them (Hartley and Zisserman, §4.1, least squares): 20 points instead of 4. A
corner that lands more than a quarter of a side away from any (a marker not laid square) is
left out, its centre kept.

:func:`marker_sheet` draws the markers to print, at their size, with their ids;
docs/camera.md says where they go.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import cv2
import numpy as np

from . import checks
from .camera import CameraModel, read_json
from .errors import CalibrationError
from .floor import FloorMap
from .workspace import MAX_EXTENT_M

#: The dictionary used unless a layout names another.
DEFAULT_DICTIONARY = "DICT_4X4_50"
#: A printed marker's default side, m: 29 px across at the paper's 2.7 mm/px, about 5 px per
#: cell of a 4 x 4 marker with its border.
DEFAULT_SIDE_M = 0.08
#: Largest layout file read, bytes.
MAX_LAYOUT_FILE_BYTES = 1 << 20
#: Fewest markers a frame must show.
MIN_MARKERS = 3


def _dictionary(name: str):
    if not isinstance(name, str) or not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
        raise CalibrationError(
            f"unknown ArUco dictionary {name!r} (e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250)"
        )
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


@dataclass(frozen=True)
class MarkerLayout:
    """Where the printed markers lie on the floor.

    Attributes
    ----------
    centres_m : dict of int to (float, float)
        Each marker id's centre on the floor, m.
    side_m : float
        The printed side of a marker (its black square), m. Default :data:`DEFAULT_SIDE_M`.
    dictionary : str
        OpenCV's predefined dictionary. Default :data:`DEFAULT_DICTIONARY`.

    Examples
    --------
    >>> lay = MarkerLayout.at_corners(1.6, 1.2)
    >>> lay.centres_m[2]
    (1.56, 1.16)
    """

    centres_m: dict
    side_m: float = DEFAULT_SIDE_M
    dictionary: str = DEFAULT_DICTIONARY

    def __post_init__(self) -> None:
        """Check the dictionary, the side and every id and centre."""
        d = _dictionary(self.dictionary)
        checks.setting(self, "side_m", checks.in_range, 0.005, 10.0, CalibrationError)
        if not isinstance(self.centres_m, dict) or len(self.centres_m) < MIN_MARKERS:
            raise CalibrationError(
                f"a marker layout needs at least {MIN_MARKERS} markers (id: [x_m, y_m])"
            )
        n = d.bytesList.shape[0]
        centres = {}
        for key, xy in self.centres_m.items():
            i = checks.integer(
                "marker id", int(key) if str(key).isdigit() else key, 0, n - 1, CalibrationError
            )
            try:
                x, y = xy
            except (TypeError, ValueError):
                raise CalibrationError(f"marker {i}: its centre must be [x_m, y_m]") from None
            centres[i] = tuple(
                checks.in_range(f"marker {i} {a}", v, -MAX_EXTENT_M, MAX_EXTENT_M, CalibrationError)
                for a, v in (("x", x), ("y", y))
            )
        object.__setattr__(self, "centres_m", dict(sorted(centres.items())))

    @classmethod
    def at_corners(
        cls,
        width_m: float,
        height_m: float,
        side_m: float = DEFAULT_SIDE_M,
        inset_m: float | None = None,
    ) -> MarkerLayout:
        """Markers 0-3 inside the corners of the workspace ``[0, W] x [0, H]``: 0 upper left
        (at the origin), 1 upper right, 2 lower right, 3 lower left, each centre ``inset_m``
        (default half a side) in from both edges.
        """
        i = side_m / 2 if inset_m is None else inset_m
        return cls(
            {0: (i, i), 1: (width_m - i, i), 2: (width_m - i, height_m - i), 3: (i, height_m - i)},
            side_m,
        )

    def corners_m(self, marker_id: int) -> np.ndarray:
        """The floor corners of a marker's square, ``(4, 2)`` m."""
        x, y = self.centres_m[marker_id]
        h = self.side_m / 2
        return np.array([[x - h, y - h], [x + h, y - h], [x + h, y + h], [x - h, y + h]])

    def to_dict(self) -> dict:
        """The layout file's content."""
        return {
            "dictionary": self.dictionary,
            "side_m": self.side_m,
            "markers": {str(k): list(v) for k, v in self.centres_m.items()},
        }

    @classmethod
    def from_mapping(cls, data: object, source: str = "marker layout") -> MarkerLayout:
        """A layout from decoded JSON: ``{"markers": {"0": [x, y], ...}, "side_m": ...,
        "dictionary": ...}``.
        """
        if not isinstance(data, dict) or not isinstance(data.get("markers"), dict):
            raise CalibrationError(
                f'{source}: expected {{"markers": {{"0": [x_m, y_m], ...}}, "side_m": S}}'
            )
        try:
            return cls(
                data["markers"],
                data.get("side_m", DEFAULT_SIDE_M),
                data.get("dictionary", DEFAULT_DICTIONARY),
            )
        except CalibrationError as exc:
            raise CalibrationError(f"{source}: {exc}") from None


def read_marker_layout(path: str | os.PathLike) -> MarkerLayout:
    """Read a marker layout file (JSON, :meth:`MarkerLayout.to_dict`'s shape)."""
    data = read_json(path, MAX_LAYOUT_FILE_BYTES, "marker layout")
    return MarkerLayout.from_mapping(data, f"marker layout {os.fsdecode(path)}")


def find_markers(image, dictionary: str = DEFAULT_DICTIONARY) -> dict[int, np.ndarray]:
    """The ArUco markers in a frame: id → its corners ``(4, 2)`` px (top left, top right,
    bottom right, bottom left as printed), refined to sub-pixel.
    """
    from .camera import _gray_u8

    detector = cv2.aruco.ArucoDetector(_dictionary(dictionary), _parameters())
    corners, ids, _ = detector.detectMarkers(_gray_u8(image))
    if ids is None:
        return {}
    found: dict[int, np.ndarray] = {}
    for c, i in zip(corners, ids.ravel(), strict=True):
        if int(i) not in found:  # a marker printed twice: the first one
            found[int(i)] = _grown(c.reshape(4, 2).astype(np.float64), CONTOUR_INSET_PX)
    return found


#: The refined contour runs through the centres of the black border's outermost pixels, half
#: a pixel inside its edge (measured on synthetic frames: corners 0.5 px inside each edge;
#: moved out by it, their mean error is under 0.06 px, RMS 0.15 px). OpenCV's other
#: refinements measured worse here: SUBPIX 0.2 px inside, APRILTAG half a pixel off and 7x
#: slower (190 against 27 ms a 640 x 480 frame).
CONTOUR_INSET_PX = 0.5


def _parameters():
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
    return p


def _grown(quad: np.ndarray, by_px: float) -> np.ndarray:
    """A quadrilateral with each edge moved outwards by ``by_px``."""
    c = quad.mean(0)
    lines = []
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        t = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
        n = np.array([t[1], -t[0]])
        if np.dot(n, (a + b) / 2 - c) < 0:
            n = -n
        lines.append((a + by_px * n, t))
    out = []
    for k in range(4):
        (p1, t1), (p2, t2) = lines[k - 1], lines[k]
        s = np.linalg.solve(np.column_stack([t1, -t2]), p2 - p1)[0]
        out.append(p1 + s * t1)
    return np.array(out)


def _centre(quad: np.ndarray) -> np.ndarray:
    """Where a quadrilateral's diagonals cross."""
    a, b, c, d = quad
    l1 = np.cross([*a, 1.0], [*c, 1.0])
    l2 = np.cross([*b, 1.0], [*d, 1.0])
    p = np.cross(l1, l2)
    return p[:2] / p[2]


def floor_from_markers(image, layout: MarkerLayout, camera: CameraModel | None = None) -> FloorMap:
    """The floor map of a frame from the printed markers it shows.

    Raises
    ------
    CalibrationError
        Fewer than :data:`MIN_MARKERS` of the layout's markers found (the missing ids named).

    Examples
    --------
    >>> from pbpf_lab.floor import FloorMap
    >>> cam = CameraModel([[700, 0, 319.5], [0, 700, 239.5], [0, 0, 1]], [0] * 5, (640, 480))
    >>> lay = MarkerLayout.at_corners(0.6, 0.45, side_m=0.06)
    >>> floor = np.pad(marker_floor(lay, 0.001), 20, constant_values=1.0)
    >>> true = FloorMap.from_pose(cam, (0.2, 0, 0), (-0.3, -0.2, 1.0))
    >>> frame = true.render_floor(floor, 0.001, origin_m=(-0.02, -0.02), fill=1.0)
    >>> fm = floor_from_markers(frame, lay, cam)
    >>> err = np.hypot(*(fm.to_floor(true.to_pixels([[0.3, 0.2]])) - [0.3, 0.2]).T)
    >>> len(fm.points), bool(err[0] < 0.001)
    (20, True)
    """
    found = find_markers(image, layout.dictionary)
    ids = [i for i in layout.centres_m if i in found]
    if len(ids) < MIN_MARKERS:
        missing = [i for i in layout.centres_m if i not in found]
        extra = sorted(set(found) - set(layout.centres_m))
        raise CalibrationError(
            f"{len(ids)} of the layout's {len(layout.centres_m)} markers found in the frame "
            f"(not found: {', '.join(map(str, missing))}"
            + (f"; found but not in the layout: {', '.join(map(str, extra))}" if extra else "")
            + f"), and the floor needs at least {MIN_MARKERS}"
        )
    h, w = np.asarray(image).shape[:2]
    cam = None if camera is None else camera.for_image_size((w, h))
    quads = np.array([found[i] for i in ids])
    # The centres first: they fix the floor whichever way each marker is turned.
    ideal = [q if cam is None else cam.undistort_points(q) for q in quads]
    centres_ideal = np.array([_centre(q) for q in ideal])
    centres_px = centres_ideal if cam is None else cam.distort_points(centres_ideal)
    rows = [[*centres_px[k], *layout.centres_m[i]] for k, i in enumerate(ids)]
    if len(rows) >= 4:
        first = FloorMap.from_points(rows, (w, h), cam, source="markers")
    else:
        # Three centres do not fix a homography: each marker's corners, taken square and
        # axis-aligned, fill in.
        first = None
    for k, i in enumerate(ids):
        square = layout.corners_m(i)
        if first is None:
            rows += [[*quads[k][j], *square[j]] for j in range(4)]
            continue
        on_floor = first.to_floor(quads[k])
        d = np.hypot(*(on_floor[:, None, :] - square[None, :, :]).transpose(2, 0, 1))
        nearest = d.argmin(1)
        if len(set(nearest)) == 4 and d.min(1).max() < layout.side_m / 4:
            rows += [[*quads[k][j], *square[nearest[j]]] for j in range(4)]
    fm = FloorMap.from_points(rows, (w, h), cam, source="markers", marker_quads_px=quads)
    detail = fm.detail.replace(
        f"homography from {len(rows)} points",
        f"homography from markers {', '.join(map(str, ids))} ({len(rows)} points: centres "
        "and corners)",
    )
    object.__setattr__(fm, "detail", detail)
    return fm


def marker_image(marker_id: int, side_px: int, dictionary: str = DEFAULT_DICTIONARY) -> np.ndarray:
    """One marker, ``side_px`` square, 8-bit (black border included, no white margin)."""
    return cv2.aruco.generateImageMarker(_dictionary(dictionary), int(marker_id), int(side_px))


def paint_marker(
    refl: np.ndarray,
    layout: MarkerLayout,
    marker_id: int,
    metres_per_px: float,
    origin_m: tuple[float, float] = (0.0, 0.0),
    black: float = 0.05,
    white: float = 0.9,
    supersample: int = 4,
) -> None:
    """Draw a printed marker where the layout puts it, in place on ``refl`` (a floor drawn
    top-down: pixel ``(i, j)`` shows the floor at ``origin_m + (j, i) * metres_per_px``), with
    a white margin of one cell and edges at their exact sub-pixel place (supersampled).
    """
    s = checks.positive("metres_per_px", metres_per_px, CalibrationError)
    cells = cv2.aruco.generateImageMarker(
        _dictionary(layout.dictionary), int(marker_id), _cells(layout.dictionary)
    )
    n = cells.shape[0]
    x, y = layout.centres_m[marker_id]
    half = layout.side_m / 2 * (n + 2) / n  # with the white margin
    j0, j1 = int(np.floor((x - half - origin_m[0]) / s)), int(np.ceil((x + half - origin_m[0]) / s))
    i0, i1 = int(np.floor((y - half - origin_m[1]) / s)), int(np.ceil((y + half - origin_m[1]) / s))
    j0, i0 = max(j0, 0), max(i0, 0)
    j1, i1 = min(j1 + 1, refl.shape[1]), min(i1 + 1, refl.shape[0])
    if j0 >= j1 or i0 >= i1:
        return
    k = supersample
    sub = (np.arange(k) + 0.5) / k - 0.5
    fx = ((np.arange(j0, j1)[:, None] + sub).ravel() * s + origin_m[0] - x) / layout.side_m
    fy = ((np.arange(i0, i1)[:, None] + sub).ravel() * s + origin_m[1] - y) / layout.side_m
    # Marker coordinates: -0.5 .. 0.5 across the black square; a cell index from them.
    cx = np.floor((fx + 0.5) * n).astype(int)
    cy = np.floor((fy + 0.5) * n).astype(int)
    inside = (cx[None, :] >= 0) & (cx[None, :] < n) & (cy[:, None] >= 0) & (cy[:, None] < n)
    value = np.where(
        inside, cells[np.clip(cy, 0, n - 1)[:, None], np.clip(cx, 0, n - 1)[None, :]] / 255, 1.0
    )
    value = black + (white - black) * value
    shp = (i1 - i0, k, j1 - j0, k)
    refl[i0:i1, j0:j1] = value.reshape(shp).mean(axis=(1, 3))


def _cells(dictionary: str) -> int:
    """Cells per side of a marker of the dictionary, its black border included."""
    return int(_dictionary(dictionary).markerSize) + 2


def marker_floor(layout: MarkerLayout, metres_per_px: float) -> np.ndarray:
    """The markers drawn where they lie on a white floor ``[0, max x] x [0, max y]`` (plus a
    side), float in [0, 1]: what a synthetic camera renders.
    """
    s = checks.positive("metres_per_px", metres_per_px, CalibrationError)
    xy = np.array(list(layout.centres_m.values()))
    w = int(np.ceil((xy[:, 0].max() + layout.side_m) / s))
    h = int(np.ceil((xy[:, 1].max() + layout.side_m) / s))
    floor = np.ones((h, w), np.float32)
    for i in layout.centres_m:
        paint_marker(floor, layout, i, s, black=0.0, white=1.0)
    return floor


def marker_sheet(layout: MarkerLayout, dpi: int = 300) -> np.ndarray:
    """The layout's markers to print, 8-bit at ``dpi``: two per row, each with a white margin
    of a quarter side and its id written beneath.
    """
    dpi = checks.integer("dpi", dpi, 50, 1200, CalibrationError)
    side = max(24, round(layout.side_m / 0.0254 * dpi))
    pad = side // 4
    label = max(30, side // 5)
    cell_w, cell_h = side + 2 * pad, side + 2 * pad + label
    ids = list(layout.centres_m)
    cols = min(2, len(ids))
    rows = -(-len(ids) // cols)
    sheet = np.full((rows * cell_h, cols * cell_w), 255, np.uint8)
    for k, i in enumerate(ids):
        r, c = divmod(k, cols)
        y0, x0 = r * cell_h + pad, c * cell_w + pad
        sheet[y0 : y0 + side, x0 : x0 + side] = marker_image(i, side, layout.dictionary)
        text = f"id {i}, {layout.dictionary}, {1000 * layout.side_m:g} mm"
        font = cv2.FONT_HERSHEY_SIMPLEX
        (tw, _), _ = cv2.getTextSize(text, font, 1.0, 2)
        scale = min(label / 40, side / tw)  # as large as fits under the marker
        cv2.putText(
            sheet,
            text,
            (x0, y0 + side + int(0.75 * label)),
            font,
            scale,
            0,
            max(1, int(2 * scale)),
            cv2.LINE_AA,
        )
    return sheet
