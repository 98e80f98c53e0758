"""Showing one frame: a contact sheet of every view with the truth and the tracked model.

What ``stratapose show`` (and the demo) call. The tracked model is drawn with each person's
body model as ``OUT/run.json`` names it (``bodies.<id>.body_model``, its
``[body_model.<name>]`` settings from the run's config), made through the plugin registry; a
run.json of format 1 (or none) means paper-22.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError

__all__ = ["find_frame_object", "run_body_models", "check_poses", "frame_sheet", "write_frame_sheet", "FrameSheet"]

#: The body model of a run whose run.json does not name one (format 1).
DEFAULT_BODY_MODEL = "paper-22"


def find_frame_object(path: Path, frame: int) -> tuple[dict | None, int]:
    """The frame object for ``frame`` in a jsonl file and its line number (``None, 0`` if absent)."""
    try:
        with open(path, encoding="utf-8") as fh:
            for lineno, line in enumerate(fh, 1):
                if not line.strip():
                    continue
                try:
                    obj = json.loads(line)
                except json.JSONDecodeError as exc:
                    if line.endswith("\n"):
                        raise InputError(f"{path}:{lineno}: not valid JSON: {exc}") from None
                    break  # a trailing incomplete line (a run in progress)
                if isinstance(obj, dict) and obj.get("frame") == frame:
                    return obj, lineno
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    return None, 0


def run_body_models(poses_path: Path, persons: dict) -> dict:
    """Per person id, the body model a run tracked with (``run.json`` beside ``poses_path``).

    Parameters
    ----------
    poses_path : the run's ``poses.jsonl``.
    persons : id -> Person of the scene.

    Returns
    -------
    id -> body model made by the registry's factory (paper-22 when run.json is absent, of
    format 1, or does not name the person's model), with the dimensions run.json recorded
    (the person files' when it records none).
    """
    import json

    from stratapose.plugin.registry import load_registry

    run_path = poses_path.parent / "run.json"
    record: dict = {}
    if run_path.is_file():
        try:
            record = json.loads(run_path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise InputError(f"{run_path}: not valid JSON: {exc}") from None
    bodies = record.get("bodies") if isinstance(record.get("bodies"), dict) else {}
    config = record.get("config") if isinstance(record.get("config"), dict) else {}
    registry = load_registry()
    out = {}
    for pid, person in persons.items():
        entry = bodies.get(pid) if isinstance(bodies.get(pid), dict) else {}
        name = entry.get("body_model", DEFAULT_BODY_MODEL)
        settings = dict(config.get("body_model", {}).get(name, {}))
        out[pid] = registry.body_model(name).factory(_tracked_person(entry, person, f"{run_path}: bodies.{pid}"),
                                                     settings)
    return out


def _tracked_person(entry: dict, person, where: str):
    """The Person with the dimensions ``run.json`` recorded for it (the ones tracked with), so
    that pictures never depend on a person file edited later; ``person`` (the scene's) when
    the record has none (an older run.json)."""
    import math

    from stratapose.body.person import Person

    lengths, radii, height = entry.get("lengths"), entry.get("radii"), entry.get("height")
    if not (isinstance(lengths, dict) and isinstance(radii, dict) and isinstance(height, (int, float))):
        return person

    def finite(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if not all(finite(v) for v in lengths.values()) or not all(
            isinstance(r, list) and r and all(finite(v) for v in r) for r in radii.values()):
        raise InputError(f"{where}: lengths and radii must be finite numbers")
    try:
        return Person(id=person.id, height=float(height), lengths={k: float(v) for k, v in lengths.items()},
                      radii={k: tuple(float(v) for v in r) for k, r in radii.items()})
    except (TypeError, ValueError, KeyError) as exc:
        raise InputError(f"{where}: not a body's dimensions: {exc}") from None


def check_poses(obj: dict, where: str, people: dict) -> None:
    """Each person of a poses line needs a known id, the body model's number of finite
    ``params`` and ``lost`` names of its parts (``people``: id -> body model, or Person for
    paper-22)."""
    from stratapose.body.layout import PAPER22_LAYOUT

    entries = obj.get("people")
    if not isinstance(entries, dict):
        raise InputError(f"{where}: expected a \"people\" object, got {type(entries).__name__}")
    for pid, entry in entries.items():
        if pid not in people:
            raise InputError(f"{where}: person {pid!r} is not in the scene (people: {', '.join(people)})")
        if isinstance(entry, dict) and entry.get("absent") is True:
            continue  # reported absent: nothing to draw
        layout = getattr(people[pid], "layout", PAPER22_LAYOUT)
        n_params, parts = layout.n_params, list(layout.parts)
        params = entry.get("params") if isinstance(entry, dict) else None
        if (
            not isinstance(params, list)
            or len(params) != n_params
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in params)
        ):
            raise InputError(f"{where}: person {pid!r}: \"params\" must be {n_params} finite numbers ({layout.name}), "
                             f"got {params!r}")
        lost = entry.get("lost", [])
        if not isinstance(lost, list) or any(p not in parts for p in lost):
            raise InputError(f"{where}: person {pid!r}: \"lost\" must be a list of part names {parts}, got {lost!r}")


@dataclass(frozen=True)
class FrameSheet:
    """A contact sheet and what it shows: ``image`` (H, W, 3) uint8 BGR, ``frame``, ``views``,
    ``truth`` (False when no truth exists for the frame: no skeleton drawn) and ``sheet``
    (the :class:`~stratapose.evaluation.sheet.Sheet`: where each view is)."""

    image: np.ndarray
    frame: int
    views: int
    truth: bool
    sheet: object = None


def frame_sheet(scene, frame: int | None = None, poses: str | Path | None = None, max_width: int = 2000,
                crop: bool = True) -> FrameSheet:
    """The contact sheet of one frame of a loaded scene.

    Parameters
    ----------
    scene : Scene
    frame : scene frame number (default the init frame).
    poses : a run's ``poses.jsonl`` to overlay (its ``run.json`` names the body models).
    max_width : the sheet's width limit in pixels (>= 64).
    crop : each view cropped to the people drawn (False: whole views).
    """
    from stratapose.evaluation.sheet import compose_sheet
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.sources import frame_ranges

    frame = scene.init_frame if frame is None else frame
    if frame not in scene.frames:
        raise InputError(
            f"--frame {frame}: not a frame of the scene {scene.folder} (frames {frame_ranges(scene.frames)})"
        )
    if max_width < 64:
        raise InputError(f"--max-width must be at least 64 pixels, got {max_width}")
    truth = None
    if scene.groundtruth_path is not None:
        truth, _ = find_frame_object(scene.groundtruth_path, frame)
    if truth is None and scene.init_frame == frame:
        truth = scene.init
    tracked = None
    persons = {p.id: p.person for p in scene.people}
    if poses is not None:
        path = Path(poses)
        if not path.is_file():
            raise InputError(f"--poses {path}: file not found")
        tracked, lineno = find_frame_object(path, frame)
        if tracked is None:
            raise InputError(f"{path}: no line for frame {frame}")
        persons = run_body_models(path, persons)
        check_poses(tracked, f"{path}:{lineno}", persons)
    with FrameReader(scene) as reader:
        images = reader.read(frame)
    sheet = compose_sheet(images, list(scene.rig), truth=truth, poses=tracked, persons=persons,
                          title=f"{scene.name} frame {frame}", max_width=max_width, crop=crop)
    return FrameSheet(sheet.image, frame, len(images), truth is not None, sheet)


def write_frame_sheet(scene, output: str | Path, frame: int | None = None, poses: str | Path | None = None,
                      max_width: int = 2000, crop: bool = True) -> FrameSheet:
    """:func:`frame_sheet` written to ``output`` (.png or .jpg)."""
    out = Path(output)
    if out.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        hint = " (for a video of the take: stratapose render OUT SCENE -o FILE)" if out.suffix.lower() in (
            ".mp4", ".mkv", ".mov", ".avi") else ""
        raise InputError(f"-o {out}: the sheet is written as .png or .jpg, got {out.suffix or 'no suffix'!r}{hint}")
    sheet = frame_sheet(scene, frame, poses, max_width, crop)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), sheet.image):
        raise InputError(f"-o {out}: could not write the image")
    return sheet
