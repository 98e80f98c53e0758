"""Elementwise float32 twins of ``kernels/common.h`` for the NumPy reference.

Every expression is written with the parentheses of its kernel twin, on float32 arrays and
float32 scalars, so results are bit-identical to the kernels' (no ``@``, no einsum, no fused
operations). Arrays broadcast; nothing here loops over points or particles.
"""

from __future__ import annotations

import numpy as np

from stratapose.backends.bodymap import BODY_DEPTH_UNIT, BODY_NONE, BODY_PART_BITS
from stratapose.colour.hsv import HUE_SCALE

F = np.float32
ZERO, HALF, ONE, TWO = F(0.0), F(0.5), F(1.0), F(2.0)


def pose(T: np.ndarray, px, py, pz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World point R p + t from transforms T (..., 12) (SP_POSE_*)."""
    X = T[..., 0] * px + T[..., 1] * py + T[..., 2] * pz + T[..., 9]
    Y = T[..., 3] * px + T[..., 4] * py + T[..., 5] * pz + T[..., 10]
    Z = T[..., 6] * px + T[..., 7] * py + T[..., 8] * pz + T[..., 11]
    return X, Y, Z


def rotate(T: np.ndarray, nx, ny, nz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World direction R n (SP_ROT_*)."""
    X = T[..., 0] * nx + T[..., 1] * ny + T[..., 2] * nz
    Y = T[..., 3] * nx + T[..., 4] * ny + T[..., 5] * nz
    Z = T[..., 6] * nx + T[..., 7] * ny + T[..., 8] * nz
    return X, Y, Z


def inverse_rotate(T: np.ndarray, ox, oy, oz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R^T o (SP_INV_*)."""
    X = T[..., 0] * ox + T[..., 3] * oy + T[..., 6] * oz
    Y = T[..., 1] * ox + T[..., 4] * oy + T[..., 7] * oz
    Z = T[..., 2] * ox + T[..., 5] * oy + T[..., 8] * oz
    return X, Y, Z


def to_camera(cam: np.ndarray, X, Y, Z):
    """SP_CAM_*: camera coordinates R X + t."""
    xc = cam[10] * X + cam[11] * Y + cam[12] * Z + cam[19]
    yc = cam[13] * X + cam[14] * Y + cam[15] * Z + cam[20]
    z = cam[16] * X + cam[17] * Y + cam[18] * Z + cam[21]
    return xc, yc, z


def pixel(cam: np.ndarray, xc, yc, z):
    """sp_pixel: camera coordinates (z > 0) to shifted pixel coordinates (pu, pv)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        iz = ONE / z
        xn = xc * iz
        yn = yc * iz
        r2 = xn * xn + yn * yn
        radial = ONE + r2 * (cam[5] + r2 * (cam[6] + r2 * cam[9]))
        a1 = TWO * xn * yn
        xd = xn * radial + cam[7] * a1 + cam[8] * (r2 + TWO * xn * xn)
        yd = yn * radial + cam[7] * (r2 + TWO * yn * yn) + cam[8] * a1
        pu = cam[0] * xd + cam[1] * yd + cam[2] + HALF
        pv = cam[3] * yd + cam[4] + HALF
    return pu, pv


def project_raw(cam: np.ndarray, X, Y, Z):
    """sp_project_raw: (ok = z > 0, pu, pv, z) with pu = u + 0.5, pv = v + 0.5.

    ``cam`` is one camera's float32 record (32,). Where ``ok`` is False the other values are
    meaningless (the kernel does not compute them)."""
    xc, yc, z = to_camera(cam, X, Y, Z)
    with np.errstate(invalid="ignore"):
        ok = z > ZERO
    pu, pv = pixel(cam, xc, yc, z)
    return ok, pu, pv, z


def in_image(cam: np.ndarray, pu, pv) -> np.ndarray:
    """sp_in_image: 0 <= pu < w and 0 <= pv < h (False for NaN)."""
    with np.errstate(invalid="ignore"):
        return (pu >= ZERO) & (pu < cam[25]) & (pv >= ZERO) & (pv < cam[26])


def project(cam: np.ndarray, X, Y, Z):
    """sp_project: (ok, ix, iy, z); ok = in front and in the image, pixel by truncation
    (ix, iy are 0 where not ok)."""
    ok, pu, pv, z = project_raw(cam, X, Y, Z)
    ok = ok & in_image(cam, pu, pv)
    ix = np.where(ok, pu, ZERO).astype(np.int32)
    iy = np.where(ok, pv, ZERO).astype(np.int32)
    return ok, ix, iy, z


def sil_bit(bits: np.ndarray, cami: np.ndarray, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """sp_sil_bit for pixels known to be in the image: bool array."""
    word = bits[cami[3] + iy * cami[4] + (ix >> 5)]
    return ((word >> (ix & 31).astype(np.uint32)) & np.uint32(1)).astype(bool)


def unpack(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Packed pixel -> (h degrees, s, v) float32, as the colour kernels unpack it."""
    h = (w & np.uint32(255)).astype(F) * HUE_SCALE
    s = ((w >> np.uint32(8)) & np.uint32(255)).astype(F) / F(255.0)
    v = ((w >> np.uint32(16)) & np.uint32(255)).astype(F) / F(255.0)
    return h, s, v


def colour_match(h, s, v, mh, ms, mv, k_black, k_colour, k_hue, k_sat, printed: bool) -> np.ndarray:
    """sp_colour_match: bool array, True where any of the three conditions holds."""
    kb, kc, kh, ks = F(k_black), F(k_colour), F(k_hue), F(k_sat)
    dark = (v < kb) & (mv < kb)
    bright = (v > kb) & (mv > kb)
    dh = h - mh
    dh = np.where(dh < ZERO, -dh, dh)
    dh = np.where(dh > F(180.0), F(360.0) - dh, dh)
    ds = s - ms
    ds = np.where(ds < ZERO, -ds, ds)
    grey = (s < kc) & (ms < kc)
    sat = (s > kc) & (ms > kc)
    close = (dh < kh) & (ds < ks)
    if printed:
        return dark | (bright & (sat | (grey & close)))
    return dark | (bright & (grey | (sat & close)))


def body_hides(w: np.ndarray, part: int, z: np.ndarray, margin) -> np.ndarray:
    """sp_body_hides16: the nearest own part at the pixel is another part, nearer than z - margin."""
    lab = w & np.uint32(BODY_NONE)
    d = (w >> np.uint32(BODY_PART_BITS)).astype(F) * F(BODY_DEPTH_UNIT)
    with np.errstate(invalid="ignore"):
        return (lab != BODY_NONE) & (lab != part) & (z > d + F(margin))
