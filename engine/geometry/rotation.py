"""Rotations: exponential map (Rodrigues), quaternions, Kabsch; vectorised over leading axes.

Conventions
-----------
- A rotation vector ``r`` (..., 3) has angle ``|r|`` (radians) about axis ``r / |r|``,
  right-handed; ``rotvec_to_matrix(r) @ p`` rotates ``p``.
- Quaternions are ``(w, x, y, z)`` (scalar first), unit, and ``q`` and ``-q`` are the same
  rotation; functions returning quaternions give ``w >= 0``.
- Everything is float64 and works on any leading shape: ``(3,)``, ``(N, 3)``, ``(N, M, 3)``...

All conversions are stable for angles near 0 (series-free formulas through ``sinc``) and
near pi (matrix -> quaternion by Shepperd's method, quaternion -> vector by ``atan2``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "hat",
    "rotvec_to_matrix",
    "matrix_to_rotvec",
    "quat_to_matrix",
    "matrix_to_quat",
    "rotvec_to_quat",
    "quat_to_rotvec",
    "quat_multiply",
    "quat_conjugate",
    "quat_normalize",
    "quat_align_signs",
    "quat_mean",
    "kabsch",
]


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric cross-product matrix.

    Parameters
    ----------
    v : (..., 3)

    Returns
    -------
    (..., 3, 3) with ``hat(v) @ p == cross(v, p)``.
    """
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [
            np.stack([z, -w, y], axis=-1),
            np.stack([w, z, -x], axis=-1),
            np.stack([-y, x, z], axis=-1),
        ],
        axis=-2,
    )


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """Exponential map: rotation vector -> rotation matrix (Rodrigues).

    ``R = I + A K + B K^2`` with ``K = hat(r)``, ``A = sin(t)/t``, ``B = (1 - cos t)/t^2``,
    ``t = |r|``; A and B are computed through ``sinc`` so there is no cancellation at t -> 0.

    Parameters
    ----------
    r : (..., 3) rotation vectors (radians).

    Returns
    -------
    (..., 3, 3) rotation matrices.
    """
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)
    a = np.sinc(theta / np.pi)  # sin(t)/t
    b = 0.5 * np.sinc(theta / (2.0 * np.pi)) ** 2  # 2 sin^2(t/2)/t^2 = (1 - cos t)/t^2
    k = hat(r)
    k2 = k @ k
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * k2


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) with ``w >= 0``."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4), wxyz, ``w >= 0``.

    Shepperd's method: of the four algebraically equal formulas the one with the largest
    denominator (trace or a diagonal element) is used, so it is accurate at every angle,
    including pi. The input is assumed orthonormal; small deviations are absorbed by the
    final normalisation.
    """
    R = np.asarray(R, dtype=float)
    m00, m01, m02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    m10, m11, m12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    m20, m21, m22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack(
        [
            np.stack([1.0 + tr, m21 - m12, m02 - m20, m10 - m01], axis=-1),
            np.stack([m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20], axis=-1),
            np.stack([m02 - m20, m01 + m10, 1.0 - m00 + m11 - m22, m12 + m21], axis=-1),
            np.stack([m10 - m01, m02 + m20, m12 + m21, 1.0 - m00 - m11 + m22], axis=-1),
        ],
        axis=-2,
    )  # (..., 4 candidates, 4)
    choice = np.argmax(np.stack([tr, m00, m11, m22], axis=-1), axis=-1)
    q = np.take_along_axis(cand, choice[..., None, None], axis=-2)[..., 0, :]
    return quat_normalize(q)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4), wxyz (normalised here), -> rotation matrices (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) -> quaternions (..., 4), wxyz.

    ``w = cos(t/2)``, ``xyz = r sin(t/2)/t`` (through ``sinc``: stable at 0). Angles above pi
    give ``w < 0``; the result is not sign-normalised so that the map stays smooth.
    """
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)
    s = 0.5 * np.sinc(theta / (2.0 * np.pi))  # sin(t/2)/t
    return np.concatenate([np.cos(0.5 * theta)[..., None], r * s[..., None]], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4), wxyz, -> rotation vectors (..., 3) with angle in [0, pi].

    Uses ``t = 2 atan2(|v|, w)`` after flipping to ``w >= 0``; the factor ``t/|v|`` is taken
    from its series ``2/w (1 - |v|^2/(3 w^2))`` where ``|v|`` is tiny, so it is accurate near 0
    and near pi.
    """
    q = quat_normalize(q)
    w = q[..., 0]
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    small = n < 1e-6
    safe_n = np.where(small, 1.0, n)
    theta = 2.0 * np.arctan2(n, w)
    scale_big = theta / safe_n
    wsafe = np.where(small, w, 1.0)
    scale_small = 2.0 / wsafe * (1.0 - (n / wsafe) ** 2 / 3.0)
    scale = np.where(small, scale_small, scale_big)
    return v * scale[..., None]


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Logarithm map: rotation matrices (..., 3, 3) -> rotation vectors (..., 3), angle in [0, pi].

    At exactly pi the sign of the axis is arbitrary (both are the same rotation).
    """
    return quat_to_rotvec(matrix_to_quat(R))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (rotation b first, then a), wxyz, broadcast over leading axes."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion), (..., 4)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_align_signs(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Flip each quaternion so that its dot product with ``reference`` is >= 0.

    Parameters
    ----------
    q : (..., 4)
    reference : (4,) or broadcastable to ``q``.

    Returns
    -------
    (..., 4): ``q`` or ``-q`` (same rotations).
    """
    q = np.asarray(q, dtype=float)
    d = np.sum(q * np.asarray(reference, dtype=float), axis=-1, keepdims=True)
    return np.where(d < 0.0, -q, q)


def quat_mean(q: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Weighted mean rotation of quaternions along axis -2.

    The quaternions are sign-aligned to the one of largest weight, summed with the weights
    and normalised (the tracker's estimate, method notes).

    Parameters
    ----------
    q : (..., N, 4)
    weights : (..., N) or None (equal weights).

    Returns
    -------
    (..., 4) unit quaternion, ``w >= 0``.
    """
    q = np.asarray(q, dtype=float)
    if weights is None:
        weights = np.ones(q.shape[:-1])
    weights = np.broadcast_to(np.asarray(weights, dtype=float), q.shape[:-1])
    best = np.argmax(weights, axis=-1)
    ref = np.take_along_axis(q, best[..., None, None], axis=-2)  # (..., 1, 4)
    aligned = quat_align_signs(q, ref)
    s = np.sum(aligned * weights[..., None], axis=-2)
    return quat_normalize(s)


