"""Contour rings: the per-scene contour candidates of the edge cues.

Design (the issue leaves it open). The occluding contour of a part depends on the particle
and the camera, so it cannot be posed once on the host: 2 people x 5 parts x 5 cameras x 1000
particles is 50 000 contours a frame. Instead each segment's surface is cut, once per scene,
into *rings*: closed loops of K samples (point, outward normal) in the segment frame, one ring
every ``spacing`` (2 cm) along the segment axis (the torso's y, every other segment's z).
On the device, per (part, camera, particle), the camera centre is taken into the segment frame
(one 3x3 product per ring) and ``s_k = n_k . (p_k - e)`` is evaluated around the ring in
segment coordinates; each sign change is one contour point, linearly interpolated, posed, its
normal made perpendicular to the view ray. So contour points come every 2 cm along the part
(two per ring for a convex cross-section) for every particle and camera, from transforms only.
A camera looking along a segment axis sees no sign change on that segment's rings and gets
no contour points there; frustum caps are not sampled.

Rings are cut from a dense surface grid (any shape, including a carved torso point set):
per slab along the axis, points are ordered by angle about the slab centroid and resampled to
K samples by nearest angle (points whose normal runs along the axis, such as flat caps, are
left out first). Slabs with too few points or an angular gap over ``max_gap_deg``
(a surface interrupted by another primitive of the union) give no ring.

Each ring gives at most two contour points: the first two sign changes in sample order (a
convex cross-section has exactly two; a concave one, as a carved torso may have, loses the
others). The kernels take rings 16 at a time (:meth:`ContourRings.blocked`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stratapose.errors import InputError

N_PARTS = 5
TORSO_SEGMENT = 0
LANES = 16  # rings per block (kernels/vec16.h)


@dataclass(frozen=True)
class RingBlocks:
    """Rings in the kernels' layout: blocks of 16 rings of one segment, padded.

    Attributes
    ----------
    samples : (6, NB * K * 16) float32
        Sample k of ring l of block b at index ``(b * K + k) * 16 + l`` of each row
        (px, py, pz, nx, ny, nz).
    seg : (NB,) int32
        Segment of each block.
    valid : (NB * 16,) float32
        1 for a ring, 0 for padding.
    part_block : (people * 5 + 1,) int32
        Blocks of (person, part) are ``part_block[5 * person + part]`` up to the next entry.
    ring_samples : int
        K.
    """

    samples: np.ndarray
    seg: np.ndarray
    valid: np.ndarray
    part_block: np.ndarray
    ring_samples: int


@dataclass(frozen=True)
class ContourRings:
    """Rings of every (person, part), concatenated.

    Attributes
    ----------
    samples : (6, R * K) float32
        px, py, pz, nx, ny, nz of every ring sample in its segment's frame.
    seg : (R,) int32
        Segment of each ring.
    part_start : (people * 5 + 1,) int32
        Rings of (person, part) are ``part_start[5 * person + part]`` up to the next entry.
    ring_samples : int
        K.
    """

    samples: np.ndarray
    seg: np.ndarray
    part_start: np.ndarray
    ring_samples: int

    @property
    def n_people(self) -> int:
        return (len(self.part_start) - 1) // N_PARTS

    @property
    def n_rings(self) -> int:
        return int(self.seg.shape[0])

    def blocked(self) -> RingBlocks:
        """The kernels' layout: blocks of 16 rings of one segment (see :class:`RingBlocks`)."""
        K = self.ring_samples
        smp = self.samples.reshape(6, -1, K)  # (6, R, K)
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
        NB = len(seg)
        # (6, NB, 16, K) -> (6, NB, K, 16): sample k of a block's 16 rings is contiguous
        blk = smp[:, order].reshape(6, NB, LANES, K).transpose(0, 1, 3, 2)
        return RingBlocks(np.ascontiguousarray(blk.reshape(6, -1), np.float32),
                          np.asarray(seg, np.int32), np.ascontiguousarray(np.concatenate(valid) if valid else
                                                                          np.zeros(0, np.float32)),
                          np.asarray(part_block, np.int32), K)

    @classmethod
    def from_rings(cls, rings: Sequence[Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]]) -> ContourRings:
        """Concatenate per-person lists of five ``(points (R, K, 3), normals (R, K, 3),
        segment (R,))`` tuples."""
        pts, nrm, seg, counts = [], [], [], []
        K = None
        for i, person in enumerate(rings):
            if len(person) != N_PARTS:
                raise InputError(f"rings[{i}]: expected {N_PARTS} parts, got {len(person)}")
            for k, (p, n, s) in enumerate(person):
                p = np.asarray(p, np.float64)
                n = np.asarray(n, np.float64)
                s = np.asarray(s)
                if p.ndim != 3 or p.shape[2] != 3 or n.shape != p.shape or s.shape != p.shape[:1]:
                    raise InputError(f"rings[{i}][{k}]: expected points (R, K, 3), normals (R, K, 3), "
                                     f"segment (R,), got {p.shape}, {n.shape}, {s.shape}")
                if len(p):
                    if K is None:
                        K = p.shape[1]
                    elif p.shape[1] != K:
                        raise InputError(f"rings[{i}][{k}]: {p.shape[1]} samples per ring, others have {K}")
                pts.append(p.reshape(-1, 3)), nrm.append(n.reshape(-1, 3)), seg.append(s), counts.append(len(p))
        K = K or 1
        P = np.concatenate(pts) if pts else np.zeros((0, 3))
        N = np.concatenate(nrm) if nrm else np.zeros((0, 3))
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        return cls(np.ascontiguousarray(np.concatenate([P.T, N.T]), np.float32),
                   np.ascontiguousarray(np.concatenate(seg) if seg else np.zeros(0), np.int32),
                   start, int(K))

    @classmethod
    def from_surfaces(cls, surfaces: Sequence[Sequence[object]], spacing: float = 0.02,
                      samples: int = 16, max_gap_deg: float = 60.0) -> ContourRings:
        """Cut rings from per-person lists of five dense ``PartSurface`` (points, normals,
        segment in segment coordinates); see :func:`rings_from_points`."""
        return cls.from_rings([[rings_from_points(np.asarray(s.points), np.asarray(s.normals),
                                                   np.asarray(s.segment), spacing, samples, max_gap_deg)
                                for s in person] for person in surfaces])


