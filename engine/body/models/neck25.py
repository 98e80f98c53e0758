"""The ``neck-25`` body model: paper-22 plus a head that turns about the neck.

Parameters (25,): paper-22's 22 (:mod:`stratapose.body.layout`), then ``[22:25]`` the head
rotation vector: the head frame relative to the torso frame, about the thorax point (the
neck base, ``(0, torso/2, 0)`` in the torso frame). With torso rotation ``R_t``, centre
``c`` and head rotation ``R_h = exp([22:25])``::

    head joint = c + R_t (thorax + R_h (0, neck_head, 0))

so a zero head rotation gives paper-22's head exactly.

Parts: paper-22's five (``torso`` now without the head) and ``head``; segments: paper-22's
13 and ``head`` (index 13, parent the torso segment), whose frame is the torso frame turned
by ``R_h`` about the thorax (origin at the thorax) and holds the neck frustum and the head
ellipsoid (the torso segment keeps the cylinder and the caps). Sampling layers
(``[body_model.neck-25] head_layer``): ``"limbs"`` (default) samples the head with the four
limbs, ``"own"`` in a third layer after them.

From measured joints (the start pose, the synthetic studio) the head rotation is the
minimal rotation (no twist about the neck) that takes the torso's +y to the direction from
the model's thorax point to the measured head, in the fitted torso frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stratapose.body import kinematics, primitives, shapes
from stratapose.body.layout import (CONVENTION_JOINTS, JOINT_INDEX, PAPER22_LAYOUT, SEGMENTS, BodyLayout,
                                    ParamGroup)
from stratapose.body.models.paper22 import Paper22
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.geometry.rotation import rotvec_to_matrix

__all__ = ["Neck25", "neck25_layout", "HEAD_LAYERS", "HEAD_SEGMENT", "HEAD_ROT", "minimal_rotvec"]

#: Parameter slice of the head rotation vector.
HEAD_ROT = slice(22, 25)
#: Index of the head segment.
HEAD_SEGMENT = len(SEGMENTS)
#: The ``head_layer`` settings: with the limbs (layer 1), or a layer of its own after them.
HEAD_LAYERS = ("limbs", "own")
DEFAULT_HEAD_LAYER = "limbs"
_HEAD = JOINT_INDEX["head"]
_P22 = PAPER22_LAYOUT.n_params


def neck25_layout(head_layer: str = DEFAULT_HEAD_LAYER) -> BodyLayout:
    """The ``neck-25`` layout with the head sampled in ``head_layer`` (:data:`HEAD_LAYERS`)."""
    if head_layer not in HEAD_LAYERS:
        raise InputError(f"[body_model.neck-25] head_layer: expected one of {list(HEAD_LAYERS)}, got {head_layer!r}")
    base = PAPER22_LAYOUT
    head = base.n_parts
    limbs = tuple(p for p in range(1, base.n_parts))
    layers = ((0,), limbs + (head,)) if head_layer == "limbs" else ((0,), limbs, (head,))
    return BodyLayout(
        name="neck-25",
        param_names=base.param_names + ("head.rx", "head.ry", "head.rz"),
        parts=base.parts + ("head",),
        groups=base.groups + (ParamGroup("head.rotation", head, "rotation", (22, 23, 24)),),
        layers=layers,
        segments=base.segments + ("head",),
        segment_part=base.segment_part + (head,),
        segment_parent=base.segment_parent + (0,),
        joints=CONVENTION_JOINTS,
    )


def minimal_rotvec(direction: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of the minimal rotations (no twist) taking +y to ``direction``.

    Parameters
    ----------
    direction : (..., 3) any length; a zero vector gives the zero rotation, a direction
        along -y the half turn about +x.

    Returns
    -------
    (..., 3): axis ``y x d / |y x d|`` (``(d_z, 0, -d_x)``) times the angle ``atan2(|y x d|, d_y)``.
    """
    d = np.asarray(direction, float)
    ax = np.stack([d[..., 2], np.zeros(d.shape[:-1]), -d[..., 0]], axis=-1)
    s = np.sqrt(d[..., 0] ** 2 + d[..., 2] ** 2)
    angle = np.arctan2(s, d[..., 1])
    tiny = s <= 1e-300
    out = ax * (angle / np.where(tiny, 1.0, s))[..., None]
    flip = tiny & (d[..., 1] < 0)
    out = np.where(tiny[..., None], 0.0, out)
    return np.where(flip[..., None], np.array([np.pi, 0.0, 0.0]), out)


