"""Small takes for the picture tests (render, sheets, plots): a synth scene and poses.jsonl
lines made from its truth, and an independent projection of joints; and the size and track
options of the kill-and-resume take (the ``numpy_take`` fixture of conftest.py).

Imported by the test modules (tests/conftest.py puts this folder on ``sys.path``). The
projection reads the scene's anipose calibration with ``tomllib`` and projects with
``cv2.projectPoints``, independently of the package's camera code.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import cv2
import numpy as np

__all__ = ["wave_with_hanging_arm", "NUMPY_TAKE_FRAMES", "NUMPY_TAKE_ARGS", "JOINTS", "PARTS", "COLOURS", "synth_scene", "read_truth", "read_cameras", "project_cv",
           "poses_line", "write_poses", "near_colour", "read_video"]

JOINTS = ["pelvis", "thorax", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
          "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"]
PARTS = ["torso", "l_arm", "r_arm", "l_leg", "r_leg"]
#: The kill-and-resume take (tests/test_resume.py, tests/test_batch.py): its frames, and the
#: track options it is run with (the NumPy backend: a frame takes long enough to be interrupted).
NUMPY_TAKE_FRAMES = 12
NUMPY_TAKE_ARGS = ("--particles", "40", "--backend", "numpy", "--no-progress")
#: The person colours the docs give (BGR), in [[people]] order: green, yellow.
COLOURS = [(0, 255, 0), (0, 255, 255)]


def synth_scene(folder: Path, people: int = 2, frames: int = 6, cameras: int = 3, size: str = "320x240") -> Path:
    from stratapose.cli import main

    assert main(["synth", str(folder), "--people", str(people), "--num-frames", str(frames), "--cameras",
                 str(cameras), "--size", size, "--no-progress"]) == 0
    return folder


def read_truth(scene: Path) -> dict[int, dict[str, np.ndarray]]:
    """frame -> person -> (15, 3) joints from groundtruth.jsonl."""
    out = {}
    for line in (scene / "groundtruth.jsonl").read_text().splitlines():
        obj = json.loads(line)
        out[obj["frame"]] = {pid: np.array([e["joints"][n] for n in JOINTS], float) for pid, e in obj["people"].items()}
    return out


def read_cameras(scene: Path) -> dict[str, dict]:
    """camera name -> {size, K, dist, rvec, tvec} from the scene's anipose calibration."""
    cal = tomllib.loads((scene / "calibration.toml").read_text())
    out = {}
    for key, cam in cal.items():
        if key == "metadata":
            continue
        out[cam["name"]] = {"size": tuple(cam["size"]), "K": np.array(cam["matrix"], float),
                            "dist": np.array(cam["distortions"], float), "rvec": np.array(cam["rotation"], float),
                            "tvec": np.array(cam["translation"], float)}
    return out


def project_cv(cam: dict, X: np.ndarray) -> np.ndarray:
    """(N, 2) pixels of world points (N, 3) with cv2.projectPoints."""
    uv, _ = cv2.projectPoints(np.asarray(X, np.float64).reshape(-1, 1, 3), cam["rvec"], cam["tvec"], cam["K"],
                              cam["dist"])
    return uv.reshape(-1, 2)


def poses_line(frame: int, people: dict[str, dict]) -> str:
    """A poses.jsonl line; per person {"joints": (15, 3), "params": (22,) or None, "confidence":
    (5,), "lost": [...]} or {"absent": True}."""
    obj = {"frame": frame, "people": {}}
    for pid, e in people.items():
        if e.get("absent"):
            obj["people"][pid] = {"absent": True}
            continue
        entry = {"joints": {n: [float(v) for v in e["joints"][j]] for j, n in enumerate(JOINTS)}}
        if e.get("params") is not None:
            entry["params"] = [float(v) for v in e["params"]]
        entry["confidence"] = {p: float(c) for p, c in zip(PARTS, e["confidence"])}
        entry["lost"] = list(e.get("lost", []))
        obj["people"][pid] = entry
    return json.dumps(obj) + "\n"


def write_poses(out: Path, lines: list[str]) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    (out / "poses.jsonl").write_text("".join(lines))
    return out


def near_colour(img: np.ndarray, uv: np.ndarray, colour, radius: int = 2, tol: float = 60.0) -> np.ndarray:
    """(N,) bool: some pixel within ``radius`` of each point ``uv`` (N, 2) is within ``tol``
    (Euclidean, BGR) of ``colour``."""
    h, w = img.shape[:2]
    out = np.zeros(len(uv), bool)
    c = np.asarray(colour, float)
    for i, (u, v) in enumerate(np.rint(uv).astype(int)):
        y0, y1, x0, x1 = max(0, v - radius), min(h, v + radius + 1), max(0, u - radius), min(w, u + radius + 1)
        if y1 <= y0 or x1 <= x0:
            continue
        patch = img[y0:y1, x0:x1].astype(float)
        out[i] = (np.linalg.norm(patch - c, axis=-1) < tol).any()
    return out


def read_video(path: Path) -> list[np.ndarray]:
    """Every frame of a video, decoded with OpenCV."""
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), path
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


def wave_with_hanging_arm(out: Path, num_frames: int, cameras: int, size: tuple[int, int]) -> Path:
    """A synth wave (the left arm raised) written to ``out`` whose init.json has the left arm
    hanging: the arm is lost from the first frame (the recovery tests)."""
    import json

    from stratapose.synth.take import synthesise

    synthesise(out, motion="wave", num_frames=num_frames, cameras=cameras, size=size)
    init = json.loads((out / "init.json").read_text())
    j = init["people"]["alice"]["joints"]
    sh = j["l_shoulder"]
    j["l_elbow"] = [sh[0] - 0.02, sh[1] - 0.04, sh[2] - 0.28]
    j["l_wrist"] = [sh[0] - 0.02, sh[1] - 0.05, sh[2] - 0.55]
    (out / "init.json").write_text(json.dumps(init))
    return out
