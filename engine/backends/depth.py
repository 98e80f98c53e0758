"""Depth maps of posed bodies by splatting dense surface points (a z-buffer).

Used by the colour model (which grid points a camera sees) and for the occluder maps of the
method notes (Several people): per (person, camera) the camera depth of the *other* people's
bodies, +inf where none.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np


def splat_depth(camera, points: np.ndarray, spacing: float, max_radius: int = 6,
                out: np.ndarray | None = None) -> np.ndarray:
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
    out : (h, w) float32, C-contiguous, optional
        Written in place and returned (a new array when None).

    Returns
    -------
    (h, w) float32 camera depth in metres, +inf where no point lands.

    Points are written far to near (so the nearest wins where several land on one pixel),
    then spread by a minimum filter (``cv2.erode``) of the splat size.
    """
    w, h = camera.size
    if out is None:
        out = np.empty(h * w, np.float32)
    elif out.shape != (h, w) or out.dtype != np.float32 or not out.flags.c_contiguous:
        raise ValueError(f"splat_depth: out must be C-contiguous float32 ({h}, {w}), got "
                         f"{out.dtype} {out.shape}")
    out = out.reshape(h * w)
    out.fill(np.inf)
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


def occluder_maps(rig, people_points: Sequence[np.ndarray], spacing: float,
                  out: np.ndarray | None = None) -> list[list[np.ndarray]]:
    """Per person, per camera: the depth map of every *other* person (+inf where none).

    Parameters
    ----------
    rig
        Sequence of cameras.
    people_points
        Per person (N_i, 3) world surface points of the estimated body.
    spacing
        Point spacing, see :func:`splat_depth`.
    out : (people, sum over cameras of h w) float32, C-contiguous, optional
        The maps packed as ``pack_frame(occluders=...)`` / ``FrameInputs.occ`` want them
        (per person the cameras' maps raveled one after the other); when given, the maps
        are written there and the returned arrays are views of it.

    Returns
    -------
    list (people) of list (cameras) of (h, w) float32, ready for ``pack_frame(occluders=...)``.
    """
    cams = list(rig)
    P = len(people_points)
    sizes = [(cam.size[1], cam.size[0]) for cam in cams]
    if out is not None:
        total = sum(h * w for h, w in sizes)
        if out.shape != (P, total) or out.dtype != np.float32 or not out.flags.c_contiguous:
            raise ValueError(f"occluder_maps: out must be C-contiguous float32 ({P}, {total}), got "
                             f"{out.dtype} {out.shape}")
    slots: list[list[np.ndarray | None]] = []
    for i in range(P):
        row, o = [], 0
        for h, w in sizes:
            row.append(out[i, o:o + h * w].reshape(h, w) if out is not None else None)
            o += h * w
        slots.append(row)
    if P == 2:  # each person's map is the other's only occluder: splat it into place
        return [[splat_depth(cam, people_points[1 - i], spacing, out=slots[i][c]) for c, cam in enumerate(cams)]
                for i in range(2)]
    maps = [[splat_depth(cam, pts, spacing) for cam in cams] for pts in people_points] if P > 1 else []
    result = []
    for i in range(P):
        row = []
        for c, (h, w) in enumerate(sizes):
            others = [maps[j][c] for j in range(P) if j != i]
            m = slots[i][c] if slots[i][c] is not None else np.empty((h, w), np.float32)
            if len(others) > 1:
                np.minimum.reduce(others, out=m)
            elif others:
                np.copyto(m, others[0])
            else:
                m.fill(np.inf)
            row.append(m)
        result.append(row)
    return result
