"""Per-scene inputs of the cue backends: packed cameras, surface-point grids and contour rings.

Built once per scene on the host and uploaded once (``backend.set_scene``). Layouts are the
ones in ``kernels/common.h``; both backends read the same packed arrays. The body layout is
the scene's, not the backends': the grid and the rings carry ``n_parts`` (parts per person)
and ``n_segments`` (segments per person), given when they are built, and the backends size
and index everything by them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stratapose.backends.checks import check_array
from stratapose.backends.packing.rings import ContourRings, check_layout, count_parts
from stratapose.body.layout import NUM_SEGMENTS
from stratapose.errors import InputError

CAM_STRIDE = 32
CAMI_STRIDE = 8
MAX_CAMERAS = 16


@dataclass(frozen=True)
class CameraPack:
    """Cameras packed for the kernels.

    Attributes
    ----------
    cam_f : (C, 32) float32
        Per camera: fx, skew, cx, fy, cy, k1, k2, p1, p2, k3, R (9, row-major), t (3),
        centre (3), width, height, (fx + fy) / 2, zeros.
    cam_i : (C, 8) int32
        Per camera: width, height, first pixel offset, first silhouette word offset, words per
        row, zeros.
    n_pix, n_words
        Total pixels and total 32-bit silhouette words over all cameras.
    """

    cam_f: np.ndarray
    cam_i: np.ndarray
    n_pix: int
    n_words: int

    @property
    def n_cameras(self) -> int:
        return int(self.cam_f.shape[0])

    @property
    def sizes(self) -> list[tuple[int, int]]:
        """(w, h) per camera."""
        return [(int(w), int(h)) for w, h in self.cam_i[:, :2]]


def pack_cameras(K: np.ndarray, dist: np.ndarray, R: np.ndarray, t: np.ndarray,
                 size: np.ndarray) -> CameraPack:
    """Pack camera arrays (any float dtype; the centre is computed in float64).

    Parameters
    ----------
    K : (C, 3, 3)
    dist : (C, 5)
        k1 k2 p1 p2 k3.
    R : (C, 3, 3)
    t : (C, 3)
        World to camera ``x = R X + t``.
    size : (C, 2)
        (w, h) in pixels.
    """
    K = np.asarray(K, np.float64)
    dist = np.asarray(dist, np.float64)
    R = np.asarray(R, np.float64)
    t = np.asarray(t, np.float64)
    size = np.asarray(size)
    C = K.shape[0] if K.ndim == 3 else -1
    for name, a, shape in (("K", K, (C, 3, 3)), ("dist", dist, (C, 5)), ("R", R, (C, 3, 3)),
                           ("t", t, (C, 3)), ("size", size, (C, 2))):
        if a.shape != shape:
            raise InputError(f"cameras: {name} expected shape {shape}, got {a.shape}")
    if not 1 <= C <= MAX_CAMERAS:
        raise InputError(f"cameras: expected 1..{MAX_CAMERAS} cameras, got {C}")
    if np.any(K[:, 1, 0] != 0) or np.any(K[:, 2, :2] != 0) or np.any(K[:, 2, 2] != 1):
        raise InputError("cameras: K must be upper triangular with K[2, 2] = 1")
    if np.any(size < 1):
        raise InputError(f"cameras: sizes must be positive, got {size.tolist()}")
    centre = -np.einsum("cji,cj->ci", R, t)  # -R^T t, host geometry in float64
    f = np.zeros((C, CAM_STRIDE), np.float64)
    f[:, 0], f[:, 1], f[:, 2] = K[:, 0, 0], K[:, 0, 1], K[:, 0, 2]
    f[:, 3], f[:, 4] = K[:, 1, 1], K[:, 1, 2]
    f[:, 5:10] = dist[:, [0, 1, 2, 3, 4]]
    f[:, 10:19] = R.reshape(C, 9)
    f[:, 19:22] = t
    f[:, 22:25] = centre
    f[:, 25:27] = size
    f[:, 27] = 0.5 * (K[:, 0, 0] + K[:, 1, 1])
    w = size[:, 0].astype(np.int64)
    h = size[:, 1].astype(np.int64)
    wpr = (w + 31) // 32
    pix_off = np.concatenate([[0], np.cumsum(w * h)])
    word_off = np.concatenate([[0], np.cumsum(wpr * h)])
    ci = np.zeros((C, CAMI_STRIDE), np.int64)
    ci[:, 0], ci[:, 1], ci[:, 2], ci[:, 3], ci[:, 4] = w, h, pix_off[:-1], word_off[:-1], wpr
    if pix_off[-1] >= 2**31:
        raise InputError(f"cameras: {pix_off[-1]} pixels in total is too many for int32 offsets")
    return CameraPack(np.ascontiguousarray(f, np.float32), np.ascontiguousarray(ci, np.int32),
                      int(pix_off[-1]), int(word_off[-1]))


def pack_rig(rig) -> CameraPack:
    """Pack a :class:`stratapose.cameras.rig.CameraRig` (or any sequence of cameras with ``K``,
    ``dist``, ``R``, ``t``, ``size``)."""
    cams = list(rig)
    return pack_cameras(np.stack([c.K for c in cams]), np.stack([c.dist for c in cams]),
                        np.stack([c.R for c in cams]), np.stack([c.t for c in cams]),
                        np.array([c.size for c in cams]))


LANES = 16  # points per block (kernels/vec16.h)
#: Most parts per person: body-map words (kernels/common.h) label parts in 3 bits, 7 meaning none.
MAX_PARTS = 7


@dataclass(frozen=True)
class PointGrid:
    """Surface-point grids of every (person, part), concatenated in blocks of 16 points.

    Within a (person, part) the points are grouped by segment, each segment's points padded to
    a multiple of 16 with invalid copies, so every block of 16 has one segment (the kernels
    pose a block with one transform and load it as float16 vectors).

    Attributes
    ----------
    grid : (6, G) float32
        px, py, pz, nx, ny, nz in segment coordinates (normals unit); G a multiple of 16.
    seg : (G,) int32
        Segment 0..n_segments-1 of each point (padding: its block's segment).
    block_seg : (G / 16,) int32
        Segment of each block.
    valid : (G,) float32
        1 for a point, 0 for padding.
    part_start : (people * n_parts + 1,) int32
        Points of (person, part) are ``part_start[n_parts * person + part]`` up to the next
        entry (multiples of 16).
    hsv : (3, G) float32
        Model colour (hue degrees, s, v); v = -1 where a point has no colour (and padding).
    has_colour : bool
        Whether a colour model was given.
    n_parts : int
        Parts per person (the body model's).
    n_segments : int
        Segments per person (the body model's): the transforms the backends take are
        ``(people, P, n_segments, 12)``.
    """

    grid: np.ndarray
    seg: np.ndarray
    block_seg: np.ndarray
    valid: np.ndarray
    part_start: np.ndarray
    hsv: np.ndarray
    has_colour: bool
    n_parts: int
    n_segments: int

    def __post_init__(self) -> None:
        check_layout("grid", self.part_start, self.seg, self.n_parts, self.n_segments)

    @property
    def n_people(self) -> int:
        return (len(self.part_start) - 1) // self.n_parts

    @property
    def points_per_part(self) -> np.ndarray:
        """(people, n_parts) int: valid points of every part."""
        c = np.add.reduceat(self.valid.astype(np.int64), self.part_start[:-1]) if len(self.valid) else 0
        c = np.where(np.diff(self.part_start) > 0, c, 0)
        return np.asarray(c).reshape(self.n_people, self.n_parts)

    def with_colour(self, hsv: np.ndarray) -> PointGrid:
        """The same grid with model colours ``hsv (3, G)`` in this grid's layout (v < 0: none)."""
        h = check_array("hsv", np.ascontiguousarray(hsv, np.float32), np.float32, self.hsv.shape).copy()
        h[:, self.valid == 0] = np.array([[0.0], [0.0], [-1.0]], np.float32)
        return PointGrid(self.grid, self.seg, self.block_seg, self.valid, self.part_start, h, True,
                         self.n_parts, self.n_segments)

    @classmethod
    def from_surfaces(cls, surfaces: Sequence[Sequence[object]],
                      hsv: Sequence[Sequence[np.ndarray]] | None = None, n_segments: int = NUM_SEGMENTS,
                      n_parts: int | None = None) -> PointGrid:
        """Build from per-person lists of ``PartSurface`` (``points (M, 3)``, ``normals (M, 3)``,
        ``segment (M,)``), one per part, and optional per-point model colours ``(M, 3)`` (hue
        degrees, s, v; NaN rows have no colour) aligned to those points.

        Parameters
        ----------
        surfaces
            Per person, per part a ``PartSurface``; every person has the same number of parts.
        hsv
            Per person, per part (M, 3) model colours, or None (no colour model).
        n_segments
            Segments per person of the body model (default: today's body model,
            ``stratapose.body.layout.NUM_SEGMENTS``); segment indices are 0..n_segments-1.
        n_parts
            Parts per person; None: the length of the per-person lists (needed when there is
            no person).
        """
        n_parts = count_parts("surfaces", surfaces, n_parts)
        pts, nrm, seg, col, val, counts = [], [], [], [], [], []
        for i, person in enumerate(surfaces):
            for k, s in enumerate(person):
                p = np.asarray(s.points, np.float64)
                n = np.asarray(s.normals, np.float64)
                g = np.asarray(s.segment)
                if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape or g.shape != p.shape[:1]:
                    raise InputError(f"surfaces[{i}][{k}]: expected points (M, 3), normals (M, 3), "
                                     f"segment (M,), got {p.shape}, {n.shape}, {g.shape}")
                if g.size and (g.min() < 0 or g.max() >= n_segments):
                    raise InputError(f"surfaces[{i}][{k}]: segment indices must be 0..{n_segments - 1}")
                norm = np.linalg.norm(n, axis=1, keepdims=True)
                if np.any(norm == 0):
                    raise InputError(f"surfaces[{i}][{k}]: a normal has zero length")
                n = n / norm
                if hsv is None:
                    c = np.full((len(p), 3), np.nan)
                else:
                    c = np.asarray(hsv[i][k], np.float64)
                    if c.shape != p.shape:
                        raise InputError(f"hsv[{i}][{k}]: expected shape {p.shape}, got {c.shape}")
                total = 0
                for sg in np.unique(g):  # blocks of one segment, padded to 16
                    idx = np.nonzero(g == sg)[0]
                    # ordered by the normal's azimuth about the segment axis, so that a block's
                    # points face about one way: in a camera whole blocks are back-facing, and
                    # the colour kernels skip them (counts do not depend on the order)
                    a, b = (2, 0) if sg == 0 else (0, 1)
                    idx = idx[np.argsort(np.arctan2(n[idx, b], n[idx, a]), kind="stable")]
                    nb = -(-len(idx) // LANES)
                    pad = np.full(nb * LANES, idx[0])
                    pad[:len(idx)] = idx
                    v = np.zeros(nb * LANES)
                    v[:len(idx)] = 1.0
                    cc = c[pad].copy()
                    cc[len(idx):] = np.nan
                    pts.append(p[pad]), nrm.append(n[pad]), col.append(cc), val.append(v)
                    seg.append(np.full(nb * LANES, sg, np.int32))
                    total += nb * LANES
                counts.append(total)
        cat = (lambda a, shape: np.concatenate(a) if a else np.zeros(shape))
        P, N, Cm = cat(pts, (0, 3)), cat(nrm, (0, 3)), cat(col, (0, 3))
        S, V = cat(seg, (0,)).astype(np.int32), cat(val, (0,))
        hsv_f = Cm.T.copy()
        none = ~np.all(np.isfinite(Cm), axis=1)
        hsv_f[:, none] = 0.0
        hsv_f[2, none] = -1.0
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        return cls(np.ascontiguousarray(np.concatenate([P.T, N.T]), np.float32), np.ascontiguousarray(S),
                   np.ascontiguousarray(S[::LANES]), np.ascontiguousarray(V, np.float32), start,
                   np.ascontiguousarray(hsv_f, np.float32), hsv is not None, n_parts, int(n_segments))


@dataclass(frozen=True)
class SceneInputs:
    """Everything that goes to the device once per scene.

    Attributes
    ----------
    cameras : CameraPack
    grid : PointGrid
        Overlap and colour sample points (and the colour model on them).
    rings : ContourRings or None
        Contour candidates of the edge cues; None when no edge cue is used.
    """

    cameras: CameraPack
    grid: PointGrid
    rings: ContourRings | None = None

    def __post_init__(self) -> None:
        check_array("cameras.cam_f", self.cameras.cam_f, np.float32, (None, CAM_STRIDE))
        check_array("cameras.cam_i", self.cameras.cam_i, np.int32, (self.cameras.n_cameras, CAMI_STRIDE))
        check_array("grid.grid", self.grid.grid, np.float32, (6, None))
        G = self.grid.grid.shape[1]
        check_array("grid.seg", self.grid.seg, np.int32, (G,))
        check_array("grid.block_seg", self.grid.block_seg, np.int32, (G // LANES,))
        check_array("grid.valid", self.grid.valid, np.float32, (G,))
        if G % LANES:
            raise InputError(f"grid.grid: expected a multiple of {LANES} points, got {G}")
        check_array("grid.hsv", self.grid.hsv, np.float32, (3, G))
        check_array("grid.part_start", self.grid.part_start, np.int32, (None,))
        if self.grid.n_parts > MAX_PARTS:
            raise InputError(f"grid: at most {MAX_PARTS} parts per person (3 body-map label bits), "
                             f"got {self.grid.n_parts}")
        if self.rings is not None:
            r, g = self.rings, self.grid
            if (r.n_people, r.n_parts, r.n_segments) != (g.n_people, g.n_parts, g.n_segments):
                raise InputError(f"rings: {r.n_people} people, {r.n_parts} parts, {r.n_segments} segments; "
                                 f"grid: {g.n_people} people, {g.n_parts} parts, {g.n_segments} segments")

    @property
    def n_people(self) -> int:
        return self.grid.n_people

    @property
    def n_parts(self) -> int:
        """Parts per person of the scene's body layout."""
        return self.grid.n_parts

    @property
    def n_segments(self) -> int:
        """Segments per person of the scene's body layout (transforms (people, P, n_segments, 12))."""
        return self.grid.n_segments
