"""Depth maps of posed bodies by splatting dense surface points (a z-buffer).

Used by the colour model (which grid points a camera sees), for the occluder maps of the
method notes (Several people): per (person, camera) the camera depth of the *other* people's
bodies, +inf where none;
bodies, and for the body maps (:func:`body_maps`): per (person, camera) the person's own
nearest part at each pixel and its depth.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from stratapose.backends.bodymap import BODY_DEPTH_UNIT, BODY_EMPTY, BODY_FAR, BODY_NONE, BODY_PART_BITS, BODY_UNITS_PER_METRE


def splat_depth(camera, points: np.ndarray, spacing: float, max_radius: int = 6,
                out: np.ndarray | None = None) -> np.ndarray:
    """Nearest camera depth per pixel of world points splatted as small squares.

    Parameters
    ----------
    camera
        A :class:`stratapose.cameras.camera.Camera` (``size``, ``project``, ``depth``, ``K``).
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
    img = out.reshape(h, w)
    img.fill(np.inf)
    res = _splat_parts(camera, [points], [spacing], max_radius)[0]
    if res is not None:  # only the splats' box can differ from +inf
        v0, u0, box = res
        img[v0:v0 + box.shape[0], u0:u0 + box.shape[1]] = box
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




class OccluderBuffer:
    """Occluder maps (:func:`occluder_maps`) rebuilt frame after frame in one persistent packed
    buffer: for two people only the previous frame's splat boxes are reset to +inf, instead of
    every whole map (the same values, less memory traffic).

    Parameters
    ----------
    rig
        Sequence of cameras.
    people
        Number of people.
    """

    def __init__(self, rig, people: int) -> None:
        self.cams = list(rig)
        total = sum(cam.size[0] * cam.size[1] for cam in self.cams)
        self.packed = np.full((people, total), np.inf, np.float32)
        self.views = [[] for _ in range(people)]
        o = 0
        for cam in self.cams:
            w, h = cam.size
            for i in range(people):
                self.views[i].append(self.packed[i, o:o + w * h].reshape(h, w))
            o += w * h
        self._boxes: dict[tuple[int, int], tuple[slice, slice]] = {}

    def update(self, people_points: Sequence[np.ndarray], spacing: float) -> tuple[list, np.ndarray]:
        """Maps of ``people_points`` (per person (N, 3) world points): (per person, per camera
        (h, w) float32 views of ``packed``, ``packed`` (people, n_pix) float32)."""
        P = len(self.views)
        if len(people_points) != P:
            raise ValueError(f"OccluderBuffer: expected {P} people, got {len(people_points)}")
        if P != 2:
            occluder_maps(self.cams, people_points, spacing, out=self.packed)
            return self.views, self.packed
        for i in range(2):
            for c, cam in enumerate(self.cams):
                view = self.views[i][c]
                old = self._boxes.pop((i, c), None)
                if old is not None:
                    view[old] = np.inf
                res = _splat_parts(cam, [people_points[1 - i]], [spacing])[0]
                if res is not None:
                    v0, u0, box = res
                    sl = (slice(v0, v0 + box.shape[0]), slice(u0, u0 + box.shape[1]))
                    view[sl] = box
                    self._boxes[(i, c)] = sl
        return self.views, self.packed


def _splat_parts(camera, parts: Sequence[np.ndarray], spacings: Sequence[float], max_radius: int = 6):
    """:func:`splat_depth` of each part on its own, restricted to its splats' box: per part
    ``(v0, u0, depth (bh, bw) float32)`` with +inf where no splat lands, or None when no point
    of the part lands in the image. All parts are projected in one call."""
    w, h = camera.size
    sizes = [len(p) for p in parts]
    points = np.concatenate([np.asarray(p, float).reshape(-1, 3) for p in parts])
    z_all = camera.depth(points)
    front = z_all > 1e-6
    uv = np.full((len(points), 2), -1.0)
    if front.any():
        uv[front] = camera.project(points[front])
    cu_all = np.floor(uv[:, 0] + 0.5)
    cv_all = np.floor(uv[:, 1] + 0.5)
    ok_all = front & (cu_all >= 0) & (cu_all < w) & (cv_all >= 0) & (cv_all < h)
    f = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
    out, o = [], 0
    for n, spacing in zip(sizes, spacings):
        sl = slice(o, o + n)
        o += n
        inside = ok_all[sl]
        if not inside.any():
            out.append(None)
            continue
        cu, cv, z = cu_all[sl][inside].astype(np.int64), cv_all[sl][inside].astype(np.int64), z_all[sl][inside]
        r = int(min(np.ceil(0.75 * spacing * f / np.median(z)), max_radius))
        u0, u1 = max(int(cu.min()) - r, 0), min(int(cu.max()) + r + 1, w)
        v0, v1 = max(int(cv.min()) - r, 0), min(int(cv.max()) + r + 1, h)
        box = np.full((v1 - v0, u1 - u0), np.inf, np.float32)
        order = np.argsort(-z, kind="stable")  # far first: the nearest is written last
        box.reshape(-1)[((cv - v0) * (u1 - u0) + (cu - u0))[order]] = z[order]
        if r > 0:
            box = cv2.erode(box, np.ones((2 * r + 1, 2 * r + 1), np.uint8), borderType=cv2.BORDER_CONSTANT,
                            borderValue=float("inf"))
        out.append((v0, u0, box))
    return out


