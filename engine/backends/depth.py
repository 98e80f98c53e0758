"""Depth maps of posed bodies by splatting dense surface points (a z-buffer).

Used by the colour model (which grid points a camera sees) and for the occluder maps of the
method notes (Several people): per (person, camera) the camera depth of the *other* people's
bodies, +inf where none.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def splat_depth(camera, points: np.ndarray, spacing: float, max_radius: int = 6) -> np.ndarray:
    """Nearest camera depth per pixel of world points splatted as small squares.

    Parameters
    ----------
    camera
        A :class:`stratapose.camera.Camera` (``size``, ``project``, ``depth``, ``K``).
    points : (N, 3)
        World points on the surfaces (float64).
    spacing
        Typical distance between neighbouring points (metres): each point covers a square of
        half-side ``ceil(0.75 spacing f / z)`` pixels (at most ``max_radius``), so that the
        splats close up into a surface.

    Returns
    -------
    (h, w) float32 camera depth in metres, +inf where no point lands.
    """
    w, h = camera.size
    out = np.full(h * w, np.inf)
    points = np.asarray(points, float).reshape(-1, 3)
    z = camera.depth(points)
    front = z > 1e-6
    if not front.any():
        return out.reshape(h, w).astype(np.float32)
    P, z = points[front], z[front]
    uv = camera.project(P)
    f = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
    r = np.minimum(np.ceil(0.75 * spacing * f / z), max_radius).astype(np.int64)
    cu = np.floor(uv[:, 0] + 0.5).astype(np.int64)
    cv = np.floor(uv[:, 1] + 0.5).astype(np.int64)
    rmax = int(r.max())
    for dy in range(-rmax, rmax + 1):  # one pass per offset, vectorised over points
        for dx in range(-rmax, rmax + 1):
            u, v = cu + dx, cv + dy
            ok = (np.abs(dx) <= r) & (np.abs(dy) <= r) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            np.minimum.at(out, v[ok] * w + u[ok], z[ok])
    return out.reshape(h, w).astype(np.float32)


def occluder_maps(rig, people_points: Sequence[np.ndarray], spacing: float) -> list[list[np.ndarray]]:
    """Per person, per camera: the depth map of every *other* person (+inf where none).

    Parameters
    ----------
    rig
        Sequence of cameras.
    people_points
        Per person (N_i, 3) world surface points of the estimated body.
    spacing
        Point spacing, see :func:`splat_depth`.

    Returns
    -------
    list (people) of list (cameras) of (h, w) float32, ready for ``pack_frame(occluders=...)``.
    """
    cams = list(rig)
    maps = [[splat_depth(cam, pts, spacing) for cam in cams] for pts in people_points]
    out = []
    for i in range(len(people_points)):
        row = []
        for c, cam in enumerate(cams):
            others = [maps[j][c] for j in range(len(people_points)) if j != i]
            w, h = cam.size
            row.append(np.minimum.reduce(others) if others else np.full((h, w), np.inf, np.float32))
        out.append(row)
    return out
