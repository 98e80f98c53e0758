"""Analytic two-bone IK with a swivel angle, and its inverse (the swivel of a mid joint).

Generic over limbs and body models: the caller gives the root, target, bone lengths and the
swivel-0 reference and fallback directions (paper-22's are ``kinematics.ARM_REFERENCE``,
``LEG_REFERENCE`` and ``FALLBACK_REFERENCE``).

- Swivel: 0 puts the mid joint in the plane of the limb axis (root -> target) and the
  reference direction, on its side. Positive swivel is right-handed about the limb axis.
  Where the limb axis is within ``SWIVEL_FALLBACK_DEG`` (1 degree) of the reference line
  (parallel or anti-parallel: both leave the reference's projection undefined), the fallback
  direction is the reference instead.
- IK: the root-target distance is clamped to ``[|l1 - l2| + 1 mm, l1 + l2 - 1 mm]``
  (``REACH_MARGIN``); a target at the root itself is taken along the fallback direction.
  Never NaN.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "REACH_MARGIN",
    "SWIVEL_FALLBACK_DEG",
    "swivel_basis",
    "two_bone_ik",
    "swivel_angle",
]

REACH_MARGIN = 1e-3
SWIVEL_FALLBACK_DEG = 1.0
_COS_FALLBACK = float(np.cos(np.radians(SWIVEL_FALLBACK_DEG)))
_TINY = 1e-12


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.add.reduce(a * b, axis=-1)


def _norm(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)`` of real (..., 3) vectors, same arithmetic, less overhead."""
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def _unit(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v / |v|, |v|); where |v| is ~0, ``fallback`` (broadcast; or a function returning it,
    called only then) instead."""
    n = _norm(v)
    bad = n < _TINY
    if not bad.any():
        return v / n[..., None], n
    safe = np.where(bad, 1.0, n)
    if callable(fallback):
        fallback = fallback()
    u = np.where(bad[..., None], fallback, v / safe[..., None])
    return u, n


def _perpendicular(axis: np.ndarray) -> np.ndarray:
    """Some unit vector perpendicular to unit ``axis`` (..., 3)."""
    ex = np.broadcast_to(np.array([1.0, 0.0, 0.0]), axis.shape)
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), axis.shape)
    pick = np.where((np.abs(axis[..., 0]) < 0.9)[..., None], ex, ey)
    p = pick - _dot(pick, axis)[..., None] * axis
    return p / _norm(p)[..., None]


def swivel_basis(
    axis: np.ndarray, ref_dir: np.ndarray, fallback_dir: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal basis ``(e0, e1)`` of the plane normal to a limb axis.

    ``e0`` is ``ref_dir`` made orthogonal to ``axis`` (``fallback_dir`` where the axis is
    within 1 degree of the line of ``ref_dir``), ``e1 = axis x e0``; the mid joint at swivel
    ``s`` lies along ``cos(s) e0 + sin(s) e1`` (right-handed about ``axis``).

    Parameters
    ----------
    axis : (..., 3) unit limb axis (root -> end).
    ref_dir, fallback_dir : (3,) or (..., 3) unit vectors.

    Returns
    -------
    e0, e1 : (..., 3) unit vectors.
    """
    axis = np.asarray(axis, dtype=float)
    ref = np.broadcast_to(np.asarray(ref_dir, dtype=float), axis.shape)
    fb = np.broadcast_to(np.asarray(fallback_dir, dtype=float), axis.shape)
    use_fb = np.abs(_dot(axis, ref)) > _COS_FALLBACK
    r = np.where(use_fb[..., None], fb, ref)
    p = r - _dot(r, axis)[..., None] * axis
    e0, _ = _unit(p, lambda: _perpendicular(axis))
    e1 = np.cross(axis, e0)
    return e0, e1


def _ik(root, target, l1, l2, swivel, ref_dir, fallback_dir):
    """IK core: returns mid, clamped end, unit axis, unit swivel direction (all (..., 3))."""
    root = np.asarray(root, dtype=float)
    target = np.asarray(target, dtype=float)
    root, target = np.broadcast_arrays(root, target)
    l1 = np.asarray(l1, dtype=float)
    l2 = np.asarray(l2, dtype=float)
    swivel = np.asarray(swivel, dtype=float)
    fb = np.broadcast_to(np.asarray(fallback_dir, dtype=float), root.shape)
    axis, d = _unit(target - root, fb)
    lo = np.abs(l1 - l2) + REACH_MARGIN
    hi = np.maximum(l1 + l2 - REACH_MARGIN, lo)
    dc = np.clip(d, lo, hi)
    x = (dc * dc + l1 * l1 - l2 * l2) / (2.0 * dc)
    h = np.sqrt(np.maximum(l1 * l1 - x * x, 0.0))
    e0, e1 = swivel_basis(axis, ref_dir, fallback_dir)
    u = np.cos(swivel)[..., None] * e0 + np.sin(swivel)[..., None] * e1
    mid = root + x[..., None] * axis + h[..., None] * u
    end = root + dc[..., None] * axis
    return mid, end, axis, u


def two_bone_ik(
    root: np.ndarray,
    target: np.ndarray,
    l1: float | np.ndarray,
    l2: float | np.ndarray,
    swivel: float | np.ndarray,
    ref_dir: np.ndarray,
    fallback_dir: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic two-bone IK with a swivel angle, vectorised.

    Parameters
    ----------
    root : (..., 3) shoulder / hip.
    target : (..., 3) wanted wrist / ankle (same frame as ``root``).
    l1, l2 : upper and lower bone lengths, scalars or (...).
    swivel : (...) radians (see :func:`swivel_basis`).
    ref_dir, fallback_dir : (3,) or (..., 3) unit swivel reference and its 1-degree fallback;
        ``fallback_dir`` is also the limb direction when the target sits on the root.

    Returns
    -------
    mid : (..., 3) elbow / knee, at distance ``l1`` from the root and ``l2`` from the end.
    clamped_target : (..., 3) the end effector after clamping the distance to
        ``[|l1 - l2| + 1 mm, l1 + l2 - 1 mm]``.
    """
    mid, end, _, _ = _ik(root, target, l1, l2, swivel, ref_dir, fallback_dir)
    return mid, end


def swivel_angle(
    root: np.ndarray, target: np.ndarray, mid: np.ndarray, ref_dir: np.ndarray, fallback_dir: np.ndarray
) -> np.ndarray:
    """Swivel angle (...) in (-pi, pi] of a mid joint about the root -> target axis.

    The inverse of :func:`two_bone_ik`'s swivel; 0 where the mid joint lies on the axis.
    All points (..., 3) in one frame.
    """
    root = np.asarray(root, dtype=float)
    target = np.asarray(target, dtype=float)
    mid = np.asarray(mid, dtype=float)
    shape = np.broadcast_shapes(root.shape, target.shape, mid.shape)
    fb = np.broadcast_to(np.asarray(fallback_dir, dtype=float), shape)
    axis, _ = _unit(np.broadcast_to(target - root, shape), fb)
    e0, e1 = swivel_basis(axis, ref_dir, fallback_dir)
    w = mid - root
    return np.arctan2(_dot(w, e1), _dot(w, e0))

