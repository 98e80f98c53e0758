"""What the cues measure, against independent computations (closed forms, OpenCV, the
shapes module's analytic contours), on both backends."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.backends.costs import part_costs
from stratapose.backends.packing.frame import pack_frame
from stratapose.backends.packing.inputs import PointGrid, SceneInputs, pack_cameras, pack_rig
from stratapose.bench.fixtures import Surface, body_case, look_at, pack, toy_surfaces
from stratapose.backends.reference.backend import NumpyBackend
from stratapose.backends.packing.rings import ContourRings, segment_rings
from stratapose.backends.settings import CueSettings
from stratapose.cameras.rig import CameraRig
from stratapose.errors import NoDeviceError
from stratapose.body.primitives import EllipticCylinder


def _backends(settings=None):
    from stratapose.backends.opencl import OpenCLBackend

    out = [NumpyBackend(settings)]
    try:
        out.append(OpenCLBackend(settings))
    except NoDeviceError:  # pragma: no cover - machines without OpenCL; a build failure raises
        pass
    return out


# -- colour readings ------------------------------------------------------------------------
def _two_point_scene():
    """One camera at the origin looking along +z; point A (torso) and point B (left arm) at
    2 m in front, facing it, with identity transforms."""
    w = h = 21
    cams = pack_cameras(np.array([[[100.0, 0, 10], [0, 100.0, 10], [0, 0, 1]]]), np.zeros((1, 5)),
                        np.eye(3)[None], np.zeros((1, 3)), np.array([[w, h]]))
    a = Surface(np.array([[0.0, 0.0, 2.0]]), np.array([[0.0, 0.0, -1.0]]), np.array([0], np.int8))
    b = Surface(np.array([[0.1, 0.0, 2.0]]), np.array([[0.0, 0.0, -1.0]]), np.array([1], np.int8))
    empty = Surface(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int8))
    model = [[np.array([[0.0, 0.8, 0.8]]), np.array([[10.0, 0.1, 0.8]]), np.zeros((0, 3)), np.zeros((0, 3)),
              np.zeros((0, 3))]]
    grid = PointGrid.from_surfaces([[a, b, empty, empty, empty]], model)
    hsv = np.zeros((h, w, 3), np.float32)
    hsv[10, 10] = [240.0, 0.8, 0.8]  # A's pixel: saturated blue against a saturated red model
    hsv[10, 15] = [200.0, 0.1, 0.8]  # B's pixel: light grey whose (meaningless) hue differs
    T = np.zeros((1, 1, 13, 12), np.float32)
    T[..., [0, 4, 8]] = 1.0
    return SceneInputs(cams, grid), pack_frame(cams, [np.ones((h, w))], hsv=[hsv]), T


@pytest.mark.parametrize("reading, mismatches", [("corrected", [1.0, 0.0]), ("printed", [0.0, 1.0])])
def test_colour_readings_differ_on_a_crafted_pair(reading, mismatches):
    # Paper, as printed: 2. both saturated -> match (any hues); 3. both unsaturated and hue close.
    # Corrected: 2. both unsaturated -> match; 3. both saturated and hue close.
    # A: red model vs blue pixel, both saturated; B: grey model vs grey pixel with far hue.
    scene, frame, T = _two_point_scene()
    for b in _backends(CueSettings(colour_reading=reading)):
        b.set_scene(scene)
        b.set_frame(frame)
        s = b.evaluate(["colour"], T, (0, 1))["colour"]
        np.testing.assert_array_equal(s.count[0, :, 0], [1.0, 1.0])
        np.testing.assert_array_equal(s.sum[0, :, 0], mismatches)


def test_the_body_layout_is_the_scenes():
    """A body model of 6 parts and 14 segments: the backends take the counts from the scene
    inputs (the point on part 5, segment 13, moves with transform 13 only)."""
    from stratapose.errors import InputError

    w = h = 21
    cams = pack_cameras(np.array([[[100.0, 0, 10], [0, 100.0, 10], [0, 0, 1]]]), np.zeros((1, 5)),
                        np.eye(3)[None], np.zeros((1, 3)), np.array([[w, h]]))
    pt = Surface(np.array([[0.0, 0.0, 2.0]]), np.array([[0.0, 0.0, -1.0]]), np.array([13], np.int8))
    empty = Surface(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int8))
    grid = PointGrid.from_surfaces([[empty] * 5 + [pt]], [[np.zeros((0, 3))] * 5 + [np.array([[0.0, 0.8, 0.8]])]],
                                   n_segments=14)
    assert (grid.n_parts, grid.n_segments, grid.n_people) == (6, 14, 1)
    scene = SceneInputs(cams, grid)
    sil = np.zeros((h, w))
    sil[10, 10] = 1.0
    hsv = np.zeros((h, w, 3), np.float32)
    hsv[10, 10] = [0.0, 0.8, 0.8]
    frame = pack_frame(cams, [sil], hsv=[hsv])
    T = np.zeros((1, 2, 14, 12), np.float32)
    T[..., [0, 4, 8]] = 1.0
    T[0, 1, 13, 9] = 0.5  # particle 1 moves segment 13 out of the silhouette and the image
    for b in _backends():
        b.set_scene(scene)
        b.set_frame(frame)
        res = b.evaluate(["overlap", "colour"], T, (5, 0))
        np.testing.assert_array_equal(res["overlap"].count[0, :, :], [[1.0, 0.0], [0.0, 0.0]], err_msg=b.name)
        np.testing.assert_array_equal(res["overlap"].sum[0, :, :], [[0.0, 0.0], [0.0, 0.0]], err_msg=b.name)
        np.testing.assert_array_equal(res["colour"].count[0, :, :], [[1.0, 0.0], [0.0, 0.0]], err_msg=b.name)
        for cues in (["overlap"], ["colour"]):
            np.testing.assert_array_equal(b.evaluate(cues, T, (5, 0))[cues[0]].count, res[cues[0]].count)
        with pytest.raises(InputError, match=r"transforms: expected shape \(1, \*, 14, 12\)"):
            b.evaluate(["overlap"], np.ascontiguousarray(T[:, :, :13]), (5,))
        with pytest.raises(InputError, match=r"part indices 0..5"):
            b.evaluate(["overlap"], T, (6,))


# -- occlusion between people -----------------------------------------------------------------
@pytest.fixture(scope="module")
def two_people():
    return body_case(2, cameras=4, particles=29, size=(201, 151), rng=np.random.default_rng(21), odd_camera=False)


def test_occluder_map_skips_colour_and_edge_samples(two_people):
    case = two_people
    C = len(case.rig)
    sizes = [c.size for c in case.rig]
    inf = [[np.full((h, w), np.inf, np.float32) for (w, h) in sizes] for _ in range(2)]
    wall = [row[:] for row in inf]
    wall[0][1] = np.full(wall[0][1].shape, 0.5, np.float32)  # something right in front of camera 1, person 0
    no_map = pack_frame(case.scene.cameras, case.silhouettes, case.images, distance=True)
    with_inf = pack_frame(case.scene.cameras, case.silhouettes, case.images, distance=True, occluders=inf)
    with_wall = pack_frame(case.scene.cameras, case.silhouettes, case.images, distance=True, occluders=wall)
    # colour without camera 1 = colour of person 0 with camera 1 walled off
    keep = [c for c in range(C) if c != 1]
    rig3 = CameraRig([case.rig[c] for c in keep])
    scene3 = SceneInputs(pack_rig(rig3), case.scene.grid, case.scene.rings)
    frame3 = pack_frame(scene3.cameras, [case.silhouettes[c] for c in keep], [case.images[c] for c in keep])
    cues = ["overlap", "colour", "edge", "edge-dt"]
    for b in _backends():
        for parts in [(0,), (1, 2, 3, 4)]:
            b.set_scene(case.scene)
            b.set_frame(no_map)
            r0 = b.evaluate(cues, case.transforms, parts)
            b.set_frame(with_inf)
            r_inf = b.evaluate(cues, case.transforms, parts)
            b.set_frame(with_wall)
            r_wall = b.evaluate(cues, case.transforms, parts)
            b.set_scene(scene3)
            b.set_frame(frame3)
            r3 = b.evaluate(["colour"], case.transforms, parts)
            for cue in cues:  # +inf everywhere skips nothing
                np.testing.assert_array_equal(r_inf[cue].sum, r0[cue].sum)
                np.testing.assert_array_equal(r_inf[cue].count, r0[cue].count)
            np.testing.assert_array_equal(r_wall["overlap"].count, r0["overlap"].count)  # overlap ignores maps
            np.testing.assert_array_equal(r_wall["overlap"].sum, r0["overlap"].sum)
            np.testing.assert_array_equal(r_wall["colour"].count[0], r3["colour"].count[0])
            np.testing.assert_array_equal(r_wall["colour"].sum[0], r3["colour"].sum[0])
            np.testing.assert_array_equal(r_wall["colour"].count[1], r0["colour"].count[1])  # person 1 untouched
            assert (r_wall["colour"].count[0] < r0["colour"].count[0]).all()
            for cue in ("edge", "edge-dt"):
                pw, p0 = r_wall[cue], r0[cue]
                assert (pw.per_camera_count[0, :, 1] == 0).all() and (p0.per_camera_count[0, :, 1] > 0).all()
                others = [c for c in range(C) if c != 1]
                np.testing.assert_array_equal(pw.per_camera_sum[0][:, others], p0.per_camera_sum[0][:, others])
                np.testing.assert_array_equal(pw.per_camera_sum[1], p0.per_camera_sum[1])
                assert not np.array_equal(part_costs(pw)[0], part_costs(p0)[0])


def test_occluder_margin(two_people):
    """A map 2 cm nearer than the part (within the 3 cm margin) skips nothing; 5 cm nearer
    skips the samples it covers."""
    case = two_people
    cams = case.scene.cameras
    sizes = [c.size for c in case.rig]
    T = case.transforms[:, :1].copy()  # the true poses
    depth = [float(np.asarray(c.depth(case.params[0, :3]))) for c in case.rig]
    counts = []
    for offset in (-0.10, 0.0):
        # a flat map at the torso centre's depth minus 10 cm hides most torso samples; at the
        # centre's depth it hides the samples behind the centre only (the back half)
        occ = [[np.full((h, w), d + offset, np.float32) for (w, h), d in zip(sizes, depth)],
               [np.full((h, w), np.inf, np.float32) for (w, h) in sizes]]
        fr = pack_frame(cams, case.silhouettes, case.images, occluders=occ)
        b = NumpyBackend()
        b.set_scene(case.scene)
        b.set_frame(fr)
        counts.append(b.evaluate(["colour"], T, (0,))["colour"].count[0, 0, 0])
    b.set_frame(pack_frame(cams, case.silhouettes, case.images))
    full = b.evaluate(["colour"], T, (0,))["colour"].count[0, 0, 0]
    assert counts[0] < counts[1] <= full
    st = CueSettings(occlusion_margin=0.6)  # a margin beyond the body's depth: nothing skipped
    occ = [[np.full((h, w), d - 0.10, np.float32) for (w, h), d in zip(sizes, depth)],
           [np.full((h, w), np.inf, np.float32) for (w, h) in sizes]]
    b.set_frame(pack_frame(cams, case.silhouettes, case.images, occluders=occ))
    assert b.evaluate(["colour"], T, (0,), settings=st)["colour"].count[0, 0, 0] == full


# -- edge distances in closed form ------------------------------------------------------------
def _cylinder_silhouette(K, R, t, size, centre, radius, y0, y1):
    """Pixels whose ray hits the vertical (world z) cylinder: closed-form ray casting."""
    w, h = size
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    d = d_cam @ R  # world directions (R^T d_cam)
    o = -R.T @ t
    ox, oy = o[0] - centre[0], o[1] - centre[1]
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    bq = 2 * (ox * d[..., 0] + oy * d[..., 1])
    c = ox**2 + oy**2 - radius**2
    disc = bq**2 - 4 * a * c
    s = (-bq - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    z = o[2] + s * d[..., 2]
    return ((disc >= 0) & (s > 0) & (z >= centre[2] + y0) & (z <= centre[2] + y1)).astype(np.uint8)


@pytest.mark.parametrize("cue", ["edge", "edge-dt"])
def test_edge_cost_measures_a_sideways_shift(cue):
    size, f = (641, 481), 600.0
    K = np.array([[f, 0, 320.0], [0, f, 240.0], [0, 0, 1]])
    R, t = look_at(np.array([0.0, -3.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    cams = pack_cameras(K[None], np.zeros((1, 5)), R[None], t[None], np.array([size]))
    torso = toy_surfaces(0.03)[0]  # cylinder r 0.15 along the torso y, y in [-0.3, 0.3]
    empty = Surface(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int8))
    cylinder = EllipticCylinder(-0.3, 0.3, 0.15, 0.15)
    rings = [segment_rings([(0, [cylinder], [(0, cylinder)])])] + [(np.zeros((0, 21)), np.zeros(0))] * 4
    scene = SceneInputs(cams, PointGrid.from_surfaces([[torso] + [empty] * 4]), ContourRings.from_parts([rings]))
    sil = _cylinder_silhouette(K, R, t, size, (0.0, 0.0, 1.0), 0.15, -0.3, 0.3)
    frame = pack_frame(cams, [sil], distance=True)
    Rt = np.zeros((13, 3, 3))
    Rt[:] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # torso y -> world z
    shifts = np.array([0.0, 0.01, 0.02, 0.03])
    tt = np.zeros((len(shifts), 13, 3))
    tt[:, :, 0] = shifts[:, None]
    tt[:, :, 2] = 1.0
    T = pack(np.broadcast_to(Rt, (len(shifts), 13, 3, 3)), tt)[None]
    metres_per_px = 3.0 / f
    for b in _backends():
        b.set_scene(scene)
        b.set_frame(frame)
        s = b.evaluate([cue], T, (0,))[cue]
        mean_t = part_costs(s)[0, 0] * 0.05  # metres
        assert s.count.min() >= 40  # two contour points per 2 cm ring along 60 cm
        # the contour moves by the shift on both sides (out on one, in on the other); allow
        # one pixel for the silhouette's rasterisation plus one search step
        np.testing.assert_allclose(mean_t, shifts, atol=1.5 * metres_per_px)
        assert np.all(np.diff(mean_t) > 0)


# -- contour rings against the analytic contours ----------------------------------------------
def test_ring_contours_lie_on_the_analytic_contours():
    from stratapose.body import contours
    from stratapose.body import kinematics
    from stratapose.backends.reference.edge import contour_points

    case = body_case(1, cameras=3, particles=1, size=(161, 121), rng=np.random.default_rng(2), colour=False)
    person = case.persons[0]
    R, t = kinematics.segment_transforms(case.params[0][None], person)
    centres = np.stack([c.centre for c in case.rig])
    batch = contours.contour_batch(person, R, t, centres, spacing=0.004)
    for c in range(len(case.rig)):
        for part in range(5):
            pi, X, Y, Z, *_ = contour_points(case.scene, case.true_transforms[0][None], 0, part, c)
            ring = np.stack([X, Y, Z], -1).astype(np.float64)
            sl = batch.part_slices[part]
            ana = batch.points[0, c, sl]
            d = np.sqrt(((ring[:, None] - ana[None]) ** 2).sum(-1)).min(1)
            assert len(ring) >= 20
            # the ring points lie on the analytic contour lines: within half the 4 mm spacing
            # of the analytic samples (plus float32 posing)
            assert d.max() < 0.0022, (c, part)


# -- overlap against OpenCV projection ----------------------------------------------------------
def test_overlap_matches_an_opencv_projection():
    case = body_case(1, cameras=4, particles=23, size=(241, 181), rng=np.random.default_rng(8), colour=False,
                     rings=False)
    from stratapose.body import shapes

    grid = shapes.surface_grid(case.persons[0])
    T = case.transforms[0].astype(np.float64)
    Rp, tp = T[..., :9].reshape(T.shape[:2] + (3, 3)), T[..., 9:]
    b = _backends()[-1]
    b.set_scene(case.scene)
    b.set_frame(case.frame)
    res = b.evaluate(["overlap"], case.transforms, range(5))["overlap"]
    for part, surf in enumerate(grid):
        g = surf.segment.astype(int)
        X = np.einsum("pmij,mj->pmi", Rp[:, g], surf.points) + tp[:, g]
        N = np.einsum("pmij,mj->pmi", Rp[:, g], surf.normals)
        tested = np.zeros(X.shape[:2], bool)
        out = np.zeros(X.shape[:2], bool)
        for c, cam in enumerate(case.rig):
            v = X - cam.centre
            cosang = np.abs((N * v).sum(-1)) / np.linalg.norm(v, axis=-1)
            uv, _ = cv2.projectPoints(X.reshape(-1, 3), cam.rvec, cam.t, cam.K, cam.dist)
            uv = uv.reshape(X.shape[:2] + (2,)) + 0.5
            w, h = cam.size
            ok = ((cam.depth(X) > 0) & (cosang >= 0.2) & (uv[..., 0] >= 0) & (uv[..., 0] < w)
                  & (uv[..., 1] >= 0) & (uv[..., 1] < h))
            px = np.where(ok[..., None], uv, 0).astype(int)
            inside = case.silhouettes[c][px[..., 1], px[..., 0]] > 0
            tested |= ok
            out |= ok & ~inside
        # float64 OpenCV and float32 kernels disagree only for points within a hair of a
        # pixel edge or of the |n.v| threshold: a handful per particle at most
        assert np.abs(tested.sum(1) - res.count[0, part]).max() <= 3
        assert np.abs(out.sum(1) - res.sum[0, part]).max() <= 3
        assert res.sum[0, part].max() > 0  # some points fall outside: the test is not vacuous
