"""Paper-22's forward kinematics, joints -> parameters, IK clamping and segment frames.

Conventions of paper-22 (docs/formats of the README, Body model):

- Parameters (..., 22): torso centre (world), torso rotation vector (torso axes -> world
  axes), then per limb (l_arm, r_arm, l_leg, r_leg) the wrist/ankle in the torso frame and
  the swivel angle.
- Swivel: 0 puts the elbow in the plane of the limb axis (shoulder -> wrist) and the torso's
  -z, on the -z side; the knee on the +z side. Positive swivel is right-handed about the
  limb axis. Where the limb axis is within 1 degree of the reference line (parallel or
  anti-parallel: both leave the reference's projection undefined), the torso's -y is the
  reference instead.
- IK: the root-target distance is clamped to ``[|l1 - l2| + 1 mm, l1 + l2 - 1 mm]``; a target
  at the root itself is taken along the fallback direction. Never NaN.

The two-bone IK itself is :mod:`stratapose.body.ik`. Segment frames follow docs/design.md: a
point ``p`` in segment coordinates is at ``R p + t``.
"""

from __future__ import annotations

import numpy as np

from stratapose.body.ik import REACH_MARGIN, _dot, _ik, _unit, swivel_angle, swivel_basis
from stratapose.body.layout import JOINT_INDEX, JOINTS, LIMBS, NUM_JOINTS, NUM_PARAMS, NUM_SEGMENTS
from stratapose.body.person import Person
from stratapose.geometry.rotation import kabsch, matrix_to_rotvec, rotvec_to_matrix

__all__ = [
    "ARM_REFERENCE",
    "LEG_REFERENCE",
    "FALLBACK_REFERENCE",
    "FIT_JOINTS",
    "forward",
    "forward_local",
    "fit_torso",
    "inverse",
    "clamp_targets",
    "segment_transforms",
    "segment_transforms_from_joints",
    "packed_transforms",
    "invert_transforms",
]

#: Swivel-0 reference directions in the torso frame.
ARM_REFERENCE = np.array([0.0, 0.0, -1.0])
LEG_REFERENCE = np.array([0.0, 0.0, 1.0])
FALLBACK_REFERENCE = np.array([0.0, -1.0, 0.0])
#: Joints used for the Kabsch fit of the torso frame.
FIT_JOINTS: tuple[str, ...] = ("pelvis", "thorax", "l_shoulder", "r_shoulder", "l_hip", "r_hip")
_FIT_INDEX = np.array([JOINT_INDEX[n] for n in FIT_JOINTS])


def _check_params(params: np.ndarray) -> np.ndarray:
    params = np.asarray(params, dtype=float)
    if params.shape[-1:] != (NUM_PARAMS,):
        raise ValueError(f"parameters must have shape (..., {NUM_PARAMS}), got {params.shape}")
    return params


def _check_joints(joints: np.ndarray) -> np.ndarray:
    joints = np.asarray(joints, dtype=float)
    if joints.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"joints must have shape (..., {NUM_JOINTS}, 3), got {joints.shape}")
    return joints


def _limb_refs(limb) -> tuple[np.ndarray, np.ndarray]:
    return (LEG_REFERENCE if limb.is_leg else ARM_REFERENCE), FALLBACK_REFERENCE


_ROOTS = [limb.root for limb in LIMBS]
_MIDS = [limb.mid for limb in LIMBS]
_ENDS = [limb.end for limb in LIMBS]
_TARGETS = [i for limb in LIMBS for i in range(limb.target.start, limb.target.stop)]
_SWIVELS = [limb.swivel for limb in LIMBS]
_REFS = np.stack([_limb_refs(limb)[0] for limb in LIMBS])  # (4, 3)


