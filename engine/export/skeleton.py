"""The BVH skeleton of a person and the joint rotations that reproduce tracked joints.

Hierarchy (16 joints, every one with three rotation channels; the root also with three
position channels), offsets from the person's lengths as tracked::

    pelvis                      root, at the pelvis joint
      thorax                    (0, torso, 0)
        neck                    (0, 0, 0): the neck's own rotation, at the thorax
          head                  (0, neck_head, 0)         End Site: top of the head
        l_shoulder              (+shoulder_width / 2, 0, 0)
          l_elbow               (+upper_arm, 0, 0)
            l_wrist             (+forearm, 0, 0)          End Site: tip of the hand
        r_shoulder ... r_wrist  the same along -x
      l_hip                     (+hip_width / 2, 0, 0)
        l_knee                  (0, -thigh, 0)
          l_ankle               (0, -shin, 0)             End Site: tip of the foot
      r_hip ... r_ankle         the same along -x

The offsets are written in the model's rest frame: +x the person's left, +y up, +z forward
(the torso frame of the conventions), so the rest pose is a T-pose facing +z with the arms
straight out sideways and the legs straight down. With ``--up z`` the rest frame is turned
like the world (+y to +z): the rest pose then faces -y.

Rotations (all from the exported joints, so any body model with the 15 joints works):

- the root: the rigid fit (Kabsch) of the rest torso (pelvis, thorax, shoulders, hips) to
  the tracked ones; its position is the fitted pelvis;
- thorax: the root's rotation turned by the least rotation taking the rest shoulder line to
  the tracked one (none for a rigid torso, as in paper-22 and neck-25);
- neck: with ``neck-25``, its head rotation (the parameters ``[22:25]``, twist included,
  given by the caller); otherwise the least rotation pointing the neck at the tracked head;
- upper arm / thigh and forearm / shin: two-bone IK with the person's lengths from this
  skeleton's shoulder / hip to the tracked wrist / ankle (clamped into reach), the elbow /
  knee in the plane of the tracked one; each bone twisted so that the hinge axis is the
  normal of that bend (a limb within a thousandth of a radian of straight keeps the hinge
  of the bend its parent carries);
- wrists: the forearm's rotation (the hand is rigid with the forearm, as in the model);
  ankles: the root's rotation (the foot level with the torso, as in the model);
- head: the neck's.

With the person's bone lengths the forward kinematics of these rotations reproduce tracked
joints of a rigid-segment model to rounding. Smoothed joints (``--smooth``) no longer keep
those lengths: the torso follows them in the least-squares sense, hands and feet land on
the smoothed wrists and ankles wherever the limb reaches, and the elbows and knees sit in
the smoothed bend plane at the person's bone lengths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stratapose.body.layout import JOINT_INDEX
from stratapose.body.person import Person
from stratapose.geometry.rotation import kabsch, rotvec_to_matrix

__all__ = ["BVH_JOINTS", "PARENTS", "Skeleton", "build_skeleton", "solve_rotations", "forward_kinematics",
           "HEAD_ROTATION"]

#: BVH joints in file (depth-first) order, and each one's parent.
BVH_JOINTS: tuple[str, ...] = ("pelvis", "thorax", "neck", "head", "l_shoulder", "l_elbow", "l_wrist",
                               "r_shoulder", "r_elbow", "r_wrist", "l_hip", "l_knee", "l_ankle",
                               "r_hip", "r_knee", "r_ankle")
PARENTS: dict[str, str | None] = {
    "pelvis": None, "thorax": "pelvis", "neck": "thorax", "head": "neck",
    "l_shoulder": "thorax", "l_elbow": "l_shoulder", "l_wrist": "l_elbow",
    "r_shoulder": "thorax", "r_elbow": "r_shoulder", "r_wrist": "r_elbow",
    "l_hip": "pelvis", "l_knee": "l_hip", "l_ankle": "l_knee",
    "r_hip": "pelvis", "r_knee": "r_hip", "r_ankle": "r_knee",
}
#: Body models whose parameters hold the head's rotation relative to the torso.
HEAD_ROTATION: dict[str, slice] = {"neck-25": slice(22, 25)}
#: The conventions' joint each BVH joint sits at (neck: the thorax).
AT_JOINT: dict[str, str] = {name: ("thorax" if name == "neck" else name) for name in BVH_JOINTS}
_TORSO_FIT = ("pelvis", "thorax", "l_shoulder", "r_shoulder", "l_hip", "r_hip")
_LIMBS = (("l_shoulder", "l_elbow", "l_wrist", 1.0), ("r_shoulder", "r_elbow", "r_wrist", 1.0),
          ("l_hip", "l_knee", "l_ankle", -1.0), ("r_hip", "r_knee", "r_ankle", -1.0))
_STRAIGHT = 1e-3  # radians of bend below which a limb counts as straight


@dataclass(frozen=True)
class Skeleton:
    """A person's BVH skeleton in export coordinates.

    Attributes
    ----------
    offsets : name -> (3,) offset from the parent (export units and axes; root: zeros).
    end_sites : name -> (3,) End Site offsets of head, wrists and ankles.
    rest : (3, 3) the model's rest frame (x left, y up, z forward) in export axes.
    """

    offsets: dict[str, np.ndarray]
    end_sites: dict[str, np.ndarray]
    rest: np.ndarray

    def rest_positions(self) -> dict[str, np.ndarray]:
        """Every joint's rest position (3,) relative to the root."""
        out: dict[str, np.ndarray] = {}
        for name in BVH_JOINTS:
            parent = PARENTS[name]
            out[name] = self.offsets[name] if parent is None else out[parent] + self.offsets[name]
        return out


