"""The ``background`` and ``median`` methods, garbage mattes, hole filling, the segmenter
plugin kind and ``stratapose masks``, checked against independent computations on small
synthetic images."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.body.layout import JOINTS
from stratapose.errors import InputError, PluginError, SceneError
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import SegmenterRecord
from stratapose.plugin.registry import load_registry
from stratapose.scene.load import load_scene
from stratapose.scene.segmentation.background import median_plate, sample_frames, subtract
from stratapose.scene.segmentation.cleanup import clean_mask
from stratapose.scene.segmentation.mattes import polygon_mask
from stratapose.scene.segmentation.settings import BackgroundSettings
from stratapose.scene.segmentation.silhouettes import Silhouettes

H, W = 120, 160


def textured_plate(seed: int = 0) -> np.ndarray:
    """A background with colour and texture (smooth gradients plus noise), BGR uint8."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    base = np.stack([90 + 60 * x / W, 120 + 40 * y / H, 150 - 50 * x / W], -1)
    return np.clip(base + rng.normal(0, 4, (H, W, 3)), 0, 255).astype(np.uint8)


def test_shadow_is_background_and_person_is_foreground():
    plate = textured_plate()
    img = plate.copy()
    person = np.zeros((H, W), bool)
    person[20:100, 60:90] = True
    img[person] = (40, 200, 230)  # a saturated yellow-orange costume
    shadow = np.zeros((H, W), bool)
    shadow[90:115, 90:150] = True
    img[shadow] = (plate[shadow] * 0.7).astype(np.uint8)  # half as bright, same chromaticity
    m = subtract(img, plate, BackgroundSettings(gain=False))
    assert m[person].mean() > 0.99
    assert m[shadow].mean() < 0.01
    # without the shadow test the shadow would be foreground: the test is what keeps it out
    m2 = subtract(img, plate, BackgroundSettings(gain=False, shadow_min=1.0))
    assert m2[shadow].mean() > 0.9


