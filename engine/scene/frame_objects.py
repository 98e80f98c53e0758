"""Frame objects: ``init.json``, ``groundtruth.jsonl`` and ``poses.jsonl`` lines.

A frame object is ``{"frame": 12, "people": {"alice": {"joints": {"pelvis": [x, y, z],
...}}}}`` (conventions, Scene folder); a person may carry more keys (a tracker line's
``params``, ``confidence``, ``lost``), and a person not seen in a frame is ``{"absent": true}``
without joints (the tracker's report, and synth's truth for a person outside every view). Checks collect every problem with its path
(file, line, key); ``groundtruth.jsonl``: blank lines are skipped and two lines for
one frame are a problem.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.errors import InputError, SceneError
from stratapose.body.layout import JOINTS

__all__ = ["check_frame_object", "joints_array", "read_frame_objects", "jsonl_lines"]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_frame_object(obj: Any, where: str, people: Sequence[str] | None = None,
                       complete: bool = False) -> list[str]:
    """Problems of one frame object ``{"frame": k, "people": {id: {"joints": {name: [x, y, z]}}}}``.

    Parameters
    ----------
    obj : the parsed JSON value.
    where : prefix of every message (file, and line number for jsonl).
    people : the scene's person ids (None: any id).
    complete : every person of ``people`` with all 15 joints (``init.json``);
        otherwise a joint or person may be missing and a joint may be null.
    """
    if not isinstance(obj, dict):
        return [f"{where}: expected a frame object {{\"frame\": ..., \"people\": ...}}, got {type(obj).__name__}"]
    problems = []
    frame = obj.get("frame")
    if not isinstance(frame, int) or isinstance(frame, bool):
        problems.append(f"{where}: frame: expected an integer frame number, got {frame!r}")
    persons = obj.get("people")
    if not isinstance(persons, dict):
        return problems + [f"{where}: people: expected an object person id -> {{\"joints\": ...}}, got {persons!r}"]
    if people is not None:
        for pid in persons:
            if pid not in people:
                problems.append(f"{where}: people.{pid}: not a person of the scene ({', '.join(people)})")
        if complete:
            for pid in people:
                if pid not in persons:
                    problems.append(f"{where}: people.{pid}: missing (every person needs all 15 joints)")
    for pid, entry in persons.items():
        key = f"{where}: people.{pid}"
        if isinstance(entry, dict) and entry.get("absent") is True and "joints" not in entry:
            if complete:  # a person reported absent (conventions): no joints in this frame
                problems.append(f"{key}: absent (every person needs all 15 joints here)")
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get("joints"), dict):
            problems.append(f"{key}: expected {{\"joints\": {{name: [x, y, z], ...}}}}")
            continue
        joints = entry["joints"]
        for name in joints:
            if name not in JOINTS:
                problems.append(f"{key}.joints.{name}: unknown joint (joints: {', '.join(JOINTS)})")
        for name in JOINTS:
            value = joints.get(name)
            if value is None:
                if complete:
                    problems.append(f"{key}.joints.{name}: missing" if name not in joints
                                    else f"{key}.joints.{name}: null (init.json needs every joint)")
                continue
            if (not isinstance(value, list) or len(value) != 3 or not all(_is_number(v) for v in value)):
                problems.append(f"{key}.joints.{name}: expected [x, y, z] (3 numbers), got {value!r}")
            elif not all(math.isfinite(v) for v in value):
                problems.append(f"{key}.joints.{name}: non-finite value {value!r}")
    return problems


def joints_array(obj: Mapping[str, Any], person_id: str) -> np.ndarray:
    """(15, 3) float64 joints of ``person_id`` in a frame object, NaN where missing or null."""
    out = np.full((len(JOINTS), 3), np.nan)
    joints = obj.get("people", {}).get(person_id, {}).get("joints", {})
    for i, name in enumerate(JOINTS):
        v = joints.get(name)
        if v is not None:
            out[i] = v
    return out


def _read_json(path: Path, problems: list[str]) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        problems.append(f"{path}: line {exc.lineno}: invalid JSON: {exc.msg}")
    except (OSError, UnicodeDecodeError) as exc:
        problems.append(f"{path}: cannot read: {exc}")
    return None


def _frame_objects(path: Path, people: Sequence[str] | None, problems: list[str]) -> list[dict]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        problems.append(f"{path}: cannot read: {exc}")
        return []
    out, seen = [], {}
    for no, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        where = f"{path}: line {no}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            problems.append(f"{where}: invalid JSON: {exc.msg} (column {exc.colno})")
            continue
        found = check_frame_object(obj, where, people, complete=False)
        problems.extend(found)
        if found:
            continue
        if obj["frame"] in seen:
            problems.append(f"{where}: frame {obj['frame']} already given on line {seen[obj['frame']]}")
            continue
        seen[obj["frame"]] = no
        out.append(obj)
    return out


def read_frame_objects(path: str | Path, people: Sequence[str] | None = None) -> list[dict]:
    """Read a jsonl file of frame objects (``groundtruth.jsonl``, ``poses.jsonl``).

    Joints may be missing or null. Raises :class:`SceneError` listing every bad
    line (file and line number).
    """
    problems: list[str] = []
    out = _frame_objects(Path(path), people, problems)
    if problems:
        raise SceneError(problems)
    return out


def jsonl_lines(path: str | Path) -> tuple[list[tuple[int, Any]], bool]:
    """Every non-blank line of a jsonl file (``poses.jsonl``) parsed, with its line number, and
    whether a last line without a newline that is not valid JSON was left out (a run killed
    or still writing). Any other line that is not valid JSON is an error naming it.

    Raises
    ------
    InputError
        The file cannot be read (a missing file says so), or a line is not valid JSON.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    raw = text.split("\n")
    out: list[tuple[int, Any]] = []
    for no, line in enumerate(raw, 1):
        if not line.strip():
            continue
        try:
            out.append((no, json.loads(line)))
        except json.JSONDecodeError as exc:
            if no == len(raw):  # no newline after it
                return out, True
            raise InputError(f"{path}: line {no}: not valid JSON: {exc.msg} (column {exc.colno})") from None
    return out, False


# --------------------------------------------------------------------------------------------
# scene.toml
# --------------------------------------------------------------------------------------------