def _local_chains_batched(params: np.ndarray, person: Person):
    """Torso-frame joints (..., 15, 3) and the four limbs' (root, mid, end, axis, u), each
    (..., 4, 3) in limb order: the IK of every limb in one vectorised pass."""
    lead = params.shape[:-1]
    local = np.empty(lead + (NUM_JOINTS, 3))
    for name, p in person.torso_joints().items():
        local[..., JOINT_INDEX[name], :] = p
    lengths = np.array([person.limb_lengths(k) for k in range(len(LIMBS))], dtype=float)  # (4, 2)
    root = local[..., _ROOTS, :]
    target = params[..., _TARGETS].reshape(lead + (len(LIMBS), 3))
    mid, end, axis, u = _ik(root, target, lengths[:, 0], lengths[:, 1], params[..., _SWIVELS], _REFS,
                            FALLBACK_REFERENCE)
    local[..., _MIDS, :] = mid
    local[..., _ENDS, :] = end
    return local, (root, mid, end, axis, u)


def _local_chains(params: np.ndarray, person: Person):
    """Torso-frame joints (..., 15, 3) and per limb (root, mid, end, axis, u)."""
    local, batched = _local_chains_batched(params, person)
    chains = [tuple(a[..., k, :] for a in batched) for k in range(len(LIMBS))]
    return local, chains


def forward_local(params: np.ndarray, person: Person) -> np.ndarray:
    """Joints (..., 15, 3) in the torso frame from parameters (..., 22)."""
    params = _check_params(params)
    local, _ = _local_chains(params, person)
    return local


def forward(params: np.ndarray, person: Person) -> np.ndarray:
    """Forward kinematics: parameters (..., 22) -> world joints (..., 15, 3).

    Targets out of reach are clamped (see :func:`stratapose.body.ik.two_bone_ik`), so the wrists/ankles returned
    are the clamped ones; bone lengths always equal the person's.
    """
    params = _check_params(params)
    local = forward_local(params, person)
    R = rotvec_to_matrix(params[..., 3:6])
    return np.einsum("...ij,...kj->...ki", R, local) + params[..., None, 0:3]


def fit_torso(joints: np.ndarray, person: Person) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares torso frame from measured joints (Kabsch on pelvis, thorax, shoulders, hips).

    Parameters
    ----------
    joints : (..., 15, 3) world joints (any skeleton with these 15 names).

    Returns
    -------
    R : (..., 3, 3) torso axes -> world axes.
    centre : (..., 3) torso centre (world); for a person's own joints, the midpoint of pelvis
        and thorax (the model points are centred on it).
    """
    joints = _check_joints(joints)
    model = np.stack([person.torso_joints()[n] for n in FIT_JOINTS])  # (6, 3)
    return kabsch(model, joints[..., _FIT_INDEX, :])


def inverse(joints: np.ndarray, person: Person) -> np.ndarray:
    """Joints -> parameters (..., 22).

    The torso is fitted by :func:`fit_torso`; wrists and ankles are expressed in the torso
    frame unchanged (not clamped: see :func:`clamp_targets`); each swivel is measured from the
    elbow/knee about the axis from the model's shoulder/hip to the measured wrist/ankle.
    """
    joints = _check_joints(joints)
    R, c = fit_torso(joints, person)
    local = np.einsum("...ji,...kj->...ki", R, joints - c[..., None, :])  # R^T (p - c)
    out = np.empty(joints.shape[:-2] + (NUM_PARAMS,))
    out[..., 0:3] = c
    out[..., 3:6] = matrix_to_rotvec(R)
    fixed = person.torso_joints()
    for limb in LIMBS:
        root = fixed[JOINTS[limb.root]]
        ref, fb = _limb_refs(limb)
        target = local[..., limb.end, :]
        out[..., limb.target] = target
        out[..., limb.swivel] = swivel_angle(root, target, local[..., limb.mid, :], ref, fb)
    return out


def clamp_targets(params: np.ndarray, person: Person) -> np.ndarray:
    """A copy of parameters (..., 22) with every wrist/ankle moved onto its reachable range.

    The same arithmetic as the end effector of ``ik._ik`` (so the targets equal those of
    :func:`forward_local`), without the elbows and knees."""
    params = _check_params(params)
    lead = params.shape[:-1]
    fixed = person.torso_joints()
    root = np.stack([fixed[JOINTS[limb.root]] for limb in LIMBS])  # (4, 3)
    lengths = np.array([person.limb_lengths(k) for k in range(len(LIMBS))], dtype=float)  # (4, 2)
    target = params[..., _TARGETS].reshape(lead + (len(LIMBS), 3))
    root, target = np.broadcast_arrays(root, target)
    fb = np.broadcast_to(np.asarray(FALLBACK_REFERENCE, dtype=float), root.shape)
    axis, d = _unit(target - root, fb)
    l1, l2 = lengths[:, 0], lengths[:, 1]
    lo = np.abs(l1 - l2) + REACH_MARGIN
    hi = np.maximum(l1 + l2 - REACH_MARGIN, lo)
    end = root + np.clip(d, lo, hi)[..., None] * axis
    out = params.copy()
    out[..., _TARGETS] = end.reshape(lead + (3 * len(LIMBS),))
    return out


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Matrix (..., 3, 3) with columns x, y, z."""
    return np.stack([x, y, z], axis=-1)


