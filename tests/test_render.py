"""The renderer against independent computations.

- Masks against the body's surface points (``shapes.surface_grid``, posed by the
  segment frames) projected with ``Camera.project``, not through the renderer's rays.
- Occlusion between people against point depths from ``Camera.depth``.
- Single pixels against a brute-force march along rays computed by OpenCV
  (``cv2.undistortPoints``), testing the primitives' ``inside``.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.body.kinematics import forward, segment_transforms_from_joints
from stratapose.body.layout import NUM_PARAMS
from stratapose.body.person import Person
from stratapose.geometry.rotation import matrix_to_rotvec
from stratapose.body.shapes import segment_shapes, surface_grid
from stratapose.synth.render import Body, Renderer, clothing_for
from stratapose.synth.studio import camera_ring

SIZE = (640, 480)


def standing_params(person: Person, pos, heading: float, arm: float = 0.0, stride: float = 0.0) -> np.ndarray:
    """A hand-made upright pose (22,) facing ``heading`` (rad, world +z up), with the arms
    held out from the body and the legs apart (so limbs are seen separately)."""
    T = person.lengths["torso"]
    sw, hw = person.lengths["shoulder_width"] / 2, person.lengths["hip_width"] / 2
    fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    R = np.stack([np.cross(up, fwd), up, fwd], axis=1)  # torso x (left), y (up), z (forward)
    leg = person.lengths["thigh"] + person.lengths["shin"]
    p = np.zeros(NUM_PARAMS)
    p[0:3] = [pos[0], pos[1], leg + 0.06 + T / 2]
    p[3:6] = matrix_to_rotvec(R)
    p[6:9] = [sw + 0.2, T / 2 - 0.42 + arm, 0.12]
    p[9] = 0.2
    p[10:13] = [-sw - 0.22, T / 2 - 0.40, 0.18]
    p[13] = -0.1
    p[14:17] = [hw + 0.05, -T / 2 - leg + 0.04, 0.05 + stride]
    p[18:21] = [-hw - 0.03, -T / 2 - leg + 0.08, -0.12 - stride]
    return p


def make_bodies(persons, params, rng):
    bodies, transforms = [], []
    for i, (person, p) in enumerate(zip(persons, params)):
        R, t = segment_transforms_from_joints(forward(p, person), person)
        bodies.append(Body(segment_shapes(person), R, t, clothing_for(i, rng), i + 1, 0.5 * person.lengths["torso"]))
        transforms.append((R, t))
    return bodies, transforms


def surface_points(person: Person, R: np.ndarray, t: np.ndarray, n: int = 1500) -> np.ndarray:
    """World surface points (M, 3) of the posed body, computed here as R[seg] p + t[seg]."""
    out = []
    for surf in surface_grid(person, points_per_part=n):
        seg = np.asarray(surf.segment, int)
        out.append(np.einsum("mij,mj->mi", R[seg], surf.points) + t[seg])
    return np.concatenate(out)


def pixels(cam, X: np.ndarray) -> np.ndarray:
    """(M, 2) int pixel (col, row) of world points by the conventions' rule; -1 outside."""
    uv = cam.project(X)
    pu, pv = uv[:, 0] + 0.5, uv[:, 1] + 0.5
    ok = (pu >= 0) & (pu < cam.size[0]) & (pv >= 0) & (pv < cam.size[1]) & (cam.depth(X) > 0)
    px = np.floor(np.stack([pu, pv], 1)).astype(int)
    px[~ok] = -1
    return px


@pytest.fixture(scope="module")
def studio():
    return camera_ring(3, size=SIZE, rng=np.random.default_rng(11))


@pytest.fixture(scope="module")
def alice():
    return Person.from_height("alice", 1.72)


@pytest.fixture(scope="module")
def bob():
    return Person.from_height("bob", 1.84)


@pytest.mark.parametrize("pose", [0, 1])
def test_single_person_mask_matches_projected_surface(studio, alice, pose):
    rng = np.random.default_rng(pose)
    params = standing_params(alice, (0.3 * pose, -0.2), 0.7 + 2.0 * pose, arm=0.3 * pose, stride=0.1 * pose)
    bodies, [(R, t)] = make_bodies([alice], [params], rng)
    X = surface_points(alice, R, t)
    k3 = np.ones((3, 3), np.uint8)
    for cam in studio:
        view = Renderer(cam).render(bodies, rng)
        mask = view.labels == 1
        assert set(np.unique(view.labels)) == {0, 1}
        px = pixels(cam, X)
        assert (px >= 0).all(), "the body must be wholly in view"
        # every surface point (seen or self-occluded) lies in the silhouette, to within a pixel
        # (exact pixel centres are checked against a brute-force ray march below; here a point
        # on the rim of a thin limb may fall in a pixel whose centre ray just misses)
        near = cv2.dilate(mask.astype(np.uint8), k3)[px[:, 1], px[:, 0]] > 0
        assert near.mean() > 0.995, f"{cam.name}: {near.mean():.4f} of the points within 1 px of the mask"
        # and the silhouette is covered by the points' footprint
        foot = np.zeros(mask.shape, np.uint8)
        foot[px[:, 1], px[:, 0]] = 1
        covered = cv2.dilate(foot, k3)[mask] > 0
        assert covered.mean() > 0.95, f"{cam.name}: mask covered {covered.mean():.4f}"


