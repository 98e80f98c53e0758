"""One synthetic take as a library call (``stratapose synth`` runs :func:`synthesise`)."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stratapose.synth.names import MOTIONS
from stratapose.synth.writer import SceneSummary

__all__ = ["synthesise", "Take"]


@dataclass(frozen=True)
class Take:
    """What :func:`synthesise` wrote: the scene summary, the motion's name, seconds spent."""

    summary: SceneSummary
    name: str
    seconds: float


def synthesise(out: str | Path, *, people: int = 1, cameras: int = 5, num_frames: int = 50, fps: float = 25.0,
               motion: str = "walk", seed: int = 0, size: tuple[int, int] = (640, 480),
               model_error: tuple[float, float, float] | None = None, force: bool = False,
               progress: bool = False) -> Take:
    """Render a synthetic studio take into the scene folder ``out``.

    Parameters are those of ``stratapose synth`` (its flags check them); ``motion`` is
    ``walk``, ``wave``, ``bump`` or a BVH path; ``model_error`` (L, R, J) writes a mismatched
    tracking model over the true images.
    """
    from stratapose.synth.motions import make_motion
    from stratapose.synth.studio import camera_ring
    from stratapose.synth.writer import PERSON_IDS, prepare_folder, write_scene

    out = Path(out)
    prepare_folder(out, force)  # refuse early, before any work
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    rig = camera_ring(cameras, size=size, rng=rng)
    take = make_motion(motion, people, num_frames, fps, rng, up="+z")
    persons = [p if p.id == pid else _renamed(p, pid) for p, pid in zip(take.persons, PERSON_IDS)]
    name = motion if motion in MOTIONS else Path(motion).stem
    bar = _progress_bar if progress and sys.stdout.isatty() else None

    summary = write_scene(out, rig, take.joints, persons, float(take.fps), rng, name=name, force=True, progress=bar)
    if model_error is not None:
        write_model_error(out, persons, take.joints[0], 0, model_error, np.random.default_rng([seed, 1]))
        name += (f" (tracking model off by lengths {model_error[0]:+.0%}, radii {model_error[1]:+.0%}, "
                 f"init joints {model_error[2]} m)")
    return Take(summary, name, time.perf_counter() - start)


def _progress_bar(frames):
    from tqdm import tqdm

    return tqdm(frames, desc="rendering", unit="frame", file=sys.stdout)


def write_model_error(out: Path, persons, init_joints: np.ndarray, init_frame: int, error: tuple[float, float, float],
                      rng: np.random.Generator) -> None:
    """Overwrite the scene's people files and init.json with the mismatched model (--model-error)."""
    import json

    from stratapose.synth.writer import frame_object

    L, R, J = error
    for person in persons:
        person.scaled(1.0 + L, 1.0 + R).save(out / "people" / f"{person.id}.toml")
    noisy = np.asarray(init_joints, float) + rng.normal(0.0, J, np.shape(init_joints))
    obj = frame_object(init_frame, [p.id for p in persons], noisy)
    (out / "init.json").write_text(json.dumps(obj, indent=1) + "\n", encoding="utf-8")


def _renamed(person, pid: str):
    """The same body model under the scene's person id."""
    from stratapose.body.person import Person

    return Person(id=pid, height=person.height, lengths=dict(person.lengths), radii=dict(person.radii))
