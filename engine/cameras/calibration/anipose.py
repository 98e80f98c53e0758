"""anipose / Pose2Sim calibration TOML: :func:`read_anipose` and its writer :func:`write_anipose`.

Formats' overview and :func:`~stratapose.cameras.calibration.load.load_calibration`: see
:mod:`stratapose.cameras.calibration.load`.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import _read_text, _numbers, _size, _camera, _named_entry, _rig, PathLike

__all__ = ["read_anipose", "write_anipose"]

_ANIPOSE_KEYS = ("name", "size", "matrix", "distortions", "rotation", "translation")


def read_anipose(path: PathLike) -> CameraRig:
    """Read an anipose / Pose2Sim calibration TOML.

    Every table but ``[metadata]`` is a camera with ``name``, ``size = [w, h]``,
    ``matrix`` (3x3), ``distortions`` (4 or 5), ``rotation`` (Rodrigues, radians)
    and ``translation`` (metres); ``fisheye = true`` is an error. Cameras are
    in file order.
    """
    path = Path(path)
    try:
        data = tomllib.loads(_read_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{path}: not valid TOML: {exc}") from None
    cameras = []
    for table_key, table in data.items():
        if table_key == "metadata":
            continue
        if not isinstance(table, dict):
            raise CalibrationError(
                f"{path}: top-level key {table_key!r} is not a camera table (every table but [metadata] is a camera)"
            )
        label = table.get("name", table_key)
        where = f"{path}: camera {label!r} (table [{table_key}])"
        name = _named_entry(table, _ANIPOSE_KEYS, where)
        fisheye = table.get("fisheye", False)
        if not isinstance(fisheye, bool):
            raise CalibrationError(f"{where}: fisheye must be true or false, got {fisheye!r}")
        if fisheye:
            raise CalibrationError(f"{where}: fisheye cameras are not supported (fisheye = true)")
        size = _size(table["size"], where, "size")
        K = _numbers(table["matrix"], where, "matrix", [(3, 3)])
        dist = _numbers(table["distortions"], where, "distortions", [(4,), (5,), (1, 4), (1, 5)]).reshape(-1)
        rvec = _numbers(table["rotation"], where, "rotation", [(3,)])
        t = _numbers(table["translation"], where, "translation", [(3,)])
        cameras.append(_camera(path, Camera.from_rvec, name, size, K, dist, rvec, t))
    return _rig(path, cameras)


def _toml_floats(values: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def write_anipose(rig: CameraRig, path: PathLike) -> None:
    """Write ``rig`` as an anipose TOML (tables ``[cam_0]``, ``[cam_1]``, ... in rig order).

    Floats are written with ``repr``, so :func:`read_anipose` gives back the same
    cameras bit for bit (for cameras made by :meth:`Camera.from_rvec`, such as
    those read from anipose files; otherwise R is rebuilt from its Rodrigues
    vector, equal to about 1e-16).
    """
    path = Path(path)
    lines: list[str] = []
    for i, cam in enumerate(rig):
        lines += [
            f"[cam_{i}]",
            f"name = {json.dumps(cam.name, ensure_ascii=False)}",
            f"size = [{cam.size[0]}, {cam.size[1]}]",
            "matrix = [" + ", ".join(_toml_floats(row) for row in cam.K) + "]",
            f"distortions = {_toml_floats(cam.dist)}",
            f"rotation = {_toml_floats(cam.rvec)}",
            f"translation = {_toml_floats(cam.t)}",
            "fisheye = false",
            "",
        ]
    lines += ["[metadata]", 'written_by = "stratapose"', ""]
    try:
        path.write_text("\n".join(lines), encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot write calibration file: {exc.strerror or exc}") from None
