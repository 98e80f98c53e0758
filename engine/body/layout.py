"""The body layout: the conventions' 15 joints, the generic :class:`BodyLayout` a body model
declares (:class:`ParamGroup`, sampling layers, segments), and the names and indices of the
built-in ``paper-22`` (parts, segments, limbs, parameter slices; :data:`PAPER22_LAYOUT`).

Other body models declare their own layout; only the 15 joints (first, in this order) and the
meaning of the part names ``torso``, ``l_arm``, ``r_arm``, ``l_leg``, ``r_leg`` are shared.

paper-22's parameter vector (22,)::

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
    "Limb",
    "LIMBS",
    "limb_slices",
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


# --------------------------------------------------------------------------------------
# The layout a body model declares (any model; paper-22's is PAPER22_LAYOUT)
# --------------------------------------------------------------------------------------
#: Kinds of parameter group, and how many parameters each has. The dynamics and the
#: estimate treat a group by its kind:
#: ``translation`` a world position of the root (metres), ``rotation`` a rotation vector
#: (radians; the root's in the world, another part's relative to its parent segment),
#: ``position`` a point in the parent frame (metres, e.g. a hand target in the torso frame),
#: ``angle`` one angle (radians, e.g. a swivel).
GROUP_KINDS: dict[str, int] = {"translation": 3, "rotation": 3, "position": 3, "angle": 1}

#: The 15 joints every body model outputs first, in this order (the conventions' joints).
CONVENTION_JOINTS: tuple[str, ...] = JOINTS


@dataclass(frozen=True)
class ParamGroup:
    """Parameters of one part that the dynamics and the estimate treat together.

    Attributes
    ----------
    name : str
        E.g. ``"torso.position"``, ``"l_arm.target"``.
    part : int
        Index of the owning part in ``BodyLayout.parts``.
    kind : str
        One of :data:`GROUP_KINDS`.
    index : tuple of int
        Parameter indices, ``GROUP_KINDS[kind]`` of them.
    """

    name: str
    part: int
    kind: str
    index: tuple[int, ...]


@dataclass(frozen=True)
class BodyLayout:
    """Everything the engine needs to know of a body model's structure.

    The driver, particles, estimate, output, cues and pictures take every count and name from
    here; nothing outside a body model assumes 22 parameters, five parts or 13 segments.

    Attributes
    ----------
    name : str
        The body model's registered name.
    param_names : tuple of str, (P,)
        One name per parameter, in order.
    parts : tuple of str
        Part names, in part order (``torso``, ``l_arm``... keep the conventions' meaning).
    groups : tuple of ParamGroup
        Every parameter in exactly one group, each group owned by one part.
    layers : tuple of tuple of int
        Part indices sampled together, in sampling order; the first layer is the root (its
        particles are resampled by the later layers' compromise). Every part in one layer.
    segments : tuple of str, (S,)
        Rigid segments; each has a transform per particle.
    segment_part : tuple of int, (S,)
        The part of each segment.
    segment_parent : tuple of int, (S,)
        The parent segment of each (-1 for a root).
    joints : tuple of str, (J,)
        Joint names; the first 15 are :data:`CONVENTION_JOINTS` in order.
    """

    name: str
    param_names: tuple[str, ...]
    parts: tuple[str, ...]
    groups: tuple[ParamGroup, ...]
    layers: tuple[tuple[int, ...], ...]
    segments: tuple[str, ...]
    segment_part: tuple[int, ...]
    segment_parent: tuple[int, ...]
    joints: tuple[str, ...] = CONVENTION_JOINTS

    def __post_init__(self) -> None:
        problems = self.problems()
        if problems:
            raise ValueError(f"body model {self.name!r}: " + "; ".join(problems))

    def problems(self) -> list[str]:
        """Every inconsistency of the layout (empty when it is valid)."""
        out: list[str] = []
        P, n_parts, S = len(self.param_names), len(self.parts), len(self.segments)
        if P < 1:
            out.append("no parameters")
        if len(set(self.parts)) != n_parts or n_parts < 1:
            out.append(f"part names must be distinct and at least one, got {list(self.parts)}")
        if n_parts > 8:
            out.append(f"at most 8 parts (body maps keep a part in 3 bits), got {n_parts}")
        seen: list[int] = []
        for g in self.groups:
            if g.kind not in GROUP_KINDS:
                out.append(f"group {g.name!r}: kind must be one of {sorted(GROUP_KINDS)}, got {g.kind!r}")
            elif len(g.index) != GROUP_KINDS[g.kind]:
                out.append(f"group {g.name!r}: a {g.kind} has {GROUP_KINDS[g.kind]} parameters, got {len(g.index)}")
            if not 0 <= g.part < n_parts:
                out.append(f"group {g.name!r}: part {g.part} out of range")
            seen += list(g.index)
        if sorted(seen) != list(range(P)):
            out.append("every parameter must be in exactly one group")
        flat = [p for layer in self.layers for p in layer]
        if sorted(flat) != list(range(n_parts)) or any(not layer for layer in self.layers):
            out.append(f"layers must hold every part exactly once, got {[list(x) for x in self.layers]}")
        if len(self.segment_part) != S or len(self.segment_parent) != S or S < 1:
            out.append("segment_part and segment_parent need one entry per segment")
        elif any(not 0 <= p < n_parts for p in self.segment_part):
            out.append("segment_part out of range")
        elif any(not -1 <= q < S for q in self.segment_parent):
            out.append("segment_parent out of range")
        elif set(self.segment_part) != set(range(n_parts)):
            out.append("every part needs at least one segment")
        if tuple(self.joints[:len(CONVENTION_JOINTS)]) != CONVENTION_JOINTS:
            out.append(f"the first {len(CONVENTION_JOINTS)} joints must be {list(CONVENTION_JOINTS)}")
        if len(set(self.joints)) != len(self.joints):
            out.append("joint names must be distinct")
        return out

    # -- derived ------------------------------------------------------------------------
    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def n_parts(self) -> int:
        return len(self.parts)

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def part_index(self, name: str) -> int:
        return self.parts.index(name)

    def part_params(self, part: int) -> tuple[int, ...]:
        """Parameter indices owned by ``part``, in group order."""
        return tuple(i for g in self.groups if g.part == part for i in g.index)

    def part_groups(self, part: int) -> tuple[ParamGroup, ...]:
        return tuple(g for g in self.groups if g.part == part)

    def part_segments(self, part: int) -> tuple[int, ...]:
        return tuple(s for s, p in enumerate(self.segment_part) if p == part)

    def layer_params(self, layer: int) -> tuple[int, ...]:
        return tuple(i for p in self.layers[layer] for i in self.part_params(p))

    def describe(self) -> dict:
        """A JSON-able summary (``run.json``)."""
        return {"name": self.name, "params": list(self.param_names), "parts": list(self.parts),
                "layers": [[self.parts[p] for p in layer] for layer in self.layers],
                "segments": list(self.segments), "joints": list(self.joints)}


def _paper22_layout() -> BodyLayout:
    names = ["torso.x", "torso.y", "torso.z", "torso.rx", "torso.ry", "torso.rz"]
    groups = [ParamGroup("torso.position", 0, "translation", (0, 1, 2)),
              ParamGroup("torso.rotation", 0, "rotation", (3, 4, 5))]
    for limb in LIMBS:
        end = JOINTS[limb.end]
        names += [f"{limb.name}.{end}.x", f"{limb.name}.{end}.y", f"{limb.name}.{end}.z", f"{limb.name}.swivel"]
        t = tuple(range(limb.target.start, limb.target.stop))
        groups += [ParamGroup(f"{limb.name}.target", limb.part, "position", t),
                   ParamGroup(f"{limb.name}.swivel", limb.part, "angle", (limb.swivel,))]
    parent = [-1]
    for limb in LIMBS:
        parent += [0, limb.upper, limb.lower]
    return BodyLayout(
        name="paper-22", param_names=tuple(names), parts=PARTS, groups=tuple(groups),
        layers=((0,), (1, 2, 3, 4)), segments=SEGMENTS, segment_part=tuple(int(p) for p in SEGMENT_PART),
        segment_parent=tuple(parent),
    )


#: The layout of the built-in ``paper-22`` model.
PAPER22_LAYOUT: BodyLayout = _paper22_layout()
