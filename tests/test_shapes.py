"""Shape primitives, surface grids and occluding contours against brute-force geometry."""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.body import kinematics as K
from stratapose.body import primitives as Pr
from stratapose.body import shapes as S
from stratapose.body import surface as Su
from stratapose.body import contours as C
from stratapose.body.layout import LIMBS, PART_SEGMENTS, PARTS, SEGMENT_INDEX
from stratapose.body.person import Person

PERSON = Person.from_height("shape", 1.75)

PRIMS = [
    Pr.Ellipsoid((0.1, -0.2, 0.05), (0.3, 0.1, 0.05)),
    Pr.Frustum(-0.1, 0.3, 0.08, 0.04),
    Pr.Frustum(0.0, 0.25, 0.0, 0.06),  # a pointed cone
    Pr.Frustum(0.05, 0.4, 0.05, 0.05, axis=1),
    Pr.Frustum(-0.2, 0.1, 0.03, 0.09, axis=0),
    Pr.EllipticCylinder(-0.25, 0.25, 0.17, 0.11),
]


def _inside_reference(prim, p):
    """Independent inside test from the primitive's defining parameters."""
    p = np.asarray(p, float)
    if isinstance(prim, Pr.Ellipsoid):
        return np.sum(((p - prim.centre) / np.asarray(prim.semi_axes)) ** 2, axis=-1) < 1.0
    if isinstance(prim, Pr.EllipticCylinder):
        y = p[..., 1]
        return (y > prim.y0) & (y < prim.y1) & ((p[..., 0] / prim.a) ** 2 + (p[..., 2] / prim.b) ** 2 < 1.0)
    k = prim.axis
    z = p[..., k]
    others = [i for i in range(3) if i != k]
    rho = np.hypot(p[..., others[0]], p[..., others[1]])
    r = prim.r0 + (prim.r1 - prim.r0) * (z - prim.z0) / (prim.z1 - prim.z0)
    return (z > prim.z0) & (z < prim.z1) & (rho < r)


@pytest.mark.parametrize("prim", PRIMS, ids=lambda p: type(p).__name__)
def test_inside_matches_definition(prim):
    rng = np.random.default_rng(0)
    lo, hi = prim.bounds()
    p = rng.uniform(lo - 0.05, hi + 0.05, size=(20000, 3))
    assert np.array_equal(prim.inside(p), _inside_reference(prim, p))
    # the box bounds the solid and is tight
    inner = p[_inside_reference(prim, p)]
    assert np.all(inner >= lo) and np.all(inner <= hi)
    assert np.all(inner.min(axis=0) < lo + 0.2 * (hi - lo)) and np.all(inner.max(axis=0) > hi - 0.2 * (hi - lo))


@pytest.mark.parametrize("prim", PRIMS, ids=lambda p: type(p).__name__)
def test_ray_intersect_against_marching(prim):
    rng = np.random.default_rng(1)
    lo, hi = prim.bounds()
    centre = 0.5 * (lo + hi)
    n = 150
    o = centre + rng.normal(size=(n, 3)) * 0.6
    # aim near the solid, so that most rays hit and some graze or miss
    aim = rng.uniform(lo - 0.03, hi + 0.03, size=(n, 3))
    d = aim - o
    d *= rng.uniform(0.5, 2.0, (n, 1))  # not unit
    t0, t1 = prim.ray_intersect(o, d)
    # march every ray in steps of 0.2 mm over 3 m
    length = np.linalg.norm(d, axis=1)
    step = 2e-4
    s_m = np.arange(0.0, 3.0, step)
    samples = o[:, None, :] + s_m[None, :, None] * (d / length[:, None])[:, None, :]
    ins = _inside_reference(prim, samples)
    any_in = ins.any(axis=1)
    first = np.where(any_in, s_m[np.argmax(ins, axis=1)], np.inf) / length
    last = np.where(any_in, s_m[ins.shape[1] - 1 - np.argmax(ins[:, ::-1], axis=1)], np.inf) / length
    dt = step / length
    hit = np.isfinite(t0)
    origin_inside = _inside_reference(prim, o)
    assert (hit[any_in]).all()  # every ray that marches through is reported
    assert any_in.sum() > n // 4
    missed = hit & ~any_in  # reported but not seen by the march: only grazing chords
    chord = np.where(missed, t1 - np.where(hit, t0, 0.0), 0.0)
    assert np.all(chord[missed] < 3 * dt[missed])
    ok = any_in & ~origin_inside
    assert np.all(np.abs(t0[ok] - first[ok]) <= 1.01 * dt[ok])
    assert np.all(np.abs(t1[any_in] - last[any_in]) <= 1.01 * dt[any_in])
    # hit points are on the surface
    pts = o[hit] + t0[hit, None] * d[hit]
    assert np.abs(prim.implicit(pts)).max() < 1e-9


