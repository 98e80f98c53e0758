"""The projected silhouette of a body model, and its overlap with an image silhouette.

Model creation (``stratapose model``, :mod:`stratapose.tracking.model_fit`) compares the
body model's silhouette in every view with the person's silhouette many times over, so the
rendering here is cheap rather than exact:

- every primitive of every segment is covered by a dense point set in its segment frame
  (:func:`segment_points`): a regular grid in (axis, angle) on the lateral surface of a cone
  or elliptic cylinder plus rings filling its end discs, a Fibonacci sphere stretched onto an
  ellipsoid. Points inside another primitive are kept (they change nothing in a silhouette),
  which is why this is much faster than the tracker's surface grids;
- the points are posed (``R p + t`` per segment), projected with the camera's lens model and
  set on a grid finer than the image's (4 x 4 sub-pixels per pixel); a morphological
  closing whose size is the points' spacing there at the nearest point's depth fills the
  gaps between them without growing the outline, and a pixel is in the silhouette when half
  of its sub-pixels are.

Any primitive other than ``Ellipsoid``, ``Frustum`` and ``EllipticCylinder`` is sampled with
its own ``sample_surface``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from stratapose.body.primitives import Ellipsoid, EllipticCylinder, Frustum
from stratapose.cameras.lens import project_camera_coords

__all__ = ["segment_points", "posed_points", "pixel_size", "render_mask", "iou", "DEFAULT_SPACING"]

#: Metres between neighbouring surface points.
DEFAULT_SPACING = 0.006
_CROSS = ((1, 2, 0), (0, 2, 1), (0, 1, 2))  # (u, v, axis) coordinates of a tapered primitive


def _fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors (n, 3)."""
    i = np.arange(n, dtype=float) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def _ellipsoid_points(e: Ellipsoid, spacing: float) -> np.ndarray:
    s = np.asarray(e.semi_axes, float)
    n = max(32, int(math.ceil(4.0 * math.pi * float(s.max()) ** 2 / spacing ** 2)))
    return np.asarray(e.centre, float) + _fibonacci_sphere(n) * s


def _tapered_points(prim, spacing: float) -> np.ndarray:
    k, z0, z1, r0, r1, ex, ey, _ = prim._geom()
    i, j, kk = _CROSS[k]
    rmax = max(r0, r1) * max(ex, ey)
    n_t = max(12, int(math.ceil(2.0 * math.pi * rmax / spacing)))
    n_z = max(2, int(math.ceil(abs(z1 - z0) / spacing)) + 1)
    theta = np.linspace(0.0, 2.0 * math.pi, n_t, endpoint=False)
    z = np.linspace(z0, z1, n_z)
    r = r0 + (r1 - r0) * (z - z0) / (z1 - z0)
    Z, T = np.meshgrid(z, theta, indexing="ij")
    Rr = np.broadcast_to(r[:, None], Z.shape)
    u, v, w = [Rr * np.cos(T)], [Rr * np.sin(T)], [Z]
    for zc, rc in ((z0, r0), (z1, r1)):  # the end discs, ring by ring
        for rho in np.arange(rc - spacing, 0.0, -spacing):
            m = max(6, int(math.ceil(2.0 * math.pi * rho * max(ex, ey) / spacing)))
            a = np.linspace(0.0, 2.0 * math.pi, m, endpoint=False)
            u.append(rho * np.cos(a)), v.append(rho * np.sin(a)), w.append(np.full(m, zc))
        u.append(np.zeros(1)), v.append(np.zeros(1)), w.append(np.full(1, zc))
    out = np.empty((sum(x.size for x in w), 3))
    out[:, i] = np.concatenate([x.ravel() for x in u]) * ex
    out[:, j] = np.concatenate([x.ravel() for x in v]) * ey
    out[:, kk] = np.concatenate([x.ravel() for x in w])
    return out


def segment_points(shapes: Sequence[Sequence[object]], spacing: float = DEFAULT_SPACING) -> list[np.ndarray]:
    """Per segment, points (M, 3) covering its primitives' surfaces (segment frame).

    Parameters
    ----------
    shapes : per segment, its primitives (``BodyModel.shapes()``).
    spacing : metres between neighbouring points.
    """
    out = []
    for prims in shapes:
        pts = []
        for p in prims:
            if isinstance(p, Ellipsoid):
                pts.append(_ellipsoid_points(p, spacing))
            elif isinstance(p, (Frustum, EllipticCylinder)):
                pts.append(_tapered_points(p, spacing))
            else:
                pts.append(np.asarray(p.sample_surface(max(16, int(p.area() / spacing ** 2)))[0], float))
        out.append(np.concatenate(pts) if pts else np.zeros((0, 3)))
    return out