def _foot_axes(torso_x: np.ndarray, torso_y: np.ndarray, torso_z: np.ndarray) -> np.ndarray:
    """Foot rotation (..., 3, 3): the torso's axes (+z forward, +y up the spine).

    The model has no ankle joint; keeping the foot level with the torso rather than
    pitched with the shin keeps the sole on the floor through the stance phase of a
    walk (a foot that follows the shin dips its toe up to 7 cm into the floor)."""
    return _frame(torso_x, torso_y, torso_z)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (..., 3) vectors with the same arithmetic (a1 b2 - a2 b1, ...), faster."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def _limb_frames(root, mid, end, axis, u, out_up=None, out_lo=None):
    """Rotations (..., 3, 3) of the upper and lower bone; hinge y = u x axis (u: unit elbow/knee
    direction normal to the axis), z along the bone, x = y x z. The hand uses the lower's.
    ``out_up``, ``out_lo``: (..., 3, 3) arrays to write into (new ones when None)."""
    y = _cross(u, axis)
    z_up, _ = _unit(mid - root, axis)
    z_lo, _ = _unit(end - mid, axis)
    lead = y.shape[:-1]
    r_up = np.empty(lead + (3, 3)) if out_up is None else out_up
    r_lo = np.empty(lead + (3, 3)) if out_lo is None else out_lo
    for r, z in ((r_up, z_up), (r_lo, z_lo)):
        r[..., 0] = _cross(y, z)
        r[..., 1] = y
        r[..., 2] = z
    return r_up, r_lo


_UPPERS = [limb.upper for limb in LIMBS]
_LOWERS = [limb.lower for limb in LIMBS]
_EXTREMITIES = [limb.extremity for limb in LIMBS]
_IS_LEG = np.array([limb.is_leg for limb in LIMBS])


def segment_transforms(params: np.ndarray, person: Person) -> tuple[np.ndarray, np.ndarray]:
    """Segment frames from parameters.

    Parameters
    ----------
    params : (N, 22) (any leading shape works).

    Returns
    -------
    R : (N, 13, 3, 3) rotations, segment axes -> world axes.
    t : (N, 13, 3) origins (world); world point = ``R @ p + t``.
    """
    params = _check_params(params)
    lead = params.shape[:-1]
    _, (root, mid, end, axis, u) = _local_chains_batched(params, person)
    Rl = np.empty(lead + (NUM_SEGMENTS, 3, 3))
    tl = np.empty(lead + (NUM_SEGMENTS, 3))
    Rl[..., 0, :, :] = np.eye(3)
    tl[..., 0, :] = 0.0
    r_up, r_lo = _limb_frames(root, mid, end, axis, u)  # (..., 4, 3, 3)
    Rl[..., _UPPERS, :, :] = r_up
    Rl[..., _LOWERS, :, :] = r_lo
    # the hand has the forearm's axes; the foot keeps the torso's (see _foot_axes): the identity
    Rl[..., _EXTREMITIES, :, :] = np.where(_IS_LEG[:, None, None], np.eye(3), r_lo)
    tl[..., _UPPERS, :] = root
    tl[..., _LOWERS, :] = mid
    tl[..., _EXTREMITIES, :] = end
    Rt = rotvec_to_matrix(params[..., 3:6])[..., None, :, :]
    R = Rt @ Rl
    # t = Rt tl + centre, summed in the order np.einsum("...ij,...sj->...si") sums (j = 0, 2, 1)
    Rc = Rt[..., 0, :, :]
    t = (Rc[..., None, :, 0] * tl[..., 0, None] + Rc[..., None, :, 2] * tl[..., 2, None]
         + Rc[..., None, :, 1] * tl[..., 1, None])
    t += params[..., None, 0:3]
    return R, t


