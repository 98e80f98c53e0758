"""Garbage mattes on the Surrey blue-screen views and median plates on the Panoptic snapshots."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.scene.load import load_scene
from stratapose.scene.segmentation.chroma import default_min_blob_px
from stratapose.scene.segmentation.silhouettes import Silhouettes
from stratapose.tracking.hull import blobs, carve

pytestmark = pytest.mark.realdata

#: Garbage mattes of the Surrey views, drawn by looking at the frames: per camera, the band
#: along the top that holds the lighting rigs (its height stays above the dancer's head in
#: that view: the heads reach rows 75-244) and a strip along the dark left edge.
#: cam3 also has a stray spot on the curtain far right and a bright right edge.
SURREY_BAND = {"cam0": 150, "cam1": 100, "cam2": 50, "cam3": 80, "cam4": 150, "cam5": 100, "cam6": 220, "cam7": 100}
SURREY_EXTRA = {"cam3": "[[1890, 0], [1919, 0], [1919, 1079], [1890, 1079]], [[1700, 320], [1800, 320], [1800, 380], "
                        "[1700, 380]]"}


def surrey_scene(root, shared, mattes: bool = True):
    """The Surrey instant as a scene folder around the files as they are (chroma key, a 1.6 m
    person file, the mattes of :data:`SURREY_BAND` unless ``mattes`` is False)."""
    calib = shared("real", "surrey-bluescreen", "calibration.txt")
    folder = calib.parent
    for i in range(8):
        shared("real", "surrey-bluescreen", f"cam{i}.png")
    (root / "people").mkdir(parents=True)
    (root / "people" / "dancer.toml").write_text('format_version = 1\nid = "dancer"\nheight = 1.6\n')
    text = ""
    if mattes:
        text = "[segmentation.mattes]\n" + "".join(
            f"{cam} = [[[0, 0], [1919, 0], [1919, {top}], [0, {top}]], [[0, 0], [80, 0], [80, 1079], [0, 1079]]"
            + (", " + SURREY_EXTRA[cam] if cam in SURREY_EXTRA else "") + "]\n"
            for cam, top in SURREY_BAND.items())
    (root / "scene.toml").write_text(
        f'format_version = 1\nfps = 25\nup = "+y"\ncalibration = "{calib}"\n'
        f'[files]\n"*" = "{folder}/{{camera}}.png"\n'
        f'[segmentation]\nmethod = "chroma"\nscreen = "blue"\n{text}'
        '[[people]]\nid = "dancer"\nmodel = "people/dancer.toml"\n')
    return root


def _components(mask: np.ndarray) -> list[np.ndarray]:
    """The connected components of ``mask`` over ``min_blob_px``, as boolean masks."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats((mask != 0).astype(np.uint8), connectivity=8)
    return [lab == k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= default_min_blob_px(mask.shape)]


def test_surrey_chroma_with_a_garbage_matte(tmp_path, shared):
    matted = load_scene(surrey_scene(tmp_path / "matted", shared))
    bare = load_scene(surrey_scene(tmp_path / "bare", shared, mattes=False))
    sil = Silhouettes(matted)
    masks = sil.masks(0)
    raw = Silhouettes(bare).masks(0)
    for cam, m, r, allowed in zip(matted.rig.names, masks, raw, sil.mattes):
        assert m[~allowed].sum() == 0
        assert len(_components(r)) > 1 or cam in ("cam2", "cam3"), cam  # the rigs are keyed without a matte
        kept = _components(m)
        assert len(kept) == 1, (cam, len(kept))  # only the dancer is left ...
        dancer = kept[0]
        whole = max(_components(r), key=lambda c: (c & dancer).sum())
        assert (whole & ~dancer).sum() < 0.01 * whole.sum(), cam  # ... and the matte does not cut her
    found = blobs(carve(matted.rig, masks, matted.up, cell=0.02))
    assert len(found) == 1 and 1.4 < found[0].height < 1.7, [b.height for b in found]


def test_panoptic_median_plates_give_three_people(tmp_path, shared):
    data = shared("real", "panoptic-snapshots")
    calib = shared("real", "panoptic-snapshots", "camera_parameters.json")
    cams = ["00_03", "00_06", "00_12", "00_13", "00_23"]
    for c in cams:
        shared("real", "panoptic-snapshots", c, f"{c}_00006859.jpg")
    root = tmp_path / "panoptic"
    (root / "people").mkdir(parents=True)
    people = ""
    for i in range(3):
        (root / "people" / f"p{i}.toml").write_text(f'format_version = 1\nid = "p{i}"\nheight = 1.7\n')
        people += f'[[people]]\nid = "p{i}"\nmodel = "people/p{i}.toml"\n'
    (root / "scene.toml").write_text(
        f'format_version = 1\nfps = 30\nup = "-y"\ncalibration = "{calib}"\ncameras = {cams!r}\n'
        f'[files]\n"*" = "{data}/{{camera}}/{{camera}}_{{frame:08d}}.jpg"\n'
        f'[segmentation]\nmethod = "median"\n' + people)
    scene = load_scene(root)
    assert tuple(scene.frames) == (4500, 5514, 6859, 9348, 13007)
    sil = Silhouettes(scene)
    assert sil.segmenter.sampled == list(scene.frames)
    found = blobs(carve(scene.rig, sil.masks(6859), scene.up))
    heights = sorted(round(b.height, 2) for b in found)
    print("Panoptic frame 6859: blobs", len(found), "heights", heights)
    assert len(found) == 3
    assert all(1.4 <= h <= 2.0 for h in heights), heights
