"""Paper-22's body: the primitives of every segment and its five parts' surface grids.

Every segment of ``layout.SEGMENTS`` is a union of primitives (:mod:`stratapose.body.primitives`)
given in its own frame (``kinematics.segment_transforms``: world = ``R p + t``).

Default body (:func:`segment_shapes`), T = lengths.torso, (a, b) = radii.torso:

- torso (torso frame, the "superellipsoid-like" default): elliptic cylinder ``(-T/2, T/2,
  a, b)`` (hip level to shoulder level), ellipsoidal caps centred on its ends with semi-axes
  ``(a, 0.2 T, b)`` below and ``(a, 0.12 T, b)`` above, a neck frustum along +y from the thorax
  to the head centre of radius ``0.6 radii.head[0]``, and the head ellipsoid at the head
  joint with semi-axes ``(head[0], head[2], head[1])`` along (x, y, z).
- upper arm, forearm, thigh, shin: ``Frustum(0, length, *radii[key])``.
- hand (forearm axes, origin wrist): ellipsoid, semi-axes (across, thickness, along) =
  ``(hand[1], hand[2], hand[0])`` along (x, y, z), centre ``(0, 0, 0.8 hand[0])``.
- foot (origin ankle, +z forward, +y up the shin): ellipsoid, semi-axes
  ``(foot[1], foot[2], foot[0])``, centre ``(0, -0.7 foot[2], 0.6 foot[0])`` (with the
  anthropometric defaults the sole is at ankle height 0.039 H below the ankle).

Surface grids (:func:`surface_grid`, built by :func:`stratapose.body.surface.part_surfaces`):
a deterministic grid on every primitive, uniform by area, points strictly inside another
primitive of the same part dropped, exactly ``points_per_part`` per part. The inside test
uses the primitives that are rigid relative to the point's segment (:func:`rigid_neighbours`):
those of the same segment, forearm <-> hand, and the shin for foot points (the foot turns
about the shin's axis, which leaves the round shin cone unchanged). Points hidden across the
elbow/knee hinge depend on the pose and stay.
"""

from __future__ import annotations

import numpy as np

from stratapose.body.layout import LIMBS, NUM_SEGMENTS, PART_SEGMENTS
from stratapose.body.person import Person
from stratapose.body.primitives import Ellipsoid, EllipticCylinder, Frustum, Primitive
from stratapose.body.surface import DEFAULT_POINTS_PER_PART, PartSurface, part_surfaces

__all__ = [
    "segment_shapes",
    "torso_shapes",
    "surface_grid",
]

TORSO_BOTTOM_CAP = 0.20  # cap semi-axis along y, times lengths.torso
TORSO_TOP_CAP = 0.12
NECK_RADIUS = 0.6  # times radii.head[0]
HAND_CENTRE = 0.8  # along the forearm, times radii.hand[0]
FOOT_CENTRE_FORWARD = 0.6  # times radii.foot[0]
FOOT_CENTRE_DOWN = 0.7  # times radii.foot[2]


def torso_shapes(person: Person) -> list[Primitive]:
    """Default torso in the torso frame: cylinder, bottom cap, top cap, neck, head (this order)."""
    T = person.lengths["torso"]
    a, b = person.radii["torso"]
    hx, hz, hy = person.radii["head"]  # left-right, front-back, up
    top = 0.5 * T
    head_y = top + person.lengths["neck_head"]
    return [
        EllipticCylinder(-top, top, a, b, rims=(False, False)),
        Ellipsoid((0.0, -top, 0.0), (a, TORSO_BOTTOM_CAP * T, b)),
        Ellipsoid((0.0, top, 0.0), (a, TORSO_TOP_CAP * T, b)),
        Frustum(top, head_y, NECK_RADIUS * hx, NECK_RADIUS * hx, axis=1, rims=(False, False)),
        Ellipsoid((0.0, head_y, 0.0), (hx, hy, hz)),
    ]


def segment_shapes(person: Person) -> list[list[Primitive]]:
    """The 13 segments' primitives, in ``layout.SEGMENTS`` order, each in its segment frame."""
    out: list[list[Primitive]] = [[] for _ in range(NUM_SEGMENTS)]
    out[0] = torso_shapes(person)
    for limb in LIMBS:
        l1, l2 = person.limb_lengths(limb.index)
        out[limb.upper] = [Frustum(0.0, l1, *person.radii[limb.upper_key])]
        out[limb.lower] = [Frustum(0.0, l2, *person.radii[limb.lower_key])]
        if limb.is_leg:
            along, across, height = person.radii["foot"]
            out[limb.extremity] = [
                Ellipsoid((0.0, -FOOT_CENTRE_DOWN * height, FOOT_CENTRE_FORWARD * along), (across, height, along))
            ]
        else:
            along, across, thick = person.radii["hand"]
            out[limb.extremity] = [Ellipsoid((0.0, 0.0, HAND_CENTRE * along), (across, thick, along))]
    return out


def rigid_neighbours(shapes: list[list[Primitive]], person: Person) -> list[list[tuple[int, Primitive]]]:
    """Per segment: (source segment, primitive in this segment's frame) that are rigid with it."""
    out = [[(s, p) for p in shapes[s]] for s in range(NUM_SEGMENTS)]
    for limb in LIMBS:
        l1, l2 = person.limb_lengths(limb.index)
        lo, ex = limb.lower, limb.extremity
        if limb.is_leg:
            r_prox, r_dist = person.radii[limb.lower_key]
            out[ex].append((lo, Frustum(0.0, l2, r_dist, r_prox, axis=1)))  # the shin in foot axes
        else:
            for p in shapes[ex]:
                if isinstance(p, Ellipsoid):
                    c = np.asarray(p.centre) + [0.0, 0.0, l2]
                    out[lo].append((ex, Ellipsoid(tuple(c), p.semi_axes)))
            for p in shapes[lo]:
                if isinstance(p, Frustum) and p.axis == 2:
                    out[ex].append((lo, Frustum(p.z0 - l2, p.z1 - l2, p.r0, p.r1, rims=p.rims)))
    return out


def surface_grid(
    person: Person, points_per_part: int = DEFAULT_POINTS_PER_PART, shapes: list[list[Primitive]] | None = None
) -> list[PartSurface]:
    """Outer-surface point grids of paper-22's five parts, exactly ``points_per_part`` each.

    Parameters
    ----------
    person : the body model.
    points_per_part : points per part (the conventions ask for at least 200; default 256).
    shapes : per-segment primitives; default :func:`segment_shapes`.

    Returns
    -------
    list of 5 PartSurface, in ``layout.PARTS`` order; deterministic.
    """
    shapes = segment_shapes(person) if shapes is None else shapes
    return part_surfaces(shapes, rigid_neighbours(shapes, person), PART_SEGMENTS, points_per_part)

