"""Retargeting BVH skeletons onto the 15 joints of the conventions.

Known skeletons (detected from joint names; see ``docs/motion.md`` for the
table of how each of the 15 joints is made):

- ``cmu``: the CMU Graphics Lab ASF-to-BVH skeleton of the files in
  ``motion/cmu`` (Hips, LHipJoint, LeftHip, LeftKnee, LeftAnkle, LeftToe,
  lowerback, Chest, Chest2, lowerneck, Neck, Head, LeftCollar, LeftShoulder,
  LeftElbow, LeftWrist, ...). Unit 0.0254 / 0.45 m.
- ``cgspeed``: the cgspeed (MotionBuilder-friendly) CMU conversion (Hips,
  LeftUpLeg, LeftLeg, LeftFoot, Spine, Spine1, Neck, Neck1, Head,
  LeftShoulder = clavicle, LeftArm, LeftForeArm, LeftHand, ...). Same unit.
- ``bandai``: Bandai Namco Research Motion Dataset (joint_Root, Hips, Spine,
  Chest, Neck, Head, Shoulder_L, UpperArm_L, LowerArm_L, Hand_L, UpperLeg_L,
  LowerLeg_L, Foot_L, Toes_L, ...). Centimetres.

In all three, ``Left``/``_L`` is the performer's own left (checked on the
shared files: the left hip lies on the side that the toes and the walking
direction call left). All are Y up.

The head centre: a BVH ``Head`` joint is the top of the neck. The head centre
is put ``HEAD_CENTRE_FRACTION`` of the head height above it, along the
direction from the BVH neck joint to the ``Head`` joint; the head height is
``HEAD_HEIGHT_RATIO`` of the stature, and the stature is estimated from the
median leg length (hip-knee + knee-ankle) as ``leg / LEG_RATIO``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stratapose.errors import InputError
from stratapose.body.layout import JOINTS
from stratapose.body.person import LENGTH_RATIOS, RADIUS_RATIOS, Person
from stratapose.synth.bvh import Bvh

__all__ = [
    "Skeleton",
    "SKELETONS",
    "JOINT_NAMES",
    "HEAD_HEIGHT_RATIO",
    "HEAD_CENTRE_FRACTION",
    "LEG_RATIO",
    "ANKLE_HEIGHT_RATIO",
    "detect_skeleton",
    "retarget",
    "up_vector",
    "up_rotation",
    "to_up",
    "resample",
    "place",
    "ankle_height",
    "bvh_motion",
    "measure_lengths",
    "person_from_joints",
]

JOINT_NAMES = JOINTS

# Anthropometry as person.py (Drillis & Contini 1966), fractions of stature H.
LEG_RATIO = LENGTH_RATIOS["thigh"] + LENGTH_RATIOS["shin"]  # hip-knee + knee-ankle, 0.491
HEAD_HEIGHT_RATIO = 2.0 * RADIUS_RATIOS["head"][2]  # chin to vertex, 0.130
ANKLE_HEIGHT_RATIO = 0.039  # floor to ankle joint centre (D&C)
HEAD_CENTRE_FRACTION = 0.30  # head centre above the BVH Head joint, in head heights


@dataclass(frozen=True)
class Skeleton:
    """How one BVH naming scheme maps onto the 15 joints.

    Attributes
    ----------
    name : str
        ``"cmu"``, ``"cgspeed"`` or ``"bandai"``.
    unit : float
        Metres per file unit.
    direct : dict
        Our joint name -> the BVH joint at the same place (every joint but
        pelvis, thorax and head).
    neck, head : str
        BVH joints whose direction ``neck -> head`` points up the neck; the
        head centre is placed beyond ``head``.
    feet : tuple of str
        BVH joints of the feet (toes, their end sites): with the ankles they
        give the facing direction.
    """

    name: str
    unit: float
    direct: dict
    neck: str
    head: str
    feet: tuple[str, ...]

    @property
    def required(self) -> tuple[str, ...]:
        """Every BVH joint name this mapping reads."""
        return tuple(dict.fromkeys([*self.direct.values(), self.neck, self.head, *self.feet]))


def _limbs(sh, el, wr, hip, kn, an, side_l, side_r) -> dict:
    out = {}
    for side, fmt in (("l", side_l), ("r", side_r)):
        for ours, theirs in zip(("shoulder", "elbow", "wrist", "hip", "knee", "ankle"), (sh, el, wr, hip, kn, an)):
            out[f"{side}_{ours}"] = fmt(theirs)
    return out


_CMU_UNIT = 0.0254 / 0.45

SKELETONS: dict[str, Skeleton] = {
    "cmu": Skeleton(
        "cmu",
        _CMU_UNIT,
        _limbs("Shoulder", "Elbow", "Wrist", "Hip", "Knee", "Ankle", "Left{}".format, "Right{}".format),
        neck="Neck",
        head="Head",
        feet=("LeftToe", "RightToe"),
    ),
    "cgspeed": Skeleton(
        "cgspeed",
        _CMU_UNIT,
        _limbs("Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "Left{}".format, "Right{}".format),
        neck="Neck1",
        head="Head",
        feet=("LeftToeBase", "RightToeBase"),
    ),
    "bandai": Skeleton(
        "bandai",
        0.01,
        _limbs("UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "{}_L".format, "{}_R".format),
        neck="Neck",
        head="Head",
        feet=("Toes_L", "Toes_R"),
    ),
}


def detect_skeleton(bvh: Bvh) -> Skeleton:
    """The known skeleton whose joint names all occur in ``bvh``.

    Raises
    ------
    InputError
        Naming the file and, for each known skeleton, the names it lacks.
    """
    have = set(bvh.names)
    missing = {}
    for sk in SKELETONS.values():
        lack = [n for n in sk.required if n not in have]
        if not lack:
            return sk
        missing[sk.name] = lack
    detail = "; ".join(f"{k} lacks {', '.join(v)}" for k, v in missing.items())
    raise InputError(f"{bvh.path}: not a known BVH skeleton (cmu, cgspeed, bandai): {detail}")


def retarget(bvh: Bvh, skeleton: Skeleton | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The 15 joints of every frame, in metres, in the file's axes (Y up).

    Parameters
    ----------
    bvh : Bvh
    skeleton : Skeleton, optional
        Detected from the joint names when None.

    Returns
    -------
    joints : (F, 15, 3) array
        In the order of ``JOINT_NAMES``, metres.
    feet : (F, 2, 3) array
        Left and right toe joints, metres (for facing and floor checks).
    """
    sk = skeleton or detect_skeleton(bvh)
    pos = bvh.world_positions() * sk.unit
    get = {n: pos[:, bvh.index(n)] for n in sk.required}
    out = np.empty((bvh.num_frames, 15, 3))
    for k, name in enumerate(JOINT_NAMES):
        if name in sk.direct:
            out[:, k] = get[sk.direct[name]]
    out[:, 0] = 0.5 * (out[:, 9] + out[:, 12])  # pelvis: midpoint of the hips
    out[:, 1] = 0.5 * (out[:, 3] + out[:, 6])  # thorax: midpoint of the upper-arm roots
    leg = np.median(np.linalg.norm(out[:, [9, 12]] - out[:, [10, 13]], axis=-1)) + np.median(
        np.linalg.norm(out[:, [10, 13]] - out[:, [11, 14]], axis=-1)
    )
    head_size = HEAD_HEIGHT_RATIO * leg / LEG_RATIO
    neck = get[sk.head] - get[sk.neck]
    norm = np.linalg.norm(neck, axis=-1, keepdims=True)
    if np.any(norm < 1e-9):
        raise InputError(f"{bvh.path}: joints {sk.neck} and {sk.head} coincide; cannot place the head centre")
    out[:, 2] = get[sk.head] + HEAD_CENTRE_FRACTION * head_size * neck / norm
    feet = np.stack([get[sk.feet[0]], get[sk.feet[1]]], axis=1)
    return out, feet