def kabsch(
    src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid fit ``dst ~ R @ src + t`` (Kabsch / Umeyama without scale).

    Minimises ``sum_i w_i |R src_i + t - dst_i|^2`` over rotations (det +1) and translations.
    Coplanar point sets (rank-2 covariance) are handled by the determinant correction.

    Parameters
    ----------
    src, dst : (..., M, 3) corresponding points, M >= 3 and not collinear.
    weights : (..., M) non-negative, or None for equal weights.

    Returns
    -------
    R : (..., 3, 3) rotation.
    t : (..., 3) translation.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    src, dst = np.broadcast_arrays(src, dst)
    if weights is None:
        w = np.ones(src.shape[:-1])
    else:
        w = np.broadcast_to(np.asarray(weights, dtype=float), src.shape[:-1])
    wsum = np.sum(w, axis=-1, keepdims=True)
    wn = (w / wsum)[..., None]  # (..., M, 1)
    cs = np.sum(wn * src, axis=-2)
    cd = np.sum(wn * dst, axis=-2)
    a = src - cs[..., None, :]
    b = dst - cd[..., None, :]
    H = np.swapaxes(wn * a, -1, -2) @ b  # (..., 3, 3) = sum w a b^T
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, -1, -2)
    d = np.sign(np.linalg.det(V @ np.swapaxes(U, -1, -2)))
    d = np.where(d == 0.0, 1.0, d)
    D = np.zeros(H.shape)
    D[..., 0, 0] = 1.0
    D[..., 1, 1] = 1.0
    D[..., 2, 2] = d
    R = V @ D @ np.swapaxes(U, -1, -2)
    t = cd - np.einsum("...ij,...j->...i", R, cs)
    return R, t
