import os

import cv2
import numpy as np
import pytest

from pbpf_lab.errors import CameraError, ImageError, SettingsError
from pbpf_lab.maps import BUNDLED_SEEDS, MAP_NAMES, data_path, paper_map
from pbpf_lab.scene import (
    MAX_IMAGE_PIXELS,
    Scene,
    SceneSettings,
    capture_frame,
    illumination,
    load_image,
    synthesize_scene,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_obstacles_hide_the_floor_with_partial_coverage_at_the_edge():
    st = SceneSettings(
        noise_sigma=0, blur_sigma_px=0, gradient=0, texture_amplitude=0, marking_level=0.25
    )
    s = synthesize_scene([(20, 20, 8)], shape=(40, 40), settings=st, rng=0)
    img = s.image.astype(float)
    assert img[20, 20] == pytest.approx(0.25) and img[2, 2] == pytest.approx(0.62)
    # Eq. 2 with a uniform obstacle on a uniform floor: the mean darkening is the disk's area.
    darkening = (0.62 - img).sum() / (0.62 - 0.25)
    assert darkening == pytest.approx(np.pi * 64, rel=5e-3)  # 4x4 supersampling: lattice error
    assert np.sum((img > 0.26) & (img < 0.61)) > 20  # edge pixels carry partial coverage


def test_marking_is_inside_and_rotation_is_random():
    st = SceneSettings(noise_sigma=0, blur_sigma_px=0, gradient=0, texture_amplitude=0)
    a = synthesize_scene([(30, 30, 15)], shape=(60, 60), settings=st, rng=1).image
    b = synthesize_scene([(30, 30, 15)], shape=(60, 60), settings=st, rng=2).image
    assert not np.array_equal(a, b)
    for img in (a, b):
        bright = np.argwhere(img > 0.7)
        d = np.hypot(bright[:, 0] - 30, bright[:, 1] - 30)
        assert len(bright) > 10 and d.max() < 0.9 * 15 and d.min() > 0  # off-centre, inside
    np.testing.assert_array_equal(
        a, synthesize_scene([(30, 30, 15)], shape=(60, 60), settings=st, rng=1).image
    )


def test_floor_is_fixed_by_floor_seed_and_lighting_follows_the_gradient():
    st = SceneSettings(noise_sigma=0)
    a = synthesize_scene([], (50, 80), settings=st, rng=1).image
    b = synthesize_scene([], (50, 80), settings=st, rng=2).image
    np.testing.assert_array_equal(a, b)  # no noise: the same carpet whatever the frame seed
    light = illumination((50, 80), SceneSettings(gradient=0.2, gradient_angle_deg=0))
    assert light[:, 0] == pytest.approx(0.8) and light[:, -1] == pytest.approx(1.2)


def test_a_given_floor_replaces_the_carpet_and_is_lit_like_it():
    st = SceneSettings(
        noise_sigma=0,
        blur_sigma_px=0,
        gradient=0.2,
        gradient_angle_deg=0,
        obstacle_level=0.25,
        marking_level=0.25,
    )
    stripes = np.tile([0.3, 0.7], (40, 30))  # a floor no carpet would make
    s = synthesize_scene([(30, 20, 6)], (40, 60), settings=st, rng=0, floor=stripes)
    light = illumination((40, 60), st)
    np.testing.assert_allclose(s.image[:, :10], (stripes * light)[:, :10], atol=1e-6)
    assert s.image[20, 30] == pytest.approx(0.25 * light[20, 30], abs=1e-6)  # hidden by it
    with pytest.raises(SettingsError, match="shape"):
        synthesize_scene([], (40, 60), floor=np.zeros((40, 61)))
    with pytest.raises(ImageError):
        synthesize_scene([], (2, 2), floor=np.full((2, 2), np.nan))


def test_noise_sigma_is_what_was_asked():
    st = SceneSettings(noise_sigma=0.05, texture_amplitude=0, gradient=0, blur_sigma_px=0)
    img = synthesize_scene([], (200, 200), settings=st, rng=3).image
    assert img.std() == pytest.approx(0.05, rel=0.05)


@pytest.mark.parametrize(
    "bad",
    [
        dict(noise_sigma=-1),
        dict(floor_level=np.nan),
        dict(marking_radius_frac=0.5, marking_offset_frac=0.5),
        dict(supersample=0),
    ],
)
def test_bad_scene_settings_raise(bad):
    with pytest.raises(SettingsError):
        SceneSettings(**bad)


def test_bundled_map_renders_pixel_for_pixel():
    m = paper_map("map2")
    again = m.render(rng=BUNDLED_SEEDS["map2"]).to_uint8()
    stored = cv2.imread(str(m.image_path), cv2.IMREAD_UNCHANGED)
    assert stored.shape == (480, 640) and stored.dtype == np.uint8
    np.testing.assert_array_equal(again, stored)


def test_images_and_package_data_hold_the_same_files():
    # images/ may hold illustrations too (the README's overview); every bundled file is there.
    images = set(os.listdir(os.path.join(ROOT, "images")))
    data = sorted(f for f in os.listdir(data_path("")) if f != "tables.json")
    expected = {f"{n}.{e}" for n in (*MAP_NAMES, "floor", "template") for e in ("png", "json")}
    assert set(data) == expected and expected <= images
    for f in data:
        with open(os.path.join(ROOT, "images", f), "rb") as a, open(data_path(f), "rb") as b:
            assert a.read() == b.read(), f


def test_map_json_records_truth_and_recipe():
    import json

    meta = json.loads(data_path("map0.json").read_text())
    m = paper_map("map0")
    np.testing.assert_allclose([[o["x"], o["y"], o["r"]] for o in meta["obstacles_px"]], m.truth_px)
    np.testing.assert_allclose(meta["obstacles_m"], m.truth_px * meta["metres_per_px"])
    assert meta["seed"] == BUNDLED_SEEDS["map0"]
    assert SceneSettings(**meta["settings"]) == SceneSettings()


def test_scene_is_read_only_and_knows_its_workspace():
    s = paper_map("map0").scene()
    with pytest.raises(ValueError):
        s.image[0, 0] = 1
    assert s.workspace().n_obstacles == 9
    with pytest.raises(ImageError):
        Scene(np.zeros((4, 4))).workspace()


# --- load_image ---------------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["png", "tif", "bmp", "jpg"])
@pytest.mark.parametrize("kind", ["gray8", "gray16", "bgr8", "bgra8", "bgr16"])
def test_load_image_formats_and_depths(tmp_path, ext, kind):
    rng = np.random.default_rng(0)
    gray = np.tile(np.linspace(0.1, 0.9, 32), (24, 1))
    depth = 65535 if kind.endswith("16") else 255
    dt = np.uint16 if depth == 65535 else np.uint8
    g = np.rint(gray * depth).astype(dt)
    arr = {
        "gray8": g,
        "gray16": g,
        "bgr8": np.dstack([g] * 3),
        "bgr16": np.dstack([g] * 3),
        "bgra8": np.dstack([g] * 3 + [np.full_like(g, depth)]),
    }[kind]
    if ext in ("bmp", "jpg") and dt == np.uint16:
        pytest.skip(f"{ext} holds 8 bits only")
    if ext == "jpg" and kind == "bgra8":
        pytest.skip("jpeg has no alpha")
    p = tmp_path / f"img.{ext}"
    assert cv2.imwrite(str(p), arr)
    out = load_image(p)
    assert out.dtype == np.float32 and out.shape == (24, 32)
    tol = 0.02 if ext == "jpg" else 0.5 / depth + 1e-6  # rounding to the file's depth
    np.testing.assert_allclose(out, gray, atol=tol)
    del rng


def test_load_image_arrays_rgb_and_bool():
    rgb = np.zeros((2, 2, 3), np.uint8)
    rgb[..., 0] = 255  # pure red, RGB order: weight 0.299
    assert load_image(rgb)[0, 0] == pytest.approx(0.299, abs=2e-3)
    assert load_image(np.eye(2, dtype=bool)).tolist() == [[1.0, 0.0], [0.0, 1.0]]


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((0, 5)),
        np.zeros(10),
        np.zeros((2, 2, 2, 2)),
        np.full((4, 4), np.nan),
        np.array([[1.0, np.inf]]),
        np.array([[np.inf, -np.inf]]),
        np.array([[1e300, 0.5]]),
        np.dstack([np.zeros((3, 3)), np.zeros((3, 3)), np.full((3, 3), np.nan)]),
        np.zeros((4, 4, 2)),
        np.array([["a"]]),
    ],
)
def test_bad_arrays_raise_image_error(bad):
    with pytest.raises(ImageError):
        load_image(bad)