_UP_AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0), "-z": (2, -1.0)}


def up_vector(up: str) -> np.ndarray:
    """Unit vector (3,) of an ``up`` string (``"+x"`` ... ``"-z"``)."""
    if up not in _UP_AXES:
        raise InputError(f"up must be one of {', '.join(_UP_AXES)}, got {up!r}")
    axis, sign = _UP_AXES[up]
    v = np.zeros(3)
    v[axis] = sign
    return v


def up_rotation(up: str, source: str = "+y") -> np.ndarray:
    """A proper rotation (3, 3) taking the ``source`` up axis to ``up``.

    The minimal rotation (about ``source x up``; 180 degrees about a
    perpendicular axis when they are opposite). For ``+y -> +z`` it is
    (x, y, z) -> (x, -z, y): a rotation by +90 degrees about x.
    """
    a, b = up_vector(source), up_vector(up)
    c = float(a @ b)
    if c > 0.5:
        return np.eye(3)
    if c < -0.5:
        axis = np.roll(np.abs(a), 1)  # a coordinate axis perpendicular to a
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = np.cross(a, b)  # unit, since a and b are perpendicular unit vectors
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + kx + kx @ kx


def to_up(points: np.ndarray, up: str, source: str = "+y") -> np.ndarray:
    """Points (..., 3) re-expressed with ``source`` up turned into ``up``."""
    return np.asarray(points) @ up_rotation(up, source).T


