"""Evaluating a tracker run against ground truth (``stratapose evaluate``).

Meanings fixed by the conventions (Command line, ``evaluate``): the init frame
is excluded; joint error = Euclidean distance in mm between the tracked and
the true joint, a missing or null truth joint is skipped; a part is lost in a
frame when the mean error of its joints is over 150 mm (judged from the truth,
never from the tracker's ``lost`` flag); part joints: torso = pelvis, thorax,
head, shoulders, hips; each arm = elbow, wrist; each leg = knee, ankle.

Choices where the conventions are silent:

- Evaluated frames = the frames of ``poses.jsonl`` that have a truth line,
  minus the init frame. Frames of ``poses.jsonl`` without truth are skipped
  (and counted); truth frames the tracker did not write are ignored.
- ``mean_mm`` pools all joint measurements of the person (not a mean of
  per-joint means); ``overall_mm`` pools all people's measurements.
  ``joints`` maps all 15 joints (conventions order) to their mean over
  frames, ``null`` for a joint with no truth at all.
- A frame's error = mean of its measured joints; ``worst_frames`` = the 5
  largest (fewer when fewer frames), largest first, ties (equal to 1e-6 mm) by frame number;
  ``frames_over_150mm`` = how many frames have a frame error over 150 mm.
- ``lost_parts`` lists all five parts, in part order (empty lists included);
  a part with no truth joint in a frame is not lost there.
- ``longest_lost_run``: per part, the longest run of consecutive frame
  numbers in which that part is lost (a frame that is not evaluated ends a
  run); the maximum over the parts. The part is ``extra...longest_lost_run_part``.
- ``pck_50``/``pck_100``: fraction of the person's joint measurements with
  error ``<=`` 50 / 100 mm.
- ``jitter_mm_s2``: the tracked joints' mean acceleration magnitude
  ``|x[k+1] - 2 x[k] + x[k-1]| fps^2`` in mm/s^2, over every joint and every
  evaluated frame k whose neighbours k-1 and k+1 are evaluated too; ``null``
  with no such frame. It is the tracked jitter only; the truth's, over the
  same frames, is in ``extra``.
- Left/right swap of a limb pair (arms: elbows and wrists; legs: knees and
  ankles), only where all four truth joints are present: the mean error of
  the four joints with the tracked left joints compared to the true right
  ones and vice versa is less than half the ordinary mean error.
  ``lr_swap_frames`` lists frames where the arms or the legs (or both) swap.
- JSON figures in mm and mm/s^2 are rounded to 1e-6 (PCK fractions are not);
  a figure that cannot be computed is ``null``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.errors import InputError
from stratapose.body.layout import JOINT_INDEX, JOINTS, PARTS
from stratapose.scene.frame_objects import joints_array, read_frame_objects
from stratapose.scene.load import load_scene

LOST_MM = 150.0
PCK_MM = (50.0, 100.0)
NUM_WORST = 5
SWAP_RATIO = 0.5

PART_JOINTS: dict[str, tuple[str, ...]] = {
    "torso": ("pelvis", "thorax", "head", "l_shoulder", "r_shoulder", "l_hip", "r_hip"),
    "l_arm": ("l_elbow", "l_wrist"),
    "r_arm": ("r_elbow", "r_wrist"),
    "l_leg": ("l_knee", "l_ankle"),
    "r_leg": ("r_knee", "r_ankle"),
}
#: (5, 15) float: 1 where a joint belongs to a part (part order, joint order).
PART_MASK = np.zeros((len(PARTS), len(JOINTS)))
for _p, _part in enumerate(PARTS):
    PART_MASK[_p, [JOINT_INDEX[j] for j in PART_JOINTS[_part]]] = 1.0
PART_MASK.setflags(write=False)

#: Limb pairs checked for left/right swaps: name -> (left joint indices, right joint indices).
SWAP_PAIRS: dict[str, tuple[list[int], list[int]]] = {
    "arms": ([JOINT_INDEX["l_elbow"], JOINT_INDEX["l_wrist"]], [JOINT_INDEX["r_elbow"], JOINT_INDEX["r_wrist"]]),
    "legs": ([JOINT_INDEX["l_knee"], JOINT_INDEX["l_ankle"]], [JOINT_INDEX["r_knee"], JOINT_INDEX["r_ankle"]]),
}


# --------------------------------------------------------------------------------------------
# metrics on arrays
# --------------------------------------------------------------------------------------------
def _masked_mean(values: np.ndarray, axis: int | tuple[int, ...] | None = None) -> np.ndarray:
    """Mean of the non-NaN entries along ``axis``; NaN where there is none (no warning)."""
    valid = ~np.isnan(values)
    total = np.where(valid, values, 0.0).sum(axis=axis)
    count = valid.sum(axis=axis)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def joint_errors_mm(tracked: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Joint errors in mm.

    Parameters
    ----------
    tracked, truth : (..., 15, 3) float, metres; NaN in ``truth`` where a joint is missing.

    Returns
    -------
    (..., 15) float64 mm, NaN where the truth joint is missing.
    """
    return np.linalg.norm(np.asarray(tracked, float) - np.asarray(truth, float), axis=-1) * 1000.0


