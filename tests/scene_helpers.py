"""Small scene folders built by hand for the scene tests (anipose TOML, person files, frames).

Imported by the test modules (tests/conftest.py puts this folder on ``sys.path``).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from stratapose.body.layout import JOINTS

__all__ = ["SIZE", "write_calibration", "init_object", "build_scene"]

SIZE = (32, 24)


def write_calibration(path: Path, names, size=SIZE) -> None:
    text = []
    for i, name in enumerate(names):
        text.append(
            f'[cam_{i}]\nname = "{name}"\nsize = [{size[0]}, {size[1]}]\n'
            f"matrix = [[40.0, 0.0, {size[0] / 2}], [0.0, 40.0, {size[1] / 2}], [0.0, 0.0, 1.0]]\n"
            f"distortions = [0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, {0.3 * i}, 0.0]\n"
            f"translation = [0.0, 0.0, 4.0]\n"
        )
    text.append('[metadata]\nnote = "test"\n')
    path.write_text("\n".join(text))


def init_object(frame: int, ids) -> dict:
    return {"frame": frame, "people": {pid: {"joints": {name: [0.1 * i, 0.2 * k, 1.0 + 0.05 * i]
                                                        for i, name in enumerate(JOINTS)}}
                                       for k, pid in enumerate(ids)}}


def build_scene(root: Path, cameras=("cam0", "cam1"), frames=range(3), people=("alice",),
                ext=".png", size=SIZE, extra="", segmentation="") -> Path:
    """A small valid scene folder built by hand (anipose TOML, person files, PNG frames)."""
    root.mkdir(parents=True, exist_ok=True)
    write_calibration(root / "calibration.toml", cameras, size)
    (root / "people").mkdir(exist_ok=True)
    for pid in people:
        (root / "people" / f"{pid}.toml").write_text(f'format_version = 1\nid = "{pid}"\nheight = 1.7\n')
    rng = np.random.default_rng(0)
    for cam in cameras:
        d = root / "images" / cam
        d.mkdir(parents=True, exist_ok=True)
        for f in frames:
            img = rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)
            assert cv2.imwrite(str(d / f"{f:06d}{ext}"), img)
    (root / "init.json").write_text(json.dumps(init_object(min(frames), people)))
    people_toml = "".join(f'[[people]]\nid = "{p}"\nmodel = "people/{p}.toml"\n' for p in people)
    (root / "scene.toml").write_text(
        'format_version = 1\nname = "test"\nfps = 25.0\nup = "+z"\n'
        f'calibration = "calibration.toml"\n{extra}\n{segmentation}\n{people_toml}')
    return root
