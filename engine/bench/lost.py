"""`stratapose bench lost`: the tracker's ``lost`` flag against truth-judged loss.

A tracked run (``OUT/poses.jsonl``) of a scene with ``groundtruth.jsonl`` is scored frame by
frame and part by part, the init frame excluded: the truth says a part is lost when its
joints' mean error is over 150 mm (``stratapose evaluate``'s ``lost_parts``), the tracker
when it lists the part in ``lost`` ("flagged"). Pooled over people, parts and frames:
precision = flagged and lost / flagged, recall = flagged and lost / lost, false-alarm rate
= flagged and not lost / part-frames. Frames where a person is reported absent are left
out. With several runs the pooled figures of all of them are printed last.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.errors import InputError
from stratapose.evaluation.metrics import PART_JOINTS
from stratapose.evaluation.report import evaluate_run

__all__ = ["flag_counts", "scores", "pooled", "format_rows"]

PARTS = tuple(PART_JOINTS)


def flag_counts(out: str | Path, scene: str | Path) -> dict[str, Any]:
    """Counts of one run: ``part_frames``, ``truth_lost``, ``flagged``, ``true_positives``
    and the run's mean joint error ``mean_mm``.

    Raises
    ------
    InputError
        As :func:`stratapose.evaluation.report.evaluate_run` (missing files, no truth, ...).
    """
    ev = evaluate_run(out, scene)
    lost_of: dict[int, dict[str, list]] = {}
    with open(Path(out) / "poses.jsonl") as fh:
        for line in fh:
            obj = json.loads(line)
            lost_of[int(obj["frame"])] = {pid: e.get("lost", []) for pid, e in obj["people"].items()}
    tp = fp = fn = n = 0
    for p in ev.people:
        present = ~np.isnan(p.frame_errors)
        flag = np.array([[part in lost_of[int(f)].get(p.id, []) for part in PARTS] for f in p.frames], bool)
        flag, truth = flag[present], p.lost[present]
        tp += int((flag & truth).sum())
        fp += int((flag & ~truth).sum())
        fn += int((~flag & truth).sum())
        n += flag.size
    return {"run": str(out), "scene": str(scene), "part_frames": n, "truth_lost": tp + fn, "flagged": tp + fp,
            "true_positives": tp, "mean_mm": ev.overall_mm}


def scores(counts: dict[str, Any]) -> dict[str, Any]:
    """``counts`` with ``precision``, ``recall`` (None when undefined) and ``false_alarm_rate``."""
    tp, flagged, lost, n = counts["true_positives"], counts["flagged"], counts["truth_lost"], counts["part_frames"]
    return {**counts, "precision": tp / flagged if flagged else None, "recall": tp / lost if lost else None,
            "false_alarm_rate": (flagged - tp) / n if n else None}


def pooled(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The counts of several runs summed (``mean_mm``: weighted by part-frames)."""
    keys = ("part_frames", "truth_lost", "flagged", "true_positives")
    out = {k: sum(r[k] for r in rows) for k in keys}
    n = out["part_frames"]
    out["mean_mm"] = sum(r["mean_mm"] * r["part_frames"] for r in rows) / n if n else math.nan
    return {"run": "pooled", "scene": f"{len(rows)} runs", **out}


def _f(x: float | None, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def format_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The table ``stratapose bench lost`` prints."""
    lines = [f"{'run':32s} {'mm':>7s} {'lost (truth)':>13s} {'flagged':>7s} {'precision':>9s} {'recall':>6s} "
             f"{'false alarms':>12s}"]
    for r in rows:
        lines.append(f"{r['run'][-32:]:32s} {_f(r['mean_mm'], '7.1f')} {r['truth_lost']:6d}/{r['part_frames']:<6d} "
                     f"{r['flagged']:7d} {_f(r['precision'], '9.3f')} {_f(r['recall'], '6.3f')} "
                     f"{_f(r['false_alarm_rate'], '12.4f')}")
    return "\n".join(lines)


def run_lost_bench(pairs: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    """Scores of every ``(OUT, SCENE)`` pair, then (for more than one) the pooled scores."""
    if not pairs:
        raise InputError("bench lost: give OUT SCENE pairs")
    rows = [flag_counts(out, scene) for out, scene in pairs]
    if len(rows) > 1:
        rows.append(pooled(rows))
    return [scores(r) for r in rows]
