"""Start poses from another tool's output (``stratapose init --from FILE``).

- **TRC** (Pose2Sim, OpenSim): markers named on the fourth header line, ``Frame#`` and
  ``Time`` columns then X/Y/Z per marker. Markers are mapped to the 15 joints by name, for
  the common marker sets (:data:`MARKER_SETS`: OpenPose BODY_25, COCO-17, HALPE-26 / Pose2Sim,
  and this project's own 15 names), detected from the names unless given. Axes: ``axes =
  "z,x,y"`` means world = (Z_trc, X_trc, Y_trc) (a leading ``-`` flips one).
- **poses.jsonl** (or any file of frame objects, e.g. another run's output): the line of the
  frame, its people's 15 joints.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from stratapose.body.layout import JOINTS
from stratapose.errors import InputError

__all__ = ["MARKER_SETS", "read_trc", "parse_axes", "joints_from_markers", "start_pose_from_trc",
           "start_pose_from_frame_objects"]

#: Per marker set, each joint as the mean of these markers (first list whose markers are all
#: present wins). pelvis is the midpoint of the hips and thorax of the shoulders (the
#: conventions); head is the head centre: the ears' midpoint, else the head marker with the
#: nose, else the nose.
_LIMBS = {f"{s}_{j}": [[f"{S}{J}"]] for s, S in (("l", "L"), ("r", "R"))
          for j, J in (("shoulder", "Shoulder"), ("elbow", "Elbow"), ("wrist", "Wrist"), ("hip", "Hip"),
                       ("knee", "Knee"), ("ankle", "Ankle"))}
_TORSO = {"pelvis": [["LHip", "RHip"], ["MidHip"], ["Hip"]],
          "thorax": [["LShoulder", "RShoulder"], ["Neck"]],
          "head": [["LEar", "REar"], ["Head", "Nose"], ["Head"], ["Nose"]]}
MARKER_SETS: dict[str, dict[str, list[list[str]]]] = {
    "body25": {**_TORSO, **_LIMBS},
    "coco": {**_TORSO, **_LIMBS},
    "halpe": {**_TORSO, **_LIMBS},
    "stratapose": {j: [[j]] for j in JOINTS},
}
#: Marker names that identify a set when ``markers="auto"``.
_SIGNATURES = {"stratapose": {"pelvis", "thorax", "l_wrist"}, "body25": {"MidHip", "Neck", "LBigToe"},
               "halpe": {"Hip", "Neck", "Head"}, "coco": {"LEar", "REar", "LHip"}}


def read_trc(path: str | Path) -> tuple[list[str], np.ndarray, np.ndarray, str]:
    """Read a TRC file.

    Returns
    -------
    names : the marker names (M).
    frames : (F,) int the ``Frame#`` column.
    data : (F, M, 3) float, NaN where a cell is empty.
    units : the header's Units ("m", "mm", ...).
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise InputError(f"{path}: not a TRC file (the first line must start with PathFileType)")
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    header = dict(zip([k.strip() for k in keys], [v.strip() for v in values]))
    units = header.get("Units", "m")
    cols = lines[3].split("\t")
    if len(cols) < 3 or cols[0].strip() != "Frame#":
        raise InputError(f"{path}: line 4 must start with Frame# and Time, then the marker names")
    names = [c.strip() for c in cols[2:] if c.strip()]
    rows, frames = [], []
    for k, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.split("\t")
        try:
            frames.append(int(float(cells[0])))
        except ValueError:
            raise InputError(f"{path}:{k}: Frame# must be a number, got {cells[0]!r}") from None
        vals = np.full(3 * len(names), np.nan)
        for i, c in enumerate(cells[2:2 + 3 * len(names)]):
            try:
                vals[i] = float(c) if c.strip() else np.nan
            except ValueError:
                raise InputError(f"{path}:{k}: column {i + 3} is not a number: {c!r}") from None
        rows.append(vals.reshape(len(names), 3))
    if not rows:
        raise InputError(f"{path}: no data rows")
    scale = {"m": 1.0, "cm": 0.01, "mm": 0.001}.get(units.lower())
    if scale is None:
        raise InputError(f"{path}: Units {units!r}: expected m, cm or mm")
    return names, np.array(frames, np.int64), np.stack(rows) * scale, units