def resample(x: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linear interpolation in time along axis 0.

    Output frame ``k`` is at time ``k / fps_out``, source frame ``i`` at
    ``i / fps_in``; frames run while the time is within the source,
    ``floor((F - 1) fps_out / fps_in) + 1`` of them (so 994 frames at 120 fps
    give 497 at 60 fps, and 195 at 30 fps give 389 at 60 fps).

    Parameters
    ----------
    x : (F, ...) array
    fps_in, fps_out : float

    Returns
    -------
    (F_out, ...) array
    """
    x = np.asarray(x, dtype=float)
    if fps_in <= 0 or fps_out <= 0:
        raise InputError(f"frame rates must be positive, got {fps_in} -> {fps_out}")
    n = int(np.floor((x.shape[0] - 1) * fps_out / fps_in + 1e-9)) + 1
    s = np.arange(n) * (fps_in / fps_out)
    i0 = np.minimum(np.floor(s + 1e-9).astype(int), x.shape[0] - 1)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    w = np.clip(s - i0, 0.0, 1.0).reshape((n,) + (1,) * (x.ndim - 1))
    return (1.0 - w) * x[i0] + w * x[i1]


def ankle_height(stature: float) -> float:
    """Height (m) of the ankle joint above the floor when a foot is flat."""
    return ANKLE_HEIGHT_RATIO * stature


def place(
    joints: np.ndarray,
    up: str = "+z",
    floor_point=(0.0, 0.0, 0.0),
    ankle: float | None = None,
) -> np.ndarray:
    """Translate a motion onto the floor.

    The first frame's pelvis goes over ``floor_point`` (its horizontal part),
    and the lowest ankle of the whole take goes to ``ankle`` above the floor
    through ``floor_point`` (default ``ankle_height`` of the stature estimated
    from the leg length).

    Parameters
    ----------
    joints : (F, 15, 3) array, world axes with ``up``
    up : str
    floor_point : (3,) array-like
    ankle : float, optional

    Returns
    -------
    (F, 15, 3) array
    """
    joints = np.asarray(joints, dtype=float)
    u = up_vector(up)
    p = np.asarray(floor_point, dtype=float)
    if ankle is None:
        ankle = ankle_height(_leg_length(joints) / LEG_RATIO)
    shift = p - joints[0, 0]
    shift -= (shift @ u) * u  # horizontal part
    lowest = float(np.min(joints[:, [11, 14]] @ u))
    shift += (float(p @ u) + ankle - lowest) * u
    return joints + shift


def _leg_length(joints: np.ndarray) -> float:
    d = lambda a, b: np.median(np.linalg.norm(joints[:, a] - joints[:, b], axis=-1))  # noqa: E731
    return 0.5 * (d(9, 10) + d(10, 11) + d(12, 13) + d(13, 14))


def bvh_motion(
    bvh: Bvh,
    fps: float,
    up: str = "+z",
    skeleton: Skeleton | None = None,
    speed: float = 1.0,
) -> np.ndarray:
    """Retarget, scale to metres, turn Y up into ``up`` and resample to ``fps``.

    ``speed`` plays the take that many times faster (``synth --speed``): the source is
    resampled as if it had been captured at ``speed * bvh.fps``, so output frame ``k``
    (time ``k / fps``) shows the performer at source time ``speed * k / fps``. The 15
    retargeted joint positions are interpolated linearly between the two nearest source
    frames (:func:`resample`), as for a change of frame rate; at the shared files' 120 fps
    two neighbouring frames are 8 ms apart, so the interpolation shortens a bone by far
    less than a millimetre. ``speed = 1`` is exactly the unscaled take.

    Returns
    -------
    (F_out, 15, 3) array
        Not yet placed on the floor (see :func:`place`).
    """
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"--speed must be a positive number, got {speed}")
    joints, _ = retarget(bvh, skeleton)
    return resample(to_up(joints, up), bvh.fps * speed, fps)


_LENGTHS = {
    "upper_arm": ((3, 4), (6, 7)),
    "forearm": ((4, 5), (7, 8)),
    "thigh": ((9, 10), (12, 13)),
    "shin": ((10, 11), (13, 14)),
    "shoulder_width": ((3, 6),),
    "hip_width": ((9, 12),),
    "torso": ((0, 1),),
    "neck_head": ((1, 2),),
}


def measure_lengths(joints: np.ndarray) -> dict[str, float]:
    """Median bone lengths (m) of joints (F, 15, 3), left and right averaged."""
    joints = np.asarray(joints, dtype=float)
    return {
        k: float(np.mean([np.median(np.linalg.norm(joints[:, a] - joints[:, b], axis=-1)) for a, b in pairs]))
        for k, pairs in _LENGTHS.items()
    }


def person_from_joints(joints: np.ndarray, id: str):
    """A ``Person`` whose lengths are the median bone lengths of ``joints``.

    The stature is estimated from the leg, ``(thigh + shin) / LEG_RATIO``
    (as the head centre of :func:`retarget`); radii come from that stature by
    person.py's defaults.

    Parameters
    ----------
    joints : (F, 15, 3) array, metres
    id : str

    Returns
    -------
    stratapose.body.person.Person
    """
    lengths = measure_lengths(joints)
    stature = (lengths["thigh"] + lengths["shin"]) / LEG_RATIO
    return Person(id=id, height=stature, lengths=lengths)