def splat_spacing(points: np.ndarray) -> float:
    """A splat spacing for a quasi-uniform surface point set (N, 3) (any frame): 1.5 times the
    median nearest-neighbour distance (from every 16th point), so the splats close up."""
    points = np.asarray(points, float)
    probe = points[::16]
    d2 = ((probe[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    d2[d2 == 0] = np.inf
    return 1.5 * float(np.sqrt(np.median(d2.min(1))))


def body_maps(rig, people_parts: Sequence[Sequence[np.ndarray]], spacing,
              out: np.ndarray | None = None) -> np.ndarray:
    """Per (person, camera) body-map words (see ``BODY_*``) from posed part surfaces: at each
    pixel the person's nearest own part and its camera depth.

    Parameters
    ----------
    rig
        Sequence of cameras.
    people_parts
        Per person, per part world surface points (N, 3) of the estimated body.
    spacing
        Point spacing, see :func:`splat_depth` (each part is splatted on its own): one value,
        or per person a sequence of one per part (e.g. :func:`splat_spacing` of each part).
    out : (people, sum over cameras of h w) uint32, C-contiguous, optional
        Written in place and returned.

    Returns
    -------
    (people, sum over cameras of h w) uint32, packed as ``FrameInputs.body`` (per person the
    cameras' maps raveled one after the other).
    """
    cams = list(rig)
    P = len(people_parts)
    total = sum(cam.size[0] * cam.size[1] for cam in cams)
    if out is None:
        out = np.empty((P, total), np.uint32)
    elif out.shape != (P, total) or out.dtype != np.uint32 or not out.flags.c_contiguous:
        raise ValueError(f"body_maps: out must be C-contiguous uint32 ({P}, {total}), got {out.dtype} {out.shape}")
    out.fill(BODY_EMPTY)
    o = 0
    for cam in cams:
        w, h = cam.size
        for i, parts in enumerate(people_parts):
            boxes = [(q, b) for q, b in enumerate(_splat_parts(cam, parts, _per_part(spacing, i, len(parts))))
                     if b is not None]
            if not boxes:
                continue
            v0 = min(b[0] for _, b in boxes)
            u0 = min(b[1] for _, b in boxes)
            v1 = max(b[0] + b[2].shape[0] for _, b in boxes)
            u1 = max(b[1] + b[2].shape[1] for _, b in boxes)
            near = np.full((v1 - v0, u1 - u0), np.inf, np.float32)
            label = np.full(near.shape, BODY_NONE, np.uint32)
            for q, (bv, bu, d) in boxes:
                sl = (slice(bv - v0, bv - v0 + d.shape[0]), slice(bu - u0, bu - u0 + d.shape[1]))
                hit = d < near[sl]
                near[sl] = np.where(hit, d, near[sl])
                label[sl] = np.where(hit, np.uint32(q), label[sl])
            mm = np.full(near.shape, BODY_FAR, np.uint32)
            fin = np.isfinite(near)
            mm[fin] = np.minimum(np.floor(near[fin].astype(np.float64) * BODY_UNITS_PER_METRE), BODY_FAR).astype(np.uint32)
            out[i, o:o + w * h].reshape(h, w)[v0:v1, u0:u1] = label | (mm << np.uint32(BODY_PART_BITS))
        o += w * h
    return out


def _per_part(spacing, person: int, n: int) -> list[float]:
    if np.ndim(spacing) == 0:
        return [float(spacing)] * n
    row = list(spacing[person])
    if len(row) != n:
        raise ValueError(f"body_maps: expected {n} spacings for person {person}, got {len(row)}")
    return [float(x) for x in row]


def occluders_from_body(body: np.ndarray, rig) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """The occluder maps of the method notes (per person, per camera: camera depth in metres
    of the *other* people, +inf where none) from the body maps of every person.

    Parameters
    ----------
    body : (people, n_pix) uint32
        :func:`body_maps` of every person.
    rig
        The cameras (for the per-camera views).

    Returns
    -------
    maps : per person, per camera (h, w) float32 views of ``packed``
    packed : (people, n_pix) float32, as ``FrameInputs.occ``
    """
    depth = np.where((body & np.uint32(BODY_NONE)) == BODY_NONE, np.float32(np.inf),
                     (body >> np.uint32(BODY_PART_BITS)).astype(np.float32) * np.float32(BODY_DEPTH_UNIT))
    P = body.shape[0]
    packed = np.empty_like(depth)
    for i in range(P):
        others = [depth[j] for j in range(P) if j != i]
        if not others:
            packed[i] = np.inf
        elif len(others) == 1:
            packed[i] = others[0]
        else:
            np.minimum.reduce(others, out=packed[i])
    maps, o = [[] for _ in range(P)], 0
    for cam in rig:
        w, h = cam.size
        for i in range(P):
            maps[i].append(packed[i, o:o + w * h].reshape(h, w))
        o += w * h
    return maps, packed
