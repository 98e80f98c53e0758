"""Depth maps of posed bodies by splatting dense surface points (a z-buffer).

Used by the colour model (which grid points a camera sees) and for the occluder maps of the
method notes (Several people): per (person, camera) the camera depth of the *other* people's
bodies, +inf where none.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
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
        half-side ``ceil(0.75 spacing f / z)`` pixels at the points' median depth z (at most
        ``max_radius``), so that the splats close up into a surface.

    Returns
    -------
    (h, w) float32 camera depth in metres, +inf where no point lands.

    Points are written far to near (so the nearest wins where several land on one pixel),
    then spread by a minimum filter (``cv2.erode``) of the splat size.
    """
    w, h = camera.size
    out = np.full(h * w, np.inf, np.float32)
    points = np.asarray(points, float).reshape(-1, 3)
    z = camera.depth(points)
    front = z > 1e-6
    if not front.any():
        return out.reshape(h, w)
    P, z = points[front], z[front]
    uv = camera.project(P)
    cu = np.floor(uv[:, 0] + 0.5)
    cv = np.floor(uv[:, 1] + 0.5)
    inside = (cu >= 0) & (cu < w) & (cv >= 0) & (cv < h)
    if not inside.any():
        return out.reshape(h, w)
    cu, cv, z = cu[inside].astype(np.int64), cv[inside].astype(np.int64), z[inside]
    order = np.argsort(-z, kind="stable")  # far first: the nearest is written last
    out[(cv * w + cu)[order]] = z[order]
    img = out.reshape(h, w)
    f = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
    r = int(min(np.ceil(0.75 * spacing * f / np.median(z)), max_radius))
    if r > 0:
        # only the splats' bounding box grown by r can change: everything else stays +inf
        u0, u1 = max(int(cu.min()) - r, 0), min(int(cu.max()) + r + 1, w)
        v0, v1 = max(int(cv.min()) - r, 0), min(int(cv.max()) + r + 1, h)
        box = img[v0:v1, u0:u1]
        img[v0:v1, u0:u1] = cv2.erode(box, np.ones((2 * r + 1, 2 * r + 1), np.uint8),
                                      borderType=cv2.BORDER_CONSTANT, borderValue=float("inf"))
    return img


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
            if not others:
                row.append(np.full((h, w), np.inf, np.float32))
            else:
                row.append(others[0] if len(others) == 1 else np.minimum.reduce(others))
        out.append(row)
    return out