class Neck25(Paper22):
    """The ``neck-25`` body model of one person (see :class:`stratapose.plugin.protocols.BodyModel`).

    Parameters
    ----------
    person : Person
        Lengths and radii of the performer.
    settings : dict, optional
        ``[body_model.neck-25]``: ``head_layer = "limbs" | "own"`` (default ``"limbs"``).
    """

    name = "neck-25"

    def __init__(self, person: Person, settings: dict[str, Any] | None = None) -> None:
        settings = dict(settings or {})
        unknown = sorted(set(settings) - {"head_layer"})
        if unknown:
            raise InputError(f"[body_model.{self.name}]: unknown keys {unknown}; expected head_layer")
        self.head_layer = settings.get("head_layer", DEFAULT_HEAD_LAYER)
        self.layout = neck25_layout(self.head_layer)
        super().__init__(person, None)
        self._thorax = person.torso_joints()["thorax"]
        self._neck = np.array([0.0, person.lengths["neck_head"], 0.0])

    # -- kinematics -----------------------------------------------------------------------
    def _check(self, params: np.ndarray) -> np.ndarray:
        params = np.asarray(params, float)
        if params.shape[-1:] != (self.layout.n_params,):
            raise ValueError(f"{self.name}: parameters must have shape (..., {self.layout.n_params}), got "
                             f"{params.shape}")
        return params

    def joints(self, params: np.ndarray) -> np.ndarray:
        """World joints (..., 15, 3) of parameters (..., 25): paper-22's, the head turned by
        ``[22:25]`` about the thorax."""
        params = self._check(params)
        local = kinematics.forward_local(params[..., :_P22], self.person)
        local[..., _HEAD, :] = self._thorax + rotvec_to_matrix(params[..., HEAD_ROT]) @ self._neck
        R = rotvec_to_matrix(params[..., 3:6])
        return np.einsum("...ij,...kj->...ki", R, local) + params[..., None, 0:3]

    def _head_rotvec(self, R_torso: np.ndarray, centre: np.ndarray, head: np.ndarray) -> np.ndarray:
        """Head rotation vectors (..., 3) that point the neck at measured ``head`` (..., 3)."""
        local = np.einsum("...ji,...j->...i", R_torso, head - centre) - self._thorax  # R^T (p - c) - thorax
        return minimal_rotvec(local)

    def params_from_joints(self, joints: np.ndarray) -> np.ndarray:
        """Parameters (..., 25) fitted to joints (..., 15, 3): paper-22's fit, then the head
        rotation that points the neck at the measured head (no twist)."""
        joints = np.asarray(joints, float)[..., :15, :]
        p22 = super().params_from_joints(joints)
        out = np.concatenate([p22, np.zeros(p22.shape[:-1] + (3,))], axis=-1)
        out[..., HEAD_ROT] = self._head_rotvec(rotvec_to_matrix(p22[..., 3:6]), p22[..., 0:3], joints[..., _HEAD, :])
        return out

    def constrain(self, params: np.ndarray, layer: int | None) -> np.ndarray:
        """Hand and foot targets clamped into reach after a layer with a limb (and for
        ``None``); the torso layer and a head layer of its own need nothing."""
        params = self._check(params)
        if layer is not None and not set(self.layout.layers[layer]) & {1, 2, 3, 4}:
            return params
        out = params.copy()
        out[..., :_P22] = kinematics.clamp_targets(params[..., :_P22], self.person)
        return out

    def _head_frame(self, R_torso: np.ndarray, centre: np.ndarray,
                    R_head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Head segment rotation (..., 3, 3) and origin (..., 3): the torso frame turned by
        ``R_head`` about the thorax, origin at the thorax."""
        return R_torso @ R_head, centre + np.einsum("...ij,j->...i", R_torso, self._thorax)

    def _with_head(self, R: np.ndarray, t: np.ndarray, R_head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lead = R.shape[:-3]
        R_out = np.empty(lead + (self.layout.n_segments, 3, 3))
        t_out = np.empty(lead + (self.layout.n_segments, 3))
        R_out[..., :HEAD_SEGMENT, :, :] = R
        t_out[..., :HEAD_SEGMENT, :] = t
        R_out[..., HEAD_SEGMENT, :, :], t_out[..., HEAD_SEGMENT, :] = self._head_frame(R[..., 0, :, :], t[..., 0, :],
                                                                                       R_head)
        return R_out, t_out

    def segment_frames(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (N, 14, 3, 3), t (N, 14, 3)) of parameters (N, 25)."""
        params = self._check(params)
        R, t = kinematics.segment_transforms(params[..., :_P22], self.person)
        return self._with_head(R, t, rotvec_to_matrix(params[..., HEAD_ROT]))

    def transforms(self, params: np.ndarray, layer: int | None = None) -> np.ndarray:
        """Packed float32 segment transforms (N, 14, 12); for the torso layer only the torso
        segment, the others zero."""
        params = self._check(params)
        if layer == 0:
            return super().transforms(params, 0)
        return kinematics.packed_transforms(*self.segment_frames(params))

    def segment_frames_from_joints(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (N, 14, 3, 3), t (N, 14, 3)) on measured joints (N, 15, 3): paper-22's 13
        segments, and the head segment at the thorax point pointed at the measured head."""
        joints = np.asarray(joints, float)[..., :15, :]
        R, t = kinematics.segment_transforms_from_joints(joints, self.person)
        rv = self._head_rotvec(R[..., 0, :, :], t[..., 0, :], joints[..., _HEAD, :])
        return self._with_head(R, t, rotvec_to_matrix(rv))

    # -- shapes -----------------------------------------------------------------------------
    def shapes(self) -> list[list[Any]]:
        """Per segment (14): paper-22's primitives, with the neck frustum and the head
        ellipsoid moved from the torso segment into the head segment (shifted down by
        torso/2 along y: the head frame's origin is the thorax)."""
        base = shapes.segment_shapes(self.person)
        top = float(self._thorax[1])
        torso = [p for p in base[0] if not _above(p, top)]
        head = [_shift_y(p, -top) for p in base[0] if _above(p, top)]
        return [torso] + base[1:] + [head]

    def neighbours(self) -> list[list[tuple[int, Any]]]:
        """Per segment, the primitives rigid with it (hidden-surface tests of grids and rings).

        Paper-22's, and across the neck one approximation (as paper-22's foot and shin):
        torso and head hide each other as at zero head rotation (the neck's base in the
        torso's top cap, the cap's apex in the neck)."""
        prims = self._model_shapes()
        out = shapes.rigid_neighbours(prims[:HEAD_SEGMENT], self.person)
        top = float(self._thorax[1])
        out[0] = out[0] + [(HEAD_SEGMENT, _shift_y(p, top)) for p in prims[HEAD_SEGMENT]]
        head = [(HEAD_SEGMENT, p) for p in prims[HEAD_SEGMENT]]
        head += [(0, _shift_y(p, -top)) for p in prims[0] if isinstance(p, primitives.Ellipsoid) and p.centre[1] > 0]
        return out + [head]

    def ring_axis(self, segment: int) -> int:
        """Ellipsoids of the torso and the head segment are sliced along y, the others along z."""
        return 1 if segment in (0, HEAD_SEGMENT) else 2

    def clamp(self, params: np.ndarray) -> np.ndarray:
        """Deprecated: every hand/foot target clamped into reach."""
        return self.constrain(params, None)


def _above(prim: Any, y: float) -> bool:
    """Whether a primitive lies at or above ``y`` (the neck and the head above the thorax)."""
    return float(prim.bounds()[0][1]) >= y - 1e-9


def _shift_y(prim: Any, dy: float) -> Any:
    """The same primitive moved by ``dy`` along its segment's y."""
    if isinstance(prim, primitives.Ellipsoid):
        c = prim.centre
        return primitives.Ellipsoid((c[0], c[1] + dy, c[2]), prim.semi_axes)
    if isinstance(prim, primitives.Frustum) and prim.axis == 1:
        return primitives.Frustum(prim.z0 + dy, prim.z1 + dy, prim.r0, prim.r1, axis=1, rims=prim.rims)
    raise InputError(f"neck-25: cannot move a {type(prim).__name__} of the neck or head along y")
