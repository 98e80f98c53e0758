"""A tracker run read for export: ``OUT/poses.jsonl`` and ``OUT/run.json`` as arrays.

The body dimensions are those the tracker used, recorded in ``run.json`` (``bodies``: per
person the body model, its parameter names and parts, the height, lengths and radii), so an
export never depends on a person file edited after tracking. The scene's frame rate and up
axis come from ``run.json`` too (``scene_fps``, ``scene_up``). A ``run.json`` written before
these keys existed falls back to the scene folder: ``--scene SCENE`` (or the scene path
``run.json`` names, for the frame rate and up axis only), with a warning for the person
files, which may have changed since the run.

A person the tracker reports absent in a frame (``"absent": true``, no joints or params)
has NaN joints and params and ``absent`` True there; a frame missing from the file (between
two present lines) is absent for everyone.
"""

from __future__ import annotations

import json
import logging
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.body.layout import JOINTS
from stratapose.body.person import Person
from stratapose.errors import InputError, PersonFileError
from stratapose.scene.frame_objects import jsonl_lines

log = logging.getLogger("stratapose.export")

__all__ = ["PersonTrack", "Take", "load_take", "parse_frame_range", "UP_AXES"]

UP_AXES = ("+x", "-x", "+y", "-y", "+z", "-z")
POSES = "poses.jsonl"
RUN = "run.json"


@dataclass
class PersonTrack:
    """One person's tracks over the exported frames.

    Attributes
    ----------
    id : the person id.
    body_model : the body model's name (``paper-22``, ``neck-25``, ...).
    param_names : (P,) the body model's parameter names.
    parts : the body model's parts, in part order.
    person : the lengths and radii tracked with.
    joints : (F, 15, 3) world joints in metres (the conventions' 15, in order), NaN where absent.
    params : (F, P) the body model's parameters, NaN where absent.
    confidence : (F, parts) best fitness per part, NaN where absent.
    lost : (F, parts) bool, parts the tracker flagged lost.
    absent : (F,) bool, frames without an estimate of this person.
    """

    id: str
    body_model: str
    param_names: tuple[str, ...]
    parts: tuple[str, ...]
    person: Person
    joints: np.ndarray
    params: np.ndarray
    confidence: np.ndarray
    lost: np.ndarray
    absent: np.ndarray


@dataclass
class Take:
    """A tracker run ready for export.

    Attributes
    ----------
    out : the tracker output folder.
    frames : (F,) int scene frame numbers, contiguous.
    fps : the scene's frame rate.
    up : the scene's world up axis (``+x`` ... ``-z``).
    people : the exported people, in the run's order.
    dims_source : where the body dimensions came from (``run.json`` or a person file path).
    """

    out: Path
    frames: np.ndarray
    fps: float
    up: str
    people: list[PersonTrack]
    dims_source: str


def _read_json_object(path: Path) -> dict:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: missing: the tracker writes it at the start of a run (stratapose track SCENE "
                         f"-o {path.parent})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: line {exc.lineno}: invalid JSON: {exc.msg}") from None
    if not isinstance(obj, dict):
        raise InputError(f"{path}: expected a JSON object, got {type(obj).__name__}")
    return obj


def _scene_toml(folder: Path) -> tuple[dict, Path]:
    path = folder / "scene.toml"
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), path
    except FileNotFoundError:
        raise InputError(f"--scene {folder}: {path} is missing (a scene folder has scene.toml)") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None


def _fps_up(run: dict, run_path: Path, scene: Path | None) -> tuple[float, str]:
    """The scene's frame rate and up axis: run.json's, else the scene folder's."""
    fps, up = run.get("scene_fps"), run.get("scene_up")
    if fps is None or up is None:
        folder = scene if scene is not None else (Path(run["scene"]) if isinstance(run.get("scene"), str) else None)
        if folder is None or not (folder / "scene.toml").is_file():
            raise InputError(f"{run_path}: records no scene_fps / scene_up (written by an older stratapose) and the "
                             f"scene folder it names is not there; pass --scene SCENE")
        cfg, where = _scene_toml(folder)
        fps, up = cfg.get("fps"), cfg.get("up")
        run_path = where
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise InputError(f"{run_path}: fps: expected a positive number, got {fps!r}")
    if up not in UP_AXES:
        raise InputError(f"{run_path}: up: expected one of {' '.join(UP_AXES)}, got {up!r}")
    return float(fps), str(up)


