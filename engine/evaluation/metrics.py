"""The metrics of a tracker run against ground truth (``stratapose evaluate``), on arrays.

Reading a run and its JSON report: :mod:`stratapose.evaluation.report`.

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
- Absent people (conventions: a ``poses.jsonl`` entry ``{"absent": true}`` has no joints; the
  truth marks a person seen by no camera the same way). A frame is *truth-absent* for a
  person when the truth has no joint of them there. A frame the tracker reports the person
  absent is not measured (no joint error: it adds nothing to ``mean_mm``, the joints,
  ``worst_frames``, ``frames_over_150mm``, PCK or jitter), but every part with a truth joint
  in that frame counts as lost there (in ``lost_parts`` and ``longest_lost_run``): the
  person was there and the tracker did not follow them. A frame where both say absent is
  not lost; a frame where only the truth says absent (the tracker still reports a pose) has
  nothing to compare and is not lost either. ``extra`` counts them per person:
  ``absent_frames`` (tracker absent), ``absent_when_present`` (tracker absent, truth
  present), ``present_when_absent`` (tracker present, truth absent) and
  ``truth_absent_frames``.
- JSON figures in mm and mm/s^2 are rounded to 1e-6 (PCK fractions are not);
  a figure that cannot be computed is ``null``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stratapose.body.layout import JOINT_INDEX, JOINTS, PARTS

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
    absent : (F,) bool, frames the tracker reports the person absent.
    truth_present : (F,) bool, frames with at least one truth joint of the person.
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
    absent: np.ndarray | None = None
    truth_present: np.ndarray | None = None

    @property
    def absent_counts(self) -> dict[str, int]:
        """``absent_frames``, ``absent_when_present``, ``present_when_absent``,
        ``truth_absent_frames`` (module docstring)."""
        absent = np.zeros(self.frames.size, bool) if self.absent is None else self.absent
        present = np.ones(self.frames.size, bool) if self.truth_present is None else self.truth_present
        return {"absent_frames": int(absent.sum()), "absent_when_present": int((absent & present).sum()),
                "present_when_absent": int((~absent & ~present).sum()), "truth_absent_frames": int((~present).sum())}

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
                    fps: float, tracker_lost: dict[str, int] | None = None,
                    absent: np.ndarray | None = None) -> PersonEvaluation:
    """Metrics of one person.

    Parameters
    ----------
    frames : (F,) int, increasing, the evaluated frames (init frame already removed).
    tracked : (F, 15, 3) metres, finite except in the frames ``absent``.
    truth : (F, 15, 3) metres, NaN where missing.
    fps : scene frame rate.
    absent : (F,) bool, frames the tracker reports the person absent (default none): not
        measured, and every part with a truth joint there is lost.
    """
    frames = np.asarray(frames)
    absent = np.zeros(frames.size, bool) if absent is None else np.asarray(absent, bool)
    tracked = np.where(absent[:, None, None], np.nan, np.asarray(tracked, float))
    truth = np.asarray(truth, float)
    errors = joint_errors_mm(tracked, truth)
    parts = part_errors_mm(errors)
    has_truth = np.tensordot((~np.isnan(truth).any(axis=-1)).astype(float), PART_MASK.T, axes=1) > 0  # (F, 5)
    lost = (parts > LOST_MM) | (absent[:, None] & has_truth)
    return PersonEvaluation(
        id=person_id, frames=frames, joint_errors=errors, frame_errors=frame_errors_mm(errors),
        part_errors=parts, lost=lost, swaps=lr_swaps(tracked, truth),
        jitter=jitter_mm_s2(tracked, frames, fps), truth_jitter=jitter_mm_s2(truth, frames, fps),
        tracker_lost=dict(tracker_lost or {part: 0 for part in PARTS}),
        absent=absent, truth_present=has_truth.any(axis=1),
    )


__all__ = [
    "LOST_MM", "PCK_MM", "NUM_WORST", "SWAP_RATIO", "PART_JOINTS", "PART_MASK", "SWAP_PAIRS", "joint_errors_mm",
    "part_errors_mm", "frame_errors_mm", "longest_run", "pck", "acceleration_mm_s2", "jitter_mm_s2", "lr_swaps",
    "PersonEvaluation", "evaluate_person",
]
