"""Silhouettes: chroma keying of drawn images against the drawn truth, hole filling, masks method."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.body.layout import JOINTS
from stratapose.scene.load import load_scene
from stratapose.colour.hsv import hue_distance
from stratapose.scene.segmentation.chroma import ChromaKeyer, estimate_thresholds
from stratapose.scene.segmentation.cleanup import clean_mask
from stratapose.scene.segmentation.settings import ChromaSettings, SegmentationSettings
from stratapose.scene.segmentation.silhouettes import Silhouettes, segment

W, H = 320, 240


def iou(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a.astype(bool), b.astype(bool)
    return float((a & b).sum() / max(1, (a | b).sum()))


def draw_scene(rng: np.random.Generator, screen_bgr=(200, 80, 40), noise=8.0, shift=(0, 0)):
    """A noisy plain screen with coloured shapes.

    Returns (image BGR uint8 (H, W, 3), truth (H, W) bool). The truth is the
    foreground a keyer should find: the shapes, the hole of the ring filled,
    the 2x2 speck absent.
    """
    dx, dy = shift
    img = np.empty((H, W, 3), np.float64)
    img[:] = screen_bgr
    truth = np.zeros((H, W), np.uint8)

    def shape(draw, colour, into_truth=True):
        m = np.zeros((H, W), np.uint8)
        draw(m)
        img[m > 0] = colour
        if into_truth:
            truth[m > 0] = 1

    # a shadow on the screen (darker blue): background
    shadow = np.zeros((H, W), np.uint8)
    cv2.ellipse(shadow, (200 + dx, 200 + dy), (70, 18), 0, 0, 360, 1, -1)
    img[shadow > 0] *= 0.62
    # an orange body touching the bottom border (feet on the floor)
    shape(lambda m: cv2.rectangle(m, (40 + dx, 120 + dy), (80 + dx, H - 1), 1, -1), (30, 120, 230))
    # skin-coloured head
    shape(lambda m: cv2.circle(m, (60 + dx, 100 + dy), 16, 1, -1), (120, 150, 210))
    # a dark blue-ish shape (hue of the screen, far too dark to be screen)
    shape(lambda m: cv2.ellipse(m, (150 + dx, 80 + dy), (30, 20), 20, 0, 360, 1, -1), (70, 28, 12))
    # a white shape (unsaturated)
    shape(lambda m: cv2.rectangle(m, (200 + dx, 40 + dy), (250 + dx, 90 + dy), 1, -1), (235, 235, 232))
    # a red ring whose hole shows the screen: the hole must be filled
    shape(lambda m: cv2.circle(m, (250 + dx, 160 + dy), 28, 1, -1), (40, 40, 200))
    hole = np.zeros((H, W), np.uint8)
    cv2.circle(hole, (250 + dx, 160 + dy), 12, 1, -1)
    img[hole > 0] = screen_bgr
    # a pale green-grey shape
    shape(lambda m: cv2.fillPoly(m, [np.array([[110, 150], [150, 140], [160, 190], [115, 200]]) + [dx, dy]],
                                 1), (140, 190, 150))
    # a speck of 2x2 pixels: removed as a small blob
    shape(lambda m: cv2.rectangle(m, (20 + dx, 20 + dy), (21 + dx, 21 + dy), 1, -1), (30, 120, 230),
          into_truth=False)
    img += rng.normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), truth.astype(bool)


class OneCamRig:
    """The least a rig must offer to :func:`segment`: names, iteration with ``name`` and ``size``."""

    class Cam:
        def __init__(self, name, size):
            self.name, self.size = name, size

    def __init__(self, names, size=(W, H)):
        self.cams = [self.Cam(n, size) for n in names]
        self.names = tuple(names)

    def __iter__(self):
        return iter(self.cams)

    def __len__(self):
        return len(self.cams)


def test_chroma_key_matches_drawn_truth():
    rng = np.random.default_rng(1)
    img, truth = draw_scene(rng)
    masks = segment([img], OneCamRig(["c"]), SegmentationSettings("chroma"))
    (m,) = masks
    assert m.dtype == np.uint8 and m.shape == (H, W) and set(np.unique(m)) <= {0, 1}
    assert iou(m, truth) > 0.98
    # the features the drawing was made for, one by one
    assert m[160, 250] == 1             # hole filled
    assert m[20:22, 20:22].sum() == 0   # speck removed
    assert m[80, 150] == 1              # dark blue-ish shape is foreground
    assert m[65, 225] == 1              # white shape is foreground
    assert m[200, 200] == 0             # shadow on the screen is background


def test_keying_without_cleaning_shows_hole_and_speck():
    """The cleaning steps do something: without them the hole and the speck remain."""
    rng = np.random.default_rng(2)
    img, truth = draw_scene(rng)
    th = estimate_thresholds(img, ChromaSettings())
    from stratapose.colour.hsv import to_hsv

    raw = ~th.background(to_hsv(img))
    assert raw[160, 250] == 0 and raw[20:22, 20:22].all()
    assert iou(raw, truth) < iou(clean_mask(raw, 10), truth)


def test_green_screen_detected_and_estimated_once():
    rng = np.random.default_rng(3)
    green = (60, 190, 50)
    img0, truth0 = draw_scene(rng, screen_bgr=green)
    keyer = ChromaKeyer(ChromaSettings(), ["g"])
    (m0,) = keyer.key([img0])
    th = keyer.thresholds["g"]
    centre = (th.hue_lo + ((th.hue_hi - th.hue_lo) % 360) / 2) % 360
    screen_hue = float(cv2.cvtColor(np.float32([[green]]) / 255, cv2.COLOR_BGR2HSV)[0, 0, 0])
    assert 100 < screen_hue < 140
    assert hue_distance(centre, screen_hue) < 6
    assert iou(m0, truth0) > 0.98
    # a later frame, shapes moved: thresholds are reused, not re-estimated
    img1, truth1 = draw_scene(rng, screen_bgr=green, shift=(-12, 6))
    (m1,) = keyer.key([img1])
    assert keyer.thresholds["g"] is th
    assert iou(m1, truth1) > 0.98
    assert "g: hue" in keyer.describe()


def test_given_thresholds_are_used():
    rng = np.random.default_rng(4)
    img, truth = draw_scene(rng)
    hsv = cv2.cvtColor(img.astype(np.float32) / 255, cv2.COLOR_BGR2HSV)
    # a hue window of orange and red instead of the screen (near 230 degrees)
    s = ChromaSettings(hue=(0.0, 60.0), s_min=0.3, v_min=0.3)
    th = estimate_thresholds(img, s)
    assert (th.hue_lo, th.hue_hi, th.s_min, th.v_min) == (0.0, 60.0, 0.3, 0.3)
    (m,) = ChromaKeyer(s, ["c"]).key([img])
    screen_hue = np.median(hsv[:5, :, 0])
    assert 200 < screen_hue < 250
    assert m[:10].all() and m[100, 150] == 1  # the screen is foreground now
    assert m[150:200, 45:75].sum() == 0      # the orange body is background
    # wrap-around window through 0 covers hue 350 but not 30
    th = estimate_thresholds(img, ChromaSettings(hue=(340.0, 20.0), s_min=0.0, v_min=0.0))
    probe = np.array([[[350.0, 1, 1], [30.0, 1, 1], [5.0, 1, 1]]], np.float32)
    assert th.background(probe).tolist() == [[True, False, True]]
    # v_min above the screen's brightness: all foreground; only v_min given, the rest estimated
    (m,) = ChromaKeyer(ChromaSettings(v_min=0.95), ["c"]).key([img])
    assert m.mean() > 0.95


def test_border_without_screen_is_a_clear_error():
    img = np.full((H, W, 3), 128, np.uint8)  # grey: no coloured screen at all
    with pytest.raises(InputError, match="camera c.*hue, s_min and v_min"):
        ChromaKeyer(ChromaSettings(), ["c"]).key([img])


def test_hole_filling_equals_flood_fill_from_border():
    """Independent check: cv2.floodFill from the border on the inverted mask."""
    rng = np.random.default_rng(5)
    blobs = (cv2.GaussianBlur(rng.random((120, 160)), (0, 0), 3) > 0.5).astype(np.uint8)
    filled = clean_mask(blobs, min_blob_px=0)
    inv = np.pad(1 - blobs, 1, constant_values=1)  # a frame of background joins every border pixel
    reach = inv.copy()
    ff = np.zeros((reach.shape[0] + 2, reach.shape[1] + 2), np.uint8)
    cv2.floodFill(reach, ff, (0, 0), 2, flags=4)
    ref = (reach[1:-1, 1:-1] != 2).astype(np.uint8)
    assert (ref != blobs).any()  # there were holes
    np.testing.assert_array_equal(filled, ref)
    # max_hole_px keeps the larger holes
    part = clean_mask(blobs, min_blob_px=0, max_hole_px=20)
    assert blobs.sum() <= part.sum() <= filled.sum()


def test_small_blob_removal_by_area():
    m = np.zeros((50, 50), np.uint8)
    m[5:8, 5:8] = 1          # 9 px
    m[20:24, 20:24] = 1      # 16 px
    m[40, 40] = m[41, 41] = 1  # 8-connected pair, 2 px
    out = clean_mask(m, min_blob_px=10)
    assert out[5:8, 5:8].sum() == 0 and out[20:24, 20:24].all() and out[40:42, 40:42].sum() == 0
    out = clean_mask(m, min_blob_px=2)
    assert out[40, 40] == out[41, 41] == 1


def test_segment_rejects_wrong_input():
    img = np.zeros((H, W, 3), np.uint8)
    with pytest.raises(InputError, match="camera c.*320x240"):
        segment([img[:-1]], OneCamRig(["c"]), SegmentationSettings("chroma"))
    with pytest.raises(InputError, match="2 images"):
        segment([img, img], OneCamRig(["c"]), SegmentationSettings("chroma"))
    with pytest.raises(InputError, match="needs the scene"):
        segment([img], OneCamRig(["c"]), SegmentationSettings("background"))


# ---- through a scene folder ---------------------------------------------------------------------
def small_scene(root: Path, method: str | None, frames=(0, 1)) -> Path:
    root.mkdir(parents=True)
    cal = "".join(f'[{c}]\nname = "{c}"\nsize = [{W}, {H}]\nmatrix = [[300.0, 0.0, 160.0], [0.0, 300.0, '
                  f'120.0], [0.0, 0.0, 1.0]]\ndistortions = [0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, {k}.0, 0.0]'
                  f'\ntranslation = [0.0, 0.0, 3.0]\n\n' for k, c in enumerate(("c0", "c1")))
    (root / "cal.toml").write_text(cal)
    (root / "people").mkdir()
    for p in ("a", "b"):
        (root / "people" / f"{p}.toml").write_text(f'format_version = 1\nid = "{p}"\nheight = 1.6\n')
    joints = {j: [0.0, 0.0, 1.0] for j in JOINTS}
    (root / "init.json").write_text(json.dumps({"frame": 0, "people": {"a": {"joints": joints},
                                                                       "b": {"joints": joints}}}))
    seg = f'[segmentation]\nmethod = "{method}"\n' if method else ""
    (root / "scene.toml").write_text(
        f'format_version = 1\nfps = 25\nup = "+y"\ncalibration = "cal.toml"\n{seg}'
        '[[people]]\nid = "a"\nmodel = "people/a.toml"\n[[people]]\nid = "b"\nmodel = "people/b.toml"\n')
    return root


def test_silhouettes_chroma_scene(tmp_path):
    root = small_scene(tmp_path / "s", "chroma")
    rng = np.random.default_rng(6)
    truth = {}
    for k, cam in enumerate(("c0", "c1")):
        (root / "images" / cam).mkdir(parents=True)
        for f in (0, 1):
            img, t = draw_scene(rng, shift=(5 * f - 3 * k, 2 * f))
            cv2.imwrite(str(root / "images" / cam / f"{f:06d}.png"), img)
            truth[cam, f] = t
    sil = Silhouettes(load_scene(root))
    for f in (0, 1):
        masks = sil.masks(f)
        for cam, m in zip(("c0", "c1"), masks):
            assert iou(m, truth[cam, f]) > 0.98
        labels = sil.labels(f)
        assert set(np.unique(labels[0])) == {0, 255}
    assert "c0: hue" in sil.describe() and "c1: hue" in sil.describe()


def test_silhouettes_masks_scene_keeps_labels(tmp_path):
    root = small_scene(tmp_path / "s", None)  # masks/ present -> method masks
    rng = np.random.default_rng(7)
    labels = {}
    for cam in ("c0", "c1"):
        (root / "images" / cam).mkdir(parents=True)
        (root / "masks" / cam).mkdir(parents=True)
        for f in (0, 1):
            cv2.imwrite(str(root / "images" / cam / f"{f:06d}.jpg"), rng.integers(0, 255, (H, W, 3), np.uint8))
            lab = rng.choice(np.array([0, 1, 2, 255], np.uint8), size=(H, W), p=[0.7, 0.1, 0.1, 0.1])
            cv2.imwrite(str(root / "masks" / cam / f"{f:06d}.png"), lab)
            labels[cam, f] = lab
    scene = load_scene(root)
    assert scene.segmentation.method == "masks"
    sil = Silhouettes(scene)
    for f in (0, 1):
        for cam, m, lab in zip(("c0", "c1"), sil.masks(f), sil.labels(f)):
            np.testing.assert_array_equal(lab, labels[cam, f])
            np.testing.assert_array_equal(m, (labels[cam, f] != 0).astype(np.uint8))


def test_silhouettes_background_scene_blank_frame(tmp_path):
    root = small_scene(tmp_path / "s", "background")
    (root / "backgrounds").mkdir()
    for cam in ("c0", "c1"):
        (root / "images" / cam).mkdir(parents=True)
        cv2.imwrite(str(root / "images" / cam / "000000.png"), np.zeros((H, W, 3), np.uint8))
        cv2.imwrite(str(root / "backgrounds" / f"{cam}.png"), np.zeros((H, W, 3), np.uint8))
    scene = load_scene(root)
    masks = Silhouettes(scene).masks(0)
    assert [m.shape for m in masks] == [(H, W)] * 2 and not any(m.any() for m in masks)


def test_keying_a_synth_scene_matches_its_rendered_masks(tmp_path):
    """Key the JPEG frames ``stratapose synth`` writes; compare with the PNG masks it rendered."""
    from stratapose.cli import main

    out = tmp_path / "syn"
    assert main(["synth", str(out), "--num-frames", "2", "--cameras", "3", "--size", "320x240", "--seed", "3",
                 "--no-progress"]) == 0
    scene = load_scene(out)
    assert scene.segmentation.method == "chroma"
    sil = Silhouettes(scene)
    for f in scene.frames:
        keyed = sil.masks(f)
        rendered = sil.reader.read_masks(f)
        for cam, k, r in zip(scene.rig.names, keyed, rendered):
            k, r = k.astype(bool), r != 0
            assert r.sum() > 200, f"{cam}: the person is hardly visible"
            assert iou(k, r) > 0.9, (cam, f, iou(k, r))
            # every disagreement lies on the outline (JPEG and anti-aliasing), none inside or far out
            outside = cv2.distanceTransform((~r).astype(np.uint8), cv2.DIST_L2, 3)
            inside = cv2.distanceTransform(r.astype(np.uint8), cv2.DIST_L2, 3)
            assert outside[k & ~r].max(initial=0) <= 2.5 and inside[r & ~k].max(initial=0) <= 2.5, (cam, f)