def test_ray_intersect_behind_and_broadcast():
    e = Pr.Ellipsoid((0, 0, 0), (1, 1, 1))
    t0, t1 = e.ray_intersect(np.array([0, 0, 5.0]), np.array([0, 0, 1.0]))  # pointing away
    assert np.isinf(t0) and np.isinf(t1)
    t0, t1 = e.ray_intersect(np.zeros((4, 5, 3)) + [0, 0, 5.0], np.array([0, 0, -2.0]))
    assert t0.shape == (4, 5)
    np.testing.assert_allclose(t0, 2.0)
    np.testing.assert_allclose(t1, 3.0)
    f = Pr.Frustum(0.0, 1.0, 0.5, 0.5)
    t0, t1 = f.ray_intersect(np.array([0, 0, 0.5]), np.array([1.0, 0, 0]))  # origin inside
    assert np.isclose(t0, -0.5) and np.isclose(t1, 0.5)


def test_segment_shapes_layout():
    shapes = S.segment_shapes(PERSON)
    assert len(shapes) == 13 and all(len(s) >= 1 for s in shapes)
    T, nh = PERSON.lengths["torso"], PERSON.lengths["neck_head"]
    head = max((p for p in shapes[0] if isinstance(p, Pr.Ellipsoid)), key=lambda p: p.centre[1])
    assert np.allclose(head.centre, [0, T / 2 + nh, 0])
    hx, hz, hy = PERSON.radii["head"]
    assert np.allclose(head.semi_axes, [hx, hy, hz])
    hand = shapes[SEGMENT_INDEX["l_hand"]][0]
    assert hand.centre[2] > 0 and hand.centre[2] < PERSON.radii["hand"][0]  # a little beyond the wrist
    assert np.isclose(hand.semi_axes[2], PERSON.radii["hand"][0])
    foot = shapes[SEGMENT_INDEX["r_foot"]][0]
    assert foot.centre[2] > 0 and foot.centre[1] < 0  # forward of and below the ankle
    assert np.isclose(foot.semi_axes[2], PERSON.radii["foot"][0])
    thigh = shapes[SEGMENT_INDEX["l_thigh"]][0]
    assert (thigh.z0, thigh.z1, thigh.r0, thigh.r1) == (0.0, PERSON.lengths["thigh"], *PERSON.radii["thigh"])
    # the torso spans roughly hip to shoulder level, with the head on top
    lo = np.min([p.bounds()[0] for p in shapes[0]], axis=0)
    hi = np.max([p.bounds()[1] for p in shapes[0]], axis=0)
    assert lo[1] < -T / 2 and np.isclose(hi[1], T / 2 + nh + hy)
    assert np.isclose(hi[0], PERSON.radii["torso"][0])


def _union_inside(prims, p):
    out = np.zeros(p.shape[:-1], bool)
    for prim in prims:
        out |= _inside_reference(prim, p)
    return out


