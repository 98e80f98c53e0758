"""Motions of the synthetic studio: :func:`make_motion` takes a procedural motion
(:data:`~stratapose.synth.names.MOTIONS`, in :mod:`stratapose.synth.procedural`) or a BVH file.

Procedural motions are 22-parameter sequences turned into joints by ``kinematics.forward``;
a BVH file gives joints only (``retarget``). World: ``up = "+z"`` by default, floor at 0
along up. See ``docs/motion.md`` for the gait model and every constant.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from stratapose.body import kinematics
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.geometry.rotation import matrix_to_rotvec, rotvec_to_matrix
from stratapose.synth.bvh import read_bvh
from stratapose.synth.procedural import IDS, bump, exit_and_return, walk, wave
from stratapose.synth.names import MAX_PEOPLE, MOTIONS, split_motion
from stratapose.synth.placement import apply_transform, parse_placement, placement_transform, reference_direction, ring_slots
from stratapose.synth.retarget import ankle_height, bvh_motion, person_from_joints, place, up_rotation

__all__ = ["Motion", "PROCEDURAL", "SCALES", "make_motion", "from_bvh", "from_bvh_takes"]

#: the procedural motions by name (:data:`~stratapose.synth.names.MOTIONS`)
PROCEDURAL = dict(zip(MOTIONS, (walk, wave, bump, exit_and_return)))
#: one BVH take for several people: person ``p`` is the take scaled by ``SCALES[p]``
SCALES = (1.0, 0.96, 1.04, 0.92)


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


def _bvh_joints(path: str | Path, num_frames: int, fps: float, speed: float = 1.0, start: int = 0) -> np.ndarray:
    """Frames ``start .. start + num_frames - 1`` (F, 15, 3) of a BVH take, z up, at ``fps``,
    played ``speed`` times faster (``retarget.bvh_motion``), not yet placed."""
    bvh = read_bvh(path)
    joints = bvh_motion(bvh, fps, up="+z", speed=speed)
    if joints.shape[0] < start + num_frames:
        at = "" if speed == 1.0 else f" played at {speed:g}x"
        want = f"the {num_frames} asked for" if start == 0 else f"the {num_frames} asked for from --start-frame {start}"
        raise InputError(
            f"{path}: {bvh.num_frames} frames at {bvh.fps:g} fps{at} give {joints.shape[0]} frames at {fps:g} fps, "
            f"fewer than {want}"
        )
    return joints[start:start + num_frames]


def from_bvh(path: str | Path, people: int, num_frames: int, fps: float,
             placement: str | None = None, speed: float = 1.0, start: int = 0) -> tuple[np.ndarray, list[Person]]:
    """Joints (F, P, 15, 3) of one BVH take for every person, z up, resampled to ``fps``, on the floor.

    Without ``placement``: one person's pelvis path is centred on the origin; a second person
    is the same take scaled by 0.96 and the two are set 1.5 m apart across the direction of
    travel; three or four people stand on the default ``ring`` (:mod:`stratapose.synth.placement`).
    Person ``p`` is the take scaled by ``SCALES[p]`` (distinct, measured people). ``speed``
    plays the take faster (``synth --speed``, :func:`~stratapose.synth.retarget.bvh_motion`);
    ``start`` skips that many frames (``synth --start-frame``): the rest is placed as a take.
    """
    if placement is None and people > 2:
        placement = "ring"
    if placement is not None:
        return from_bvh_takes([path] * people, num_frames, fps, placement, scales=SCALES[:people], speed=speed,
                              start=start)
    joints = _bvh_joints(path, num_frames, fps, speed, start)
    travel = joints[-1, 0, :2] - joints[0, 0, :2]
    norm = float(np.linalg.norm(travel))
    side = np.array([-travel[1], travel[0]]) / norm if norm > 0.3 else np.array([1.0, 0.0])
    out, persons = [], []
    for p in range(people):
        scale = SCALES[p]
        j = joints * scale
        person = person_from_joints(j, IDS[p])
        j = place(j, "+z", (0.0, 0.0, 0.0), ankle=ankle_height(person.height))
        lo, hi = j[:, 0, :2].min(0), j[:, 0, :2].max(0)
        offset = 0.0 if people == 1 else (0.75 if p == 0 else -0.75)
        j[..., :2] += offset * side - 0.5 * (lo + hi)
        out.append(j)
        persons.append(person)
    return np.stack(out, 1), persons


def from_bvh_takes(paths: Sequence[str | Path], num_frames: int, fps: float, placement: str | None = None,
                   scales: Sequence[float] | None = None, speed: float = 1.0,
                   start: int = 0) -> tuple[np.ndarray, list[Person]]:
    """Joints (F, P, 15, 3) of one BVH take per person, each placed by ``placement``.

    Parameters
    ----------
    paths : sequence of P BVH files
        Person ``p`` performs ``paths[p]`` (a path may repeat).
    num_frames, fps : the take's length and rate; every file must be long enough.
    placement : str, optional
        ``ring``, ``ring:R`` or ``X:Y[:DEG],...`` (:func:`~stratapose.synth.placement.parse_placement`);
        default ``ring`` (radius 1 m).
    scales : sequence of P floats, optional
        Each take scaled about the file's origin before it is measured and placed (default 1).
    speed : float
        Every take played this many times faster (``synth --speed``; default 1).
    start : int
        Frames skipped at the start of every take (``synth --start-frame``; default 0).

    Returns
    -------
    joints : (F, P, 15, 3) array
        Take ``p`` on the floor (``retarget.place``), then moved by
        :func:`~stratapose.synth.placement.placement_transform` into its slot.
    persons : list of P Person
        Measured by ``retarget.person_from_joints`` from the scaled take.
    """
    people = len(paths)
    kind, value = parse_placement("ring" if placement is None else placement, people)
    scales = [1.0] * people if scales is None else list(scales)
    raw: dict[str, np.ndarray] = {}
    takes, persons = [], []
    for p, path in enumerate(paths):
        if str(path) not in raw:
            raw[str(path)] = _bvh_joints(path, num_frames, fps, speed, start)
        j = raw[str(path)] * scales[p]
        person = person_from_joints(j, IDS[p])
        takes.append(place(j, "+z", (0.0, 0.0, 0.0), ankle=ankle_height(person.height)))
        persons.append(person)
    if kind == "ring":
        slots = ring_slots(people, value, [reference_direction(j)[1] for j in takes])
    else:
        slots = value
    out = [apply_transform(j, placement_transform(j, slot)) for j, slot in zip(takes, slots)]
    return np.stack(out, 1), persons


def make_motion(name_or_path: str | Path | Sequence[str | Path], people: int, num_frames: int, fps: float,
                rng: np.random.Generator, up: str = "+z", placement: str | None = None,
                speed: float = 1.0, start: int = 0) -> Motion:
    """A take of ``num_frames`` frames at ``fps``.

    Parameters
    ----------
    name_or_path : ``"walk"``, ``"wave"``, ``"bump"``, a BVH file, or one BVH file per person
        (a sequence, or one string with the paths separated by commas).
    people : 1..4 (``MAX_PEOPLE``; ``bump`` needs 2).
    num_frames : int >= 1
    fps : float > 0
    rng : numpy.random.Generator
        Varies only small things (phases, exact speed and radius within their
        ranges, heading); same seed, same motion.
    up : one of ``+x -x +y -y +z -z``; the floor passes through the origin.
    placement : str, optional
        Layout of a BVH take's people (:func:`~stratapose.synth.placement.parse_placement`);
        procedural motions have their own and refuse one.
    speed : float
        BVH takes only: play the take this many times faster (``synth --speed``; joint
        positions interpolated linearly in time, :func:`~stratapose.synth.retarget.bvh_motion`).
    start : int
        BVH takes only: frames (at ``fps``, after ``speed``) skipped at the start; the rest is
        placed as if the take began there (``synth --start-frame``).

    Returns
    -------
    Motion
        joints (F, P, 15, 3); params (F, P, 22) for walk/wave/bump, None for BVH.
    """
    if isinstance(people, bool) or int(people) != people or not 1 <= people <= MAX_PEOPLE:
        raise InputError(f"motion: people must be 1 to {MAX_PEOPLE}, got {people}")
    people = int(people)
    if int(num_frames) != num_frames or num_frames < 1:
        raise InputError(f"motion: num_frames must be a positive integer, got {num_frames}")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"motion: fps must be positive, got {fps}")
    q = up_rotation(up, source="+z")
    num_frames = int(num_frames)
    names = split_motion(name_or_path) if not isinstance(name_or_path, Path) else (str(name_or_path),)
    if len(names) == 1 and names[0] in MOTIONS:
        name = names[0]
        if placement is not None:
            raise InputError(f"--placement applies to BVH takes; {name} has its own layout (docs/motion.md)")
        if speed != 1.0:
            raise InputError(f"--speed applies to BVH takes; {name} has its own pace (docs/motion.md)")
        if start != 0:
            raise InputError(f"--start-frame applies to BVH takes; {name} starts where it starts (docs/motion.md)")
        params, persons = PROCEDURAL[name](people, num_frames, fps, rng)
        params = params.copy()
        params[..., 0:3] = params[..., 0:3] @ q.T
        params[..., 3:6] = matrix_to_rotvec(q @ rotvec_to_matrix(params[..., 3:6]))
        joints = np.stack([kinematics.forward(params[:, p], persons[p]) for p in range(people)], 1)
        return Motion(name, joints, params, persons, float(fps), up)
    for n in names:
        if Path(n).suffix.lower() != ".bvh":
            what = "a .bvh file per person" if len(names) > 1 else "a .bvh file"
            raise InputError(f"--motion must be one of {', '.join(MOTIONS)} or {what}, got {n!r}")
    if len(names) == 1:
        joints, persons = from_bvh(Path(names[0]), people, num_frames, fps, placement, speed, start)
        return Motion(Path(names[0]).stem + _speed_tag(speed), joints @ q.T, None, persons, float(fps), up)
    if len(names) != people:
        raise InputError(f"--motion gives {len(names)} BVH files for --people {people}: give one file for "
                         f"everybody or one per person")
    joints, persons = from_bvh_takes([Path(n) for n in names], num_frames, fps, placement, speed=speed, start=start)
    return Motion("+".join(Path(n).stem for n in names) + _speed_tag(speed), joints @ q.T, None, persons, float(fps),
                  up)


def _speed_tag(speed: float) -> str:
    """``""`` at normal speed, else ``" x1.5"`` (appended to the take's name)."""
    return "" if speed == 1.0 else f" x{speed:g}"
