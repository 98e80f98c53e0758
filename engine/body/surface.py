"""Surface point grids with normals of any body model's parts, and posing them.

A part is a union of primitives (:mod:`stratapose.body.primitives`) on one or more segments.
Its grid (:func:`part_surfaces`): every primitive's deterministic R-sequence grid, thinned to
uniform density by area (so the count per primitive is proportional to its area), points
strictly inside another primitive rigid with the point's segment dropped, then evenly
subsampled to exactly ``points_per_part`` per part. Which primitives are rigid with a segment
is the body model's to say (paper-22's: :func:`stratapose.body.shapes.rigid_neighbours`).

:func:`pose_points` and :func:`pose_normals` take segment-frame samples to the world.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from stratapose.body.primitives import (Ellipsoid, EllipticCylinder, Frustum, Primitive, _sample_primitive,
                                        _total_area)

__all__ = [
    "PartSurface",
    "part_surfaces",
    "pose_points",
    "pose_normals",
    "DEFAULT_POINTS_PER_PART",
]

DEFAULT_POINTS_PER_PART = 256
#: Grids of the last few distinct inputs of :func:`part_surfaces` (each run's body models are
#: new objects of the same dimensions; the area integrals behind a grid take a large share of a
#: short run's set-up). Keyed by the primitives' exact ``repr`` (frozen dataclasses of floats).
_CACHE_SIZE = 32
_cache: OrderedDict[str, tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]] = OrderedDict()
_cache_lock = threading.Lock()


@dataclass(frozen=True)
class PartSurface:
    """Surface grid of one part, in segment coordinates.

    Attributes
    ----------
    points : (M, 3) float64, each in the frame of its segment.
    normals : (M, 3) float64 unit outward normals.
    segment : (M,) int8 global segment index (``layout.SEGMENTS``).
    """

    points: np.ndarray
    normals: np.ndarray
    segment: np.ndarray


def _part_candidates(
    segs: tuple[int, ...], shapes, neighbours, density: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    P, N, S = [], [], []
    for s in segs:
        for k, prim in enumerate(shapes[s]):
            p, n = _sample_primitive(prim, density)
            hidden = np.zeros(len(p), bool)
            for src, other in neighbours[s]:
                if src == s and other is prim:
                    continue
                hidden |= other.inside(p)
            P.append(p[~hidden])
            N.append(n[~hidden])
            S.append(np.full(int((~hidden).sum()), s, np.int8))
    return np.concatenate(P), np.concatenate(N), np.concatenate(S)


def part_surfaces(shapes: list[list[Primitive]], neighbours: list[list[tuple[int, Primitive]]],
                  part_segments: tuple[tuple[int, ...], ...],
                  points_per_part: int = DEFAULT_POINTS_PER_PART) -> list[PartSurface]:
    """Outer-surface point grids of any body model's parts, exactly ``points_per_part`` each.

    Parameters
    ----------
    shapes : per segment (S), its primitives in the segment frame.
    neighbours : per segment, ``(source segment, primitive in this segment's frame)`` of
        everything rigid with it (its own primitives included, as
        :func:`stratapose.body.shapes.rigid_neighbours`);
        a sample inside any other of them is not on the outer surface.
    part_segments : per part, its segment indices.
    points_per_part : points per part.

    Returns
    -------
    list of PartSurface, one per part; deterministic.
    """
    n = int(points_per_part)
    if n < 1:
        raise ValueError(f"points_per_part must be >= 1, got {points_per_part!r}")
    if not _cacheable(shapes, neighbours):
        return _part_surfaces(shapes, neighbours, part_segments, n)
    key = repr((shapes, neighbours, part_segments, n))
    with _cache_lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
    if hit is None:
        hit = tuple((s.points, s.normals, s.segment) for s in _part_surfaces(shapes, neighbours, part_segments, n))
        for arrays in hit:
            for a in arrays:
                a.flags.writeable = False
        with _cache_lock:
            _cache[key] = hit
            while len(_cache) > _CACHE_SIZE:
                _cache.popitem(last=False)
    # copies: a caller may change its grid in place without touching the cached one
    return [PartSurface(points=p.copy(), normals=nn.copy(), segment=g.copy()) for p, nn, g in hit]


def _cacheable(shapes, neighbours) -> bool:
    """Only the built-in primitives, whose ``repr`` gives every field exactly, key the cache
    (a plugin's primitive class may leave something out of its ``repr``)."""
    builtin = (Ellipsoid, Frustum, EllipticCylinder)
    return (all(type(p) in builtin for prims in shapes for p in prims)
            and all(type(p) in builtin for near in neighbours for _, p in near))


def _part_surfaces(shapes, neighbours, part_segments, n: int) -> list[PartSurface]:
    """:func:`part_surfaces` without the cache."""
    out = []
    for segs in part_segments:
        area = _total_area([p for s in segs for p in shapes[s]])
        density = 1.1 * n / area
        for _ in range(8):
            P, N, S = _part_candidates(segs, shapes, neighbours, density)
            if len(P) >= n:
                break
            density *= 1.25 * n / max(len(P), 1)
        idx = np.floor((np.arange(n) + 0.5) * len(P) / n).astype(np.int64)
        out.append(PartSurface(points=P[idx], normals=N[idx], segment=S[idx]))
    return out


def pose_points(points: np.ndarray, segment: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Segment-frame points to the world for every pose.

    Parameters
    ----------
    points : (M, 3); segment : (M,) global segment indices.
    R : (N, 13, 3, 3); t : (N, 13, 3) (any leading shape, e.g. (13, 3, 3) for one pose).

    Returns
    -------
    (N, M, 3) world points ``R[seg] p + t[seg]``.
    """
    seg = np.asarray(segment, dtype=np.int64)
    Rs = np.asarray(R, float)[..., seg, :, :]
    return np.einsum("...mij,mj->...mi", Rs, np.asarray(points, float)) + np.asarray(t, float)[..., seg, :]


def pose_normals(normals: np.ndarray, segment: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Segment-frame normals (M, 3) to world normals (N, M, 3) (rigid frames: ``R[seg] n``)."""
    seg = np.asarray(segment, dtype=np.int64)
    return np.einsum("...mij,mj->...mi", np.asarray(R, float)[..., seg, :, :], np.asarray(normals, float))
