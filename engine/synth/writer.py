"""Writing a synthetic take as a scene folder in the conventions' format.

Layout written under ``OUT``::

    scene.toml                      format_version 1, name, fps, up "+z", anipose calibration,
                                    [segmentation] method "chroma", [[people]]
    calibration.toml                write_anipose(rig)
    people/<id>.toml                Person.to_toml() (height_only: format_version, id, height)
    images/<camera>/<frame:06d>.jpg JPEG quality 95, BGR
    masks/<camera>/<frame:06d>.png  8-bit labels: 0 background, 1..P people in order
    init.json                       the first frame object (all 15 joints of every person);
                                    not written with write_init=False
    groundtruth.jsonl               one frame object per line

Frames are rendered and written one at a time; only the joints of the take
(a few kilobytes a frame) are held in memory. Frame numbers start at 0.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import cv2
import numpy as np

from stratapose.cameras.calibration.anipose import write_anipose
from stratapose.cameras.rig import CameraRig
from stratapose.errors import InputError
from stratapose.body.layout import JOINTS
from stratapose.body.models.neck25 import Neck25
from stratapose.body.person import FORMAT_VERSION, Person
from stratapose.synth.render import Body, Renderer, clothing_for

#: Person ids handed out in order.
PERSON_IDS = ("alice", "bob", "carol", "dave", "erin", "frank")
JPEG_QUALITY = 95
#: What the writer owns in OUT (removed first with ``force``).
_OWNED_FILES = ("scene.toml", "calibration.toml", "init.json", "groundtruth.jsonl")
_OWNED_DIRS = ("people", "images", "masks")


@dataclass(frozen=True)
class SceneSummary:
    """What :func:`write_scene` wrote: the folder, camera names, person ids, frame count."""

    folder: Path
    cameras: tuple[str, ...]
    people: tuple[str, ...]
    num_frames: int


def frame_object(frame: int, ids: Sequence[str], joints: np.ndarray) -> dict:
    """The conventions' frame object for one frame.

    Parameters
    ----------
    frame : int
        Scene frame number.
    ids : sequence of P str
        Person ids, in ``[[people]]`` order.
    joints : (P, 15, 3)
        World joints (metres) in ``layout.JOINTS`` order.

    Returns
    -------
    dict
        ``{"frame": frame, "people": {id: {"joints": {name: [x, y, z]}}}}``.
    """
    people = {}
    for pid, j in zip(ids, np.asarray(joints, float)):
        people[pid] = {"joints": {name: [float(x) for x in j[k]] for k, name in enumerate(JOINTS)}}
    return {"frame": int(frame), "people": people}


def scene_toml(name: str, fps: float, ids: Sequence[str]) -> str:
    """Text of ``scene.toml`` for a synthetic take (blue screen, chroma keyed)."""
    lines = [
        "format_version = 1",
        f"name = {json.dumps(name)}",
        f"fps = {float(fps)!r}",
        'up = "+z"',
        'calibration = "calibration.toml"',
        'calibration_format = "anipose"',
        "",
        "[segmentation]",
        'method = "chroma"',
        'screen = "blue"',
    ]
    for pid in ids:
        lines += ["", "[[people]]", f"id = {json.dumps(pid)}", f"model = {json.dumps(f'people/{pid}.toml')}"]
    return "\n".join(lines) + "\n"


def height_only_toml(person: Person) -> str:
    """A person file with only ``format_version``, ``id`` and ``height`` (the stature of
    ``person``): it loads as ``Person.from_height(person.id, person.height)``."""
    return f"format_version = {FORMAT_VERSION}\nid = {json.dumps(person.id)}\nheight = {float(person.height)!r}\n"


def prepare_folder(out: Path, force: bool) -> None:
    """Create ``out``; refuse a non-empty folder unless ``force``.

    With ``force`` only what the writer itself writes (``scene.toml``,
    ``calibration.toml``, ``init.json``, ``groundtruth.jsonl``, ``people/``,
    ``images/``, ``masks/``) is removed first, so no stale frame survives.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder; give a new or empty folder for the scene")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise InputError(f"{out}: folder is not empty; use --force to overwrite the scene in it")
        for name in _OWNED_FILES:
            (out / name).unlink(missing_ok=True)
        for name in _OWNED_DIRS:
            if (out / name).is_dir():
                shutil.rmtree(out / name)
    out.mkdir(parents=True, exist_ok=True)


def _write_image(path: Path, image: np.ndarray, params: list[int]) -> None:
    if not cv2.imwrite(str(path), image, params):
        raise OSError(f"{path}: could not write image")