def test_global_gain_absorbs_lighting_drift():
    plate = (textured_plate(1) // 2 + 40).astype(np.uint8)
    img = np.clip(plate.astype(np.float32) * 1.4, 0, 255).astype(np.uint8)  # brighter exposure
    img[30:90, 40:70] = (20, 20, 200)
    without = subtract(img, plate, BackgroundSettings(gain=False))
    with_gain = subtract(img, plate, BackgroundSettings())
    assert without.mean() > 0.5          # most of the frame differs by more than the threshold
    assert with_gain[30:90, 40:70].all()
    assert with_gain.sum() == pytest.approx(60 * 30, rel=0.05)


def test_holes_smaller_than_max_hole_px_are_filled_larger_stay_open():
    plate = textured_plate(2)
    img = plate.copy()
    img[10:110, 30:130] = (0, 0, 255)
    img[20:25, 40:45] = plate[20:25, 40:45]        # 25 px: filled
    img[40:100, 60:100] = plate[40:100, 60:100]    # 2400 px, between "arm" and "body": open
    m = subtract(img, plate, BackgroundSettings(gain=False, max_hole_px=100))
    assert m[20:25, 40:45].all() and not m[40:100, 60:100].any()
    # the reference: flood fill of holes (every hole) vs clean_mask with a size limit
    every = clean_mask(m, 1)
    assert every[40:100, 60:100].all()


def test_median_plate_of_a_moving_square_is_the_background():
    plate = textured_plate(3)
    frames = []
    for k in range(7):
        f = plate.copy()
        f[40:70, 10 + 20 * k:40 + 20 * k] = (255, 0, 255)
        frames.append(f)
    # independent: numpy's median of the stack (odd count: the middle value)
    ref = np.median(np.stack(frames), axis=0).astype(np.uint8)
    got = median_plate(frames, rows=16)
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(got, plate)  # the square covers each pixel in at most 2 of 7
    assert sample_frames(range(100), 5) == [0, 25, 50, 74, 99]
    assert sample_frames([3, 4], 5) == [3, 4]


def point_in_polygon(x: np.ndarray, y: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd ray casting (independent of OpenCV)."""
    inside = np.zeros(x.shape, bool)
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        cross = (y1 > y) != (y2 > y)
        xi = x1 + (y - y1) * (x2 - x1) / np.where(y2 != y1, y2 - y1, 1)
        inside ^= cross & (x < xi)
    return inside


def _check_against_ray_casting(m: np.ndarray, polys: list[np.ndarray]) -> None:
    """``m`` is the union of ``polys`` by ray casting, up to a one-pixel band on the edges."""
    y, x = np.mgrid[0:H, 0:W].astype(float)
    ray = np.zeros((H, W), bool)
    for poly in polys:
        ray |= point_in_polygon(x, y, poly)
    boundary = np.zeros((H, W), np.uint8)
    for poly in polys:
        cv2.polylines(boundary, [poly.astype(np.int32).reshape(-1, 1, 2)], True, 1, thickness=3)
    assert not ((m != ray) & ~boundary.astype(bool)).any(), "matte and ray casting differ away from the edges"
    assert ray.sum() > 100 and (m & ray).sum() >= 0.9 * ray.sum()


def test_polygon_matte_matches_fillpoly_and_ray_casting():
    polys = [np.array([[10, 5], [80, 12], [60, 70], [15, 50]], float), np.array([[100, 60], [150, 60], [125, 110]], float)]
    m = polygon_mask((H, W), polys)
    ref = np.zeros((H, W), np.uint8)
    cv2.fillPoly(ref, [p.astype(np.int32) for p in polys], 1)
    np.testing.assert_array_equal(m, ref.astype(bool))
    _check_against_ray_casting(m, polys)


def test_overlapping_polygons_make_a_union_not_a_hole():
    # a top band and a left strip overlap in the corner; the corner stays matted out
    polys = [np.array([[0, 0], [W - 1, 0], [W - 1, 20], [0, 20]], float),
             np.array([[0, 0], [30, 0], [30, H - 1], [0, H - 1]], float)]
    m = polygon_mask((H, W), polys)
    assert m[5, 5] and m[10, 15], "the overlap of two matte polygons must stay covered"
    _check_against_ray_casting(m, polys)


def write_scene(root: Path, method: str, frames: dict[str, list[np.ndarray]], extra: str = "") -> Path:
    """A two-camera scene with ``frames[camera]`` as its images."""
    root.mkdir(parents=True)
    cal = "".join(f'[{c}]\nname = "{c}"\nsize = [{W}, {H}]\nmatrix = [[150.0, 0.0, 80.0], [0.0, 150.0, '
                  f'60.0], [0.0, 0.0, 1.0]]\ndistortions = [0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, {k}.0, 0.0]'
                  f'\ntranslation = [0.0, 0.0, 3.0]\n\n' for k, c in enumerate(frames))
    (root / "cal.toml").write_text(cal)
    (root / "people").mkdir()
    (root / "people" / "a.toml").write_text('format_version = 1\nid = "a"\nheight = 1.6\n')
    for cam, imgs in frames.items():
        (root / "images" / cam).mkdir(parents=True)
        for f, img in enumerate(imgs):
            cv2.imwrite(str(root / "images" / cam / f"{f:06d}.png"), img)
    (root / "scene.toml").write_text(
        f'format_version = 1\nfps = 25\nup = "+y"\ncalibration = "cal.toml"\n[segmentation]\n'
        f'method = "{method}"\n{extra}\n[[people]]\nid = "a"\nmodel = "people/a.toml"\n')
    return root


def moving_square(plate: np.ndarray, n: int) -> list[np.ndarray]:
    out = []
    for k in range(n):
        f = plate.copy()
        f[40:80, 10 + 25 * k:30 + 25 * k] = (0, 0, 255)
        out.append(f)
    return out


def test_median_scene_and_polygon_matte(tmp_path):
    plate = textured_plate(4)
    root = write_scene(tmp_path / "s", "median", {"c0": moving_square(plate, 5), "c1": moving_square(plate, 5)},
                       '[segmentation.mattes]\nc1 = [[[0, 0], [159, 0], [159, 59], [0, 59]]]\n')
    sil = Silhouettes(load_scene(root))
    m0, m1 = sil.masks(2)
    assert m0[40:80, 60:80].all() and m0.sum() == 40 * 20
    assert m1[60:80, 60:80].all() and m1.sum() == 20 * 20   # the top half is garbage in c1


def test_background_scene_png_matte_and_bad_inputs(tmp_path):
    plate = textured_plate(5)
    root = write_scene(tmp_path / "s", "background", {"c0": moving_square(plate, 2), "c1": moving_square(plate, 2)})
    with pytest.raises(SceneError, match="backgrounds/c0.png: missing"):
        load_scene(root)
    (root / "backgrounds").mkdir()
    cv2.imwrite(str(root / "backgrounds" / "c0.jpg"), plate, [cv2.IMWRITE_JPEG_QUALITY, 98])
    cv2.imwrite(str(root / "backgrounds" / "c1.png"), plate[:-2])
    with pytest.raises(SceneError, match="c1.png: clean plate is 160x118"):
        load_scene(root)
    cv2.imwrite(str(root / "backgrounds" / "c1.png"), plate)
    (root / "mattes").mkdir()
    matte = np.full((H, W), 255, np.uint8)
    matte[:, :40] = 0
    cv2.imwrite(str(root / "mattes" / "c0.png"), matte)
    m0, m1 = Silhouettes(load_scene(root)).masks(0)
    assert m0.sum() == 0 and m1[40:80, 10:30].all() and m1.sum() == 800
    cv2.imwrite(str(root / "mattes" / "c0.png"), matte[:50])
    with pytest.raises(SceneError, match="mattes/c0.png: garbage matte is 160x50"):
        load_scene(root)


def test_bad_mattes_table(tmp_path):
    plate = textured_plate(6)
    root = write_scene(tmp_path / "s", "chroma", {"c0": [plate], "c1": [plate]},
                       '[segmentation.mattes]\nc9 = [[[0, 0], [1, 0], [1, 1]]]\nc0 = [[[0, 0], [1, 0]]]\n')
    with pytest.raises(SceneError) as info:
        load_scene(root)
    text = str(info.value)
    assert "segmentation.mattes.c9: not a camera" in text and "segmentation.mattes.c0[0]" in text


class HalfSegmenter:
    """A test plugin: the left half of every view is foreground; labels say person 1."""

    def __init__(self, context, settings):
        self.rig, self.side = context.rig, settings.get("side", "left")

    def segment(self, frame, images):
        out = []
        for img in images:
            m = np.zeros(img.shape[:2], np.uint8)
            m[:, : img.shape[1] // 2] = 1
            out.append(m if self.side == "left" else m[:, ::-1].copy())
        return out

    def labels(self, frame, images):
        return self.segment(frame, images)


class HalfPlugin:
    @hookimpl
    def stratapose_register_segmenters(self):
        return [SegmenterRecord(name="half", factory=HalfSegmenter, description="left half")]


def test_segmenter_plugin_kind(tmp_path):
    reg = load_registry(use_entry_points=False, extra_plugins=[("half-plugin", HalfPlugin())])
    assert {"chroma", "background", "median", "half"} <= set(reg.kinds["segmenters"])
    assert reg.origin_of("segmenters", "half").startswith("distribution (embedded)")
    plate = textured_plate(7)
    root = write_scene(tmp_path / "s", "half", {"c0": [plate], "c1": [plate]},
                       '[segmentation.half]\nside = "right"\n')
    scene_cfg = (root / "scene.toml").read_text()
    # the loader checks the name against the installed plugins: "half" is only embedded here
    with pytest.raises(SceneError, match="no segmenter named 'half'"):
        load_scene(root)
    import stratapose.plugin.registry as registry_module

    original = registry_module.load_registry
    registry_module.load_registry = lambda **kw: reg
    try:
        scene = load_scene(root)
    finally:
        registry_module.load_registry = original
    sil = Silhouettes(scene, registry=reg)
    m0, _ = sil.masks(0)
    assert m0[:, W // 2:].all() and not m0[:, : W // 2].any()
    assert set(np.unique(sil.labels(0)[0])) == {0, 1}
    assert "side" in scene_cfg
    with pytest.raises(PluginError, match="reserved"):
        SegmenterRecord(name="masks", factory=HalfSegmenter)


def test_masks_command_end_to_end(tmp_path, capsys):
    from stratapose.cli import main

    plate = textured_plate(8)
    root = write_scene(tmp_path / "s", "median", {"c0": moving_square(plate, 4), "c1": moving_square(plate, 4)},
                       '[segmentation.mattes]\nc1 = [[[0, 0], [159, 0], [159, 59], [0, 59]]]\n')
    assert not (root / "init.json").exists()
    out = tmp_path / "out"
    assert main(["masks", str(root), "-o", str(out), "--frames", "1:2"]) == 0
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.png"))
    assert files == ["c0/000001.png", "c0/000002.png", "c1/000001.png", "c1/000002.png",
                     "sheets/000001.png", "sheets/000002.png"]
    m = cv2.imread(str(out / "c0" / "000001.png"), cv2.IMREAD_UNCHANGED)
    assert m.dtype == np.uint8 and set(np.unique(m)) == {0, 255} and (m[40:80, 35:55] == 255).all()
    assert (cv2.imread(str(out / "c1" / "000001.png"), cv2.IMREAD_UNCHANGED)[:60] == 0).all()
    assert main(["masks", str(root), "-o", str(out), "--frames", "7:9"]) == 2
    assert "no scene frame in 7..9" in capsys.readouterr().err
    # show works without init.json
    assert main(["show", str(root), "-o", str(tmp_path / "sheet.png")]) == 0
