"""Occluding contours of the body model's primitives, as seen from a camera centre.

Occluding contours (:func:`occluding_contour` for one pose and camera, :func:`contour_batch`
for N poses x C cameras with a fixed number of samples per primitive): analytic for every
primitive. Ellipsoid: the tangent circle of the unit sphere mapped back. Frustum and
cylinder: the two tangent generators plus the cap-rim arcs where cap and side face opposite
ways (rims of caps that are always covered, e.g. the torso cylinder's, are skipped).
Samples whose view ray passes through another primitive of the same part are marked
invalid, so every valid sample projects onto the boundary of its part's silhouette.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stratapose.body.layout import PARTS, PART_SEGMENTS
from stratapose.body.person import Person
from stratapose.body.primitives import DEFAULT_SPACING, Primitive
from stratapose.body.shapes import segment_shapes

__all__ = ["ContourBatch", "contour_batch", "occluding_contour", "HIDDEN_CHORD"]

#: A contour point is hidden when its view ray runs this far (m) inside another primitive.
HIDDEN_CHORD = 1e-4


@dataclass(frozen=True)
class ContourBatch:
    """Occluding-contour samples of one person for N poses and C cameras (fixed size).

    Every primitive has a fixed number of samples (``contour_count(spacing)``: its longest
    possible contour divided by the spacing); samples are ordered by part, then segment, then
    primitive, and ``valid`` marks those that are on the part's occluding contour for that
    (pose, camera): on the primitive's contour, with the camera outside it, and with a view
    ray that does not pass through another primitive of the same part (so the sample
    projects onto the boundary of the part's silhouette).

    Attributes
    ----------
    points : (N, C, K, 3) world points.
    normals : (N, C, K, 3) unit outward normals, perpendicular to the view ray.
    valid : (N, C, K) bool.
    segment : (K,) int8 global segment index of each sample.
    part : (K,) int8 part index of each sample (non-decreasing).
    part_slices : 5 slices of the K axis, one per part.
    """

    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    segment: np.ndarray
    part: np.ndarray
    part_slices: tuple[slice, ...] = field(default=())


def _to_local(R: np.ndarray, t: np.ndarray, X: np.ndarray) -> np.ndarray:
    """World points X (N, ..., 3) into frames R (N, 3, 3), t (N, 3): R^T (X - t)."""
    shape = X.shape
    Xf = X.reshape(shape[0], -1, 3) - t[:, None, :]
    return np.matmul(Xf, R).reshape(shape)


def _to_world(R: np.ndarray, t: np.ndarray, p: np.ndarray, translate: bool = True) -> np.ndarray:
    shape = p.shape
    out = np.matmul(p.reshape(shape[0], -1, 3), np.swapaxes(R, -1, -2)).reshape(shape)
    return out + t.reshape((shape[0],) + (1,) * (len(shape) - 2) + (3,)) if translate else out


def contour_batch(
    person: Person,
    R: np.ndarray,
    t: np.ndarray,
    camera_centres: np.ndarray,
    spacing: float = DEFAULT_SPACING,
    shapes: list[list[Primitive]] | None = None,
) -> ContourBatch:
    """Occluding contours of every part for N poses seen from C camera centres.

    Parameters
    ----------
    person : the body model.
    R : (N, 13, 3, 3), t : (N, 13, 3) segment frames (``kinematics.segment_transforms``).
    camera_centres : (C, 3) world camera centres.
    spacing : target distance (m) between samples along a contour (about 2 cm).
    shapes : per-segment primitives; default :func:`segment_shapes`.

    Returns
    -------
    ContourBatch with K fixed by the person and ``spacing`` only.
    """
    R = np.asarray(R, float)
    t = np.asarray(t, float)
    if R.ndim == 3:
        R, t = R[None], t[None]
    cams = np.atleast_2d(np.asarray(camera_centres, float))
    N, C = R.shape[0], cams.shape[0]
    shapes = segment_shapes(person) if shapes is None else shapes
    entries = [(p, s, prim) for p in range(len(PARTS)) for s in PART_SEGMENTS[p] for prim in shapes[s]]
    pts, nrm, val, seg_ids, part_ids, spans = [], [], [], [], [], []
    start = 0
    for part, s, prim in entries:
        Rs, ts = R[:, s], t[:, s]
        cam_local = _to_local(Rs, ts, np.broadcast_to(cams, (N, C, 3)).copy())
        p, n, v = prim.contour(cam_local.reshape(N * C, 3), spacing)
        k = p.shape[1]
        pts.append(_to_world(Rs, ts, p.reshape(N, C, k, 3)))
        nrm.append(_to_world(Rs, ts, n.reshape(N, C, k, 3), translate=False))
        val.append(v.reshape(N, C, k))
        seg_ids.append(np.full(k, s, np.int8))
        part_ids.append(np.full(k, part, np.int8))
        spans.append(slice(start, start + k))
        start += k
    # hide samples whose view ray passes through another primitive of the same part; rays
    # that miss a primitive's bounding sphere are not tested exactly
    spheres = []
    for _, s_j, prim_j in entries:
        lo, hi = prim_j.bounds()
        spheres.append((0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))))
    for i, (part, _, _) in enumerate(entries):
        view = pts[i] - cams[None, :, None, :]  # (N, C, k, 3)
        vv = np.einsum("nckd,nckd->nck", view, view)
        for j, (part_j, s_j, prim_j) in enumerate(entries):
            if j == i or part_j != part:
                continue
            centre = R[:, s_j] @ spheres[j][0] + t[:, s_j]  # (N, 3)
            w = centre[:, None, :] - cams[None, :, :]  # (N, C, 3)
            wv = np.einsum("nckd,ncd->nck", view, w)
            along = np.maximum(wv / vv, 0.0)
            gap2 = np.einsum("ncd,ncd->nc", w, w)[..., None] - along * (2.0 * wv - along * vv)
            near = (gap2 < spheres[j][1] ** 2) & val[i]
            if not near.any():
                continue
            n_idx, c_idx, k_idx = np.nonzero(near)
            Rj, tj = R[n_idx, s_j], t[n_idx, s_j]  # (H, 3, 3), (H, 3)
            o = np.einsum("hji,hj->hi", Rj, cams[c_idx] - tj)
            d = np.einsum("hji,hj->hi", Rj, view[n_idx, c_idx, k_idx])
            t0, t1 = prim_j.ray_intersect(o, d)
            chord = (np.minimum(t1, 1e30) - np.maximum(t0, 0.0)) * np.sqrt(vv[n_idx, c_idx, k_idx])
            hidden = np.isfinite(t0) & (chord > HIDDEN_CHORD)
            val[i][n_idx[hidden], c_idx[hidden], k_idx[hidden]] = False
    part_arr = np.concatenate(part_ids)
    slices = tuple(slice(int(np.searchsorted(part_arr, p)), int(np.searchsorted(part_arr, p, side="right")))
                   for p in range(len(PARTS)))
    return ContourBatch(
        points=np.concatenate(pts, axis=2),
        normals=np.concatenate(nrm, axis=2),
        valid=np.concatenate(val, axis=2),
        segment=np.concatenate(seg_ids),
        part=part_arr,
        part_slices=slices,
    )


def occluding_contour(
    person: Person,
    R: np.ndarray,
    t: np.ndarray,
    camera_centre: np.ndarray,
    spacing: float = DEFAULT_SPACING,
    shapes: list[list[Primitive]] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Occluding-contour points of every part of one pose seen from one camera centre.

    Parameters
    ----------
    R : (13, 3, 3), t : (13, 3) segment frames; camera_centre : (3,) world.
    spacing : about this distance (m) between samples.

    Returns
    -------
    points : (K, 3) world; normals : (K, 3) unit, outward, perpendicular to the view ray;
    part : (K,) int8 part index (non-decreasing).
    """
    b = contour_batch(person, np.asarray(R)[None], np.asarray(t)[None], np.asarray(camera_centre)[None], spacing, shapes)
    v = b.valid[0, 0]
    return b.points[0, 0][v], b.normals[0, 0][v], b.part[v]
