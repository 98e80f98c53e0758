"""The paper's 22-parameter body model, ``paper-22``.

Truncated cones, ellipsoids and a torso point set over analytic two-bone IK (paper section
3.1): the torso's position and rotation (6), then per limb (l_arm, r_arm, l_leg, r_leg) the
hand or foot position in the torso frame (3) and the elbow or knee swivel (1). Parts
``torso`` (with the head), ``l_arm``, ``r_arm``, ``l_leg``, ``r_leg``; layers: the torso,
then the four limbs; 13 segments (:data:`stratapose.body.layout.SEGMENTS`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stratapose.body import kinematics, shapes, surface
from stratapose.body.layout import PAPER22_LAYOUT, BodyLayout
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.geometry.rotation import rotvec_to_matrix

__all__ = ["Paper22", "DEFAULT_POINTS_PER_PART"]

DEFAULT_POINTS_PER_PART = surface.DEFAULT_POINTS_PER_PART


class Paper22:
    """The ``paper-22`` body model of one person (see :class:`stratapose.plugin.protocols.BodyModel`).

    Parameters
    ----------
    person : Person
        Lengths and radii of the performer.
    settings : dict, optional
        ``[body_model.paper-22]`` of the config; this model has none.

    Subclasses may override :meth:`shapes` (e.g. other radii): the surface grids, contour
    rings and everything drawn from them follow.
    """

    name = "paper-22"
    layout: BodyLayout = PAPER22_LAYOUT

    def __init__(self, person: Person, settings: dict[str, Any] | None = None) -> None:
        if not isinstance(person, Person):
            raise TypeError(f"{self.name}: expected a Person, got {type(person).__name__}")
        if settings:
            raise InputError(f"[body_model.{self.name}]: unknown keys {sorted(settings)}; this model has no settings")
        self.person = person
        self._surfaces: dict[int, list] = {}
        self._shapes: list[list[Any]] | None = None

    # -- kinematics -----------------------------------------------------------------------
    def joints(self, params: np.ndarray) -> np.ndarray:
        """World joints (..., 15, 3) of parameters (..., 22)."""
        return kinematics.forward(params, self.person)

    def params_from_joints(self, joints: np.ndarray) -> np.ndarray:
        """Parameters (..., 22) fitted to joints (..., 15, 3), targets clamped into reach."""
        return kinematics.clamp_targets(kinematics.inverse(np.asarray(joints, float)[..., :15, :], self.person),
                                        self.person)

    def constrain(self, params: np.ndarray, layer: int | None) -> np.ndarray:
        """Hand and foot targets clamped into reach after the limb layer (and for ``None``,
        every part); the torso layer needs nothing."""
        return params if layer == 0 else kinematics.clamp_targets(params, self.person)

    def segment_frames(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (N, 13, 3, 3), t (N, 13, 3)) of parameters (N, 22)."""
        return kinematics.segment_transforms(params, self.person)

    def transforms(self, params: np.ndarray, layer: int | None = None) -> np.ndarray:
        """Packed float32 segment transforms (N, 13, 12); for the torso layer only the torso
        segment (rotation exp(params[3:6]), origin params[0:3]), the others zero."""
        params = np.asarray(params, float)
        if layer == 0:
            out = np.zeros(params.shape[:-1] + (self.layout.n_segments, 12), np.float32)
            out[..., 0, :9] = rotvec_to_matrix(params[..., 3:6]).reshape(params.shape[:-1] + (9,))
            out[..., 0, 9:] = params[..., 0:3]
            return out
        R, t = kinematics.segment_transforms(params, self.person)
        return kinematics.packed_transforms(R, t)

    def segment_frames_from_joints(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (N, 13, 3, 3), t (N, 13, 3)) on measured joints (N, 15, 3)."""
        return kinematics.segment_transforms_from_joints(np.asarray(joints, float)[..., :15, :], self.person)

    # -- shapes -----------------------------------------------------------------------------
    def shapes(self) -> list[list[Any]]:
        """Per segment (13), its primitives in the segment frame (``shapes.segment_shapes``)."""
        return shapes.segment_shapes(self.person)

    def _model_shapes(self) -> list[list[Any]]:
        if self._shapes is None:
            self._shapes = self.shapes()
        return self._shapes

    def neighbours(self) -> list[list[tuple[int, Any]]]:
        """Per segment, the primitives rigid with it (hidden-surface tests of grids and rings)."""
        return shapes.rigid_neighbours(self._model_shapes(), self.person)

    def ring_axis(self, segment: int) -> int:
        """The axis an ellipsoid of ``segment`` is sliced along for contour rings."""
        return 1 if segment == 0 else 2

    def surface(self, points_per_part: int | None = None) -> list[surface.PartSurface]:
        """Per part, its surface grid (``points_per_part`` points, default 256), computed once
        per size."""
        n = int(points_per_part or DEFAULT_POINTS_PER_PART)
        if n not in self._surfaces:
            self._surfaces[n] = surface.part_surfaces(self._model_shapes(), self.neighbours(),
                                                     tuple(self.layout.part_segments(p)
                                                           for p in range(self.layout.n_parts)), n)
        return self._surfaces[n]

    def rings(self, spacing: float = 0.02) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per part, its contour rings ``(coeffs (R, 21), segment (R,))``."""
        from stratapose.backends.packing.rings import segment_rings

        prims, hiders = self._model_shapes(), self.neighbours()
        return [segment_rings([(s, prims[s], hiders[s]) for s in self.layout.part_segments(p)], spacing,
                              slice_axis=self.ring_axis)
                for p in range(self.layout.n_parts)]

    # -- compatibility (0.1 names) -----------------------------------------------------------
    def forward(self, params: np.ndarray) -> np.ndarray:
        """Deprecated name of :meth:`joints`."""
        return self.joints(params)

    def inverse(self, joints: np.ndarray) -> np.ndarray:
        """Deprecated name of :meth:`params_from_joints`."""
        return self.params_from_joints(joints)

    def clamp(self, params: np.ndarray) -> np.ndarray:
        """Deprecated: every hand/foot target clamped into reach."""
        return kinematics.clamp_targets(params, self.person)
