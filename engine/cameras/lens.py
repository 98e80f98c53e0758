"""OpenCV's lens model: distortion of normalised coordinates, its inverse, and projection.

Distortion ``k1 k2 p1 p2 k3`` (OpenCV's five-coefficient model, no skew). Everything is
float64 and broadcasts over leading axes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["UNDISTORT_TOL", "UNDISTORT_MAX_ITER", "distort", "project_camera_coords", "undistort_normalised"]

#: Undistortion stops when the residual in normalised coordinates is below this
#: (about 1e-9 px for a 1000 px focal length).
UNDISTORT_TOL = 1e-12
UNDISTORT_MAX_ITER = 50


def distort(x: np.ndarray, y: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's distortion of normalised coordinates.

    ``x``, ``y`` broadcast with each of ``dist[..., i]`` (``dist`` (..., 5)); returns
    the distorted normalised coordinates ``(x'', y'')``.
    """
    k1, k2, p1, p2, k3 = (dist[..., i] for i in range(5))
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xy2 = 2.0 * x * y
    xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2
    return xd, yd


def project_camera_coords(
    xc: np.ndarray, fx: np.ndarray, fy: np.ndarray, cx: np.ndarray, cy: np.ndarray, dist: np.ndarray
) -> np.ndarray:
    """Pixels of camera-frame points ``xc (..., 3)``; parameters broadcast with ``xc[..., 0]``.

    Points with ``z == 0`` give inf/NaN; points behind the camera are projected
    formally (as ``cv2.projectPoints`` does): callers test ``depth > 0``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        x = xc[..., 0] / xc[..., 2]
        y = xc[..., 1] / xc[..., 2]
    xd, yd = distort(x, y, dist)
    return np.stack([fx * xd + cx, fy * yd + cy], axis=-1)


def undistort_normalised(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert :func:`distort` by Newton's method (all points at once).

    Parameters
    ----------
    xd, yd : (...) distorted normalised coordinates.
    dist : (5,) distortion coefficients.

    Returns
    -------
    x, y : (...) undistorted normalised coordinates; NaN where the iteration did
        not reach :data:`UNDISTORT_TOL` (outside the region where the distortion
        polynomial is invertible).
    """
    if not np.any(dist):
        return xd.copy(), yd.copy()
    k1, k2, p1, p2, k3 = (float(v) for v in dist)
    x, y = xd.copy(), yd.copy()
    # iterate until the residual is at rounding level (Newton converges quadratically)
    tight = 1e-15 * (1.0 + np.abs(xd) + np.abs(yd))
    with np.errstate(all="ignore"):
        for _ in range(UNDISTORT_MAX_ITER):
            fx_, fy_ = distort(x, y, dist)
            ex, ey = fx_ - xd, fy_ - yd
            done = ~(np.abs(ex) + np.abs(ey) > tight)  # NaN counts as done (it stays NaN)
            if done.all():
                break
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            g = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
            a = radial + 2.0 * x * x * g + 2.0 * p1 * y + 6.0 * p2 * x
            b = 2.0 * x * y * g + 2.0 * p1 * x + 2.0 * p2 * y  # d xd/dy == d yd/dx
            d = radial + 2.0 * y * y * g + 6.0 * p1 * y + 2.0 * p2 * x
            det = a * d - b * b
            x = np.where(done, x, x - (d * ex - b * ey) / det)
            y = np.where(done, y, y - (a * ey - b * ex) / det)
        fx_, fy_ = distort(x, y, dist)
        ok = np.abs(fx_ - xd) + np.abs(fy_ - yd) <= UNDISTORT_TOL
    return np.where(ok, x, np.nan), np.where(ok, y, np.nan)
