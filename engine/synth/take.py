"""One synthetic take as a library call (``stratapose synth`` runs :func:`synthesise`)."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from stratapose.errors import InputError
from stratapose.synth.names import MAX_PEOPLE, MOTIONS, split_motion
from stratapose.synth.placement import parse_placement
from stratapose.synth.writer import SceneSummary

__all__ = ["synthesise", "check_take", "Take"]


@dataclass(frozen=True)
class Take:
    """What :func:`synthesise` wrote: the scene summary, the motion's name, seconds spent."""

    summary: SceneSummary
    name: str
    seconds: float


def check_take(people: int, motion: str | Sequence[str], model_error: tuple[float, float, float] | None = None,
               placement: str | None = None, write_init: bool = True, height_only: bool = False,
               speed: float = 1.0, start_frame: int = 0) -> tuple[str, ...]:
    """Refuse a take that cannot be made, naming the flag; returns the motions (one, or one per person).

    Raises
    ------
    InputError
        ``--people`` outside 1..4; ``--motion`` not walk/wave/bump/BVH, a missing BVH file, a list
        of BVH files whose count is not ``--people``, bump without two people; ``--placement``
        with a procedural motion or unreadable; ``--height-only`` with ``--model-error`` (both
        write the person files); ``--no-init`` with a ``--model-error`` whose J (noise on
        init.json) is not 0; ``--speed`` not a positive number, or with a procedural motion;
        ``--start-frame`` negative, or with a procedural motion.
    """
    if isinstance(people, bool) or int(people) != people or not 1 <= people <= MAX_PEOPLE:
        raise InputError(f"--people must be 1 to {MAX_PEOPLE}, got {people}")
    motions = split_motion(motion) if not isinstance(motion, Path) else (str(motion),)
    procedural = len(motions) == 1 and motions[0] in MOTIONS
    if not procedural:
        for m in motions:
            path = Path(m)
            if path.suffix.lower() != ".bvh":
                what = "a .bvh file" if len(motions) == 1 else "one .bvh file per person, separated by commas"
                raise InputError(f"--motion must be one of {', '.join(MOTIONS)} or {what}, got {m!r}")
            if not path.is_file():
                raise InputError(f"--motion {m}: BVH file not found")
        if len(motions) > 1 and len(motions) != people:
            raise InputError(f"--motion gives {len(motions)} BVH files for --people {people}: give one for "
                             f"everybody or one per person")
    if motions == ("bump",) and people != 2:
        raise InputError(f"--motion bump needs two people (--people 2), got --people {people}")
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not (np.isfinite(speed) and speed > 0):
        raise InputError(f"--speed must be a positive number (1.5 plays the take 1.5 times faster), got {speed!r}")
    if procedural and speed != 1.0:
        raise InputError(f"--speed applies to BVH takes; {motions[0]} has its own pace")
    if isinstance(start_frame, bool) or int(start_frame) != start_frame or start_frame < 0:
        raise InputError(f"--start-frame must be a non-negative whole number of frames, got {start_frame!r}")
    if procedural and start_frame != 0:
        raise InputError(f"--start-frame applies to BVH takes; {motions[0]} starts where it starts")
    if placement is not None:
        if procedural:
            raise InputError(f"--placement applies to BVH takes; {motions[0]} has its own layout")
        parse_placement(placement, people)
    if model_error is not None and height_only:
        raise InputError("--height-only and --model-error both write the person files (the height alone, or "
                         "the true model scaled); give one of them")
    if model_error is not None and not write_init and model_error[2] != 0:
        raise InputError(f"--model-error J = {model_error[2]} is noise on init.json, which --no-init does not "
                         f"write; give J = 0 (e.g. {model_error[0]},{model_error[1]},0)")
    return motions