def _rigid_union(shapes, seg):
    """Primitives of seg's own frame plus those rigid with it, built independently here."""
    prims = list(shapes[seg])
    for limb in LIMBS:
        l2 = PERSON.limb_lengths(limb.index)[1]
        if seg == limb.extremity and not limb.is_leg:
            prims.append(Pr.Frustum(-l2, 0.0, *PERSON.radii["forearm"]))
        if seg == limb.lower and not limb.is_leg:
            h = shapes[limb.extremity][0]
            prims.append(Pr.Ellipsoid(np.add(h.centre, [0, 0, l2]), h.semi_axes))
        if seg == limb.extremity and limb.is_leg:
            r_prox, r_dist = PERSON.radii["shin"]
            prims.append(Pr.Frustum(0.0, l2, r_dist, r_prox, axis=1))
    return prims


def test_surface_grid_on_outer_surface_with_outward_normals():
    shapes = S.segment_shapes(PERSON)
    grid = S.surface_grid(PERSON)
    assert len(grid) == len(PARTS)
    eps = 1e-6
    for part, surf in enumerate(grid):
        assert surf.points.shape == (Su.DEFAULT_POINTS_PER_PART, 3)
        assert surf.normals.shape == surf.points.shape and surf.segment.dtype == np.int8
        assert set(np.unique(surf.segment)) == set(PART_SEGMENTS[part])
        np.testing.assert_allclose(np.linalg.norm(surf.normals, axis=1), 1.0, atol=1e-12)
        for seg in PART_SEGMENTS[part]:
            sel = surf.segment == seg
            p, n = surf.points[sel], surf.normals[sel]
            own = shapes[seg]
            dist = np.min(np.abs(np.stack([prim.implicit(p) for prim in own])), axis=0)
            assert dist.max() < 1e-9  # on some primitive's surface
            union = _rigid_union(shapes, seg)
            assert not _union_inside(union, p + eps * n).any()  # outward, and outer surface only
            assert _union_inside(union, p - eps * n).all()


def test_surface_grid_is_deterministic_and_sized():
    a = S.surface_grid(PERSON, 300)
    b = S.surface_grid(PERSON, 300)
    for x, y in zip(a, b):
        assert x.points.shape == (300, 3)
        np.testing.assert_array_equal(x.points, y.points)
        np.testing.assert_array_equal(x.segment, y.segment)
    assert all(len(s.points) >= 200 for s in S.surface_grid(PERSON))


def test_surface_density_is_uniform_by_area():
    # one elongated ellipsoid as the whole torso: the share of points above z = 0.2 a must equal
    # the share of area there (integrated here on a fine latitude-longitude grid)
    e = Pr.Ellipsoid((0.0, 0.0, 0.0), (0.06, 0.1, 0.3))
    shapes = S.segment_shapes(PERSON)
    shapes[0] = [e]
    surf = S.surface_grid(PERSON, 2000, shapes=shapes)[0]
    share = np.mean(surf.points[:, 2] > 0.2 * 0.3 * 3)
    th = np.linspace(0, np.pi, 4001)
    ph = np.linspace(0, 2 * np.pi, 801)
    T, P = np.meshgrid(0.5 * (th[1:] + th[:-1]), 0.5 * (ph[1:] + ph[:-1]), indexing="ij")
    a, b, c = e.semi_axes
    # |dX/dtheta x dX/dphi| for X = (a sin t cos p, b sin t sin p, c cos t)
    dt = np.stack([a * np.cos(T) * np.cos(P), b * np.cos(T) * np.sin(P), -c * np.sin(T)], -1)
    dp = np.stack([-a * np.sin(T) * np.sin(P), b * np.sin(T) * np.cos(P), np.zeros_like(T)], -1)
    dA = np.linalg.norm(np.cross(dt, dp), axis=-1)
    expected = dA[c * np.cos(T) > 0.18].sum() / dA.sum()
    assert abs(share - expected) < 0.015
    # and the frustum's area shares between lateral surface and caps
    f = Pr.Frustum(0.0, 0.4, 0.1, 0.02)
    shapes[0] = [f]
    surf = S.surface_grid(PERSON, 3000, shapes=shapes)[0]
    slant = np.hypot(0.4, 0.08)
    areas = np.array([np.pi * (0.1 + 0.02) * slant, np.pi * 0.1**2, np.pi * 0.02**2])
    on_cap0 = np.isclose(surf.points[:, 2], 0.0)
    on_cap1 = np.isclose(surf.points[:, 2], 0.4)
    got = np.array([np.mean(~on_cap0 & ~on_cap1), np.mean(on_cap0), np.mean(on_cap1)])
    np.testing.assert_allclose(got, areas / areas.sum(), atol=0.01)