def part_errors_mm(errors: np.ndarray) -> np.ndarray:
    """(..., 15) joint errors -> (..., 5) mean error of each part's measured joints (NaN: none)."""
    valid = ~np.isnan(errors)
    total = np.tensordot(np.where(valid, errors, 0.0), PART_MASK.T, axes=1)
    count = np.tensordot(valid.astype(float), PART_MASK.T, axes=1)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def frame_errors_mm(errors: np.ndarray) -> np.ndarray:
    """(..., 15) joint errors -> (...) mean over the measured joints (NaN: none)."""
    return _masked_mean(errors, axis=-1)


def longest_run(frames: np.ndarray, mask: np.ndarray) -> int:
    """Longest run of consecutive frame numbers where ``mask`` holds.

    Parameters
    ----------
    frames : (F,) int, increasing.
    mask : (F,) bool.
    """
    f = np.asarray(frames)[np.asarray(mask, bool)]
    if f.size == 0:
        return 0
    breaks = np.flatnonzero(np.diff(f) != 1)
    starts = np.r_[0, breaks + 1]
    ends = np.r_[breaks, f.size - 1]
    return int((ends - starts + 1).max())


def pck(errors: np.ndarray, threshold_mm: float) -> float:
    """Fraction of the measured (non-NaN) joint errors ``<= threshold_mm`` (NaN: none measured)."""
    valid = ~np.isnan(errors)
    n = int(valid.sum())
    return float(np.count_nonzero(errors[valid] <= threshold_mm)) / n if n else math.nan


def acceleration_mm_s2(positions: np.ndarray, frames: np.ndarray, fps: float) -> np.ndarray:
    """Joint acceleration magnitudes at frames whose two neighbours are present.

    Parameters
    ----------
    positions : (F, 15, 3) metres (NaN allowed; propagates).
    frames : (F,) int, increasing.
    fps : frames per second (dt = 1 / fps).

    Returns
    -------
    (T, 15) mm/s^2, T = number of frames k with k - 1 and k + 1 in ``frames``.
    """
    frames = np.asarray(frames)
    if frames.size < 3:
        return np.zeros((0, positions.shape[1]))
    mid = np.flatnonzero((frames[1:-1] - frames[:-2] == 1) & (frames[2:] - frames[1:-1] == 1)) + 1
    p = np.asarray(positions, float)
    second = p[mid + 1] - 2.0 * p[mid] + p[mid - 1]
    return np.linalg.norm(second, axis=-1) * (fps * fps * 1000.0)


def jitter_mm_s2(positions: np.ndarray, frames: np.ndarray, fps: float) -> float:
    """Mean joint acceleration magnitude (mm/s^2) of :func:`acceleration_mm_s2`; NaN when none."""
    return float(_masked_mean(acceleration_mm_s2(positions, frames, fps)))