def test_bad_files_raise_image_error_with_reason(tmp_path):
    with pytest.raises(ImageError, match="not found"):
        load_image(tmp_path / "missing.png")
    with pytest.raises(ImageError, match="not a file"):
        load_image(tmp_path)
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ImageError, match="empty"):
        load_image(tmp_path / "empty.png")
    (tmp_path / "text.png").write_text("not an image at all")
    with pytest.raises(ImageError, match="cannot decode"):
        load_image(tmp_path / "text.png")
    good = data_path("map0.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(good[: len(good) // 3])
    with pytest.raises(ImageError, match="cannot decode"):
        load_image(tmp_path / "cut.png")


def test_huge_images_are_refused_from_the_header(tmp_path):
    # A valid PNG header announcing 100000 x 100000 px, and nothing else: refused unread.
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 0, 0, 0, 0)
    png = (
        b"\x89PNG\r\n\x1a\n"
        + struct.pack(">I", 13)
        + b"IHDR"
        + ihdr
        + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    )
    (tmp_path / "huge.png").write_bytes(png)
    with pytest.raises(ImageError, match="too large"):
        load_image(tmp_path / "huge.png")
    big = np.lib.stride_tricks.as_strided(
        np.zeros(1, np.uint8), (MAX_IMAGE_PIXELS // 1000 + 1, 1000), (0, 0)
    )
    with pytest.raises(ImageError, match="too large"):
        load_image(big)


# --- camera -------------------------------------------------------------------------------


def test_no_camera_raises_camera_error_quietly(capfd):
    with pytest.raises(CameraError, match="no camera"):
        capture_frame(97)
    assert "WARN" not in capfd.readouterr().err


def test_camera_that_gives_no_frame(monkeypatch):
    class Fake:
        released = False

        def __init__(self, device):
            pass

        def isOpened(self):
            return True

        def read(self):
            return False, None

        def release(self):
            Fake.released = True

    monkeypatch.setattr(cv2, "VideoCapture", Fake)
    with pytest.raises(CameraError, match="no frame"):
        capture_frame(0)
    assert Fake.released


def test_camera_frame_is_gray_float(monkeypatch):
    class Fake:
        def __init__(self, device):
            pass

        def isOpened(self):
            return True

        def read(self):
            return True, np.full((3, 4, 3), 255, np.uint8)

        def release(self):
            pass

    monkeypatch.setattr(cv2, "VideoCapture", Fake)
    frame = capture_frame(0)
    assert frame.shape == (3, 4) and frame.dtype == np.float32 and np.allclose(frame, 1.0)
