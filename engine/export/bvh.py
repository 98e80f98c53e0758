"""BVH export: one file per person (``<id>.bvh``) and a sidecar ``<id>.bvh.json``.

The hierarchy and the rotations are :mod:`stratapose.export.skeleton`'s. Every joint has
``CHANNELS 3 Zrotation Xrotation Yrotation`` (the root ``CHANNELS 6 Xposition Yposition
Zposition Zrotation Xrotation Yrotation``): angles in degrees, the local rotation is
``Rz(z) Rx(x) Ry(y)`` (rotations about the joint's parent-frame axes applied in the order
listed, as Blender and other BVH readers compose them), and a joint's world transform is
its parent's, then its ``OFFSET``, then that rotation. The root's ``OFFSET`` is zero and
its position channels are its world position. ``Frame Time`` is ``1 / fps``. Each angle
track is unwrapped over time (no jumps of 360 degrees between frames).

A BVH has no gaps: every frame from the first to the last exported is written. A frame in
which the person is absent holds the pose of the last frame present before it (the first
present frame for a leading gap); the sidecar lists those frames (``absent_frames``) and the
frames with parts the tracker flagged lost (``lost``: frame -> parts), which are written as
tracked.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from stratapose.errors import InputError
from stratapose.export.axes import UNITS, to_export, world_to_export
from stratapose.export.skeleton import (BVH_JOINTS, HEAD_ROTATION, PARENTS, AT_JOINT, build_skeleton,
                                        forward_kinematics, local_rotations, solve_rotations)
from stratapose.body.layout import JOINT_INDEX

__all__ = ["ROTATION_ORDER", "CHANNELS", "euler_zxy", "matrix_zxy", "held_frames", "write_person"]

#: The rotation channels of every joint, in file order.
ROTATION_ORDER = "ZXY"
CHANNELS = ("Zrotation", "Xrotation", "Yrotation")


def euler_zxy(R: np.ndarray) -> np.ndarray:
    """Angles (..., 3) in radians ``(z, x, y)`` with ``R = Rz(z) Rx(x) Ry(y)`` for rotations
    R (..., 3, 3); at gimbal lock (x = +-90 degrees) y is 0."""
    x = np.arctan2(R[..., 2, 1], np.hypot(R[..., 2, 0], R[..., 2, 2]))
    locked = np.hypot(R[..., 2, 0], R[..., 2, 2]) < 1e-9
    z = np.where(locked, np.arctan2(R[..., 1, 0], R[..., 0, 0]), np.arctan2(-R[..., 0, 1], R[..., 1, 1]))
    y = np.where(locked, 0.0, np.arctan2(-R[..., 2, 0], R[..., 2, 2]))
    return np.stack([z, x, y], axis=-1)


def matrix_zxy(angles: np.ndarray) -> np.ndarray:
    """``Rz(z) Rx(x) Ry(y)`` (..., 3, 3) of angles (..., 3) in radians ``(z, x, y)``."""
    z, x, y = (angles[..., k] for k in range(3))
    cz, sz, cx, sx, cy, sy = np.cos(z), np.sin(z), np.cos(x), np.sin(x), np.cos(y), np.sin(y)
    return np.stack([
        np.stack([cz * cy - sz * sx * sy, -sz * cx, cz * sy + sz * sx * cy], -1),
        np.stack([sz * cy + cz * sx * sy, cz * cx, sz * sy - cz * sx * cy], -1),
        np.stack([-cx * sy, sx, cx * cy], -1),
    ], -2)


def held_frames(absent: np.ndarray) -> np.ndarray:
    """Index (F,) of the frame whose pose each frame writes: itself when present, else the last
    present frame before it, else the first present frame."""
    present = np.flatnonzero(~absent)
    if present.size == 0:
        raise ValueError("no present frame")
    idx = np.arange(len(absent))
    last = np.maximum.accumulate(np.where(~absent, idx, -1))
    return np.where(last >= 0, last, present[0])


def _hierarchy(skeleton) -> list[str]:
    lines = ["HIERARCHY"]
    children = {n: [c for c in BVH_JOINTS if PARENTS[c] == n] for n in BVH_JOINTS}

    def emit(name: str, depth: int) -> None:
        pad = "\t" * depth
        root = PARENTS[name] is None
        lines.append(f"{pad}{'ROOT' if root else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.6f}" for v in skeleton.offsets[name]))
        chans = (("Xposition", "Yposition", "Zposition") if root else ()) + CHANNELS
        lines.append(f"{pad}\tCHANNELS {len(chans)} " + " ".join(chans))
        for child in children[name]:
            emit(child, depth + 1)
        if name in skeleton.end_sites:
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET " + " ".join(f"{v:.6f}" for v in skeleton.end_sites[name]))
            lines.append(f"{pad}\t}}")
        lines.append(f"{pad}}}")

    emit("pelvis", 0)
    return lines


def write_person(track, frames: np.ndarray, joints_world: np.ndarray, fps: float, rotation: np.ndarray,
                 units: str, up: str, folder: Path, meta: dict, params: np.ndarray | None = None) -> list[Path]:
    """Write ``<id>.bvh`` and ``<id>.bvh.json`` into ``folder``; returns their paths.

    Parameters
    ----------
    track : the person's :class:`~stratapose.export.tracks.PersonTrack`.
    frames : (F,) scene frame numbers.
    joints_world : (F, 15, 3) world joints in metres (smoothed or not), NaN where absent.
    rotation : (3, 3) world -> export axes; units : export units; up : ``"y"`` or ``"z"``.
    meta : extra keys for the sidecar (source, smoothing).
    params : (F, P) the body model's parameters (smoothed like the joints), default the
        track's; only a head rotation is read from them (``neck-25``).
    """
    absent = track.absent
    if absent.all():
        raise InputError(f"{track.id} is absent in every exported frame: no pose to write as BVH (choose other "
                         f"--frames, or the other people with --person)")
    scale = UNITS[units]
    rest = world_to_export("+y", up)  # the model rest frame (x left, y up, z forward) in export axes
    skeleton = build_skeleton(track.person, rest, scale)
    src = held_frames(absent)
    joints = to_export(joints_world[src], rotation, units)
    params = track.params if params is None else params
    head = None
    if track.body_model in HEAD_ROTATION and np.all(np.isfinite(params[src][:, HEAD_ROTATION[track.body_model]])):
        head = params[src][:, HEAD_ROTATION[track.body_model]]
    root, G = solve_rotations(skeleton, joints, head)
    local = local_rotations(G)
    angles = {n: np.unwrap(euler_zxy(local[n]), axis=0) for n in BVH_JOINTS}
    posed = forward_kinematics(skeleton, root, {n: matrix_zxy(angles[n]) for n in BVH_JOINTS})
    err = np.stack([np.linalg.norm(posed[n] - joints[:, JOINT_INDEX[AT_JOINT[n]]], axis=-1) for n in BVH_JOINTS], 1)
    lines = _hierarchy(skeleton)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {1.0 / fps:.9f}"]
    deg = {n: np.degrees(angles[n]) for n in BVH_JOINTS}
    for k in range(len(frames)):
        values = list(root[k]) + [v for n in BVH_JOINTS for v in deg[n][k]]
        lines.append(" ".join(f"{v:.6f}" for v in values))
    bvh_path = folder / f"{track.id}.bvh"
    bvh_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    lost = {str(int(f)): [p for p, flag in zip(track.parts, track.lost[k]) if flag]
            for k, f in enumerate(frames) if track.lost[k].any() and not absent[k]}
    sidecar = {
        "person": track.id, "file": bvh_path.name, "frames": [int(frames[0]), int(frames[-1])],
        "bvh_frame_of_scene_frame": "bvh frame k (0-based) is scene frame frames[0] + k",
        "fps": fps, "frame_time_s": 1.0 / fps, "units": units, "up": up, "rotation_order": ROTATION_ORDER,
        "channels": list(CHANNELS), "rest_pose": "T-pose facing " + ("+z" if up == "y" else "-y"),
        "world_to_export": rotation.tolist(), "body_model": track.body_model,
        "absent_fill": "hold: the last present frame before (the first present frame for a leading gap)",
        "absent_frames": [int(f) for f, a in zip(frames, absent) if a],
        "lost": lost,
        "fit_mm": {"max": float(np.max(err) * 1000.0 / scale), "mean": float(np.mean(err) * 1000.0 / scale),
                   "max_per_joint": {n: float(np.max(err[:, i]) * 1000.0 / scale) for i, n in enumerate(BVH_JOINTS)},
                   "note": "distance of the BVH's joints from the exported (held, smoothed) tracks"},
        **meta,
    }
    side = folder / f"{track.id}.bvh.json"
    side.write_text(json.dumps(sidecar, indent=2) + "\n", encoding="utf-8")
    return [bvh_path, side]

