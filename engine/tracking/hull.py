"""People in the floor plan: a visual hull carved from the silhouettes, and its blobs.

The volume the cameras surround is cut into cubic cells; a cell is kept when every camera
that sees it (in front of it, inside its image) has it inside the silhouette (but
``misses``, one with six cameras or more), and at least ``min_views`` cameras see it inside. Columns of kept cells give a floor-plan occupancy image whose
connected components are the people (their position on the floor, the hull's height).
Used by ``stratapose init`` (and re-acquisition): no learned model, only the silhouettes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from stratapose.cameras.lens import project_camera_coords
from stratapose.errors import InputError

__all__ = ["FloorFrame", "floor_frame", "Hull", "carve", "Blob", "blobs"]

UP_VECTORS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


@dataclass(frozen=True)
class FloorFrame:
    """World axes of the floor plan: ``e1``, ``e2`` span the floor, ``up`` is its normal (all
    unit, right-handed); the floor is the plane through the world origin."""

    e1: np.ndarray
    e2: np.ndarray
    up: np.ndarray

    def to_world(self, a: np.ndarray, b: np.ndarray, h: np.ndarray) -> np.ndarray:
        """World points (..., 3) of floor coordinates ``a``, ``b`` and height ``h``."""
        a, b, h = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(h, float))
        return a[..., None] * self.e1 + b[..., None] * self.e2 + h[..., None] * self.up

    def to_floor(self, X: np.ndarray) -> np.ndarray:
        """Floor coordinates (..., 3) = (a, b, height) of world points (..., 3)."""
        X = np.asarray(X, float)
        return np.stack([X @ self.e1, X @ self.e2, X @ self.up], axis=-1)


def floor_frame(up: str) -> FloorFrame:
    """The floor frame of a scene's ``up`` ("+x" ... "-z")."""
    if up not in UP_VECTORS:
        raise InputError(f"up: expected one of {' '.join(UP_VECTORS)}, got {up!r}")
    u = np.array(UP_VECTORS[up], float)
    e1 = np.roll(np.abs(u), 1) * 1.0  # any axis other than up's
    e1 = e1 - (e1 @ u) * u
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    return FloorFrame(e1, e2, u)


@dataclass(frozen=True)
class Hull:
    """A carved visual hull on a floor-aligned grid.

    Attributes
    ----------
    occupied : (na, nb, nh) bool
        Kept cells, indexed by floor coordinates a, b and height.
    origin : (3,)
        Floor coordinates (a, b, h) of cell (0, 0, 0)'s centre.
    cell : float
        Cell size (metres).
    floor : FloorFrame
    """

    occupied: np.ndarray
    origin: np.ndarray
    cell: float
    floor: FloorFrame

    def column_heights(self) -> np.ndarray:
        """(na, nb) height of each column's top kept cell above the floor (0 where empty)."""
        nh = self.occupied.shape[2]
        top = np.where(self.occupied.any(axis=2), nh - 1 - np.argmax(self.occupied[..., ::-1], axis=2), -1)
        return np.where(top >= 0, self.origin[2] + (top + 0.5) * self.cell, 0.0)

    def floor_points(self) -> np.ndarray:
        """(M, 3) floor coordinates (a, b, height) of the kept cells' centres."""
        return self.origin + np.argwhere(self.occupied) * self.cell

    def points(self) -> np.ndarray:
        """(M, 3) world centres of the kept cells."""
        a, b, h = self.floor_points().T
        return self.floor.to_world(a, b, h)

    def near(self, floor_xy: np.ndarray, radius: float) -> Hull:
        """The hull with only the cells within ``radius`` metres (floor distance) of the floor
        point ``floor_xy`` (2,) kept."""
        idx = np.argwhere(self.occupied)
        fa, fb, _ = (self.origin + idx * self.cell).T
        keep = idx[np.hypot(fa - floor_xy[0], fb - floor_xy[1]) <= radius]
        occ = np.zeros_like(self.occupied)
        occ[tuple(keep.T)] = True
        return Hull(occ, self.origin, self.cell, self.floor)

    def silhouette(self, camera) -> np.ndarray:
        """(h, w) uint8 0/1: the kept cells as ``camera`` sees them (each cell closed to its
        size). Its IoU with the masks is about as well as any body model can do there."""
        from stratapose.body.silhouette import render_mask

        X = self.points()
        w, h = camera.size
        return render_mask(camera, X, spacing=self.cell) if len(X) else np.zeros((h, w), np.uint8)


