"""OpenCV FileStorage calibrations (YAML or XML): :func:`read_opencv`.

Two layouts:

- one file per camera, named after the file's stem, with the keys of one camera at the
  top level;
- one file for every camera: a top-level map ``cameras`` whose keys are the camera names
  and whose values hold the keys of one camera (cameras in file order).

The keys of one camera: ``camera_matrix`` (3x3), ``distortion_coefficients`` (4 or 5:
``k1 k2 p1 p2 [k3]``; longer vectors of OpenCV's rational / thin-prism models are
accepted when their extra terms are 0), ``R`` (3x3 world-to-camera matrix) or ``rvec``
(Rodrigues, 3), ``T`` or ``tvec`` (3, in ``units``: metres unless told), and optionally
``image_width`` / ``image_height`` (pixels; otherwise the size must be given).

Formats' overview: see :mod:`stratapose.cameras.calibration.load`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import (
    MATRIX_ROTATION_TOL, PathLike, SizeSource, _camera, _given_size, _rig, _rotation_matrix, _unit_scale, _where,
)
from stratapose.cameras.calibration.easymocap import _open_storage, _storage_array, _vector

__all__ = ["read_opencv", "opencv_layout", "OPENCV_KEYS"]

#: Keys that make a FileStorage node one camera's calibration.
OPENCV_KEYS = ("camera_matrix", "distortion_coefficients", "R | rvec", "T | tvec")


def _has(node: Any, key: str) -> bool:
    n = node.getNode(key)
    return not (n.empty() or n.isNone())


def opencv_layout(path: PathLike) -> str | None:
    """``"camera"`` (one camera at the top level), ``"cameras"`` (a ``cameras`` map) or None
    (not a readable FileStorage file of either layout)."""
    path = Path(path)
    try:
        fs = _open_storage(path)
    except CalibrationError:
        return None
    try:
        if _has(fs, "camera_matrix"):
            return "camera"
        node = fs.getNode("cameras")
        return "cameras" if node.isMap() else None
    finally:
        fs.release()


def _first(node: Any, keys: Sequence[str], where: str) -> tuple[str, np.ndarray] | None:
    for key in keys:
        a = _storage_array(node, key, where)
        if a is not None:
            return key, a
    return None


def _opencv_camera(path: Path, node: Any, name: str, size: SizeSource, scale: float) -> Camera:
    where = _where(path, name)
    K = _storage_array(node, "camera_matrix", where)
    if K is None:
        raise CalibrationError(f"{where}: missing key 'camera_matrix'")
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise CalibrationError(f"{where}: camera_matrix must be 3x3 finite numbers, got shape {K.shape}")
    d = _storage_array(node, "distortion_coefficients", where)
    if d is None:
        raise CalibrationError(f"{where}: missing key 'distortion_coefficients' (k1 k2 p1 p2 [k3])")
    d = _vector(d, (4, 5, 8, 12, 14), where, "distortion_coefficients")
    if d.size > 5 and np.any(d[5:] != 0):
        raise CalibrationError(
            f"{where}: distortion_coefficients has {d.size} terms with non-zero k4.. terms "
            f"{d[5:].tolist()}: only k1 k2 p1 p2 k3 are supported"
        )
    dist = d[:5]
    got_t = _first(node, ("T", "tvec"), where)
    if got_t is None:
        raise CalibrationError(f"{where}: missing key 'T' (or 'tvec')")
    t = _vector(got_t[1], (3,), where, got_t[0]) * scale
    if _has(node, "image_width") or _has(node, "image_height"):
        wh = []
        for key in ("image_width", "image_height"):
            v = _storage_array(node, key, where)
            if v is None:
                raise CalibrationError(f"{where}: {key} is missing while the other image size key is given")
            v = _vector(v, (1,), where, key)
            if v[0] != round(v[0]) or v[0] <= 0:
                raise CalibrationError(f"{where}: {key} must be a positive integer, got {v[0]!r}")
            wh.append(int(v[0]))
        wh_t = (wh[0], wh[1])
    else:
        wh_t = _given_size(size, name, where, "the file has no image_width / image_height")
    Rm = _storage_array(node, "R", where)
    rvec = _storage_array(node, "rvec", where)
    if Rm is not None and Rm.size == 3 and rvec is None:
        raise CalibrationError(f"{where}: R must be a 3x3 matrix; a Rodrigues vector goes under 'rvec'")
    if Rm is not None:
        if Rm.shape != (3, 3) or not np.all(np.isfinite(Rm)):
            raise CalibrationError(f"{where}: R must be 3x3 finite numbers, got shape {Rm.shape}")
        Rm = _rotation_matrix(Rm, where, "R")
    if rvec is not None:
        rvec = _vector(rvec, (3,), where, "rvec")
        cam = _camera(path, Camera.from_rvec, name, wh_t, K, dist, rvec, t)
        if Rm is not None and np.abs(cam.R - Rm).max() > MATRIX_ROTATION_TOL:
            raise CalibrationError(f"{where}: rvec and R disagree by {np.abs(cam.R - Rm).max():.3g}")
        return cam
    if Rm is None:
        raise CalibrationError(f"{where}: missing key 'R' (3x3) or 'rvec' (Rodrigues)")
    return _camera(path, Camera, name, wh_t, K, dist, Rm, t)


def read_opencv(paths: PathLike | Sequence[PathLike], size: SizeSource = None, units: str | None = None) -> CameraRig:
    """Read OpenCV FileStorage calibration files (layouts in the module's notes).

    Parameters
    ----------
    paths : path or sequence of paths
        One file per camera (each named after its stem), or one file with a ``cameras`` map.
    size : (w, h), mapping or callable name -> (w, h), or None
        Image size of cameras whose file has no ``image_width`` / ``image_height``.
    units : {"m", "cm", "mm"} or None
        Unit of ``T`` / ``tvec`` (None: metres).
    """
    ps = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    if not ps:
        raise CalibrationError("the opencv format needs at least one file, got none")
    scale = _unit_scale(units, ", ".join(map(str, ps)))
    cameras = []
    for path in ps:
        fs = _open_storage(path)
        try:
            if _has(fs, "camera_matrix"):
                cameras.append(_opencv_camera(path, fs, path.stem, size, scale))
                continue
            node = fs.getNode("cameras")
            if not node.isMap():
                raise CalibrationError(
                    f"{path}: not an OpenCV calibration: expected the keys {', '.join(OPENCV_KEYS)} at the "
                    "top level (one camera, named after the file) or a map 'cameras' of camera name -> those keys"
                )
            names = list(node.keys())
            if not names:
                raise CalibrationError(f"{path}: cameras: the map is empty")
            for name in names:
                sub = node.getNode(name)
                if not sub.isMap():
                    raise CalibrationError(f"{_where(path, name)}: cameras.{name} must be a map of the camera's keys")
                cameras.append(_opencv_camera(path, sub, name, size, scale))
        finally:
            fs.release()
    return _rig(ps[0] if len(ps) == 1 else Path(", ".join(map(str, ps))), cameras)
