"""The EasyMocap calibration format: ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage). See
engine/calibration.py for the formats' overview and :func:`load_calibration`."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import (
    _where, _rotation_matrix, _camera, _given_size, _rig, PathLike, SizeSource, MATRIX_ROTATION_TOL,
)


def _cv_message(exc: BaseException) -> str:
    """OpenCV's error text without its source-file prefix."""
    text = str(exc).strip()
    return re.sub(r"^OpenCV\([^)]*\) \S+: error: ", "", text)


def _open_storage(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except Exception as exc:  # cv2.error, or SystemError wrapping it
        cause = exc.__cause__ or exc
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file: {_cv_message(cause)}") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage (YAML) file")
    return fs


def _matrix(node: cv2.FileNode, key: str, where: str) -> np.ndarray:
    """An ``!!opencv-matrix`` read from its ``rows``, ``cols`` and ``data`` (checked here:
    OpenCV's own ``FileNode.mat()`` aborts the process on some malformed matrices)."""
    bad = f"{where}: {key} is not a valid !!opencv-matrix"
    rows, cols, data, sizes = (node.getNode(k) for k in ("rows", "cols", "data", "sizes"))
    if not sizes.empty():  # !!opencv-nd-matrix
        dims = [sizes.at(i) for i in range(sizes.size())] if sizes.isSeq() else []
        if not dims or len(dims) > 2 or not all(d.isInt() and 0 < int(d.real()) <= 64 for d in dims):
            raise CalibrationError(f"{bad}: sizes must be one or two integers in 1..64")
        shape = tuple(int(d.real()) for d in dims)
        r, c = shape[0], (shape[1] if len(shape) > 1 else 1)
    else:
        if rows.empty() or cols.empty():
            raise CalibrationError(f"{bad} (it needs rows, cols, dt and data)")
        if not (rows.isInt() and cols.isInt()):
            raise CalibrationError(f"{bad}: rows and cols must be integers")
        r, c = int(rows.real()), int(cols.real())
        shape = (r, c)
    if not (0 < r <= 64 and 0 < c <= 64):
        raise CalibrationError(f"{bad}: rows and cols must be in 1..64, got {r} x {c}")
    if data.empty() or not data.isSeq():
        raise CalibrationError(f"{bad}: data must be a sequence of numbers")
    items = [data.at(i) for i in range(data.size())]
    if not all(it.isReal() or it.isInt() for it in items):
        raise CalibrationError(f"{bad}: every element of data must be a number")
    if len(items) != r * c:
        raise CalibrationError(f"{bad}: data holds {len(items)} numbers, rows x cols = {r * c}")
    return np.array([it.real() for it in items], dtype=np.float64).reshape(shape)


def _storage_array(fs: cv2.FileStorage, key: str, where: str) -> np.ndarray | None:
    """The numbers stored under ``key``: a matrix, a sequence or a scalar; None if absent."""
    try:
        node = fs.getNode(key)
    except cv2.error:  # the top level is not a map of keys
        raise CalibrationError(f"{where}: not a map of keys (a cut or damaged file?)") from None
    if node.empty() or node.isNone():
        return None
    if node.isMap():
        return _matrix(node, key, where)
    if node.isSeq():
        items = [node.at(i) for i in range(node.size())]
        if not all(it.isReal() or it.isInt() for it in items):
            raise CalibrationError(f"{where}: {key}: every element must be a number")
        return np.array([it.real() for it in items], dtype=np.float64)
    if node.isReal() or node.isInt():
        return np.array([node.real()], dtype=np.float64)
    raise CalibrationError(f"{where}: {key}: {node.string()!r} is not a number")


def _storage_required(fs: cv2.FileStorage, keys: Sequence[str], path: Path, where: str) -> np.ndarray:
    for key in keys:
        a = _storage_array(fs, key, where)
        if a is not None:
            return a
    raise CalibrationError(f"{where}: missing key {keys[0]!r} in {path.name}")


def _vector(a: np.ndarray, n: Sequence[int], where: str, key: str) -> np.ndarray:
    """A (1, n), (n, 1) or (n,) array as (n,), checked finite."""
    if a.ndim > 2 or (a.ndim == 2 and 1 not in a.shape) or a.size not in n:
        want = " or ".join(f"{k}x1 / 1x{k}" for k in n)
        raise CalibrationError(f"{where}: {key} must be {want}, got shape {a.shape}")
    a = a.reshape(-1)
    if not np.all(np.isfinite(a)):
        raise CalibrationError(f"{where}: {key} has non-finite values: {a.tolist()}")
    return a