def _extent(rig, floor: FloorFrame, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Floor box (a, b) of the camera centres, shrunk by ``margin`` (the cameras look inwards)."""
    c = floor.to_floor(np.stack([cam.centre for cam in rig]))[:, :2]
    lo, hi = c.min(axis=0) + margin, c.max(axis=0) - margin
    if np.any(hi - lo < 0.5):  # cameras on one side: a 6 m box in front of their mean
        mid = c.mean(axis=0)
        lo, hi = mid - 3.0, mid + 3.0
    return lo, hi


def _grow(occ: np.ndarray) -> np.ndarray:
    """(na, nb, nh) bool: ``occ`` and the 26 neighbours of every True cell."""
    out = occ.copy()
    for axis in range(3):
        grown = out.copy()
        n = out.shape[axis]
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, n - 1), slice(1, n)
        grown[tuple(lo)] |= out[tuple(hi)]
        grown[tuple(hi)] |= out[tuple(lo)]
        out = grown
    return out


def carve(rig, silhouettes: Sequence[np.ndarray], up: str, *, cell: float = 0.05, top: float = 2.4,
          min_views: int | None = None, misses: int | None = None, margin: float = 0.3,
          chunk: int = 200_000) -> Hull:
    """Carve the visual hull of one frame's silhouettes.

    Parameters
    ----------
    rig : CameraRig
    silhouettes : per camera (h, w) 0/1, rig order.
    up : the scene's up axis.
    cell : cell size (metres).
    top : the highest point considered above the floor (metres).
    min_views : cameras that must see a kept cell (default: 2, or 1 with one camera, and at
        least half the cameras).
    misses : cameras that may see a kept cell outside their silhouette (default 1 with six
        cameras or more, else 0): real masks and calibrations are not exact, and with many
        views the strict intersection carves the person away.
    margin : the volume is the floor box of the camera centres shrunk by this.

    Below 4 cm cells the hull is first carved at four times the cell size, and only the fine
    cells in or next to a kept coarse cell are tested (a hull thinner than a coarse cell
    everywhere may be missed). A cell missed by more than ``misses`` cameras is not projected
    into the later cameras (the same hull, fewer projections: most of the volume is empty).
    """
    if len(silhouettes) != len(rig):
        raise InputError(f"carve: {len(silhouettes)} silhouettes for {len(rig)} cameras")
    floor = floor_frame(up)
    lo, hi = _extent(rig, floor, margin)
    na, nb = (np.ceil((hi - lo) / cell)).astype(int)
    nh = int(np.ceil(top / cell))
    a = lo[0] + (np.arange(na) + 0.5) * cell
    b = lo[1] + (np.arange(nb) + 0.5) * cell
    h = (np.arange(nh) + 0.5) * cell
    need = min_views if min_views is not None else max(min(2, len(rig)), (len(rig) + 1) // 2)
    allowed = misses if misses is not None else (1 if len(rig) >= 6 else 0)
    sils = [np.asarray(sil) != 0 for sil in silhouettes]
    if cell < 0.04:  # coarse to fine: only the fine cells near a coarse cell kept are tried
        coarse = carve(rig, silhouettes, up, cell=4 * cell, top=top, min_views=min_views, misses=misses,
                       margin=margin, chunk=chunk)
        near = _grow(coarse.occupied)
        ia = np.clip(((a - coarse.origin[0]) / coarse.cell + 0.5).astype(int), 0, near.shape[0] - 1)
        ib = np.clip(((b - coarse.origin[1]) / coarse.cell + 0.5).astype(int), 0, near.shape[1] - 1)
        ih = np.clip(((h - coarse.origin[2]) / coarse.cell + 0.5).astype(int), 0, near.shape[2] - 1)
        todo = near[np.ix_(ia, ib, ih)].ravel()
    else:
        todo = np.ones(na * nb * nh, bool)
    A, B, H = np.meshgrid(a, b, h, indexing="ij")
    idx = np.flatnonzero(todo)
    X = floor.to_world(A.ravel()[idx], B.ravel()[idx], H.ravel()[idx])
    missed = np.zeros(len(X), np.int32)
    seen = np.zeros(len(X), np.int32)
    alive = np.arange(len(X))  # cells not yet missed by more than ``allowed`` cameras
    for cam, sil in zip(rig, sils):
        w, hgt = cam.size
        K = cam.K
        for s in range(0, len(alive), chunk):
            cells = alive[s:s + chunk]
            xc = cam.to_camera(X[cells])  # once for the depth and the pixel
            uv = project_camera_coords(xc, K[0, 0], K[1, 1], K[0, 2], K[1, 2], cam.dist)
            pu, pv = uv[:, 0] + 0.5, uv[:, 1] + 0.5
            ok = (xc[:, 2] > 0) & (pu >= 0) & (pu < w) & (pv >= 0) & (pv < hgt)
            iu = np.clip(pu, 0, w - 1).astype(np.int64)
            iv = np.clip(pv, 0, hgt - 1).astype(np.int64)
            inside = sil[iv, iu]
            missed[cells] += ok & ~inside
            seen[cells] += ok
        alive = alive[missed[alive] <= allowed]  # a cell missed too often can never be kept
    occ = np.zeros(na * nb * nh, bool)
    occ[idx] = (missed <= allowed) & (seen - missed >= need)
    occ = occ.reshape(na, nb, nh)
    return Hull(occ, np.array([a[0], b[0], h[0]]), float(cell), floor)


@dataclass(frozen=True)
class Blob:
    """One person-sized component of the hull's floor plan.

    Attributes
    ----------
    centre : (3,) world point on the floor under the component's centroid.
    floor_xy : (2,) its floor coordinates (a, b).
    height : the hull's height there (metres above the floor; the visual hull overestimates a
        little).
    area : footprint area (m^2).
    """

    centre: np.ndarray
    floor_xy: np.ndarray
    height: float
    area: float


def blobs(hull: Hull, *, min_column: float = 0.3, min_area: float = 0.04, min_height: float = 0.9) -> list[Blob]:
    """The floor plan's people: columns with at least ``min_column`` metres of kept cells,
    opened, split into connected components; components smaller than ``min_area`` or lower
    than ``min_height`` dropped. Sorted by height, tallest first."""
    column = hull.occupied.sum(axis=2) * hull.cell >= min_column
    img = column.astype(np.uint8)
    img = cv2.morphologyEx(img, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels = cv2.connectedComponents(img, connectivity=8)
    heights = hull.column_heights()
    out = []
    for k in range(1, n):
        ia, ib = np.nonzero(labels == k)
        area = len(ia) * hull.cell ** 2
        height = float(heights[ia, ib].max())
        if area < min_area or height < min_height:
            continue
        w = hull.occupied[ia, ib].sum(axis=1).astype(float)  # weight columns by their volume
        fa = hull.origin[0] + (np.average(ia, weights=w)) * hull.cell
        fb = hull.origin[1] + (np.average(ib, weights=w)) * hull.cell
        out.append(Blob(hull.floor.to_world(fa, fb, 0.0), np.array([fa, fb]), height, area))
    return sorted(out, key=lambda bl: -bl.height)