def build_skeleton(person: Person, rest: np.ndarray, scale: float) -> Skeleton:
    """The skeleton of ``person`` with rest frame ``rest`` (3, 3: model axes -> export axes)
    and ``scale`` export units per metre."""
    L, R = person.lengths, person.radii
    model = {
        "pelvis": (0.0, 0.0, 0.0), "thorax": (0.0, L["torso"], 0.0), "neck": (0.0, 0.0, 0.0),
        "head": (0.0, L["neck_head"], 0.0),
        "l_shoulder": (0.5 * L["shoulder_width"], 0.0, 0.0), "l_elbow": (L["upper_arm"], 0.0, 0.0),
        "l_wrist": (L["forearm"], 0.0, 0.0),
        "l_hip": (0.5 * L["hip_width"], 0.0, 0.0), "l_knee": (0.0, -L["thigh"], 0.0), "l_ankle": (0.0, -L["shin"], 0.0),
    }
    for side in ("shoulder", "elbow", "wrist", "hip"):
        x, y, z = model[f"l_{side}"]
        model[f"r_{side}"] = (-x, y, z)
    model["r_knee"], model["r_ankle"] = model["l_knee"], model["l_ankle"]
    hand, foot = 1.8 * R["hand"][0], (0.0, -0.7 * R["foot"][2], 1.6 * R["foot"][0])
    ends = {"head": (0.0, R["head"][2], 0.0), "l_wrist": (hand, 0.0, 0.0), "r_wrist": (-hand, 0.0, 0.0),
            "l_ankle": foot, "r_ankle": foot}
    to = lambda v: scale * (rest @ np.asarray(v, float))  # noqa: E731
    return Skeleton({k: to(v) for k, v in model.items()}, {k: to(v) for k, v in ends.items()}, rest)


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0), n[..., 0]