def rings_from_points(points: np.ndarray, normals: np.ndarray, segment: np.ndarray,
                      spacing: float = 0.02, samples: int = 16,
                      max_gap_deg: float = 60.0, max_axial: float = 0.8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cut one part's dense surface points into rings.

    Parameters
    ----------
    points, normals : (M, 3)
        Surface points and outward normals in segment coordinates.
    segment : (M,)
        Segment of each point; the torso segment (0) is sliced along y, the others along z.
    spacing
        Slab thickness along the axis (metres).
    samples
        K, samples per ring.
    max_gap_deg
        A slab whose points leave an angular gap wider than this gives no ring.
    max_axial
        Points whose normal has an axial component of at least this (flat caps, ellipsoid
        tips) are left out.

    Returns
    -------
    points (R, K, 3), normals (R, K, 3), segment (R,) int32
    """
    if samples < 3:
        raise InputError(f"ring samples: expected at least 3, got {samples}")
    out_p, out_n, out_s = [], [], []
    targets = np.arange(samples) * (2 * np.pi / samples)
    for s in np.unique(segment):
        axis = 1 if s == TORSO_SEGMENT else 2
        # points facing along the axis (flat caps, the tips of ellipsoids) are not on a ring
        sel = (segment == s) & (np.abs(normals[:, axis]) < max_axial)
        p, n = points[sel], normals[sel]
        if not len(p):
            continue
        a, b = [i for i in range(3) if i != axis]
        if axis == 1:
            a, b = 2, 0  # keep the ring orientation right-handed about +y
        h = p[:, axis]
        slab = np.floor((h - h.min()) / spacing).astype(np.int64)
        n_slab = int(slab.max()) + 1 if len(h) else 0
        count = np.bincount(slab, minlength=n_slab)
        ca = np.bincount(slab, weights=p[:, a], minlength=n_slab) / np.maximum(count, 1)
        cb = np.bincount(slab, weights=p[:, b], minlength=n_slab) / np.maximum(count, 1)
        ang = np.mod(np.arctan2(p[:, b] - cb[slab], p[:, a] - ca[slab]), 2 * np.pi)
        order = np.lexsort((ang, slab))
        slab_o, ang_o = slab[order], ang[order]
        first = np.searchsorted(slab_o, np.arange(n_slab))
        for k in range(n_slab):  # one iteration per ring, vectorised inside
            if count[k] < max(samples // 2, 3):
                continue
            idx = order[first[k]:first[k] + count[k]]
            th = ang_o[first[k]:first[k] + count[k]]
            gaps = np.diff(np.concatenate([th, [th[0] + 2 * np.pi]]))
            if gaps.max() > np.radians(max_gap_deg):
                continue
            d = np.abs(np.mod(targets[:, None] - th[None, :] + np.pi, 2 * np.pi) - np.pi)
            pick = idx[np.argmin(d, axis=1)]
            out_p.append(p[pick]), out_n.append(n[pick]), out_s.append(s)
    if not out_p:
        return np.zeros((0, samples, 3)), np.zeros((0, samples, 3)), np.zeros(0, np.int32)
    return np.stack(out_p), np.stack(out_n), np.asarray(out_s, np.int32)
