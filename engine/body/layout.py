"""Names and indices of the body model: parts, joints, segments, limbs, parameter slices.

Fixed by the conventions (``shared/reference/conventions.md``, Body model) and
``docs/design.md`` (Body layout). A body-model plugin keeps all of these.

Parameter vector (22,)::

    [0:3]   torso centre, world
    [3:6]   torso rotation vector (torso axes -> world axes)
    [6:9]   l_arm wrist in the torso frame,  [9]  l_arm swivel
    [10:13] r_arm wrist,                     [13] r_arm swivel
    [14:17] l_leg ankle,                     [17] l_leg swivel
    [18:21] r_leg ankle,                     [21] r_leg swivel
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PARTS",
    "PART_INDEX",
    "LIMB_PARTS",
    "JOINTS",
    "JOINT_INDEX",
    "SEGMENTS",
    "SEGMENT_INDEX",
    "SEGMENT_PART",
    "PART_SEGMENTS",
    "NUM_PARAMS",
    "NUM_JOINTS",
    "NUM_SEGMENTS",
    "TORSO_POS",
    "TORSO_ROT",
    "TORSO_PARAMS",
    "Limb",
    "LIMBS",
    "LIMB_TARGET",
    "LIMB_SWIVEL",
    "LIMB_PARAMS",
    "limb_slices",
    "TORSO_JOINTS",
]

PARTS: tuple[str, ...] = ("torso", "l_arm", "r_arm", "l_leg", "r_leg")
PART_INDEX: dict[str, int] = {name: i for i, name in enumerate(PARTS)}
LIMB_PARTS: tuple[str, ...] = PARTS[1:]

JOINTS: tuple[str, ...] = (
    "pelvis",
    "thorax",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}
NUM_JOINTS = len(JOINTS)

#: Joints fixed in the torso frame (the others come from the limbs' IK).
TORSO_JOINTS: tuple[str, ...] = ("pelvis", "thorax", "head", "l_shoulder", "r_shoulder", "l_hip", "r_hip")

SEGMENTS: tuple[str, ...] = (
    "torso",
    "l_upper_arm",
    "l_forearm",
    "l_hand",
    "r_upper_arm",
    "r_forearm",
    "r_hand",
    "l_thigh",
    "l_shin",
    "l_foot",
    "r_thigh",
    "r_shin",
    "r_foot",
)
SEGMENT_INDEX: dict[str, int] = {name: i for i, name in enumerate(SEGMENTS)}
NUM_SEGMENTS = len(SEGMENTS)
#: (13,) int: the part index of each segment.
SEGMENT_PART: np.ndarray = np.array([0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4], dtype=np.int64)
SEGMENT_PART.setflags(write=False)
#: Per part, the tuple of its global segment indices.
PART_SEGMENTS: tuple[tuple[int, ...], ...] = tuple(
    tuple(int(s) for s in np.flatnonzero(SEGMENT_PART == p)) for p in range(len(PARTS))
)

NUM_PARAMS = 22
TORSO_POS = slice(0, 3)
TORSO_ROT = slice(3, 6)
TORSO_PARAMS = slice(0, 6)


def limb_slices(k: int) -> tuple[slice, int]:
    """Parameter slice of limb ``k``'s end effector and index of its swivel.

    Parameters
    ----------
    k : 0..3 = l_arm, r_arm, l_leg, r_leg.

    Returns
    -------
    (slice(6 + 4k, 9 + 4k), 9 + 4k)
    """
    if not 0 <= int(k) < 4:
        raise ValueError(f"limb index must be 0..3 (l_arm, r_arm, l_leg, r_leg), got {k!r}")
    k = int(k)
    return slice(6 + 4 * k, 9 + 4 * k), 9 + 4 * k


@dataclass(frozen=True)
class Limb:
    """One limb of the model: names and indices.

    Attributes
    ----------
    index : 0..3 (limb order).
    name : part name (``"l_arm"``...).
    part : index into ``PARTS``.
    is_leg : True for legs.
    root, mid, end : joint indices (shoulder/elbow/wrist or hip/knee/ankle).
    upper, lower, extremity : global segment indices (upper arm/forearm/hand, thigh/shin/foot).
    upper_key, lower_key, extremity_key : keys of the person's lengths/radii
        (``"upper_arm"``, ``"forearm"``, ``"hand"`` or ``"thigh"``, ``"shin"``, ``"foot"``).
    target : parameter slice of the end effector (torso frame).
    swivel : parameter index of the swivel angle.
    params : slice of all four parameters of the limb.
    """

    index: int
    name: str
    part: int
    is_leg: bool
    root: int
    mid: int
    end: int
    upper: int
    lower: int
    extremity: int
    upper_key: str
    lower_key: str
    extremity_key: str
    target: slice
    swivel: int
    params: slice


def _make_limb(k: int) -> Limb:
    name = LIMB_PARTS[k]
    side = name[0]
    leg = name.endswith("leg")
    jr, jm, je = (("hip", "knee", "ankle") if leg else ("shoulder", "elbow", "wrist"))
    su, sl, se = (("thigh", "shin", "foot") if leg else ("upper_arm", "forearm", "hand"))
    target, swivel = limb_slices(k)
    return Limb(
        index=k,
        name=name,
        part=PART_INDEX[name],
        is_leg=leg,
        root=JOINT_INDEX[f"{side}_{jr}"],
        mid=JOINT_INDEX[f"{side}_{jm}"],
        end=JOINT_INDEX[f"{side}_{je}"],
        upper=SEGMENT_INDEX[f"{side}_{su}"],
        lower=SEGMENT_INDEX[f"{side}_{sl}"],
        extremity=SEGMENT_INDEX[f"{side}_{se}"],
        upper_key=su,
        lower_key=sl,
        extremity_key=se,
        target=target,
        swivel=swivel,
        params=slice(6 + 4 * k, 10 + 4 * k),
    )


LIMBS: tuple[Limb, ...] = tuple(_make_limb(k) for k in range(4))
LIMB_TARGET: tuple[slice, ...] = tuple(limb.target for limb in LIMBS)
LIMB_SWIVEL: tuple[int, ...] = tuple(limb.swivel for limb in LIMBS)
LIMB_PARAMS: tuple[slice, ...] = tuple(limb.params for limb in LIMBS)
