"""A tiny BVH take for the synth and benchmark tests, written by the test itself.

A Bandai-named skeleton (centimetres, Y up) whose joints all hang rigidly off the root,
with no rotation channel moving: every joint's position at source frame ``i`` is its rest
position plus the root position channels, so a test can compute the truth of any playback
with numpy alone.

Imported by the test modules (tests/conftest.py puts this folder on ``sys.path``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["SOURCE_FPS", "root_path_cm", "write_tiny_bvh", "synth_frame"]

SOURCE_FPS = 120.0

#: (name, parent, offset in cm) in file order; end sites are named <parent>_End
_JOINTS = [
    ("Hips", None, (0.0, 95.0, 0.0)),
    ("UpperLeg_L", "Hips", (9.0, -4.0, 0.0)), ("LowerLeg_L", "UpperLeg_L", (0.0, -43.0, 2.0)),
    ("Foot_L", "LowerLeg_L", (0.0, -42.0, -2.0)), ("Toes_L", "Foot_L", (0.0, -6.0, 13.0)),
    ("UpperLeg_R", "Hips", (-9.0, -4.0, 0.0)), ("LowerLeg_R", "UpperLeg_R", (0.0, -43.0, 2.0)),
    ("Foot_R", "LowerLeg_R", (0.0, -42.0, -2.0)), ("Toes_R", "Foot_R", (0.0, -6.0, 13.0)),
    ("Neck", "Hips", (0.0, 52.0, 0.0)), ("Head", "Neck", (0.0, 10.0, 1.0)),
    ("UpperArm_L", "Neck", (18.0, -4.0, 0.0)), ("LowerArm_L", "UpperArm_L", (4.0, -28.0, 3.0)),
    ("Hand_L", "LowerArm_L", (2.0, -25.0, 6.0)),
    ("UpperArm_R", "Neck", (-18.0, -4.0, 0.0)), ("LowerArm_R", "UpperArm_R", (-4.0, -28.0, 3.0)),
    ("Hand_R", "LowerArm_R", (-2.0, -25.0, 6.0)),
]
_LEAVES = ("Toes_L", "Toes_R", "Head", "Hand_L", "Hand_R")


def root_path_cm(t: np.ndarray) -> np.ndarray:
    """Root position (F, 3), cm, Y up, at times ``t`` (s): a sway along x and a drift along z."""
    t = np.asarray(t, float)
    return np.stack([40.0 * np.sin(2 * np.pi * 0.6 * t), np.zeros_like(t), 30.0 * t + 8.0 * np.sin(2 * np.pi * t)], -1)


def rest_positions_cm() -> dict[str, np.ndarray]:
    """World rest position (cm, Y up) of every joint with the root at the origin."""
    pos: dict[str, np.ndarray] = {}
    for name, parent, off in _JOINTS:
        pos[name] = np.asarray(off) if parent is None else pos[parent] + np.asarray(off)
    pos["Hips"] = np.zeros(3)
    return pos


def write_tiny_bvh(path: Path, frames: int = 240, root_path=None) -> Path:
    """Write the take (``frames`` frames at ``SOURCE_FPS``) to ``path``; ``root_path`` (times s ->
    (F, 3) cm, Y up) replaces :func:`root_path_cm`."""
    children: dict[str | None, list] = {}
    for j in _JOINTS:
        children.setdefault(j[1], []).append(j)
    lines = ["HIERARCHY"]

    def block(j, depth):
        name, parent, off = j
        ind = "  " * depth
        off = (0.0, 0.0, 0.0) if parent is None else off
        lines.append(f"{ind}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {off[0]} {off[1]} {off[2]}")
        chans = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if parent is None else \
            "3 Zrotation Xrotation Yrotation"
        lines.append(f"{ind}  CHANNELS {chans}")
        for c in children.get(name, []):
            block(c, depth + 1)
        if name in _LEAVES:
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET 0 -1 0", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    block(_JOINTS[0], 0)
    t = np.arange(frames) / SOURCE_FPS
    root = (root_path_cm if root_path is None else root_path)(t) + np.array(_JOINTS[0][2])
    n_rot = 3 * (len(_JOINTS) - 1)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / SOURCE_FPS:.10f}"]
    for r in root:
        lines.append(" ".join(f"{v:.6f}" for v in r) + " 0 0 0" + " 0" * n_rot)
    path.write_text("\n".join(lines) + "\n")
    return path


def synth_frame(folder: Path, frame: int):
    """A synth scene's frame as the tracker sees it: ``(scene, images, silhouettes, truth joints
    (15, 3) of alice)``, the silhouettes from the scene's own segmentation."""
    import json

    from stratapose.body.layout import JOINTS
    from stratapose.scene.load import load_scene
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes

    scene = load_scene(folder, truth=False)
    with FrameReader(scene) as reader:
        images = reader.read(frame)
        sils = Silhouettes(scene, reader).masks(frame, images)
    truth = {o["frame"]: o for o in map(json.loads, (Path(folder) / "groundtruth.jsonl").read_text().splitlines())}
    joints = np.array([truth[frame]["people"]["alice"]["joints"][j] for j in JOINTS])
    return scene, images, sils, joints
