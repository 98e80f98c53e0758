"""The paper's 22-parameter body model (``paper-22``), a built-in plugin.

A body model keeps the conventions' five parts, 15 joints and 22-parameter
layout; it may change shapes, lengths, radii and IK. The tracker uses only the
methods of :class:`Paper22`.
"""

from __future__ import annotations

import numpy as np

from stratapose.body import kinematics
from stratapose.body import shapes
from stratapose.plugin.hookspecs import hookimpl
from stratapose.body.person import Person
from stratapose.plugin.records import BodyModelRecord


class Paper22:
    """Truncated cones, ellipsoids and a torso point set over analytic two-bone IK.

    Parameters
    ----------
    person : Person
        Lengths and radii of the performer.
    """

    name = "paper-22"

    def __init__(self, person: Person) -> None:
        if not isinstance(person, Person):
            raise TypeError(f"paper-22: expected a Person, got {type(person).__name__}")
        self.person = person
        self._surfaces: dict[int | None, list] = {}

    def forward(self, params: np.ndarray) -> np.ndarray:
        """Joints (..., 15, 3) of parameters (..., 22)."""
        return kinematics.forward(params, self.person)

    def inverse(self, joints: np.ndarray) -> np.ndarray:
        """Parameters (..., 22) fitted to joints (..., 15, 3), targets clamped to reach."""
        return kinematics.clamp_targets(kinematics.inverse(joints, self.person), self.person)

    def clamp(self, params: np.ndarray) -> np.ndarray:
        """Parameters with every hand/foot target clamped into reach."""
        return kinematics.clamp_targets(params, self.person)

    def transforms(self, params: np.ndarray) -> np.ndarray:
        """Packed float32 segment transforms (N, 13, 12) of parameters (N, 22)."""
        R, t = kinematics.segment_transforms(params, self.person)
        return kinematics.packed_transforms(R, t)

    def segment_frames(self, params: np.ndarray):
        """(R (N, 13, 3, 3), t (N, 13, 3)) of parameters (N, 22)."""
        return kinematics.segment_transforms(params, self.person)

    def surface(self, points_per_part: int | None = None):
        """The five parts' surface grids (``shapes.surface_grid``), computed once per size."""
        if points_per_part not in self._surfaces:
            self._surfaces[points_per_part] = (shapes.surface_grid(self.person, points_per_part) if points_per_part
                                               else shapes.surface_grid(self.person))
        return self._surfaces[points_per_part]


@hookimpl
def stratapose_register_body_models():
    return [BodyModelRecord(name="paper-22", factory=Paper22,
                            description="22 parameters: torso 6 DOF + hand/foot targets and swivels, two-bone IK")]
