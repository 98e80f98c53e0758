"""CSV and NPZ export: every exported person in one file.

CSV (``poses.csv``): one row per frame and person, in frame order then the run's person
order. Columns: ``frame``, ``time_s`` (scene frame / fps), ``person``, ``absent`` (0/1),
``<joint>.x``, ``<joint>.y``, ``<joint>.z`` for the 15 joints (export axes and units),
``params.<name>`` for the body model's parameters, ``confidence.<part>`` and
``lost.<part>`` (0/1) for its parts. An absent person's row has empty joint, parameter,
confidence and lost cells. Parameters and confidences are copied as tracked (world frame,
metres and radians, never smoothed or turned); numbers are written in full precision.

NPZ (``poses.npz``, ``numpy.load`` without pickles): arrays, each with its axis names beside
it in ``<name>_axes``:

- ``joints`` (frame, person, joint, xyz), NaN where absent; ``params`` (frame, person,
  param); ``confidence`` and ``lost`` (frame, person, part); ``absent`` (frame, person);
- ``frames`` and ``time_s`` (frame); ``people`` (person); ``joint_names``, ``param_names``,
  ``part_names``; ``units``, ``up``, ``fps``, ``smooth_hz`` (NaN: none),
  ``world_to_export`` (3, 3).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from stratapose.body.layout import JOINTS
from stratapose.errors import InputError

__all__ = ["write_csv", "write_npz"]


def _names(tracks, attr: str) -> list[str]:
    out: list[str] = []
    for t in tracks:
        out += [n for n in getattr(t, attr) if n not in out]
    return out


def write_csv(tracks, frames: np.ndarray, joints: list[np.ndarray], fps: float, folder: Path) -> list[Path]:
    """Write ``poses.csv``; ``joints``: per track (F, 15, 3) export coordinates."""
    params, parts = _names(tracks, "param_names"), _names(tracks, "parts")
    header = (["frame", "time_s", "person", "absent"] + [f"{j}.{a}" for j in JOINTS for a in "xyz"]
              + [f"params.{p}" for p in params] + [f"confidence.{p}" for p in parts] + [f"lost.{p}" for p in parts])
    path = folder / "poses.csv"
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k, f in enumerate(frames):
            for t, J in zip(tracks, joints):
                row = [int(f), repr(float(f) / fps), t.id, int(t.absent[k])]
                if t.absent[k]:
                    row += [""] * (len(header) - len(row))
                else:
                    row += [repr(float(v)) for v in J[k].reshape(-1)]
                    pv = dict(zip(t.param_names, t.params[k]))
                    row += ["" if not np.isfinite(pv.get(p, np.nan)) else repr(float(pv[p])) for p in params]
                    cv = dict(zip(t.parts, t.confidence[k]))
                    row += ["" if not np.isfinite(cv.get(p, np.nan)) else repr(float(cv[p])) for p in parts]
                    lv = dict(zip(t.parts, t.lost[k]))
                    row += ["" if p not in lv else int(lv[p]) for p in parts]
                w.writerow(row)
    return [path]


def write_npz(tracks, frames: np.ndarray, joints: list[np.ndarray], fps: float, meta: dict, folder: Path) -> list[Path]:
    """Write ``poses.npz``; ``meta``: units, up, smooth_hz, world_to_export."""
    first = tracks[0]
    for t in tracks[1:]:
        if t.param_names != first.param_names or t.parts != first.parts:
            raise InputError(f"--format npz: {first.id} ({first.body_model}) and {t.id} ({t.body_model}) have "
                             f"different parameters or parts; export them one at a time with --person")
    stack = lambda attr: np.stack([getattr(t, attr) for t in tracks], axis=1)  # noqa: E731
    arrays = {
        "joints": (np.stack(joints, axis=1), ["frame", "person", "joint", "xyz"]),
        "params": (stack("params"), ["frame", "person", "param"]),
        "confidence": (stack("confidence"), ["frame", "person", "part"]),
        "lost": (stack("lost"), ["frame", "person", "part"]),
        "absent": (stack("absent"), ["frame", "person"]),
        "frames": (np.asarray(frames, np.int64), ["frame"]),
        "time_s": (np.asarray(frames, float) / fps, ["frame"]),
        "people": (np.array([t.id for t in tracks]), ["person"]),
        "joint_names": (np.array(JOINTS), ["joint"]),
        "param_names": (np.array(first.param_names), ["param"]),
        "part_names": (np.array(first.parts), ["part"]),
        "world_to_export": (np.asarray(meta["world_to_export"], float), ["export_axis", "world_axis"]),
    }
    out: dict[str, np.ndarray] = {}
    for name, (value, axes) in arrays.items():
        out[name] = value
        out[f"{name}_axes"] = np.array(axes)
    hz = meta.get("smooth_hz")
    out.update(units=np.array(meta["units"]), up=np.array(meta["up"]), fps=np.array(float(fps)),
               smooth_hz=np.array(np.nan if hz is None else float(hz)))
    path = folder / "poses.npz"
    np.savez_compressed(path, **out)
    return [path]