def _bodies(run: dict, run_path: Path, ids: list[str], scene: Path | None) -> tuple[dict[str, dict], str]:
    """Per person: body_model, params, parts, person (a :class:`Person`)."""
    bodies = run.get("bodies")
    out: dict[str, dict] = {}
    if isinstance(bodies, dict):
        for pid in ids:
            rec = bodies.get(pid)
            where = f"{run_path}: bodies.{pid}"
            if not isinstance(rec, dict):
                raise InputError(f"{where}: missing (every person of the run has a body record)")
            for key in ("body_model", "params", "parts", "height", "lengths", "radii"):
                if key not in rec:
                    raise InputError(f"{where}.{key}: missing")
            try:
                person = Person(id=pid, height=rec["height"], lengths=rec["lengths"], radii=rec["radii"])
            except (PersonFileError, TypeError, AttributeError) as exc:
                raise InputError(f"{where}: bad dimensions: {exc}") from None
            out[pid] = {"body_model": str(rec["body_model"]), "params": tuple(rec["params"]),
                        "parts": tuple(rec["parts"]), "person": person}
        return out, str(run_path)
    if scene is None:
        raise InputError(f"{run_path}: records no body dimensions (bodies: written by an older stratapose); pass "
                         f"--scene SCENE to take them from the scene's person files as they are now")
    cfg, where = _scene_toml(scene)
    entries = {e.get("id"): e.get("model") for e in cfg.get("people", []) if isinstance(e, dict)}
    model = str((run.get("config") or {}).get("tracker", {}).get("body_model", "paper-22"))
    if model != "paper-22":
        raise InputError(f"{run_path}: body model {model!r} without recorded parameter names; re-track the take")
    from stratapose.body.layout import PAPER22_LAYOUT

    sources = []
    for pid in ids:
        if not isinstance(entries.get(pid), str):
            raise InputError(f"{where}: people: no person {pid!r} (the run tracked {', '.join(ids)})")
        path = Path(entries[pid]) if Path(entries[pid]).is_absolute() else scene / entries[pid]
        person = Person.load(path)
        sources.append(str(path))
        out[pid] = {"body_model": model, "params": tuple(PAPER22_LAYOUT.param_names),
                    "parts": tuple(PAPER22_LAYOUT.parts), "person": person}
    log.warning("%s records no body dimensions: using the person files %s as they are now (they may differ from "
                "those tracked with)", run_path, ", ".join(sources))
    return out, ", ".join(sources)


def _read_poses(path: Path, ids: list[str]) -> dict[int, dict]:
    """Frame -> people object of each complete line; a trailing incomplete line is skipped."""
    if not path.is_file():
        raise InputError(f"{path}: missing: not a tracker output folder (stratapose track SCENE -o "
                         f"{path.parent} writes it)")
    lines, cut = jsonl_lines(path)
    if cut:
        log.warning("%s: the last line is incomplete (an interrupted run); skipped", path)
    out: dict[int, dict] = {}
    for no, obj in lines:
        frame = obj.get("frame") if isinstance(obj, dict) else None
        if not isinstance(frame, int) or isinstance(frame, bool) or not isinstance(obj.get("people"), dict):
            raise InputError(f"{path}: line {no}: expected a frame object {{\"frame\": k, \"people\": {{...}}}}")
        if frame in out:
            raise InputError(f"{path}: line {no}: frame {frame} given twice")
        for pid in obj["people"]:
            if pid not in ids:
                raise InputError(f"{path}: line {no}: people.{pid}: not a person of the run ({', '.join(ids)})")
        out[frame] = obj["people"]
    if not out:
        raise InputError(f"{path}: no frames (the run tracked nothing yet)")
    return out


def _vector(value: Any, n: int, where: str) -> list[float]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise InputError(f"{where}: expected {n} numbers, got {value!r}")
    return value


