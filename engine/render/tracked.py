"""A tracker run read whole: ``OUT/poses.jsonl`` as arrays per person, for pictures and plots.

Each line of ``poses.jsonl`` is a frame object extended per person with ``params``,
``confidence`` (part -> best fitness) and ``lost`` (the parts the tracker flagged); a person
the tracker reports absent has ``"absent": true`` and no joints or params in that frame.
:func:`read_tracked` checks every line (naming the file, line and key of each problem) and
returns a :class:`TrackedRun`: per person the joints, parameters, confidence and flags over
the run's frames, NaN / False where the person is absent.

A trailing line without its newline is a line being written by a run in progress and is
left out; any other line that is not valid JSON is an error.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stratapose.body.layout import JOINTS, PAPER22_LAYOUT
from stratapose.errors import InputError
from stratapose.scene.frame_objects import jsonl_lines

__all__ = ["TrackedPerson", "TrackedRun", "read_tracked", "poses_path_of", "run_record"]

#: At most this many problems are listed in one error.
MAX_PROBLEMS = 20


@dataclass(frozen=True)
class TrackedPerson:
    """One person over the run's frames (F = ``len(TrackedRun.frames)``).

    Attributes
    ----------
    id : the person's id.
    parts : the body model's part names (run.json's, else paper-22's), in part order.
    joints : (F, 15, 3) float64 world joints, NaN where absent.
    params : (F, P) float64 body-model parameters, NaN where absent (P = 0 when no line
        carries any).
    confidence : (F, len(parts)) float64 best fitness per part, NaN where absent or not given.
    flagged : (F, len(parts)) bool, the parts the tracker flagged (its ``lost`` list).
    present : (F,) bool, False where the tracker reports the person absent or the line
        does not name the person.
    """

    id: str
    parts: tuple[str, ...]
    joints: np.ndarray
    params: np.ndarray
    confidence: np.ndarray
    flagged: np.ndarray
    present: np.ndarray


@dataclass(frozen=True)
class TrackedRun:
    """``poses.jsonl`` as arrays: ``path``, ``frames`` (F,) int64 increasing, ``people`` in
    order of first appearance (or the order asked for), ``record`` (run.json, {} if none)."""

    path: Path
    frames: np.ndarray
    people: tuple[TrackedPerson, ...]
    record: Mapping

    def person(self, pid: str) -> TrackedPerson:
        for p in self.people:
            if p.id == pid:
                return p
        raise KeyError(pid)

    def index(self, frame: int) -> int | None:
        """Row of ``frame`` in the arrays, None when the run has no line for it."""
        k = int(np.searchsorted(self.frames, frame))
        return k if k < self.frames.size and self.frames[k] == frame else None


def poses_path_of(out: str | Path) -> Path:
    """``OUT/poses.jsonl`` of a tracker output folder; an :class:`InputError` naming what is
    missing when the folder or the file does not exist (``OUT`` may also name the file)."""
    out = Path(out)
    if out.is_file() and out.suffix == ".jsonl":
        return out
    path = out / "poses.jsonl"
    if not out.exists():
        raise InputError(f"{out}: the tracker output folder does not exist (expected the folder "
                         f"'stratapose track SCENE -o OUT' wrote)")
    if not path.is_file():
        raise InputError(f"{path}: missing (expected the poses.jsonl written by 'stratapose track')")
    return path


def run_record(poses_path: Path) -> dict:
    """``run.json`` beside ``poses_path`` ({} when absent); invalid JSON is an error."""
    run_path = poses_path.parent / "run.json"
    if not run_path.is_file():
        return {}
    try:
        record = json.loads(run_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{run_path}: not valid JSON: {exc}") from None
    return record if isinstance(record, dict) else {}


def _run_parts(record: Mapping) -> dict[str, tuple[str, ...]]:
    bodies = record.get("bodies")
    if not isinstance(bodies, dict):
        return {}
    out = {}
    for pid, body in bodies.items():
        parts = body.get("parts") if isinstance(body, dict) else None
        if isinstance(parts, list) and parts and all(isinstance(p, str) for p in parts):
            out[pid] = tuple(parts)
    return out


def _finite_numbers(value, n: int | None = None) -> bool:
    return (isinstance(value, list) and (n is None or len(value) == n)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value))


def _check_entry(entry, where: str, parts: Sequence[str], n_params: int | None, problems: list[str]) -> None:
    if not isinstance(entry, dict):
        problems.append(f"{where}: expected an object with joints, params, confidence and lost, got "
                        f"{type(entry).__name__}")
        return
    if entry.get("absent") is True:
        return
    joints = entry.get("joints")
    if not isinstance(joints, dict):
        problems.append(f"{where}.joints: missing (a tracked person has its joints, or \"absent\": true)")
    else:
        for name in JOINTS:
            if not _finite_numbers(joints.get(name), 3):
                problems.append(f"{where}.joints.{name}: expected [x, y, z] (3 finite numbers), got "
                                f"{joints.get(name)!r}")
                break
    params = entry.get("params")
    if params is not None and not _finite_numbers(params, n_params):
        count = f"{n_params} " if n_params is not None else ""
        problems.append(f"{where}.params: expected {count}finite numbers, got {params!r}")
    conf = entry.get("confidence", {})
    if not isinstance(conf, dict) or any(k not in parts or not _finite_numbers([v]) for k, v in conf.items()):
        problems.append(f"{where}.confidence: expected an object part -> number with parts {list(parts)}, "
                        f"got {conf!r}")
    lost = entry.get("lost", [])
    if not isinstance(lost, list) or any(p not in parts for p in lost):
        problems.append(f"{where}.lost: expected a list of part names {list(parts)}, got {lost!r}")


def read_tracked(path: str | Path, people: Sequence[str] | None = None,
                 layouts: Mapping[str, object] | None = None) -> TrackedRun:
    """Read and check a whole ``poses.jsonl``.

    Parameters
    ----------
    path : the file (``OUT/poses.jsonl``).
    people : the scene's person ids: unknown ids are errors and the result has exactly these
        people, in this order (None: every id the file names, in order of appearance).
    layouts : id -> body model or :class:`~stratapose.body.layout.BodyLayout` to check
        ``params`` counts and part names against (default: run.json's parts, else paper-22's).

    Returns
    -------
    TrackedRun

    Raises
    ------
    InputError
        naming the file, line and key: invalid JSON, a frame number that is not an integer or
        repeats, an unknown person, joints / params / confidence / lost of the wrong form, or
        no line at all.
    """
    path = Path(path)
    record = run_record(path)
    run_parts = _run_parts(record)
    lines, _ = jsonl_lines(path)  # a trailing line still being written is left out
    if not lines:
        raise InputError(f"{path}: no frames (expected one frame object per line, as 'stratapose track' writes)")
    problems: list[str] = []
    seen: dict[int, int] = {}
    ids: list[str] = list(people) if people is not None else []
    kept: list[dict] = []
    for no, obj in lines:
        where = f"{path}: line {no}"
        if not isinstance(obj, dict):
            problems.append(f"{where}: expected a frame object {{\"frame\": ..., \"people\": ...}}")
            continue
        frame = obj.get("frame")
        if not isinstance(frame, int) or isinstance(frame, bool):
            problems.append(f"{where}: frame: expected an integer frame number, got {frame!r}")
            continue
        if frame in seen:
            problems.append(f"{where}: frame {frame} already given on line {seen[frame]}")
            continue
        seen[frame] = no
        entries = obj.get("people")
        if not isinstance(entries, dict):
            problems.append(f"{where}: people: expected an object person id -> pose, got {entries!r}")
            continue
        for pid, entry in entries.items():
            if people is not None and pid not in people:
                problems.append(f"{where}: people.{pid}: not a person of the scene ({', '.join(people)})")
                continue
            if pid not in ids:
                ids.append(pid)
            layout = getattr((layouts or {}).get(pid), "layout", (layouts or {}).get(pid))
            parts = tuple(layout.parts) if layout is not None else run_parts.get(pid, PAPER22_LAYOUT.parts)
            n_params = layout.n_params if layout is not None else None
            _check_entry(entry, f"{where}: people.{pid}", parts, n_params, problems)
        kept.append(obj)
        if len(problems) >= MAX_PROBLEMS:
            break
    if problems:
        more = " (and maybe more)" if len(problems) >= MAX_PROBLEMS else ""
        raise InputError("\n".join(problems[:MAX_PROBLEMS]) + more)
    kept.sort(key=lambda o: o["frame"])
    frames = np.array([o["frame"] for o in kept], np.int64)
    out = []
    for pid in ids:
        layout = getattr((layouts or {}).get(pid), "layout", (layouts or {}).get(pid))
        parts = tuple(layout.parts) if layout is not None else run_parts.get(pid, PAPER22_LAYOUT.parts)
        n_params = layout.n_params if layout is not None else max(
            (len(o["people"][pid].get("params") or []) for o in kept if isinstance(o["people"].get(pid), dict)),
            default=0)
        F = frames.size
        joints = np.full((F, len(JOINTS), 3), np.nan)
        params = np.full((F, n_params), np.nan)
        conf = np.full((F, len(parts)), np.nan)
        flagged = np.zeros((F, len(parts)), bool)
        present = np.zeros(F, bool)
        for k, o in enumerate(kept):
            entry = o["people"].get(pid)
            if not isinstance(entry, dict) or entry.get("absent") is True:
                continue
            present[k] = True
            joints[k] = [entry["joints"][name] for name in JOINTS]
            if entry.get("params") is not None and len(entry["params"]) == n_params:
                params[k] = entry["params"]
            for j, part in enumerate(parts):
                if part in entry.get("confidence", {}):
                    conf[k, j] = entry["confidence"][part]
                flagged[k, j] = part in entry.get("lost", [])
        out.append(TrackedPerson(pid, parts, joints, params, conf, flagged, present))
    return TrackedRun(path, frames, tuple(out), record)