def lr_swaps(tracked: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Frames where a limb pair's tracked left/right joints match the opposite true side.

    Parameters
    ----------
    tracked, truth : (F, 15, 3) metres, NaN in ``truth`` where missing.

    Returns
    -------
    (F, 2) bool: column 0 the arms, column 1 the legs (order of :data:`SWAP_PAIRS`).
    """
    out = np.zeros((tracked.shape[0], len(SWAP_PAIRS)), bool)
    for c, (left, right) in enumerate(SWAP_PAIRS.values()):
        own = joint_errors_mm(tracked[:, left + right], truth[:, left + right]).mean(axis=1)
        swapped = joint_errors_mm(tracked[:, left + right], truth[:, right + left]).mean(axis=1)
        out[:, c] = np.isfinite(own) & np.isfinite(swapped) & (swapped < SWAP_RATIO * own)
    return out


# --------------------------------------------------------------------------------------------
# one person, one run
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PersonEvaluation:
    """The metrics of one person.

    Attributes
    ----------
    id : person id.
    frames : (F,) int, the evaluated frames.
    joint_errors : (F, 15) mm, NaN where the truth joint is missing.
    frame_errors : (F,) mm, mean over measured joints (NaN: none).
    part_errors : (F, 5) mm, mean over each part's measured joints.
    lost : (F, 5) bool, part error over :data:`LOST_MM`.
    swaps : (F, 2) bool, arms / legs swapped left-right.
    jitter, truth_jitter : mm/s^2 (NaN without three consecutive evaluated frames).
    tracker_lost : part -> number of evaluated frames the tracker flagged the part lost.
    """

    id: str
    frames: np.ndarray
    joint_errors: np.ndarray
    frame_errors: np.ndarray
    part_errors: np.ndarray
    lost: np.ndarray
    swaps: np.ndarray
    jitter: float
    truth_jitter: float
    tracker_lost: dict[str, int]

    @property
    def mean_mm(self) -> float:
        return float(_masked_mean(self.joint_errors))

    def worst_frames(self, n: int = NUM_WORST) -> list[tuple[int, float]]:
        """The ``n`` frames with the largest frame error, largest first.

        Errors equal to 1e-6 mm (as the JSON shows them) count as ties, earlier frame first.
        """
        ok = np.flatnonzero(~np.isnan(self.frame_errors))
        order = ok[np.lexsort((self.frames[ok], -np.round(self.frame_errors[ok], 6)))][:n]
        return [(int(self.frames[i]), float(self.frame_errors[i])) for i in order]

    def longest_lost_runs(self) -> dict[str, int]:
        """Part -> longest run of consecutive lost frames."""
        return {part: longest_run(self.frames, self.lost[:, p]) for p, part in enumerate(PARTS)}


def evaluate_person(person_id: str, frames: np.ndarray, tracked: np.ndarray, truth: np.ndarray,
                    fps: float, tracker_lost: dict[str, int] | None = None) -> PersonEvaluation:
    """Metrics of one person.

    Parameters
    ----------
    frames : (F,) int, increasing, the evaluated frames (init frame already removed).
    tracked : (F, 15, 3) metres, finite.
    truth : (F, 15, 3) metres, NaN where missing.
    fps : scene frame rate.
    """
    errors = joint_errors_mm(tracked, truth)
    parts = part_errors_mm(errors)
    return PersonEvaluation(
        id=person_id, frames=np.asarray(frames), joint_errors=errors, frame_errors=frame_errors_mm(errors),
        part_errors=parts, lost=parts > LOST_MM, swaps=lr_swaps(tracked, truth),
        jitter=jitter_mm_s2(tracked, frames, fps), truth_jitter=jitter_mm_s2(truth, frames, fps),
        tracker_lost=dict(tracker_lost or {part: 0 for part in PARTS}),
    )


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
    """``poses.jsonl`` frame objects; every person with all 15 joints, else an error naming the line."""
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
            missing = [name for name in JOINTS if entry["joints"].get(name) is None]
            if missing:
                problems.append(f"{path}: line {no}: people.{pid}.joints: missing or null: {', '.join(missing)} "
                                f"(a tracked frame gives all 15 joints)")
    if problems:
        raise _problems_error(problems)
    return objects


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
    results = []
    for pid in ids:
        tracked = np.stack([joints_array(by_frame[f], pid) for f in frames])
        true = np.stack([joints_array(truth_by_frame[f], pid) for f in frames])
        if np.isnan(true).all():
            raise InputError(f"{truth_path}: no truth joint of person {pid!r} in any evaluated frame "
                             f"({frames[0]}-{frames[-1]})")
        flags = [by_frame[f]["people"][pid].get("lost") for f in frames]
        flags = [lost if isinstance(lost, list) else [] for lost in flags]
        flagged = {part: sum(part in lost for lost in flags) for part in PARTS}
        results.append(evaluate_person(pid, frames, tracked, true, scene.fps, flagged))
    return Evaluation(people=tuple(results), poses_path=poses_path, truth_path=truth_path,
                      init_frame=scene.init_frame, fps=scene.fps, without_truth=without)


__all__ = [
    "LOST_MM", "PCK_MM", "PART_JOINTS", "PART_MASK", "SWAP_PAIRS", "joint_errors_mm", "part_errors_mm",
    "frame_errors_mm", "longest_run", "pck", "acceleration_mm_s2", "jitter_mm_s2", "lr_swaps",
    "PersonEvaluation", "evaluate_person", "Evaluation", "evaluate_run",
]