def parse_axes(text: str) -> tuple[np.ndarray, np.ndarray]:
    """``"z,x,y"`` -> (index (3,), sign (3,)): world axis k = sign[k] * file axis index[k]."""
    parts = [p.strip().lower() for p in str(text).split(",")]
    if len(parts) != 3:
        raise InputError(f"--axes must name three axes like z,x,y (or -y,x,z), got {text!r}")
    index, sign = [], []
    for p in parts:
        neg = p.startswith("-")
        a = p.lstrip("+-")
        if a not in ("x", "y", "z"):
            raise InputError(f"--axes {text!r}: {p!r} is not x, y or z (with an optional sign)")
        index.append("xyz".index(a))
        sign.append(-1.0 if neg else 1.0)
    if sorted(index) != [0, 1, 2]:
        raise InputError(f"--axes {text!r}: each of x, y and z once")
    return np.array(index), np.array(sign)


def _detect(names: Sequence[str]) -> str:
    have = set(names)
    for name, sig in _SIGNATURES.items():
        if sig <= have:
            return name
    return "coco"


def joints_from_markers(names: Sequence[str], data: np.ndarray, markers: str = "auto",
                        where: str = "markers") -> np.ndarray:
    """The 15 joints (..., 15, 3) from marker positions (..., M, 3) named ``names``."""
    if markers == "auto":
        markers = _detect(names)
    if markers not in MARKER_SETS:
        raise InputError(f"--markers: expected auto or one of {sorted(MARKER_SETS)}, got {markers!r}")
    index = {n: i for i, n in enumerate(names)}
    out = np.full(data.shape[:-2] + (len(JOINTS), 3), np.nan)
    missing = []
    for j, joint in enumerate(JOINTS):
        for option in MARKER_SETS[markers][joint]:
            if all(m in index for m in option):
                out[..., j, :] = np.mean([data[..., index[m], :] for m in option], axis=0)
                break
        else:
            missing.append(joint)
    if missing:
        raise InputError(f"{where}: marker set {markers!r}: no markers for {missing} (markers: {', '.join(names)})")
    return out


def start_pose_from_trc(path: str | Path, frame: int, person: str, *, axes: str = "x,y,z", markers: str = "auto",
                        first_frame: int | None = None) -> dict:
    """A frame object for scene frame ``frame`` from a TRC file's row.

    Parameters
    ----------
    frame : the scene frame.
    person : the scene person id the TRC's markers belong to.
    axes : world axes in terms of the file's (see :func:`parse_axes`).
    first_frame : the TRC ``Frame#`` of scene frame 0 (default: the file's first ``Frame#``,
        so that Frame# 1 is scene frame 0 in a file that starts at 1).
    """
    names, frames, data, _ = read_trc(path)
    base = int(frames[0]) if first_frame is None else int(first_frame)
    want = base + int(frame)
    rows = np.nonzero(frames == want)[0]
    if not len(rows):
        raise InputError(f"{path}: no row with Frame# {want} (scene frame {frame}; its Frame# run "
                         f"{frames[0]}..{frames[-1]})")
    index, sign = parse_axes(axes)
    X = data[rows[0]][:, index] * sign
    joints = joints_from_markers(names, X, markers, str(path))
    bad = [JOINTS[j] for j in range(len(JOINTS)) if not np.all(np.isfinite(joints[j]))]
    if bad:
        raise InputError(f"{path}: Frame# {want}: empty cells for {bad}")
    return {"frame": int(frame), "people": {person: {"joints": {n: [float(v) for v in joints[j]]
                                                                for j, n in enumerate(JOINTS)}}}}


def start_pose_from_frame_objects(path: str | Path, frame: int, people: Sequence[str]) -> dict:
    """The frame object of ``frame`` in a jsonl file of frame objects (e.g. poses.jsonl), with
    the 15 joints of ``people``."""
    from stratapose.scene.frame_objects import check_frame_object, read_frame_objects

    objs = read_frame_objects(Path(path), list(people))
    for obj in objs:
        if obj.get("frame") == frame:
            keep = {"frame": int(frame), "people": {pid: {"joints": obj["people"][pid]["joints"]}
                                                    for pid in people if pid in obj.get("people", {})}}
            problems = check_frame_object(keep, f"{path} frame {frame}", list(people), complete=True)
            if problems:
                raise InputError("\n".join(problems))
            return keep
    raise InputError(f"{path}: no line for frame {frame}")
