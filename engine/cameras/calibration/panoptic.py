"""CMU Panoptic ``camera_parameters.json`` (translations in centimetres -> metres): :func:`read_panoptic`.

Formats' overview: see :mod:`stratapose.cameras.calibration.load`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import _where, _read_text, _numbers, _size, _rotation_matrix, _camera, _named_entry, _rig, PathLike

__all__ = ["read_panoptic"]

_PANOPTIC_KEYS = ("name", "resolution", "K", "distCoef", "R", "t")


def read_panoptic(path: PathLike, types: Sequence[str] | None = ("hd",)) -> CameraRig:
    """Read a CMU Panoptic ``camera_parameters.json``.

    ``cameras[]`` with ``name``, ``resolution`` [w, h], ``K``, ``distCoef``
    (k1 k2 p1 p2 k3), ``R`` and ``t`` (centimetres, converted to metres).

    Parameters
    ----------
    types : sequence of str or None
        Keep only cameras whose ``type`` is one of these (default: HD cameras;
        the full Panoptic file also lists VGA and Kinect cameras). Cameras
        without a ``type`` key are always kept; None keeps every camera.
    """
    path = Path(path)
    try:
        data = json.loads(_read_text(path))
    except json.JSONDecodeError as exc:
        raise CalibrationError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("cameras"), list):
        raise CalibrationError(f"{path}: expected an object with a list 'cameras'")
    cameras = []
    for i, entry in enumerate(data["cameras"]):
        if not isinstance(entry, dict):
            raise CalibrationError(f"{path}: cameras[{i}] is not an object")
        label = entry.get("name", f"cameras[{i}]")
        where = _where(path, label)
        if types is not None and "type" in entry and entry["type"] not in types:
            continue
        name = _named_entry(entry, _PANOPTIC_KEYS, where)
        size = _size(entry["resolution"], where, "resolution")
        K = _numbers(entry["K"], where, "K", [(3, 3)])
        dist = _numbers(entry["distCoef"], where, "distCoef", [(4,), (5,)])
        R = _rotation_matrix(_numbers(entry["R"], where, "R", [(3, 3)]), where, "R")
        t = _numbers(entry["t"], where, "t", [(3,), (3, 1)]).reshape(3) / 100.0
        cameras.append(_camera(path, Camera, name, size, K, dist, R, t))
    if not cameras and data["cameras"]:
        raise CalibrationError(f"{path}: no camera of type {list(types or [])}")
    return _rig(path, cameras)