def test_two_people_labels_and_occlusion(studio, alice, bob):
    """Bob stands behind Alice as cam00 sees them: where they overlap, the nearer one's label wins."""
    rng = np.random.default_rng(5)
    c0 = studio[0].centre
    towards = -c0[:2] / np.linalg.norm(c0[:2])
    pa, pb = -0.25 * towards + [0.05, 0.0], 0.55 * towards + [0.0, 0.12]
    params = [standing_params(alice, pa, 0.3), standing_params(bob, pb, 2.5, arm=0.2)]
    bodies, transforms = make_bodies([alice, bob], params, rng)
    X = [surface_points(p, R, t, 2500) for p, (R, t) in zip((alice, bob), transforms)]
    overlaps = []
    for cam in studio:
        view = Renderer(cam).render(bodies, rng)
        assert set(np.unique(view.labels)) == {0, 1, 2}
        h, w = view.labels.shape
        first = np.full((2, h, w), np.inf)
        for i in range(2):
            px = pixels(cam, X[i])
            assert (px >= 0).all()
            np.minimum.at(first[i], (px[:, 1], px[:, 0]), cam.depth(X[i]))
            # every point of a person lies in the union silhouette (to within a pixel)
            union = cv2.dilate((view.labels > 0).astype(np.uint8), np.ones((3, 3), np.uint8))
            assert (union[px[:, 1], px[:, 0]] > 0).mean() > 0.995
        seen = np.isfinite(first)
        # pixels only one person projects into, well away from the other: that person's label
        far = [cv2.dilate(seen[i].astype(np.uint8), np.ones((7, 7), np.uint8)) == 0 for i in range(2)]
        for i in range(2):
            only = seen[i] & far[1 - i] & (view.labels > 0)
            assert (view.labels[only] == i + 1).mean() > 0.99
        # pixels both project into with depths 5 cm apart, inside the nearer one's footprint
        # (closed, then eroded by a pixel, so not at its edge): the label of the nearer
        k3 = np.ones((3, 3), np.uint8)
        inner = [cv2.erode(cv2.morphologyEx(seen[i].astype(np.uint8), cv2.MORPH_CLOSE, k3), k3) > 0 for i in range(2)]
        finite = np.where(seen, first, 0.0)
        gap = np.where(seen[0] & seen[1], np.abs(finite[0] - finite[1]), 0.0)
        nearer = np.where(first[0] < first[1], 1, 2)
        both = seen[0] & seen[1] & (gap > 0.05) & np.where(nearer == 1, inner[0], inner[1])
        if both.sum() > 0:
            agree = (view.labels[both] == nearer[both]).mean()
            assert agree > 0.97, f"{cam.name}: {agree:.3f} of {both.sum()} overlap pixels"
        overlaps.append(int(both.sum()))
    assert overlaps[0] > 500, f"the test scene should overlap the people in cam00, got {overlaps}"


