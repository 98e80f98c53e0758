"""Shared checks of the calibration readers (engine/calibration.py): every problem raises
:class:`CalibrationError` whose message starts with the file and names the camera (and key)
where there is one."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError

#: Largest ``max |R^T R - I|`` accepted for a rotation matrix read from a file.
MATRIX_ROTATION_TOL = 1e-4

PathLike = str | os.PathLike


def _where(path: Path, camera: str | None = None) -> str:
    return f"{path}: camera {camera!r}" if camera is not None else str(path)


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CalibrationError(f"{path}: calibration file not found") from None
    except UnicodeDecodeError as exc:
        raise CalibrationError(f"{path}: not a text file (not UTF-8: {exc.reason})") from None
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read calibration file: {exc.strerror or exc}") from None


def _numbers(value: Any, where: str, key: str, shapes: Sequence[tuple[int, ...]]) -> np.ndarray:
    """A float64 array of one of ``shapes`` from nested lists of int/float (TOML, JSON)."""

    def check(v: Any) -> Any:
        if isinstance(v, (list, tuple)):
            return [check(x) for x in v]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CalibrationError(f"{where}: {key}: {v!r} is not a number")
        try:
            return float(v)
        except OverflowError:
            raise CalibrationError(f"{where}: {key}: {v!r} is out of range") from None

    nested = check(value)
    try:
        a = np.array(nested, dtype=np.float64)
    except ValueError:
        a = None
    want = " or ".join(str(s) for s in shapes)
    if a is None or a.shape not in shapes:
        got = "a ragged list" if a is None else f"shape {a.shape}"
        raise CalibrationError(f"{where}: {key} must have shape {want}, got {got}")
    if not np.all(np.isfinite(a)):
        raise CalibrationError(f"{where}: {key} has non-finite values: {a.tolist()}")
    return a


def _named_entry(entry: dict, keys: Sequence[str], where: str) -> str:
    """The ``name`` of a camera entry (table / object) that must have every key of ``keys``;
    a missing key or a name that is not a string raises :class:`CalibrationError` at ``where``."""
    missing = [k for k in keys if k not in entry]
    if missing:
        raise CalibrationError(f"{where}: missing key(s) {missing}")
    name = entry["name"]
    if not isinstance(name, str):
        raise CalibrationError(f"{where}: name must be a string, got {name!r}")
    return name


def _size(value: Any, where: str, key: str) -> tuple[int, int]:
    """Image size (w, h): two positive integers (floats allowed when integral)."""
    a = _numbers(value, where, key, [(2,)])
    if not np.all(a == np.round(a)) or not np.all(a > 0):
        raise CalibrationError(f"{where}: {key} must be two positive integers [w, h], got {a.tolist()}")
    return int(a[0]), int(a[1])


def _rotation_matrix(R: np.ndarray, where: str, key: str) -> np.ndarray:
    """Nearest rotation to a (3, 3) matrix read from a file, or an error if it is not close to one."""
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if err > MATRIX_ROTATION_TOL or det <= 0:
        raise CalibrationError(
            f"{where}: {key} is not a rotation (orthonormal, det +1; tolerance {MATRIX_ROTATION_TOL:g}): "
            f"max |R^T R - I| = {err:.3g}, det = {det:.6g}"
        )
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def _camera(path: Path, build: Any, *args: Any) -> Camera:
    """Call a Camera constructor, prefixing its errors (which name the camera) with the file."""
    try:
        return build(*args)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def _rig(path: Path, cameras: list[Camera]) -> CameraRig:
    if not cameras:
        raise CalibrationError(f"{path}: no cameras found")
    try:
        return CameraRig(cameras)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


#: An image size for readers of formats that do not store one: ``(w, h)`` for every camera,
#: a mapping camera name -> ``(w, h)``, or a callable camera name -> ``(w, h)`` or None.
SizeSource = tuple[int, int] | Mapping[str, tuple[int, int]] | Callable[[str], "tuple[int, int] | None"] | None

#: Length units of translations in formats that let the user say (``units`` option), in metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _given_size(size: SizeSource, camera: str, where: str, how: str) -> tuple[int, int]:
    """The image size (w, h) of ``camera`` from ``size``; a :class:`CalibrationError` at ``where``
    saying that the file has no size and how to give one (``how``) when ``size`` has none."""
    if callable(size):
        got = size(camera)
    elif isinstance(size, Mapping):
        got = size.get(camera)
    else:
        got = size
    if got is None:
        raise CalibrationError(
            f"{where}: the image size is unknown: {how}; give it (a scene's images, or --size WxH)"
        )
    return _size(list(got), where, "size")


def _unit_scale(units: str | None, where: str, default: str = "m") -> float:
    """Metres per unit of ``units`` (None: ``default``)."""
    units = default if units is None else units
    if units not in UNITS:
        raise CalibrationError(f"{where}: units must be one of {', '.join(UNITS)}, got {units!r}")
    return UNITS[units]