def test_pose_points_and_normals():
    rng = np.random.default_rng(2)
    params = np.zeros((3, 22))
    params[:, 3:6] = rng.normal(size=(3, 3))
    params[:, 0:3] = rng.normal(size=(3, 3))
    R, t = K.segment_transforms(params, PERSON)
    surf = S.surface_grid(PERSON)[1]
    w = Su.pose_points(surf.points, surf.segment, R, t)
    n = Su.pose_normals(surf.normals, surf.segment, R)
    assert w.shape == (3, len(surf.points), 3)
    for i in (0, 2):
        for m in (0, 100, 255):
            s = surf.segment[m]
            np.testing.assert_allclose(w[i, m], R[i, s] @ surf.points[m] + t[i, s], atol=1e-14)
            np.testing.assert_allclose(n[i, m], R[i, s] @ surf.normals[m], atol=1e-14)


def _posed_primitives(shapes, R, t, part):
    return [(prim, R[s], t[s]) for s in PART_SEGMENTS[part] for prim in shapes[s]]


def _part_inside_world(posed, X):
    out = np.zeros(X.shape[:-1], bool)
    for prim, Rs, ts in posed:
        out |= _inside_reference(prim, (X - ts) @ Rs)
    return out


def _pose(rng):
    p = np.zeros(22)
    p[3:6] = rng.normal(scale=0.5, size=3)
    tj = PERSON.torso_joints()
    for limb in LIMBS:
        l1, l2 = PERSON.limb_lengths(limb.index)
        root = tj[["l_shoulder", "r_shoulder", "l_hip", "r_hip"][limb.index]]
        v = rng.normal(size=3)
        p[limb.target] = root + 0.8 * (l1 + l2) * v / np.linalg.norm(v)
        p[limb.swivel] = rng.uniform(-1, 1)
    return p


def test_occluding_contour_is_tangent_and_on_the_silhouette_boundary():
    rng = np.random.default_rng(3)
    shapes = S.segment_shapes(PERSON)
    total_bad, total = 0, 0
    for trial in range(2):
        params = _pose(rng)
        R, t = K.segment_transforms(params[None], PERSON)
        R, t = R[0], t[0]
        v = rng.normal(size=3)
        cam = 3.5 * v / np.linalg.norm(v)
        pts, nrm, part = C.occluding_contour(PERSON, R, t, cam)
        assert len(pts) > 200 and part.dtype == np.int8
        view = pts - cam
        view /= np.linalg.norm(view, axis=1, keepdims=True)
        np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
        assert np.abs(np.sum(nrm * view, axis=1)).max() < 1e-9  # perpendicular to the view ray
        for k in range(len(PARTS)):
            sel = part == k
            posed = _posed_primitives(shapes, R, t, k)
            p, n = pts[sel], nrm[sel]
            # on the surface of the part
            d = np.min([np.abs(prim.implicit((p - ts) @ Rs)) for prim, Rs, ts in posed], axis=0)
            assert d.max() < 1e-9
            # brute-force silhouette: march rays from the camera through points shifted sideways
            # by +-delta along the normal; outside must miss the part, inside must hit it
            delta = 5e-4
            steps = np.linspace(0.6, 1.4, 3201)  # the part lies within 1 m of p, 3.5 m away
            for sign, want in ((1.0, False), (-1.0, True)):
                q = p + sign * delta * n
                rays = cam + steps[None, :, None] * (q - cam)[:, None, :]
                hit = _part_inside_world(posed, rays).any(axis=1)
                bad = hit != want
                total_bad += int(bad.sum())
                total += len(p)
    # a sample within delta of a junction of two primitives (where the outline has a corner)
    # can fail the outward test; everything else must pass
    print(f"silhouette boundary check: {total_bad} of {2 * total} shifted rays wrong")
    assert total_bad <= 0.01 * total


