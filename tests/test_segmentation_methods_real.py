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

#: the lighting rigs along the top of the Surrey views: the top 22 % of every view is garbage
SURREY_TOP = 240


def test_surrey_chroma_with_a_garbage_matte(tmp_path, shared):
    calib = shared("real", "surrey-bluescreen", "calibration.txt")
    folder = calib.parent
    for i in range(8):
        shared("real", "surrey-bluescreen", f"cam{i}.png")
    root = tmp_path / "surrey"
    (root / "people").mkdir(parents=True)
    (root / "people" / "dancer.toml").write_text('format_version = 1\nid = "dancer"\nheight = 1.6\n')
    band = f"[[[0, 0], [1919, 0], [1919, {SURREY_TOP}], [0, {SURREY_TOP}]]]"
    mattes = "".join(f"cam{i} = {band}\n" for i in range(8))
    (root / "scene.toml").write_text(
        f'format_version = 1\nfps = 25\nup = "+y"\ncalibration = "{calib}"\n'
        f'[files]\n"*" = "{folder}/{{camera}}.png"\n'
        f'[segmentation]\nmethod = "chroma"\nscreen = "blue"\n[segmentation.mattes]\n{mattes}'
        '[[people]]\nid = "dancer"\nmodel = "people/dancer.toml"\n')
    scene = load_scene(root)
    sil = Silhouettes(scene)
    masks = sil.masks(0)
    outside = []
    for m, allowed in zip(masks, sil.mattes):
        n, lab, stats, _ = cv2.connectedComponentsWithStats((m & ~allowed).astype(np.uint8), connectivity=8)
        outside.append(int((stats[1:, cv2.CC_STAT_AREA] >= default_min_blob_px(m.shape)).sum()))
        assert m[~allowed].sum() == 0
    print("Surrey components outside the matte over min_blob_px, per camera:", outside)
    assert outside == [0] * 8
    assert all(m.sum() > 5000 for m in masks)  # the dancer is still there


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