def _frame(d: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Rotation matrices (F, 3, 3) with columns d, h, d x h (d, h unit and orthogonal)."""
    return np.stack([d, h, np.cross(d, h)], axis=-1)


def _least_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The least rotations (F, 3, 3) taking unit vectors a (F, 3) to b (F, 3)."""
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    angle = np.arctan2(s, c)
    fallback = np.cross(a, np.where(np.abs(a[..., :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    axis = np.where((s > 1e-12)[..., None], axis, fallback)
    return rotvec_to_matrix(_unit(axis)[0] * angle[..., None])


def _two_bone(start: np.ndarray, target: np.ndarray, hint: np.ndarray, l1: float, l2: float,
              behind: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-bone IK (F, 3) each: the middle and end joints of bones ``l1``, ``l2`` from
    ``start`` reaching for ``target`` (clamped into reach), the middle joint in the plane of
    ``hint`` (the tracked elbow / knee; ``behind`` where the limb is straight)."""
    a, d = _unit(target - start)
    d = np.clip(d, abs(l1 - l2), l1 + l2)
    side = hint - start
    side = side - np.sum(side * a, -1, keepdims=True) * a
    v, n = _unit(side)
    other = _unit(behind - np.sum(behind * a, -1, keepdims=True) * a)[0]
    v = np.where((n > 1e-9 * max(l1, 1e-12))[:, None], v, other)
    cos = np.clip((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * np.maximum(d, 1e-12)), -1.0, 1.0)
    mid = start + l1 * (cos[:, None] * a + np.sqrt(1.0 - cos * cos)[:, None] * v)
    return mid, start + d[:, None] * a


def solve_rotations(skeleton: Skeleton, joints: np.ndarray, head_rotation: np.ndarray | None = None
                    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Root positions and global joint rotations that pose ``skeleton`` on ``joints``.

    Parameters
    ----------
    joints : (F, 15, 3) export-frame joints (finite), the conventions' 15 in order.
    head_rotation : (F, 3) the head's rotation vector relative to the torso (model axes),
        or None.

    Returns
    -------
    root : (F, 3) root positions.
    rotations : name -> (F, 3, 3) global rotation of each BVH joint (rest -> posed).
    """
    J = lambda name: joints[:, JOINT_INDEX[name]]  # noqa: E731
    rest = skeleton.rest_positions()
    src = np.stack([rest[n] for n in _TORSO_FIT])
    G_root, root = kabsch(np.broadcast_to(src, (len(joints),) + src.shape), np.stack([J(n) for n in _TORSO_FIT], 1))
    G: dict[str, np.ndarray] = {"pelvis": G_root}
    line_rest = _unit(rest["l_shoulder"] - rest["r_shoulder"])[0]
    line_now = _unit(J("l_shoulder") - J("r_shoulder"))[0]
    G["thorax"] = _least_rotation(np.einsum("fij,j->fi", G_root, line_rest), line_now) @ G_root
    if head_rotation is not None:
        C = skeleton.rest
        G["neck"] = G["thorax"] @ (C @ rotvec_to_matrix(head_rotation) @ C.T)
    else:
        up_rest = _unit(skeleton.offsets["head"])[0]
        G["neck"] = _least_rotation(np.einsum("fij,j->fi", G["thorax"], up_rest), _unit(J("head") - J("thorax"))[0]) \
            @ G["thorax"]
    G["head"] = G["neck"]
    forward = skeleton.rest @ np.array([0.0, 0.0, 1.0])
    for root_j, mid_j, end_j, bend in _LIMBS:
        o = _unit(skeleton.offsets[mid_j])[0]
        h0 = _unit(np.cross(o, bend * forward))[0]  # the rest hinge: the limb bent forward (arm) / back (leg)
        parent = G[PARENTS[root_j]]
        start = root + np.einsum("fij,j->fi", G_root, rest[root_j] - skeleton.offsets[root_j]) \
            + np.einsum("fij,j->fi", parent, skeleton.offsets[root_j])  # this skeleton's shoulder / hip
        behind = np.einsum("fij,j->fi", parent, -bend * forward)  # where the elbow / knee goes when bent
        mid, end = _two_bone(start, J(end_j), J(mid_j), np.linalg.norm(skeleton.offsets[mid_j]),
                             np.linalg.norm(skeleton.offsets[end_j]), behind)
        d_up, _ = _unit(mid - start)
        d_lo, _ = _unit(end - mid)
        h, s = _unit(np.cross(d_up, d_lo))
        carried, cs = _unit(np.cross(d_up, np.einsum("fij,j->fi", parent, bend * forward)))
        fallback = np.where((cs > 1e-9)[:, None], carried, np.einsum("fij,j->fi", parent, h0))
        h = np.where((s > np.sin(_STRAIGHT))[:, None], h, fallback)
        h_up = _unit(h - np.sum(h * d_up, -1, keepdims=True) * d_up)[0]
        h_lo = _unit(h - np.sum(h * d_lo, -1, keepdims=True) * d_lo)[0]
        rest_frame = _frame(o, h0)
        G[root_j] = _frame(d_up, h_up) @ rest_frame.T
        G[mid_j] = _frame(d_lo, h_lo) @ rest_frame.T
        G[end_j] = G[mid_j] if end_j.endswith("wrist") else G_root
    return root, G


def local_rotations(G: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each joint's rotation relative to its parent: name -> (F, 3, 3)."""
    return {n: (G[n] if PARENTS[n] is None else np.swapaxes(G[PARENTS[n]], -1, -2) @ G[n]) for n in BVH_JOINTS}


def forward_kinematics(skeleton: Skeleton, root: np.ndarray, local: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Joint positions name -> (F, 3) of root positions (F, 3) and local rotations."""
    pos: dict[str, np.ndarray] = {}
    glob: dict[str, np.ndarray] = {}
    for name in BVH_JOINTS:
        parent = PARENTS[name]
        if parent is None:
            pos[name], glob[name] = root, local[name]
        else:
            pos[name] = pos[parent] + np.einsum("fij,j->fi", glob[parent], skeleton.offsets[name])
            glob[name] = glob[parent] @ local[name]
    return pos
