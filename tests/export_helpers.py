"""A small tracked synthetic take shared by the export tests, and readers of its truth.

Imported by name by the test modules (tests/conftest.py puts this folder on ``sys.path``), so
the take is synthesised and tracked once per session whichever export test asks first.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from stratapose.cli import main

__all__ = ["JOINTS15", "tracked_take", "read_poses", "z_up_to_y_up", "with_absent"]

JOINTS15 = ("pelvis", "thorax", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
            "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")
N_FRAMES = 8
_CACHE: dict[str, tuple[Path, Path]] = {}


def tracked_take(tmp_path_factory) -> tuple[Path, Path]:
    """(scene, out): two people, 8 frames, 3 cameras at 160x120, 40 particles; the scene is Z-up."""
    if "take" not in _CACHE:
        root = tmp_path_factory.mktemp("export-take")
        scene, out = root / "scene", root / "track"
        assert main(["synth", str(scene), "--people", "2", "--num-frames", str(N_FRAMES), "--cameras", "3",
                     "--size", "160x120", "--no-progress"]) == 0
        assert main(["track", str(scene), "-o", str(out), "--particles", "40", "--no-progress"]) == 0
        _CACHE["take"] = (scene, out)
    return _CACHE["take"]


def read_poses(path: Path) -> tuple[list[int], dict[str, np.ndarray]]:
    """Frames and per person (F, 15, 3) joints of a poses.jsonl, read with json (NaN where absent)."""
    lines = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    frames = [o["frame"] for o in lines]
    ids = sorted({pid for o in lines for pid in o["people"]})
    out = {pid: np.full((len(lines), 15, 3), np.nan) for pid in ids}
    for k, o in enumerate(lines):
        for pid, entry in o["people"].items():
            if not entry.get("absent"):
                out[pid][k] = [entry["joints"][j] for j in JOINTS15]
    return frames, out


def z_up_to_y_up(p: np.ndarray) -> np.ndarray:
    """The documented turn of a Z-up world into a Y-up export: (x, y, z) -> (x, z, -y)."""
    p = np.asarray(p, float)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def with_absent(out: Path, dest: Path, absent: dict[str, list[int]]) -> Path:
    """A copy of the tracker output ``out`` in which each person is reported absent
    (``"absent": true``, no joints or params) in the given frames."""
    shutil.copytree(out, dest)
    lines = []
    for line in (out / "poses.jsonl").read_text().splitlines():
        obj = json.loads(line)
        for pid, frames in absent.items():
            if obj["frame"] in frames:
                obj["people"][pid] = {"absent": True}
        lines.append(json.dumps(obj))
    (dest / "poses.jsonl").write_text("\n".join(lines) + "\n")
    return dest
