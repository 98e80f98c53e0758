"""Contour rings: the per-scene contour candidates of the edge cues, in closed form.

Design (the issue leaves it open). The occluding contour of a part depends on the particle
and the camera, so it cannot be posed once on the host: 2 people x 5 parts x 5 cameras x 1000
particles (today's body model) is 50 000 contours a frame. Instead every primitive of the body model (frustum,
elliptic cylinder, ellipsoid: all quadrics) is cut, once per scene, into *rings*: its
elliptic cross-sections, one every ``spacing`` (2 cm) along the slicing axis (the primitive's
own axis for frustums and cylinders; the torso's y, or any other segment's z, for ellipsoids).
A ring is written in its segment's frame as

    point   p(th) = P0 + cos(th) Pc + sin(th) Ps
    normal  n(th) = N0 + cos(th) Nc + sin(th) Ns      (outward, not unit)

and for these cross-sections the side function seen from a camera centre ``e`` is exactly a
first harmonic in ``th`` (the quadratic terms cancel because ``Nc . Pc = Ns . Ps`` and
``Nc . Ps + Ns . Pc = 0``):

    s(th) = n(th) . (p(th) - e) = g + a cos(th) + b sin(th),
    g = G0 - N0 . e,   a = A0 - Nc . e,   b = B0 - Ns . e,
    G0 = N0 . P0 + Nc . Pc,   A0 = Nc . P0 + N0 . Pc,   B0 = Ns . P0 + N0 . Ps.

The occluding contour crosses the ring where ``s = 0``: with ``r2 = a^2 + b^2`` and
``d = r2 - g^2 > 0`` the two points are ``(cos, sin) = (-g a -+ b sqrt(d), -g b +- a sqrt(d)) / r2``
(d <= 0: the camera sees the ring end-on and it gives no contour point). So on the device,
per (ring, camera, particle), a contour point costs three dot products, one square root and a
division, from the ring's 21 coefficients and the particle's transforms only: no sampling
around the ring, and the points lie exactly on the model's contour.

Rings that the union of primitives hides (any point of the ring strictly inside another
primitive of the segment or of a rigid neighbour, such as the neck inside the head, the torso
caps inside the cylinder, the wrist inside the hand) are dropped, and so are ellipsoid rings
whose normal comes within 37 degrees (acos 0.8) of the slicing axis somewhere (the tips). Frustum caps
give no rings. The kernels take rings 16 at a time, all of one segment (:meth:`ContourRings.blocked`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stratapose.body.layout import NUM_SEGMENTS
from stratapose.errors import InputError

TORSO_SEGMENT = 0
LANES = 16  # rings per block (kernels/vec16.h)
N_COEFFS = 21  # P0, Pc, Ps, N0, Nc, Ns (3 each), G0, A0, B0
#: Points around a ring tested against the other primitives when deciding whether it is hidden.
HIDDEN_SAMPLES = 64
#: A ring point counts as hidden when at least this far (m) inside another primitive.
HIDDEN_TOLERANCE = 1e-3


@dataclass(frozen=True)
class RingBlocks:
    """Rings in the kernels' layout: blocks of 16 rings of one segment, padded.

    Attributes
    ----------
    coeffs : (21, NB * 16) float32
        Coefficient row r of ring l of block b at ``coeffs[r, b * 16 + l]``.
    seg : (NB,) int32
        Segment of each block.
    valid : (NB * 16,) float32
        1 for a ring, 0 for padding.
    part_block : (people * n_parts + 1,) int32
        Blocks of (person, part) are ``part_block[n_parts * person + part]`` up to the next
        entry (``n_parts`` that of the :class:`ContourRings`).
    """

    coeffs: np.ndarray
    seg: np.ndarray
    valid: np.ndarray
    part_block: np.ndarray


@dataclass(frozen=True)
class ContourRings:
    """Rings of every (person, part), concatenated.

    Attributes
    ----------
    coeffs : (21, R) float32
        Per ring, rows P0 (0-2), Pc (3-5), Ps (6-8), N0 (9-11), Nc (12-14), Ns (15-17), G0 (18),
        A0 (19), B0 (20), in its segment's frame (module docstring).
    seg : (R,) int32
        Segment 0..n_segments-1 of each ring.
    part_start : (people * n_parts + 1,) int32
        Rings of (person, part) are ``part_start[n_parts * person + part]`` up to the next
        entry.
    n_parts : int
        Parts per person (the body model's).
    n_segments : int
        Segments per person (the body model's).
    """

    coeffs: np.ndarray
    seg: np.ndarray
    part_start: np.ndarray
    n_parts: int
    n_segments: int

    def __post_init__(self) -> None:
        check_layout("rings", self.part_start, self.seg, self.n_parts, self.n_segments)

    @property
    def n_people(self) -> int:
        return (len(self.part_start) - 1) // self.n_parts

    @property
    def n_rings(self) -> int:
        return int(self.seg.shape[0])

    def blocked(self) -> RingBlocks:
        """The kernels' layout: blocks of 16 rings of one segment (see :class:`RingBlocks`);
        built at the first call and kept (the reference asks for it per part and view)."""
        cached = self.__dict__.get("_blocks")
        if cached is None:
            cached = self._make_blocks()
            object.__setattr__(self, "_blocks", cached)
        return cached

    def _make_blocks(self) -> RingBlocks:
        order, seg, valid, part_block = [], [], [], [0]
        for pp in range(len(self.part_start) - 1):
            r0, r1 = int(self.part_start[pp]), int(self.part_start[pp + 1])
            segs = self.seg[r0:r1]
            for sg in dict.fromkeys(segs.tolist()):  # segments in order of appearance
                idx = r0 + np.nonzero(segs == sg)[0]
                nb = -(-len(idx) // LANES)
                pad = np.full(nb * LANES, idx[0])
                pad[:len(idx)] = idx
                v = np.zeros(nb * LANES, np.float32)
                v[:len(idx)] = 1.0
                order.append(pad)
                valid.append(v)
                seg += [sg] * nb
            part_block.append(len(seg))
        order = np.concatenate(order) if order else np.zeros(0, np.int64)
        valid = np.concatenate(valid) if valid else np.zeros(0, np.float32)
        return RingBlocks(np.ascontiguousarray(self.coeffs[:, order], np.float32), np.asarray(seg, np.int32),
                          np.ascontiguousarray(valid, np.float32), np.asarray(part_block, np.int32))

    @classmethod
    def from_parts(cls, parts: Sequence[Sequence[tuple[np.ndarray, np.ndarray]]],
                   n_segments: int = NUM_SEGMENTS, n_parts: int | None = None) -> ContourRings:
        """Concatenate per-person lists of ``(coeffs (R, 21), segment (R,))`` pairs, one per part.

        Parameters
        ----------
        parts
            Per person, per part the rings; every person has the same number of parts.
        n_segments, n_parts
            The body layout, as ``PointGrid.from_surfaces`` takes it (n_parts None: the length
            of the per-person lists).
        """
        n_parts = count_parts("rings", parts, n_parts)
        co, seg, counts = [], [], []
        for i, person in enumerate(parts):
            for k, (c, s) in enumerate(person):
                c = np.asarray(c, np.float64).reshape(-1, N_COEFFS)
                s = np.asarray(s, np.int64).reshape(-1)
                if c.shape[0] != s.shape[0] or not np.all(np.isfinite(c)):
                    raise InputError(f"rings[{i}][{k}]: expected finite coefficients (R, {N_COEFFS}) and "
                                     f"segments (R,), got {c.shape} and {s.shape}")
                co.append(c), seg.append(s), counts.append(len(c))
        C = np.concatenate(co) if co else np.zeros((0, N_COEFFS))
        S = np.concatenate(seg) if seg else np.zeros(0, np.int64)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        return cls(np.ascontiguousarray(C.T, np.float32), np.ascontiguousarray(S, np.int32), start, n_parts,
                   int(n_segments))

    @classmethod
    def from_bodies(cls, bodies: Sequence[object], spacing: float = 0.02) -> ContourRings:
        """Rings of every person's body model (``BodyModel.rings``), in its part order, with its
        layout's part and segment counts."""
        layout = bodies[0].layout
        return cls.from_parts([body.rings(spacing) for body in bodies], n_segments=layout.n_segments,
                              n_parts=layout.n_parts)


def count_parts(name: str, per_person: Sequence[Sequence[object]], n_parts: int | None) -> int:
    """Parts per person of per-person lists: ``n_parts`` if given, else the first list's length;
    every list must have that length (an :class:`InputError` names the first that has not)."""
    if n_parts is None:
        if not len(per_person):
            raise InputError(f"{name}: no person; give n_parts")
        n_parts = len(per_person[0])
    n_parts = int(n_parts)
    for i, person in enumerate(per_person):
        if len(person) != n_parts:
            raise InputError(f"{name}[{i}]: expected {n_parts} parts, got {len(person)}")
    return n_parts


def check_layout(name: str, part_start: np.ndarray, seg: np.ndarray, n_parts: int, n_segments: int) -> None:
    """Check a body layout (``n_parts`` >= 1 parts and ``n_segments`` >= 1 segments per person)
    against per-(person, part) ranges ``part_start (people * n_parts + 1,)`` and segment indices
    ``seg``; raise :class:`InputError` naming ``name``."""
    if int(n_parts) < 1 or int(n_segments) < 1:
        raise InputError(f"{name}: expected at least one part and one segment per person, got "
                         f"{n_parts} parts and {n_segments} segments")
    if part_start.ndim != 1 or (len(part_start) - 1) % int(n_parts):
        raise InputError(f"{name}.part_start: expected shape (people * {n_parts} + 1,), got {part_start.shape}")
    if seg.size and (seg.min() < 0 or seg.max() >= n_segments):
        raise InputError(f"{name}.seg: segment indices must be 0..{n_segments - 1}")


def finish(P0, Pc, Ps, N0, Nc, Ns) -> np.ndarray:
    """Ring coefficients (R, 21) from the six (R, 3) vectors (adds G0, A0, B0)."""
    def dot(u, v):
        return (u * v).sum(-1, keepdims=True)

    return np.concatenate([P0, Pc, Ps, N0, Nc, Ns, dot(N0, P0) + dot(Nc, Pc), dot(Nc, P0) + dot(N0, Pc),
                           dot(Ns, P0) + dot(N0, Ps)], axis=-1)


def primitive_rings(prim, slice_axis: int, spacing: float = 0.02, max_axial: float = 0.8) -> np.ndarray:
    """Cross-section rings of one primitive, (R, 21) float64, in the primitive's frame.

    Parameters
    ----------
    prim
        ``primitives.Frustum``, ``primitives.EllipticCylinder`` or ``primitives.Ellipsoid``.
    slice_axis
        Axis an ellipsoid is sliced along (frustums and cylinders use their own axis).
    spacing
        Distance between rings along the axis (metres): slabs of about this thickness, one
        ring at each slab's centre.
    max_axial
        Ellipsoid rings whose unit normal has an axial component of at least this somewhere
        are left out (the tips, where the contour runs across the rings).
    """
    from stratapose.body import primitives

    if spacing <= 0:
        raise InputError(f"ring spacing: expected > 0, got {spacing}")
    if isinstance(prim, primitives.Ellipsoid):
        k = int(slice_axis)
        i, j = [a for a in range(3) if a != k]
        c, s = np.asarray(prim.centre, float), np.asarray(prim.semi_axes, float)
        n = max(1, int(round(2 * s[k] / spacing)))
        w = -1.0 + (np.arange(n) + 0.5) * (2.0 / n)  # (h - c_k) / s_k
        rho = np.sqrt(1.0 - w * w)
        # largest axial share of the unit normal (rho cos/s_i, rho sin/s_j, w/s_k) around the
        # ring: where the in-plane part is smallest, at the end of the longer cross axis
        gk = np.abs(w) / s[k]
        axial = gk / np.sqrt(gk * gk + (rho / max(s[i], s[j])) ** 2)
        keep = axial < max_axial
        w, rho = w[keep], rho[keep]
        R = len(w)
        P0 = np.tile(c, (R, 1))
        P0[:, k] = c[k] + w * s[k]
        Pc, Ps, N0, Nc, Ns = (np.zeros((R, 3)) for _ in range(5))
        Pc[:, i] = s[i] * rho
        Ps[:, j] = s[j] * rho
        N0[:, k] = w / s[k]
        Nc[:, i] = rho / s[i]
        Ns[:, j] = rho / s[j]
        return finish(P0, Pc, Ps, N0, Nc, Ns)
    if isinstance(prim, (primitives.Frustum, primitives.EllipticCylinder)):
        k, z0, z1, r0, r1, ex, ey, _ = prim._geom()
        i, j, _ = prim._cross()
        n = max(1, int(round((z1 - z0) / spacing)))
        z = z0 + (np.arange(n) + 0.5) * ((z1 - z0) / n)
        r = prim._radius(z)
        keep = r > 0
        z, r = z[keep], r[keep]
        R = len(z)
        P0, Pc, Ps, N0, Nc, Ns = (np.zeros((R, 3)) for _ in range(6))
        P0[:, k] = z
        Pc[:, i] = ex * r
        Ps[:, j] = ey * r
        N0[:, k] = -prim._slope()
        Nc[:, i] = 1.0 / ex
        Ns[:, j] = 1.0 / ey
        return finish(P0, Pc, Ps, N0, Nc, Ns)
    raise InputError(f"contour rings: unsupported primitive {type(prim).__name__}")


def ring_points(coeffs: np.ndarray, n: int = HIDDEN_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Points and normals (R, n, 3) of rings (R, 21) at n angles (float64)."""
    th = np.arange(n) * (2 * np.pi / n)
    cs, sn = np.cos(th)[None, :, None], np.sin(th)[None, :, None]
    c = np.asarray(coeffs, float)[:, None, :]
    return (c[..., 0:3] + cs * c[..., 3:6] + sn * c[..., 6:9],
            c[..., 9:12] + cs * c[..., 12:15] + sn * c[..., 15:18])


def segment_rings(segments: Sequence[tuple[int, Sequence[object], Sequence[tuple[int, object]]]],
                  spacing: float = 0.02, slice_axis=None) -> tuple[np.ndarray, np.ndarray]:
    """Rings of one part: ``(coeffs (R, 21), segment (R,))``.

    Parameters
    ----------
    segments
        Per segment of the part: ``(segment index, its primitives, hiders)`` where hiders are
        ``(source segment, primitive in this segment's frame)`` of everything rigid with it (the
        segment's own primitives included, as ``shapes.rigid_neighbours`` gives them); a ring
        with a point strictly inside any hider other than its own primitive is dropped.
    slice_axis
        ``slice_axis(segment) -> 0 | 1 | 2``: the axis its ellipsoids are sliced along
        (default: 1 for paper-22's torso segment, 2 for the others).
    """
    co, seg = [], []
    for s, prims, hiders in segments:
        axis = (1 if s == TORSO_SEGMENT else 2) if slice_axis is None else int(slice_axis(s))
        for prim in prims:
            c = primitive_rings(prim, axis, spacing)
            if not len(c):
                continue
            pts, _ = ring_points(c)
            hidden = np.zeros(len(c), bool)
            for src, other in hiders:
                if src == s and other is prim:
                    continue
                hidden |= (other.implicit(pts) < -HIDDEN_TOLERANCE).any(axis=1)
            co.append(c[~hidden])
            seg.append(np.full(int((~hidden).sum()), s, np.int32))
    if not co:
        return np.zeros((0, N_COEFFS)), np.zeros(0, np.int32)
    return np.concatenate(co), np.concatenate(seg)
