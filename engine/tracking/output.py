"""Tracker output: ``poses.jsonl`` (one line flushed per frame), ``run.json``, checkpoints.

Resume (conventions, Tracker output): a line is written and flushed, then the
particle and random-generator state of that frame is saved atomically to
``checkpoint.npz``. A resumed run drops a trailing incomplete line and any
complete line newer than the checkpoint (a kill between the two writes), loads
the checkpoint and tracks only the later frames, so the file ends up
byte-identical to an uninterrupted run.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.errors import InputError
from stratapose.body.layout import PAPER22_LAYOUT, BodyLayout

POSES = "poses.jsonl"
RUN = "run.json"
CHECKPOINT = "checkpoint.npz"


def frame_line(frame: int, people: dict[str, dict[str, Any]], layout: BodyLayout = PAPER22_LAYOUT) -> str:
    """One ``poses.jsonl`` line (with its newline).

    Parameters
    ----------
    people
        id -> {"joints": (J, 3), "params": (P,), "confidence": (parts,), "lost": [part, ...]}, or
        {"absent": True} for a person the tracker reports absent (written as such: no joints,
        params, confidence or lost).
    layout
        The body model's layout (joint and part names).
    """
    obj = {"frame": int(frame), "people": {}}
    for pid, est in people.items():
        if est.get("absent") is True:
            obj["people"][pid] = {"absent": True}
            continue
        joints = np.asarray(est["joints"], float)
        params = np.asarray(est["params"], float)
        conf = np.asarray(est["confidence"], float)
        if not (np.all(np.isfinite(joints)) and np.all(np.isfinite(params)) and np.all(np.isfinite(conf))):
            raise ValueError(f"frame {frame}, person {pid}: non-finite estimate")
        obj["people"][pid] = {
            "joints": {name: [float(x) for x in joints[j]] for j, name in enumerate(layout.joints)},
            "params": [float(x) for x in params],
            "confidence": {part: float(conf[k]) for k, part in enumerate(layout.parts)},
            "lost": [p for p in layout.parts if p in est["lost"]],
        }
    return json.dumps(obj) + "\n"


def write_json_atomic(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2)
        fh.write("\n")
    os.replace(tmp, path)


def save_checkpoint(out: Path, frame: int, state: dict[str, np.ndarray], rng_state: dict) -> None:
    """Save the state after ``frame`` atomically (``checkpoint.npz``)."""
    tmp = out / (CHECKPOINT + ".tmp.npz")
    np.savez(tmp, frame=np.int64(frame), rng=np.array(json.dumps(rng_state)), **state)
    os.replace(tmp, out / CHECKPOINT)


def load_checkpoint(out: Path) -> tuple[int, dict[str, np.ndarray], dict]:
    path = out / CHECKPOINT
    try:
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError(f"{path}: no checkpoint to resume from (run without --resume, or --force)") from None
    except Exception as exc:
        raise InputError(f"{path}: unreadable checkpoint ({exc}); run with --force") from None
    frame = int(data.pop("frame"))
    rng = json.loads(str(data.pop("rng")))
    return frame, data, rng


def complete_lines(path: Path) -> list[bytes]:
    """The complete lines of ``poses.jsonl`` (a trailing incomplete line dropped)."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return []
    lines = raw.split(b"\n")
    return [ln + b"\n" for ln in lines[:-1]]  # the last piece has no newline: incomplete or empty


def check_prefix(path: Path, first: int, last: int) -> None:
    """Check that the complete lines of ``path`` are exactly frames ``first..last`` in order
    (lines after ``last``, in order, are allowed: they are dropped on resume).

    Raises
    ------
    InputError
        Naming the first missing or unexpected frame (resume refuses: use --force).
    """
    expected = first
    for i, ln in enumerate(complete_lines(path)):
        try:
            frame = json.loads(ln)["frame"]
        except (ValueError, KeyError, TypeError):
            raise InputError(f"{path}: line {i + 1} is not a frame object; cannot resume (use --force)") from None
        if expected > last:
            if frame != expected:  # a line newer than the checkpoint must still be the next frame
                raise InputError(f"{path}: line {i + 1}: unexpected frame {frame} after frame {expected - 1} "
                                 f"(expected {expected}); cannot resume (use --force)")
            expected += 1
            continue
        if frame != expected:
            if isinstance(frame, int) and not isinstance(frame, bool) and frame > expected:
                raise InputError(f"{path}: frame {expected} is missing (line {i + 1} holds frame {frame}); "
                                 f"the checkpoint is at frame {last}, so resuming would leave a gap; "
                                 f"use --force to start again")
            raise InputError(f"{path}: line {i + 1}: unexpected frame {frame!r} (expected frame {expected}); "
                             f"cannot resume (use --force)")
        expected += 1
    if expected <= last:
        raise InputError(f"{path}: frame {expected} is missing (the file ends there; the checkpoint is at frame "
                         f"{last}), so resuming would leave a gap; use --force to start again")


def truncate_to_frame(path: Path, last_frame: int) -> int:
    """Keep the complete lines up to ``last_frame``; returns how many lines remain."""
    keep = []
    for i, ln in enumerate(complete_lines(path)):
        try:
            frame = json.loads(ln)["frame"]
        except (ValueError, KeyError, TypeError):
            raise InputError(f"{path}: line {i + 1} is not a frame object; cannot resume (use --force)") from None
        if frame > last_frame:
            break
        keep.append(ln)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(b"".join(keep))
    os.replace(tmp, path)
    return len(keep)


class PosesWriter:
    """Appends one line per frame and flushes it to disk."""

    def __init__(self, path: Path, append: bool) -> None:
        self.path = path
        self.fh = open(path, "ab" if append else "wb")

    def write(self, line: str) -> None:
        self.fh.write(line.encode())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()
