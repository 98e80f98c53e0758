"""Chroma keying of the real Surrey blue-screen frames, checked by multi-view consistency.

The 8 keyed masks are checked independently of the keyer: a voxel hull is
carved from them (voxel centres projected with ``cv2.projectPoints``) and
must stand as tall as a person on the floor (world Y up, floor near Y = 0)
and reproject onto every mask. The data README reports a 2 cm hull about
1.5 m tall with IoU 0.67-0.88.
"""

from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pytest

from stratapose.body.layout import JOINTS
from stratapose.scene.load import load_scene
from stratapose.scene.segmentation.silhouettes import Silhouettes

pytestmark = pytest.mark.realdata

CAMERAS = 8
VOXEL = 0.02
SCALE = 4  # masks are compared at 1/4 resolution (480 x 270)


def project(cam, X: np.ndarray) -> np.ndarray:
    """(N, 3) world -> (N, 2) pixels, by OpenCV (not the camera module)."""
    uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.dist)
    return uv.reshape(-1, 2)


def inside(rig, masks, X: np.ndarray) -> np.ndarray:
    """(N, C) bool: the centre of each point projects inside camera c's silhouette."""
    out = np.zeros((len(X), len(rig)), bool)
    for c, (cam, m) in enumerate(zip(rig, masks)):
        z = X @ cam.R[2] + cam.t[2]
        uv = project(cam, X) + 0.5
        pu, pv = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
        ok = (z > 0) & (pu >= 0) & (pv >= 0) & (pu < m.shape[1]) & (pv < m.shape[0])
        out[ok, c] = m[pv[ok], pu[ok]] > 0
    return out


def grid(lo, hi, step: float) -> np.ndarray:
    axes = [np.arange(a + step / 2, b, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def render(cam, voxels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(h, w) bool footprint at 1/SCALE resolution of voxels sampled at 8 points each."""
    offs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * VOXEL / 4
    uv = (project(cam, (voxels[:, None] + offs).reshape(-1, 3)) + 0.5) / SCALE
    pu, pv = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    h, w = shape
    ok = (pu >= 0) & (pv >= 0) & (pu < w) & (pv < h)
    out = np.zeros(shape, bool)
    out[pv[ok], pu[ok]] = True
    return out


def iou_with_touching(mask: np.ndarray, footprint: np.ndarray) -> float:
    """IoU of ``footprint`` with the components of ``mask`` (1/SCALE resolution) it touches.

    The studio's rigging along the top of some views keys as foreground too;
    it is not the performer and no hull voxel projects onto it.
    """
    h, w = footprint.shape
    small = (cv2.resize(mask.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA) >= 0.5)
    n, lab = cv2.connectedComponents(small.astype(np.uint8), connectivity=8)
    touched = np.zeros(n, bool)
    touched[np.unique(lab[footprint])] = True
    touched[0] = False
    sel = touched[lab]
    return float((sel & footprint).sum() / max(1, (sel | footprint).sum()))


def surrey_scene(tmp_path, shared):
    """A scene folder in tmp_path whose frames are links to the real PNGs (nothing copied)."""
    calib = shared("real", "surrey-bluescreen", "calibration.txt")
    root = tmp_path / "surrey"
    for i in range(CAMERAS):
        png = shared("real", "surrey-bluescreen", f"cam{i}.png")
        (root / "images" / f"cam{i}").mkdir(parents=True)
        (root / "images" / f"cam{i}" / "000000.png").symlink_to(png)
    (root / "people").mkdir()
    (root / "people" / "dancer.toml").write_text('format_version = 1\nid = "dancer"\nheight = 1.6\n')
    joints = {j: [2.4, 0.9, 1.4] for j in JOINTS}
    (root / "init.json").write_text(json.dumps({"frame": 0, "people": {"dancer": {"joints": joints}}}))
    (root / "scene.toml").write_text(
        f'format_version = 1\nname = "surrey"\nfps = 25\nup = "+y"\ncalibration = "{calib}"\n'
        '[segmentation]\nmethod = "chroma"\nscreen = "blue"\n'
        '[[people]]\nid = "dancer"\nmodel = "people/dancer.toml"\n')
    return root


def test_surrey_bluescreen_masks_agree_across_views(tmp_path, shared):
    t0 = time.perf_counter()
    scene = load_scene(surrey_scene(tmp_path, shared))
    assert scene.rig.names == tuple(f"cam{i}" for i in range(CAMERAS))
    assert all(cam.size == (1920, 1080) for cam in scene.rig)
    sil = Silhouettes(scene)
    masks = sil.masks(0)
    assert len(masks) == CAMERAS and all(m.shape == (1080, 1920) for m in masks)
    rig = scene.rig

    # coarse carving over the studio floor finds the performer, then 2 cm voxels around it
    coarse = grid((-4.0, -0.2, -4.0), (4.0, 2.6, 4.0), 0.1)
    kept = coarse[inside(rig, masks, coarse).all(1)]
    assert len(kept) > 10, "the masks of the 8 views have (almost) nothing in common"
    fine = grid(kept.min(0) - 0.2, kept.max(0) + 0.2, VOXEL)
    ins = inside(rig, masks, fine)
    hull = fine[ins.all(1)]
    height = hull[:, 1].max() - hull[:, 1].min()
    assert 1.3 <= height <= 1.8, f"hull is {height:.2f} m tall"
    assert abs(hull[:, 1].min()) < 0.1, f"hull's lowest voxel at Y = {hull[:, 1].min():.2f} m, not on the floor"

    shape = (1080 // SCALE, 1920 // SCALE)
    ious = [iou_with_touching(m, render(cam, hull, shape)) for cam, m in zip(rig, masks)]
    # leave one out: the hull of the other 7 views must explain this view's mask too
    loo = [iou_with_touching(m, render(cam, fine[np.delete(ins, c, 1).all(1)], shape))
           for c, (cam, m) in enumerate(zip(rig, masks))]
    elapsed = time.perf_counter() - t0
    print(f"hull {height:.2f} m, {len(hull)} voxels; IoU all-view "
          f"{min(ious):.2f}-{max(ious):.2f}, leave-one-out {min(loo):.2f}-{max(loo):.2f}; {elapsed:.1f} s")
    assert min(ious) > 0.6, ious
    assert min(loo) > 0.6, loo
