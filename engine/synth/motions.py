"""Motions of the synthetic studio: :func:`make_motion` takes a procedural motion
(:data:`~stratapose.synth.names.MOTIONS`, in :mod:`stratapose.synth.procedural`) or a BVH file.

Procedural motions are 22-parameter sequences turned into joints by ``kinematics.forward``;
a BVH file gives joints only (``retarget``). World: ``up = "+z"`` by default, floor at 0
along up. See ``docs/motion.md`` for the gait model and every constant.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stratapose.body import kinematics
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.geometry.rotation import matrix_to_rotvec, rotvec_to_matrix
from stratapose.synth.bvh import read_bvh
from stratapose.synth.procedural import IDS, bump, walk, wave
from stratapose.synth.names import MOTIONS
from stratapose.synth.retarget import ankle_height, bvh_motion, person_from_joints, place, up_rotation

__all__ = ["Motion", "PROCEDURAL", "make_motion", "from_bvh"]

#: the procedural motions by name (:data:`~stratapose.synth.names.MOTIONS`)
PROCEDURAL = dict(zip(MOTIONS, (walk, wave, bump)))


@dataclass(frozen=True)
class Motion:
    """A take: joints of every person at every frame.

    Attributes
    ----------
    name : str
    joints : (F, P, 15, 3) array
        World joints (metres), the ground truth.
    params : (F, P, 22) array or None
        The parameters the joints came from (None for BVH motion).
    persons : list of Person
        One per person, in order; BVH performers measured by
        ``retarget.person_from_joints``.
    fps : float
    up : str
    """

    name: str
    joints: np.ndarray
    params: np.ndarray | None
    persons: list[Person]
    fps: float
    up: str = "+z"

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    def fitted_params(self) -> np.ndarray:
        """``params`` if known, else ``kinematics.inverse`` of the joints per person: (F, P, 22)."""
        if self.params is not None:
            return self.params
        return np.stack([kinematics.inverse(self.joints[:, p], person) for p, person in enumerate(self.persons)], 1)


def from_bvh(path: str | Path, people: int, num_frames: int, fps: float) -> tuple[np.ndarray, list[Person]]:
    """Joints (F, P, 15, 3) of a BVH take, z up, resampled to ``fps``, on the floor,
    the pelvis path centred on the origin; a second person is the same take
    scaled by 0.96 and set 1.5 m to the side of the direction of travel."""
    bvh = read_bvh(path)
    joints = bvh_motion(bvh, fps, up="+z")
    if joints.shape[0] < num_frames:
        raise InputError(
            f"{path}: {bvh.num_frames} frames at {bvh.fps:g} fps give {joints.shape[0]} frames at {fps:g} fps, "
            f"fewer than the {num_frames} asked for"
        )
    joints = joints[:num_frames]
    travel = joints[-1, 0, :2] - joints[0, 0, :2]
    norm = float(np.linalg.norm(travel))
    side = np.array([-travel[1], travel[0]]) / norm if norm > 0.3 else np.array([1.0, 0.0])
    out, persons = [], []
    for p in range(people):
        scale = 1.0 if p == 0 else 0.96
        j = joints * scale
        person = person_from_joints(j, IDS[p])
        j = place(j, "+z", (0.0, 0.0, 0.0), ankle=ankle_height(person.height))
        lo, hi = j[:, 0, :2].min(0), j[:, 0, :2].max(0)
        offset = 0.0 if people == 1 else (0.75 if p == 0 else -0.75)
        j[..., :2] += offset * side - 0.5 * (lo + hi)
        out.append(j)
        persons.append(person)
    return np.stack(out, 1), persons


def make_motion(name_or_path: str | Path, people: int, num_frames: int, fps: float,
                rng: np.random.Generator, up: str = "+z") -> Motion:
    """A take of ``num_frames`` frames at ``fps``.

    Parameters
    ----------
    name_or_path : ``"walk"``, ``"wave"``, ``"bump"`` or a BVH file.
    people : 1 or 2 (``bump`` needs 2).
    num_frames : int >= 1
    fps : float > 0
    rng : numpy.random.Generator
        Varies only small things (phases, exact speed and radius within their
        ranges, heading); same seed, same motion.
    up : one of ``+x -x +y -y +z -z``; the floor passes through the origin.

    Returns
    -------
    Motion
        joints (F, P, 15, 3); params (F, P, 22) for walk/wave/bump, None for BVH.
    """
    if people not in (1, 2):
        raise InputError(f"motion: people must be 1 or 2, got {people}")
    if int(num_frames) != num_frames or num_frames < 1:
        raise InputError(f"motion: num_frames must be a positive integer, got {num_frames}")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"motion: fps must be positive, got {fps}")
    q = up_rotation(up, source="+z")
    num_frames = int(num_frames)
    if str(name_or_path) in MOTIONS:
        name = str(name_or_path)
        params, persons = PROCEDURAL[name](people, num_frames, fps, rng)
        params = params.copy()
        params[..., 0:3] = params[..., 0:3] @ q.T
        params[..., 3:6] = matrix_to_rotvec(q @ rotvec_to_matrix(params[..., 3:6]))
        joints = np.stack([kinematics.forward(params[:, p], persons[p]) for p in range(people)], 1)
        return Motion(name, joints, params, persons, float(fps), up)
    path = Path(name_or_path)
    if path.suffix.lower() != ".bvh":
        raise InputError(f"motion must be one of {', '.join(MOTIONS)} or a .bvh file, got {str(name_or_path)!r}")
    joints, persons = from_bvh(path, people, num_frames, fps)
    return Motion(path.stem, joints @ q.T, None, persons, float(fps), up)
