"""Evaluating a tracker run: reading ``poses.jsonl`` and the truth, the :class:`Evaluation`
report and its ``--json`` object (``stratapose evaluate``).

The metrics and their exact meanings: :mod:`stratapose.evaluation.metrics`. JSON figures in
mm and mm/s^2 are rounded to 1e-6 (PCK fractions are not); a figure that cannot be computed
is ``null``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.body.layout import JOINTS, PARTS
from stratapose.errors import InputError
from stratapose.evaluation.metrics import LOST_MM, PCK_MM, SWAP_PAIRS, PersonEvaluation, _masked_mean, evaluate_person, pck
from stratapose.scene.frame_objects import joints_array, read_frame_objects
from stratapose.scene.load import load_scene

__all__ = ["Evaluation", "evaluate_run"]


def _mm(x: float) -> float | None:
    """A figure in mm (or mm/s^2) for JSON: rounded to 1e-6, None when NaN."""
    return None if not math.isfinite(x) else round(float(x), 6)


def _fraction(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class Evaluation:
    """A whole run: every person's metrics and where they came from.

    Attributes
    ----------
    people : per person, in ``[[people]]`` order.
    poses_path, truth_path : the files compared.
    init_frame, fps : from the scene.
    without_truth : frames of ``poses.jsonl`` skipped because the truth has no line for them.
    """

    people: tuple[PersonEvaluation, ...]
    poses_path: Path
    truth_path: Path
    init_frame: int
    fps: float
    without_truth: tuple[int, ...]

    @property
    def overall_mm(self) -> float:
        return float(_masked_mean(np.concatenate([p.joint_errors.ravel() for p in self.people])))

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` object of the conventions, plus ``extra``."""
        people, extra = {}, {}
        for p in self.people:
            runs = p.longest_lost_runs()
            longest = max(runs.values())
            people[p.id] = {
                "mean_mm": _mm(p.mean_mm),
                "joints": {name: _mm(float(_masked_mean(p.joint_errors[:, j]))) for j, name in enumerate(JOINTS)},
                "worst_frames": [[f, _mm(e)] for f, e in p.worst_frames()],
                "frames_over_150mm": int(np.count_nonzero(p.frame_errors > LOST_MM)),
                "lost_parts": {part: [int(f) for f in p.frames[p.lost[:, k]]] for k, part in enumerate(PARTS)},
                "longest_lost_run": longest,
                "pck_50": _fraction(pck(p.joint_errors, PCK_MM[0])),
                "pck_100": _fraction(pck(p.joint_errors, PCK_MM[1])),
                "jitter_mm_s2": _mm(p.jitter),
                "lr_swap_frames": [int(f) for f in p.frames[p.swaps.any(axis=1)]],
            }
            extra[p.id] = {
                "truth_jitter_mm_s2": _mm(p.truth_jitter),
                "longest_lost_run_part": max(runs, key=runs.get) if longest else None,
                "longest_lost_run_per_part": runs,
                "lr_swaps": {name: [int(f) for f in p.frames[p.swaps[:, c]]] for c, name in enumerate(SWAP_PAIRS)},
                "tracker_flagged_lost": p.tracker_lost,
                "frames_evaluated": int(np.count_nonzero(~np.isnan(p.frame_errors))),
                **p.absent_counts,
            }
        return {
            "overall_mm": _mm(self.overall_mm),
            "people": people,
            "extra": {
                "poses": str(self.poses_path), "truth": str(self.truth_path), "init_frame": self.init_frame,
                "fps": self.fps, "lost_threshold_mm": LOST_MM,
                "frames_evaluated": int(self.people[0].frames.size),
                "frames_without_truth": list(self.without_truth), "people": extra,
            },
        }


# --------------------------------------------------------------------------------------------
# reading a run
# --------------------------------------------------------------------------------------------
def _problems_error(problems: Sequence[str], limit: int = 20) -> InputError:
    more = len(problems) - limit
    text = "\n".join(list(problems[:limit]) + ([f"... and {more} more"] if more > 0 else []))
    return InputError(text)


def _read_poses(path: Path, person_ids: Sequence[str]) -> list[dict]:
    """``poses.jsonl`` frame objects; every person with all 15 joints or reported absent
    (``{"absent": true}``, no joints), else an error naming the line."""
    objects = read_frame_objects(path, person_ids)   # bad JSON, unknown people/joints: SceneError with lines
    if not objects:
        raise InputError(f"{path}: no frames (expected one frame object per line)")
    lines = [no for no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if line.strip()]
    problems = []
    for no, obj in zip(lines, objects):
        for pid in person_ids:
            entry = obj["people"].get(pid)
            if entry is None:
                problems.append(f"{path}: line {no}: people.{pid}: missing (the scene's person {pid!r} "
                                f"must be in every tracked frame)")
                continue
            if entry.get("absent") is True and "joints" not in entry:
                continue  # reported absent (conventions, Tracker output)
            missing = [name for name in JOINTS if entry["joints"].get(name) is None]
            if missing:
                problems.append(f"{path}: line {no}: people.{pid}.joints: missing or null: {', '.join(missing)} "
                                f"(a tracked frame gives all 15 joints)")
    if problems:
        raise _problems_error(problems)
    return objects