def write_scene(
    out: str | Path,
    rig: CameraRig,
    joints: np.ndarray,
    persons: Sequence[Person],
    fps: float,
    rng: np.random.Generator,
    name: str = "synth",
    force: bool = False,
    progress: Callable[[range], Iterable[int]] | None = None,
    write_init: bool = True,
    height_only: bool = False,
    wall_radius: float | None = None,
) -> SceneSummary:
    """Render a take with every camera of ``rig`` and write it as a scene folder.

    Parameters
    ----------
    out : path
        Scene folder; created; must be empty unless ``force``.
    rig : CameraRig
        The studio cameras (written to ``calibration.toml``).
    joints : (F, P, 15, 3)
        World joints of every person at every frame (metres, +z up); the
        ground truth, and what the rendered body follows: ``neck-25``'s segments placed
        on the joints (``Neck25.segment_frames_from_joints``), so the head turns about the
        neck to the head joint while the limbs and torso are paper-22's.
    persons : sequence of P Person
        Body models; their ``id`` names the people (in label order 1..P).
    fps : float
        Frame rate written to ``scene.toml``.
    rng : numpy.random.Generator
        Clothing texture and sensor noise; same seed, byte-identical files.
    name : str
        Scene name.
    force : bool
        Overwrite a non-empty ``out`` (see :func:`prepare_folder`).
    progress : callable, optional
        Wraps the frame loop ``range(F)``, e.g. ``tqdm.tqdm`` for a bar.
    write_init : bool
        Write ``init.json`` (the first frame's true joints); False leaves it to the user.
    height_only : bool
        Person files hold only the height (:func:`height_only_toml`): every length and radius
        then comes from it by the person file's defaults, as a user starts. The images still
        show the true ``persons``.
    wall_radius : float, optional
        The backdrop's radius (m; ``Renderer``): body surface beyond it is hidden. A person
        of whom no camera's mask holds a single pixel in a frame is written to
        ``groundtruth.jsonl`` as ``{"absent": true}`` (no joints) for that frame, as the
        tracker reports a person it cannot see; ``init.json`` needs everyone in view at
        frame 0.

    Returns
    -------
    SceneSummary
    """
    joints = np.asarray(joints, float)
    if joints.ndim != 4 or joints.shape[2:] != (len(JOINTS), 3):
        raise InputError(f"write_scene: joints must have shape (F, P, 15, 3), got {joints.shape}")
    num_frames, num_people = joints.shape[:2]
    if len(persons) != num_people:
        raise InputError(f"write_scene: {num_people} people in the joints but {len(persons)} person models")
    if not 1 <= num_people <= 255:
        raise InputError(f"write_scene: 1..255 people can be labelled, got {num_people}")
    if not np.all(np.isfinite(joints)):
        raise InputError("write_scene: the motion has non-finite joint positions")
    ids = tuple(p.id for p in persons)
    if len(set(ids)) != len(ids):
        raise InputError(f"write_scene: person ids must be unique, got {list(ids)}")
    out = Path(out)
    prepare_folder(out, force)

    (out / "scene.toml").write_text(scene_toml(name, fps, ids), encoding="utf-8")
    write_anipose(rig, out / "calibration.toml")
    (out / "people").mkdir()
    for person in persons:
        text = height_only_toml(person) if height_only else person.to_toml()
        (out / "people" / f"{person.id}.toml").write_text(text, encoding="utf-8")
    for cam in rig:
        (out / "images" / cam.name).mkdir(parents=True)
        (out / "masks" / cam.name).mkdir(parents=True)

    models = [Neck25(p) for p in persons]
    shapes = [m.shapes() for m in models]
    clothing = [clothing_for(i, rng) for i in range(num_people)]
    poses = [m.segment_frames_from_joints(joints[:, i]) for i, m in enumerate(models)]
    renderers = [Renderer(cam, wall_radius=wall_radius) for cam in rig]
    jpeg = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    png = [cv2.IMWRITE_PNG_COMPRESSION, 3]

    with open(out / "groundtruth.jsonl", "w", encoding="utf-8") as truth:
        frames = range(num_frames)
        for f in frames if progress is None else progress(frames):
            bodies = [
                Body(shapes[i], poses[i][0][f], poses[i][1][f], clothing[i], i + 1, 0.5 * persons[i].lengths["torso"])
                for i in range(num_people)
            ]
            seen = np.zeros(num_people + 1, bool)
            for renderer in renderers:
                view = renderer.render(bodies, rng)
                cam = renderer.camera.name
                _write_image(out / "images" / cam / f"{f:06d}.jpg", view.image, jpeg)
                _write_image(out / "masks" / cam / f"{f:06d}.png", view.labels, png)
                seen[np.unique(view.labels)] = True
            obj = frame_object(f, ids, joints[f])
            for i in np.nonzero(~seen[1:])[0]:
                if f == 0 and write_init:
                    raise InputError(f"write_scene: person {ids[i]!r} is seen by no camera in frame 0, which "
                                     f"init.json needs")
                obj["people"][ids[i]] = {"absent": True}
            truth.write(json.dumps(obj) + "\n")
            if f == 0 and write_init:
                (out / "init.json").write_text(json.dumps(obj, indent=1) + "\n", encoding="utf-8")
    return SceneSummary(folder=out, cameras=tuple(rig.names), people=ids, num_frames=num_frames)