def segment_transforms_from_joints(joints: np.ndarray, person: Person) -> tuple[np.ndarray, np.ndarray]:
    """Segment frames from measured joints (the renderer's path for BVH motion).

    The torso frame is :func:`fit_torso`; each bone's origin is the measured proximal joint and
    its +z points at the measured distal joint; the hinge axis is the normal of the measured
    root-mid-end plane, or for a straight limb the swivel-0 reference. R is always a rotation
    (rigid frames), so a cone of the person's length ends at the measured distal joint when
    the person's lengths are the measured ones (e.g. ``retarget.person_from_joints``); hand
    and foot sit at the measured wrist and ankle in any case. For joints from
    :func:`forward` the result equals :func:`segment_transforms` (to round-off).

    Parameters
    ----------
    joints : (N, 15, 3) world joints (any leading shape works).

    Returns
    -------
    R : (N, 13, 3, 3), t : (N, 13, 3), as :func:`segment_transforms`.
    """
    joints = _check_joints(joints)
    lead = joints.shape[:-2]
    Rt, c = fit_torso(joints, person)
    R = np.empty(lead + (NUM_SEGMENTS, 3, 3))
    t = np.empty(lead + (NUM_SEGMENTS, 3))
    R[..., 0, :, :] = Rt
    t[..., 0, :] = c
    tx = Rt[..., :, 0]
    ty = Rt[..., :, 1]
    tz = Rt[..., :, 2]
    for limb in LIMBS:
        root = joints[..., limb.root, :]
        mid = joints[..., limb.mid, :]
        end = joints[..., limb.end, :]
        ref_local, fb_local = _limb_refs(limb)
        ref = np.einsum("...ij,j->...i", Rt, ref_local)
        fb = np.einsum("...ij,j->...i", Rt, fb_local)
        axis, _ = _unit(end - root, fb)
        w = mid - root
        perp = w - _dot(w, axis)[..., None] * axis
        e0, _ = swivel_basis(axis, ref, fb)
        n = np.linalg.norm(perp, axis=-1)
        straight = n < 1e-9 * np.maximum(np.linalg.norm(w, axis=-1), 1e-3)
        u = np.where(straight[..., None], e0, perp / np.where(straight, 1.0, n)[..., None])
        r_up, r_lo = _limb_frames(root, mid, end, axis, u)
        R[..., limb.upper, :, :] = r_up
        R[..., limb.lower, :, :] = r_lo
        R[..., limb.extremity, :, :] = _foot_axes(tx, ty, tz) if limb.is_leg else r_lo
        t[..., limb.upper, :] = root
        t[..., limb.lower, :] = mid
        t[..., limb.extremity, :] = end
    return R, t


def packed_transforms(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Kernel layout: (N, 13, 12) float32, C-contiguous, row-major R (9 values) then t (3).

    Parameters
    ----------
    R : (N, 13, 3, 3), t : (N, 13, 3) (any common leading shape).
    """
    R = np.asarray(R)
    t = np.asarray(t)
    lead = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    flat = np.empty(lead + (12,), np.float32)
    flat[..., :9] = R.reshape(R.shape[:-2] + (9,))
    flat[..., 9:] = t
    return flat


def invert_transforms(R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World -> segment maps: ``p = Rinv @ X + tinv`` (``Rinv = R^T`` for these rigid frames).

    Parameters
    ----------
    R : (..., 3, 3), t : (..., 3).

    Returns
    -------
    Rinv : (..., 3, 3), tinv : (..., 3).
    """
    Rinv = np.swapaxes(np.asarray(R, dtype=float), -1, -2)
    tinv = -np.einsum("...ij,...j->...i", Rinv, np.asarray(t, dtype=float))
    return Rinv, tinv