def _run_parts(run_path: Path) -> dict[str, list[str]]:
    """Per person id, the body model's part names from ``run.json`` (format 2; empty for
    format 1 or no run.json: paper-22's parts are counted anyway)."""
    import json

    try:
        bodies = json.loads(run_path.read_text(encoding="utf-8")).get("bodies")
    except (OSError, ValueError, AttributeError):
        return {}
    if not isinstance(bodies, dict):
        return {}
    return {pid: [p for p in b.get("parts", []) if isinstance(p, str)] for pid, b in bodies.items()
            if isinstance(b, dict)}


def evaluate_run(out: str | Path, scene_folder: str | Path, truth: str | Path | None = None) -> Evaluation:
    """Evaluate ``OUT/poses.jsonl`` against the scene's ``groundtruth.jsonl`` (or ``truth``).

    Raises
    ------
    InputError
        naming the file: missing ``poses.jsonl`` or truth, an invalid or
        truncated line (with its number), a scene person missing from a line,
        no evaluated frame, a person without any truth joint.
    """
    scene = load_scene(scene_folder)
    out = Path(out)
    poses_path = out / "poses.jsonl"
    if not poses_path.is_file():
        what = "the tracker output folder does not exist" if not out.is_dir() else "missing"
        raise InputError(f"{poses_path}: {what} (expected the poses.jsonl written by 'stratapose track')")
    if truth is not None:
        truth_path = Path(truth)
        if not truth_path.is_file():
            raise InputError(f"{truth_path}: truth file does not exist")
    elif scene.groundtruth_path is not None:
        truth_path = scene.groundtruth_path
    else:
        raise InputError(f"{Path(scene.folder) / 'groundtruth.jsonl'}: missing: the scene has no ground truth "
                         f"(give one with --truth FILE)")
    ids = scene.person_ids
    poses = _read_poses(poses_path, ids)
    truth_by_frame = {obj["frame"]: obj for obj in read_frame_objects(truth_path, ids)}
    tracked_frames = sorted(obj["frame"] for obj in poses if obj["frame"] != scene.init_frame)
    frames = np.array([f for f in tracked_frames if f in truth_by_frame], dtype=np.int64)
    without = tuple(f for f in tracked_frames if f not in truth_by_frame)
    if frames.size == 0:
        span = (lambda fs: f"{min(fs)}-{max(fs)}" if fs else "none")
        raise InputError(f"{poses_path}: no frame to evaluate: none of its frames (other than the init frame "
                         f"{scene.init_frame}) is in {truth_path} (poses frames {span(tracked_frames)}, "
                         f"truth frames {span(list(truth_by_frame))})")
    by_frame = {obj["frame"]: obj for obj in poses}
    model_parts = _run_parts(out / "run.json")
    results = []
    for pid in ids:
        tracked = np.stack([joints_array(by_frame[f], pid) for f in frames])
        true = np.stack([joints_array(truth_by_frame[f], pid) for f in frames])
        if np.isnan(true).all():
            raise InputError(f"{truth_path}: no truth joint of person {pid!r} in any evaluated frame "
                             f"({frames[0]}-{frames[-1]})")
        absent = np.array([by_frame[f]["people"][pid].get("absent") is True for f in frames])
        flags = [by_frame[f]["people"][pid].get("lost") for f in frames]
        flags = [lost if isinstance(lost, list) else [] for lost in flags]
        seen = (p for lost in flags for p in lost if isinstance(p, str))
        named = list(dict.fromkeys([*PARTS, *model_parts.get(pid, ()), *seen]))  # e.g. neck-25's head
        flagged = {part: sum(part in lost for lost in flags) for part in named}
        results.append(evaluate_person(pid, frames, tracked, true, scene.fps, flagged, absent))
    return Evaluation(people=tuple(results), poses_path=poses_path, truth_path=truth_path,
                      init_frame=scene.init_frame, fps=scene.fps, without_truth=without)


def write_error_plot(evaluation: Evaluation, path: str | Path, scene=None) -> Path:
    """The figure of the evaluated run (``stratapose evaluate --plot``): per person the
    trajectories, the confidence per part and the mean joint error per frame against the
    evaluated truth (:func:`stratapose.evaluation.figure.write_take_plot`).

    ``scene``: the scene folder or Scene (its people's order and up axis); the init frame is
    left out as in the evaluation.
    """
    from stratapose.evaluation.figure import write_take_plot

    write_take_plot(evaluation.poses_path.parent, path, scene=scene, truth=evaluation.truth_path,
                    init_frame=evaluation.init_frame)
    return Path(path)
