"""Body maps (engine/backends/depth.py) against the ray-casting renderer, part by part."""

from __future__ import annotations

import numpy as np

from stratapose.body import kinematics
from stratapose.body import shapes
from stratapose.backends.depth import BODY_NONE, body_maps, splat_spacing
from stratapose.body.layout import PART_SEGMENTS
from stratapose.synth.motions import make_motion
from stratapose.synth.render import Body, Renderer, clothing_for
from stratapose.synth.studio import camera_ring


def test_body_maps_match_ray_cast_parts():
    rng = np.random.default_rng(5)
    rig = camera_ring(3, size=(640, 480), rng=rng)
    motion = make_motion("bump", 2, 1, 25.0, rng)
    parts, depth = [], []  # splatted points; ray-cast depth per (person, camera, part)
    for i, person in enumerate(motion.persons):
        R, t = kinematics.segment_transforms(np.asarray(motion.params[0][i])[None], person)
        grid = shapes.surface_grid(person, 1000)
        parts.append([np.einsum("mij,mj->mi", R[0][s.segment.astype(int)], s.points) + t[0][s.segment.astype(int)]
                      for s in grid])
        prims = shapes.segment_shapes(person)
        per_cam = []
        for cam in rig:
            r = Renderer(cam)
            views = []
            for segs in PART_SEGMENTS:
                only = [p if s in segs else [] for s, p in enumerate(prims)]
                body = Body(only, R[0], t[0], clothing_for(i, rng), 1, 0.5 * person.lengths["torso"])
                views.append(r.render([body], rng, noise=False).depth)
            per_cam.append(np.stack(views))
        depth.append(per_cam)
    spacing = [[splat_spacing(p) for p in person] for person in parts]
    words = body_maps(rig, parts, spacing)
    o = 0
    for c, cam in enumerate(rig):
        w, h = cam.size
        for i in range(2):
            m = words[i, o:o + w * h].reshape(h, w)
            d = depth[i][c]  # (5, h, w) ray-cast depth of each part alone
            cover = np.isfinite(d)
            label = m & 7
            depth_m = (m >> 3).astype(float) / 1000.0
            any_part = cover.any(0)
            # every ray-cast pixel of the body has a nearest part; the splats add at most a rim
            assert (label != BODY_NONE)[any_part].mean() > 0.97, (c, i)
            assert (label != BODY_NONE).sum() < 1.6 * any_part.sum() + 300, (c, i)  # measured up to 1.45
            bad = depth_m[label == BODY_NONE]; assert np.all(bad > 1e5), bad[bad <= 1e5][:5]
            # the nearest part and its depth where both say something is there
            seen = any_part & (label != BODY_NONE)
            true_label = np.argmin(np.where(cover, d, np.inf), axis=0)
            assert (label[seen] == true_label[seen]).mean() > 0.9, (c, i)
            ok = seen & (label == true_label)
            err = depth_m[ok] - np.min(d, axis=0)[ok]
            # the splats' minimum filter takes the nearest depth in a few pixels: a bias towards
            # the camera of about a centimetre, rarely behind the surface (by under 1 cm, against
            # the 3 cm occlusion margin)
            assert np.median(np.abs(err)) < 0.02 and np.percentile(err, 95) < 0.01, (c, i)
        o += w * h


def test_occluder_buffer_equals_fresh_maps_frame_after_frame():
    from stratapose.backends.depth import OccluderBuffer, occluder_maps

    rng = np.random.default_rng(2)
    rig = camera_ring(3, size=(320, 240), rng=rng)
    motion = make_motion("bump", 2, 30, 25.0, rng)
    buf = OccluderBuffer(rig, 2)
    total = sum(c.size[0] * c.size[1] for c in rig)
    for f in (0, 15, 29):  # the people move: old splat boxes must be cleared
        pts = []
        for i, person in enumerate(motion.persons):
            R, t = kinematics.segment_transforms(np.asarray(motion.params[f][i])[None], person)
            grid = shapes.surface_grid(person, 400)
            pts.append(np.concatenate([np.einsum("mij,mj->mi", R[0][s.segment.astype(int)], s.points)
                                       + t[0][s.segment.astype(int)] for s in grid]))
        fresh = np.empty((2, total), np.float32)
        occluder_maps(rig, pts, 0.03, out=fresh)
        _, packed = buf.update(pts, 0.03)
        np.testing.assert_array_equal(packed, fresh)
        assert np.isfinite(packed).any()