def _storage_names(fs: cv2.FileStorage, path: Path) -> list[str]:
    node = fs.getNode("names")
    if node.empty() or node.isNone():
        raise CalibrationError(f"{path}: missing key 'names' (the list of camera names)")
    if not node.isSeq():
        raise CalibrationError(f"{path}: names must be a list of camera names")
    names = []
    for i in range(node.size()):
        item = node.at(i)
        if item.isString():
            names.append(item.string())
        elif item.isInt():  # an unquoted 01 reads as the integer 1, as in EasyMocap
            names.append(str(int(item.real())))
        else:
            raise CalibrationError(f"{path}: names[{i}] is not a camera name")
    return names


def read_easymocap(intri: PathLike, extri: PathLike, size: SizeSource = None) -> CameraRig:
    """Read an EasyMocap ``intri.yml`` + ``extri.yml`` pair (OpenCV FileStorage).

    Per camera ``n`` of ``names`` (intri.yml): ``K_<n>`` (3x3), ``dist_<n>``
    (or ``D_<n>``; 4 or 5 values), ``H_<n>`` and ``W_<n>`` (image height and
    width; when the file has neither, ``size`` gives them: (w, h), a mapping or a
    callable camera name -> (w, h), as from a scene's images); in extri.yml ``R_<n>``
    (Rodrigues) or ``Rot_<n>`` (matrix) and ``T_<n>`` (metres). When both
    ``R_`` and ``Rot_`` exist, ``R_`` is used (as EasyMocap does) and they must
    agree to :data:`MATRIX_ROTATION_TOL`.
    """
    ipath, epath = Path(intri), Path(extri)
    fi, fe = _open_storage(ipath), _open_storage(epath)
    cameras = []
    for name in _storage_names(fi, ipath):
        wi, we = _where(ipath, name), _where(epath, name)
        K = _storage_required(fi, [f"K_{name}"], ipath, wi)
        if K.shape != (3, 3):
            raise CalibrationError(f"{wi}: K_{name} must be 3x3, got shape {K.shape}")
        dist = _vector(_storage_required(fi, [f"dist_{name}", f"D_{name}"], ipath, wi), (4, 5), wi, f"dist_{name}")
        hw = []
        for key in (f"W_{name}", f"H_{name}"):
            v = _storage_array(fi, key, wi)
            if v is None:
                if size is not None and _storage_array(fi, f"W_{name}", wi) is None \
                        and _storage_array(fi, f"H_{name}", wi) is None:
                    break  # neither is in the file: the size given is used
                raise CalibrationError(
                    f"{wi}: missing key {key!r}: the image size is needed (add H_{name} and W_{name}, in pixels, "
                    "or give the size: a scene's images, or --size WxH)"
                )
            v = _vector(v, (1,), wi, key)
            if v[0] != round(v[0]) or v[0] <= 0:
                raise CalibrationError(f"{wi}: {key} must be a positive integer, got {v[0]!r}")
            hw.append(int(v[0]))
        if len(hw) == 2:
            wh = (hw[0], hw[1])
        else:
            wh = _given_size(size, name, wi, f"{ipath.name} has no W_{name} / H_{name}")
        T = _vector(_storage_required(fe, [f"T_{name}"], epath, we), (3,), we, f"T_{name}")
        rvec = _storage_array(fe, f"R_{name}", we)
        Rot = _storage_array(fe, f"Rot_{name}", we)
        if Rot is not None:
            if Rot.shape != (3, 3):
                raise CalibrationError(f"{we}: Rot_{name} must be 3x3, got shape {Rot.shape}")
            if not np.all(np.isfinite(Rot)):
                raise CalibrationError(f"{we}: Rot_{name} has non-finite values: {Rot.tolist()}")
            Rot = _rotation_matrix(Rot, we, f"Rot_{name}")
        if rvec is not None:
            rvec = _vector(rvec, (3,), we, f"R_{name}")
            cam = _camera(epath, Camera.from_rvec, name, wh, K, dist, rvec, T)
            if Rot is not None and np.abs(cam.R - Rot).max() > MATRIX_ROTATION_TOL:
                raise CalibrationError(
                    f"{we}: R_{name} (Rodrigues) and Rot_{name} (matrix) disagree by "
                    f"{np.abs(cam.R - Rot).max():.3g}"
                )
        elif Rot is not None:
            cam = _camera(epath, Camera, name, wh, K, dist, Rot, T)
        else:
            raise CalibrationError(f"{we}: missing key 'R_{name}' (or 'Rot_{name}') in {epath.name}")
        cameras.append(cam)
    return _rig(ipath, cameras)