def test_contour_spacing_about_two_centimetres():
    e = Pr.Ellipsoid((0, 0, 0), (0.05, 0.04, 0.13))  # a foot
    cam = np.array([[4.0, 0.3, 0.2]])
    p, n, v = e.contour(cam, 0.02)
    assert v.all()
    q = p[0]
    gaps = np.linalg.norm(np.roll(q, -1, axis=0) - q, axis=1)
    assert gaps.max() < 0.02 and gaps.max() < 1.6 * gaps.min()
    f = Pr.Frustum(0.0, 0.3, 0.05, 0.04)
    p, n, v = f.contour(np.array([[3.0, 0.0, 0.15]]), 0.02)
    n_line = int(np.ceil(np.hypot(0.3, 0.01) / 0.02)) + 1
    assert v[0, : 2 * n_line].all()  # both generators, every 0.3 / 16 m
    z = np.sort(p[0, :n_line, 2])
    assert np.diff(z).max() <= 0.02
    # seen from the side, the near half of each rim is on the outline (between the generators)
    rim = p[0, 2 * n_line :][v[0, 2 * n_line :]]
    assert 0.3 < len(rim) / (len(v[0]) - 2 * n_line) < 0.6
    assert np.all(rim[:, 0] > 0)


def test_contour_batch_matches_single_calls_and_is_fixed_size():
    rng = np.random.default_rng(4)
    params = np.stack([_pose(rng) for _ in range(3)])
    R, t = K.segment_transforms(params, PERSON)
    cams = np.array([[3.0, 0.5, 0.2], [-0.5, 0.3, 3.5]])
    b = C.contour_batch(PERSON, R, t, cams)
    K_ = len(b.segment)
    assert b.points.shape == (3, 2, K_, 3) and b.valid.shape == (3, 2, K_)
    assert np.all(np.diff(b.part) >= 0)
    assert [s.stop - s.start for s in b.part_slices] == [int((b.part == k).sum()) for k in range(5)]
    for i in range(3):
        for c in range(2):
            pts, nrm, part = C.occluding_contour(PERSON, R[i], t[i], cams[c])
            v = b.valid[i, c]
            np.testing.assert_allclose(b.points[i, c][v], pts, atol=1e-12)
            np.testing.assert_array_equal(b.part[v], part)
    b2 = C.contour_batch(PERSON, R[:1], t[:1], cams[:1])
    assert len(b2.segment) == K_  # the size depends on the person and spacing only


def test_camera_inside_gives_no_contour():
    e = Pr.Ellipsoid((0, 0, 0), (0.1, 0.1, 0.1))
    _, _, v = e.contour(np.array([[0.01, 0.0, 0.0]]), 0.02)
    assert not v.any()
    f = Pr.Frustum(0.0, 1.0, 0.2, 0.2)
    _, _, v = f.contour(np.array([[0.0, 0.0, 0.5]]), 0.02)
    assert not v.any()


def test_area_and_sample_surface_closed_forms():
    assert np.isclose(Pr.Ellipsoid((0, 0, 0), (0.2, 0.2, 0.2)).area(), 4 * np.pi * 0.04, rtol=1e-9)
    f = Pr.Frustum(0.0, 0.4, 0.1, 0.02)
    assert np.isclose(f.area(), np.pi * 0.12 * np.hypot(0.4, 0.08) + np.pi * (0.01 + 0.0004), rtol=1e-9)
    a, b = 0.3, 0.1
    ramanujan = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))
    c = Pr.EllipticCylinder(0.0, 1.0, a, b)
    assert np.isclose(c.area(), ramanujan + 2 * np.pi * a * b, rtol=1e-4)
    p, n = c.sample_surface(1000)
    assert abs(len(p) - 1000) < 30
    assert np.abs(c.implicit(p)).max() < 1e-12
    assert not c.inside(p + 1e-6 * n).any() and c.inside(p - 1e-6 * n).all()
