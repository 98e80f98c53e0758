"""Contour rings in closed form (engine/backends/rings.py) against the primitives' own geometry."""

from __future__ import annotations

import numpy as np

from stratapose.body.models.paper22 import Paper22
import pytest

from stratapose.body import primitives, shapes
from stratapose.backends.packing.rings import ContourRings, primitive_rings, ring_points, segment_rings
from stratapose.errors import InputError
from stratapose.body.layout import PART_SEGMENTS
from stratapose.body.person import Person

PRIMITIVES = [
    (primitives.Frustum(0.0, 0.3, 0.06, 0.04), 2),
    (primitives.Frustum(0.1, 0.2, 0.05, 0.05, axis=1), 1),
    (primitives.EllipticCylinder(-0.25, 0.25, 0.16, 0.1), 1),
    (primitives.Ellipsoid((0.01, -0.02, 0.05), (0.05, 0.03, 0.1)), 2),
    (primitives.Ellipsoid((0.0, 0.5, 0.0), (0.08, 0.11, 0.09)), 1),
]


@pytest.mark.parametrize("prim,axis", PRIMITIVES, ids=lambda p: type(p).__name__)
def test_rings_lie_on_the_primitive_with_its_normals(prim, axis):
    c = primitive_rings(prim, axis, 0.02)
    assert len(c) >= 3
    p, n = ring_points(c, 48)
    # on the surface (implicit about metres) ...
    assert np.abs(prim.implicit(p)).max() < 1e-9
    # ... with outward normals parallel to the primitive's
    nu = n / np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.abs((nu * prim.normal(p)).sum(-1) - 1.0).max() < 1e-9
    # rings about 2 cm apart along the slicing axis
    k = prim._geom()[0] if not isinstance(prim, primitives.Ellipsoid) else axis
    h = np.sort(c[:, k])
    assert np.all(np.abs(np.diff(h) - 0.02) < 0.005)


@pytest.mark.parametrize("prim,axis", PRIMITIVES, ids=lambda p: type(p).__name__)
def test_side_function_is_a_first_harmonic(prim, axis):
    """n(th) . (p(th) - e) = g + a cos + b sin with the stored G0, A0, B0, for any camera e."""
    c = primitive_rings(prim, axis, 0.02)
    rng = np.random.default_rng(3)
    e = rng.normal(size=(len(c), 1, 3)) * 3.0
    th = np.arange(32) * (2 * np.pi / 32)
    p, n = ring_points(c, 32)
    direct = (n * (p - e)).sum(-1)
    g = c[:, 18, None] - (c[:, None, 9:12] * e).sum(-1)
    a = c[:, 19, None] - (c[:, None, 12:15] * e).sum(-1)
    b = c[:, 20, None] - (c[:, None, 15:18] * e).sum(-1)
    np.testing.assert_allclose(direct, g + a * np.cos(th) + b * np.sin(th), atol=1e-12)


def test_hidden_rings_are_dropped():
    person = Person.from_height("p", 1.75)
    prims = shapes.segment_shapes(person)
    hiders = shapes.rigid_neighbours(prims, person)
    dropped = 0
    for segs in PART_SEGMENTS:
        co, seg = segment_rings([(s, prims[s], hiders[s]) for s in segs])
        p, _ = ring_points(co)
        for s in segs:
            # no kept ring has a point strictly inside any primitive rigid with its segment
            for _, other in hiders[s]:
                assert not (other.implicit(p[seg == s]) < -1e-3).any(), (s, type(other).__name__)
            axis = 1 if s == 0 else 2
            dropped += sum(len(primitive_rings(q, axis)) for q in prims[s]) - int((seg == s).sum())
    assert dropped >= 10  # the neck, the torso caps, the wrists and ankles lose rings


def test_person_rings_cover_every_part():
    r = ContourRings.from_bodies([Paper22(Person.from_height("a", 1.6)), Paper22(Person.from_height("b", 1.9))])
    counts = np.diff(r.part_start)
    assert counts.shape == (10,) and counts.min() >= 20
    assert (counts[5:] > counts[:5]).all()  # the taller person has more rings everywhere
    blk = r.blocked()
    assert blk.coeffs.shape == (21, 16 * len(blk.seg))
    assert blk.valid.sum() == r.n_rings
    # every valid lane is one of the rings, of its block's segment and its block's part
    for lane in np.nonzero(blk.valid)[0]:
        same = np.nonzero((r.coeffs == blk.coeffs[:, lane:lane + 1]).all(axis=0))[0]  # left = right
        b = lane // 16
        pp = np.searchsorted(blk.part_block, b, side="right") - 1
        ok = (r.seg[same] == blk.seg[b]) & (same >= r.part_start[pp]) & (same < r.part_start[pp + 1])
        assert ok.any(), lane


def test_bad_inputs_are_clear_errors():
    with pytest.raises(InputError, match="spacing"):
        primitive_rings(primitives.Frustum(0.0, 0.3, 0.06, 0.04), 2, 0.0)
    empty = (np.zeros((0, 21)), np.zeros(0))
    with pytest.raises(InputError, match=r"rings\[0\]: expected 5 parts"):
        ContourRings.from_parts([[empty] * 4], n_parts=5)
    with pytest.raises(InputError, match=r"rings\[1\]: expected 4 parts"):  # parts from the first person
        ContourRings.from_parts([[empty] * 4, [empty] * 5])
    with pytest.raises(InputError, match=r"rings.seg: segment indices must be 0..12"):
        ContourRings.from_parts([[(np.zeros((1, 21)), np.full(1, 13))] + [empty] * 4])
    with pytest.raises(InputError, match=r"rings\[0\]\[1\]: expected finite"):
        ContourRings.from_parts([[(np.zeros((0, 21)), np.zeros(0)), (np.full((1, 21), np.nan), np.zeros(1))]
                                 + [(np.zeros((0, 21)), np.zeros(0))] * 3])
