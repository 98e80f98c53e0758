"""The text calibration formats: anipose / Pose2Sim TOML (reader and writer), CMU Panoptic
``camera_parameters.json`` (centimetres -> metres) and Surrey ``calibration.txt``. See
engine/calibration.py for the formats' overview and :func:`load_calibration`."""

from __future__ import annotations

import json
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import _where, _read_text, _numbers, _size, _rotation_matrix, _camera, _rig, PathLike


# ---------------------------------------------------------------------------------------------
# anipose / Pose2Sim TOML
# ---------------------------------------------------------------------------------------------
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
        missing = [k for k in _ANIPOSE_KEYS if k not in table]
        if missing:
            raise CalibrationError(f"{where}: missing key(s) {missing}")
        name = table["name"]
        if not isinstance(name, str):
            raise CalibrationError(f"{where}: name must be a string, got {name!r}")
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


# ---------------------------------------------------------------------------------------------
# CMU Panoptic camera_parameters.json
# ---------------------------------------------------------------------------------------------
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
        missing = [k for k in _PANOPTIC_KEYS if k not in entry]
        if missing:
            raise CalibrationError(f"{where}: missing key(s) {missing}")
        name = entry["name"]
        if not isinstance(name, str):
            raise CalibrationError(f"{where}: name must be a string, got {name!r}")
        size = _size(entry["resolution"], where, "resolution")
        K = _numbers(entry["K"], where, "K", [(3, 3)])
        dist = _numbers(entry["distCoef"], where, "distCoef", [(4,), (5,)])
        R = _rotation_matrix(_numbers(entry["R"], where, "R", [(3, 3)]), where, "R")
        t = _numbers(entry["t"], where, "t", [(3,), (3, 1)]).reshape(3) / 100.0
        cameras.append(_camera(path, Camera, name, size, K, dist, R, t))
    if not cameras and data["cameras"]:
        raise CalibrationError(f"{path}: no camera of type {list(types or [])}")
    return _rig(path, cameras)


# ---------------------------------------------------------------------------------------------
# Surrey calibration.txt
# ---------------------------------------------------------------------------------------------
def _surrey_header(text: str) -> tuple[int, int] | None:
    """``(cameras, frames)`` if the first line is two integers, else None."""
    first = text.split("\n", 1)[0].split()
    if len(first) != 2:
        return None
    try:
        return int(first[0]), int(first[1])
    except ValueError:
        return None


def read_surrey(path: PathLike) -> CameraRig:
    """Read a Surrey ``calibration.txt``.

    First line ``<cameras> <frames>``; then 7 lines per camera: image bounds
    ``row_min row_max col_min col_max``, ``fx fy cx cy``, one radial coefficient
    (k1 on normalised coordinates), three rows of R, one row T (metres).
    Cameras are named ``cam0`` .. ``cam<n-1>``; size = (col_max - col_min + 1,
    row_max - row_min + 1).
    """
    path = Path(path)
    text = _read_text(path).lstrip("\ufeff")
    lines = [(no, line.split()) for no, line in enumerate(text.splitlines(), 1) if line.strip()]
    header = _surrey_header(text)
    if header is None or not lines or lines[0][0] != 1:
        raise CalibrationError(f"{path}: line 1 must be '<cameras> <frames>' (two integers)")
    n = header[0]
    if n <= 0:
        raise CalibrationError(f"{path}: line 1: the number of cameras must be positive, got {n}")
    if len(lines) != 1 + 7 * n:
        raise CalibrationError(
            f"{path}: {n} cameras need 1 + 7 x {n} = {1 + 7 * n} non-empty lines, got {len(lines)}"
        )
    cameras = []
    for c in range(n):
        name = f"cam{c}"
        where = _where(path, name)
        rows = []
        for (no, tokens), count in zip(lines[1 + 7 * c : 8 + 7 * c], (4, 4, 1, 3, 3, 3, 3)):
            if len(tokens) != count:
                raise CalibrationError(f"{where}: line {no}: expected {count} numbers, got {len(tokens)}")
            try:
                values = [float(tok) for tok in tokens]
            except ValueError:
                bad = next(tok for tok in tokens if not _is_float(tok))
                raise CalibrationError(f"{where}: line {no}: {bad!r} is not a number") from None
            if not all(np.isfinite(values)):
                raise CalibrationError(f"{where}: line {no}: non-finite value in {tokens}")
            rows.append(values)
        r0, r1, c0, c1 = rows[0]
        if not all(v == round(v) for v in rows[0]):
            raise CalibrationError(f"{where}: line {lines[1 + 7 * c][0]}: image bounds must be integers")
        size = (int(c1 - c0 + 1), int(r1 - r0 + 1))
        if size[0] <= 0 or size[1] <= 0:
            raise CalibrationError(
                f"{where}: line {lines[1 + 7 * c][0]}: image bounds give a non-positive size {size}"
            )
        fx, fy, cx, cy = rows[1]
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        dist = np.array([rows[2][0], 0.0, 0.0, 0.0, 0.0])
        R = _rotation_matrix(np.array(rows[3:6]), f"{where} (lines {lines[4 + 7 * c][0]}-{lines[6 + 7 * c][0]})", "R")
        t = np.array(rows[6])
        cameras.append(_camera(path, Camera, name, size, K, dist, R, t))
    return _rig(path, cameras)


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True