def _cv_rays(cam, uv: np.ndarray) -> np.ndarray:
    """Unit world directions through pixels uv (K, 2), by OpenCV's iterative undistortion."""
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    xy = cv2.undistortPointsIter(uv.reshape(-1, 1, 2).astype(float), np.asarray(cam.K), np.asarray(cam.dist),
                                 None, None, crit).reshape(-1, 2) if hasattr(cv2, "undistortPointsIter") else \
        cv2.undistortPoints(uv.reshape(-1, 1, 2).astype(float), np.asarray(cam.K), np.asarray(cam.dist),
                            criteria=crit).reshape(-1, 2)
    d = np.concatenate([xy, np.ones((len(xy), 1))], 1) @ np.asarray(cam.R)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_pixels_agree_with_brute_force_ray_march(studio, alice, bob):
    rng = np.random.default_rng(8)
    params = [standing_params(alice, (-0.3, 0.1), 1.0, arm=0.25), standing_params(bob, (0.35, -0.2), 3.5)]
    persons = [alice, bob]
    bodies, transforms = make_bodies(persons, params, rng)
    shapes = [segment_shapes(p) for p in persons]
    cam = studio[1]
    view = Renderer(cam).render(bodies, rng)
    lab = view.labels
    inner = cv2.erode((lab > 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    outer = cv2.dilate((lab > 0).astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    ys, xs = np.nonzero(inner)
    pick = rng.choice(len(ys), 60, replace=False)
    ys_b, xs_b = np.nonzero(outer)
    pick_b = rng.choice(len(ys_b), 20, replace=False)
    uv = np.concatenate([np.stack([xs[pick], ys[pick]], 1), np.stack([xs_b[pick_b], ys_b[pick_b]], 1)]).astype(float)
    d = _cv_rays(cam, uv)
    step = 0.0005
    dist = np.linalg.norm(cam.centre[:2])
    s = np.arange(dist - 2.0, dist + 2.0, step)  # (S,) along the ray
    X = cam.centre + s[None, :, None] * d[:, None, :]  # (K, S, 3)
    first = np.full(len(uv), np.inf)
    who = np.zeros(len(uv), int)
    for i, (R, t) in enumerate(transforms):
        for seg, prims in enumerate(shapes[i]):
            p = (X - t[seg]) @ np.linalg.inv(R[seg]).T
            inside = np.zeros(X.shape[:2], bool)
            for prim in prims:
                inside |= prim.inside(p)
            hit = inside.any(axis=1)
            s_hit = np.where(hit, s[np.argmax(inside, axis=1)], np.inf)
            better = s_hit < first
            first[better] = s_hit[better]
            who[better] = i + 1
    col, row = uv[:, 0].astype(int), uv[:, 1].astype(int)
    np.testing.assert_array_equal(lab[row, col], who)
    fg = who > 0
    march_depth = first[fg] * (d[fg] @ np.asarray(cam.R)[2])
    np.testing.assert_allclose(view.depth[row[fg], col[fg]], march_depth, atol=step + 1e-4)
    assert np.isinf(view.depth[row[~fg], col[~fg]]).all()


def test_look_blue_screen_texture_and_distinct_clothing(studio, alice, bob):
    rng = np.random.default_rng(2)
    params = [standing_params(alice, (-0.5, 0.0), 0.0), standing_params(bob, (0.5, 0.0), np.pi)]
    bodies, _ = make_bodies([alice, bob], params, rng)
    view = Renderer(studio[0]).render(bodies, rng)
    hsv = cv2.cvtColor(view.image, cv2.COLOR_BGR2HSV_FULL).astype(float)  # hue 0..255
    hue = hsv[..., 0] * 360 / 256
    bg = view.labels == 0
    assert np.median(hue[bg]) == pytest.approx(218, abs=12)  # blue
    assert np.median(hsv[..., 1][bg]) > 0.75 * 255  # saturated
    v = hsv[..., 2][bg]
    corners = np.concatenate([view.image[:20, :20].reshape(-1, 3), view.image[-20:, -20:].reshape(-1, 3)])
    centre = view.image[220:260, 300:340][(view.labels[220:260, 300:340] == 0)]
    assert corners.astype(float).mean() < centre.astype(float).mean()  # vignetting
    noise = np.diff(view.image[:40, :40].astype(float), axis=1).std()
    assert 1.0 < noise < 6.0  # sensor noise of a few grey levels
    assert v.min() > 0.4 * 255
    # not blue anywhere on a person; texture (colour varies); the two people look different
    for lab in (1, 2):
        px = view.image[view.labels == lab].astype(float)
        assert px.std(axis=0).max() > 12
        person_hue = hue[view.labels == lab]
        person_sat = hsv[..., 1][view.labels == lab]
        blueish = (np.abs(person_hue - 218) < 15) & (person_sat > 0.4 * 255)
        assert blueish.mean() < 0.01
    m1 = view.image[view.labels == 1].astype(float).mean(axis=0)
    m2 = view.image[view.labels == 2].astype(float).mean(axis=0)
    assert np.abs(m1 - m2).max() > 20


def test_same_rng_same_image(studio, alice):
    params = [standing_params(alice, (0.0, 0.0), 0.5)]
    renderer = Renderer(studio[2])
    a = renderer.render(make_bodies([alice], params, np.random.default_rng(1))[0], np.random.default_rng(4))
    b = renderer.render(make_bodies([alice], params, np.random.default_rng(1))[0], np.random.default_rng(4))
    c = renderer.render(make_bodies([alice], params, np.random.default_rng(1))[0], np.random.default_rng(5))
    assert np.array_equal(a.image, b.image) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.image, c.image) and np.array_equal(a.labels, c.labels)


@pytest.mark.slow
def test_render_time_5_cameras_50_frames_640x480():
    """The issue's budget: 5 cameras x 50 frames at 640x480 well under a minute (two people)."""
    import time

    from stratapose.synth.motions import make_motion

    rng = np.random.default_rng(0)
    rig = camera_ring(5, size=(640, 480), rng=rng)
    motion = make_motion("bump", 2, 50, 25.0, rng)
    start = time.perf_counter()
    renderers = [Renderer(cam) for cam in rig]
    shapes = [segment_shapes(p) for p in motion.persons]
    poses = [segment_transforms_from_joints(motion.joints[:, i], p) for i, p in enumerate(motion.persons)]
    clothes = [clothing_for(i, rng) for i in range(2)]
    for f in range(50):
        bodies = [Body(shapes[i], poses[i][0][f], poses[i][1][f], clothes[i], i + 1,
                       0.5 * motion.persons[i].lengths["torso"]) for i in range(2)]
        for r in renderers:
            assert set(np.unique(r.render(bodies, rng).labels)) <= {0, 1, 2}
    assert time.perf_counter() - start < 30.0