def posed_points(points: Sequence[np.ndarray], R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """World points (M, 3) of per-segment points posed by segment frames R (S, 3, 3), t (S, 3)."""
    out = []
    for s, p in enumerate(points):
        if len(p):
            x, y, z = p[:, 0], p[:, 1], p[:, 2]
            out.append(np.stack([x * R[s, i, 0] + y * R[s, i, 1] + z * R[s, i, 2] + t[s, i] for i in range(3)], -1))
    return np.concatenate(out)


def _to_camera(camera, X: np.ndarray) -> np.ndarray:
    """``camera.to_camera`` written out per coordinate (a (M, 3) @ (3, 3) product through BLAS
    is slow on a loaded machine)."""
    R, t = camera.R, camera.t
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    return np.stack([x * R[i, 0] + y * R[i, 1] + z * R[i, 2] + t[i] for i in range(3)], axis=-1)


def pixel_size(camera, X: np.ndarray) -> float:
    """Metres per pixel of ``camera`` at the median depth of the points ``X`` (M, 3) in front."""
    z = camera.depth(X)
    z = z[z > 1e-3]
    f = float(max(camera.K[0, 0], camera.K[1, 1]))
    return float(np.median(z)) / f if z.size else math.inf


def render_mask(camera, X: np.ndarray, spacing: float = DEFAULT_SPACING, supersample: int = 4) -> np.ndarray:
    """The silhouette (h, w) uint8 0/1 of world points ``X`` (M, 3) seen by ``camera``.

    Points behind the camera are dropped. The points are set on a grid ``supersample``
    times finer than the image (inside their bounding box), closed with a square of their
    spacing there at the nearest depth, and a pixel is in the silhouette when at least half
    of its sub-pixels are (so the outline grows by a fraction of a pixel only).
    """
    w, h = camera.size
    out = np.zeros((h, w), np.uint8)
    Xc = _to_camera(camera, X)
    front = Xc[:, 2] > 1e-3
    if not front.any():
        return out
    Xc = Xc[front]
    K = camera.K
    uv = project_camera_coords(Xc, K[0, 0], K[1, 1], K[0, 2], K[1, 2], camera.dist)
    ss = int(supersample)
    f = float(max(K[0, 0], K[1, 1]))
    k = 2 * int(math.ceil(spacing * f / float(Xc[:, 2].min()) * ss)) + 1
    k = max(3, min(k, 31))
    pad = k // ss + 2
    lo = np.floor(uv.min(axis=0)).astype(int) - pad
    hi = np.ceil(uv.max(axis=0)).astype(int) + pad
    u0, v0 = max(lo[0], 0), max(lo[1], 0)
    u1, v1 = min(hi[0], w - 1), min(hi[1], h - 1)
    if u1 < u0 or v1 < v0:
        return out
    W, H = (u1 - u0 + 1) * ss, (v1 - v0 + 1) * ss
    su = np.floor((uv[:, 0] - (u0 - 0.5)) * ss).astype(np.int64)
    sv = np.floor((uv[:, 1] - (v0 - 0.5)) * ss).astype(np.int64)
    ok = (su >= 0) & (su < W) & (sv >= 0) & (sv < H)
    fine = np.zeros((H, W), np.uint8)
    fine[sv[ok], su[ok]] = 1
    fine = cv2.morphologyEx(fine, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    cover = fine.reshape(H // ss, ss, W // ss, ss).sum(axis=(1, 3))
    out[v0:v1 + 1, u0:u1 + 1] = cover * 2 >= ss * ss
    return out


def iou(model: np.ndarray, silhouette: np.ndarray, ignore: np.ndarray | None = None) -> float:
    """Intersection over union of two masks (h, w), leaving out ``ignore`` pixels (e.g.
    another person's model); 0 when both are empty."""
    a = model.astype(bool)
    b = silhouette.astype(bool)
    if ignore is not None:
        keep = ~ignore.astype(bool)
        a, b = a & keep, b & keep
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0