def _fill(track: PersonTrack, k: int, entry: Any, where: str) -> None:
    if not isinstance(entry, dict):
        raise InputError(f"{where}: expected an object")
    if entry.get("absent") is True:
        track.absent[k] = True
        return
    joints = entry.get("joints")
    if not isinstance(joints, dict):
        raise InputError(f"{where}.joints: missing (a person not reported absent has joints)")
    for j, name in enumerate(JOINTS):
        track.joints[k, j] = _vector(joints.get(name), 3, f"{where}.joints.{name}")
    if "params" in entry:
        track.params[k] = _vector(entry["params"], len(track.param_names), f"{where}.params")
    conf = entry.get("confidence", {})
    if isinstance(conf, dict):
        for p, part in enumerate(track.parts):
            v = conf.get(part)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                track.confidence[k, p] = v
    lost = entry.get("lost", [])
    if not isinstance(lost, list):
        raise InputError(f"{where}.lost: expected a list of part names, got {lost!r}")
    for part in lost:
        if part not in track.parts:
            raise InputError(f"{where}.lost: {part!r} is not a part of {track.body_model} ({', '.join(track.parts)})")
        track.lost[k, track.parts.index(part)] = True


def parse_frame_range(text: str | None, first: int, last: int) -> tuple[int, int]:
    """``--frames A:B`` (inclusive scene frame numbers within the run's ``first..last``)."""
    if text is None:
        return first, last
    try:
        a, b = (int(x) for x in str(text).split(":"))
    except ValueError:
        raise InputError(f"--frames must be A:B (inclusive frame numbers), got {text!r}") from None
    if not (first <= a <= b <= last):
        raise InputError(f"--frames {text}: need {first} <= A <= B <= {last} (the frames of the run)")
    return a, b


def load_take(out: str | Path, *, scene: str | Path | None = None, person: str | None = None,
              frames: str | None = None) -> Take:
    """Read a tracker output folder for export.

    Parameters
    ----------
    out : the folder holding ``poses.jsonl`` and ``run.json``.
    scene : a scene folder, read only when ``run.json`` lacks the body dimensions or the
        scene's frame rate and up axis (older runs).
    person : export only this person (default: everyone, in the run's order).
    frames : ``"A:B"``, inclusive scene frames (default: every frame of the run).

    Raises
    ------
    InputError
        Missing or malformed files, an unknown person, a bad frame range.
    """
    out = Path(out)
    if not out.is_dir():
        raise InputError(f"{out}: not a folder (the tracker output folder: stratapose track SCENE -o OUT)")
    run_path, poses_path = out / RUN, out / POSES
    if not poses_path.is_file():
        raise InputError(f"{poses_path}: missing: not a tracker output folder (stratapose track SCENE -o {out} "
                         f"writes it)")
    run = _read_json_object(run_path)
    ids = run.get("people")
    if not isinstance(ids, list) or not ids or not all(isinstance(i, str) for i in ids):
        raise InputError(f"{run_path}: people: expected the list of person ids, got {ids!r}")
    if person is not None and person not in ids:
        raise InputError(f"--person {person}: not a person of the run (people: {', '.join(ids)})")
    scene_path = Path(scene) if scene is not None else None
    fps, up = _fps_up(run, run_path, scene_path)
    wanted = ids if person is None else [person]
    bodies, source = _bodies(run, run_path, wanted, scene_path)
    lines = _read_poses(poses_path, ids)
    a, b = parse_frame_range(frames, min(lines), max(lines))
    frame_numbers = np.arange(a, b + 1)
    F = len(frame_numbers)
    tracks = []
    for pid in wanted:
        body = bodies[pid]
        P, n_parts = len(body["params"]), len(body["parts"])
        track = PersonTrack(pid, body["body_model"], body["params"], body["parts"], body["person"],
                            np.full((F, len(JOINTS), 3), np.nan), np.full((F, P), np.nan),
                            np.full((F, n_parts), np.nan), np.zeros((F, n_parts), bool), np.zeros(F, bool))
        for k, f in enumerate(frame_numbers):
            people = lines.get(int(f))
            if people is None or pid not in people:
                track.absent[k] = True
                continue
            _fill(track, k, people[pid], f"{poses_path}: frame {f}: people.{pid}")
        tracks.append(track)
    return Take(out, frame_numbers, fps, up, tracks, source)