def synthesise(out: str | Path, *, people: int = 1, cameras: int = 5, num_frames: int = 50, fps: float = 25.0,
               motion: str | Sequence[str] = "walk", seed: int = 0, size: tuple[int, int] = (640, 480),
               model_error: tuple[float, float, float] | None = None, force: bool = False,
               progress: bool = False, placement: str | None = None, write_init: bool = True,
               height_only: bool = False, speed: float = 1.0, start_frame: int = 0) -> Take:
    """Render a synthetic studio take into the scene folder ``out``.

    Parameters are those of ``stratapose synth`` (its flags check them, and so does
    :func:`check_take` here): ``people`` 1 to 4 (alice, bob, carol, dave); ``motion`` is
    ``walk``, ``wave``, ``bump``, a BVH path, or one BVH path per person (a sequence or a
    comma-separated string); ``placement`` lays out a BVH take's people (``ring``,
    ``ring:R`` or ``X:Y[:DEG],...``, see :mod:`stratapose.synth.placement`); ``model_error``
    (L, R, J) writes a mismatched tracking model over the true images; ``write_init=False``
    (``--no-init``) writes no init.json; ``height_only`` (``--height-only``) writes person
    files holding only the height; ``speed`` (``--speed``) plays a BVH take that many times
    faster (joint positions interpolated linearly in time, see
    :func:`stratapose.synth.retarget.bvh_motion`); ``start_frame`` (``--start-frame``) skips
    that many frames (at ``fps``, after ``speed``) of a BVH take, which is placed as if it
    began there.
    """
    from stratapose.synth.motions import make_motion
    from stratapose.synth.studio import WALL_RADIUS, camera_ring
    from stratapose.synth.writer import PERSON_IDS, prepare_folder, write_scene

    motions = check_take(people, motion, model_error, placement, write_init, height_only, speed, start_frame)
    out = Path(out)
    prepare_folder(out, force)  # refuse early, before any work
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    rig = camera_ring(cameras, size=size, rng=rng)
    take = make_motion(motions if len(motions) > 1 else motions[0], people, num_frames, fps, rng, up="+z",
                       placement=placement, speed=float(speed), start=int(start_frame))
    persons = [p if p.id == pid else _renamed(p, pid) for p, pid in zip(take.persons, PERSON_IDS)]
    name = take.name
    bar = _progress_bar if progress and sys.stdout.isatty() else None

    summary = write_scene(out, rig, take.joints, persons, float(take.fps), rng, name=name, force=True, progress=bar,
                          write_init=write_init, height_only=height_only, wall_radius=WALL_RADIUS)
    if model_error is not None:
        write_model_error(out, persons, take.joints[0], 0, model_error, np.random.default_rng([seed, 1]),
                          write_init=write_init)
        name += (f" (tracking model off by lengths {model_error[0]:+.0%}, radii {model_error[1]:+.0%}, "
                 f"init joints {model_error[2]} m)")
    return Take(summary, name, time.perf_counter() - start)


def _progress_bar(frames):
    from tqdm import tqdm

    return tqdm(frames, desc="rendering", unit="frame", file=sys.stdout)


def write_model_error(out: Path, persons, init_joints: np.ndarray, init_frame: int, error: tuple[float, float, float],
                      rng: np.random.Generator, write_init: bool = True) -> None:
    """Overwrite the scene's people files and (``write_init``) init.json with the mismatched
    model (--model-error); ``init_joints`` (P, 15, 3)."""
    import json

    from stratapose.synth.writer import frame_object

    L, R, J = error
    for person in persons:
        person.scaled(1.0 + L, 1.0 + R).save(out / "people" / f"{person.id}.toml")
    if not write_init:
        return
    noisy = np.asarray(init_joints, float) + rng.normal(0.0, J, np.shape(init_joints))
    obj = frame_object(init_frame, [p.id for p in persons], noisy)
    (out / "init.json").write_text(json.dumps(obj, indent=1) + "\n", encoding="utf-8")


def _renamed(person, pid: str):
    """The same body model under the scene's person id."""
    from stratapose.body.person import Person

    return Person(id=pid, height=person.height, lengths=dict(person.lengths), radii=dict(person.radii))
