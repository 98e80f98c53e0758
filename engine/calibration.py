"""Readers and writers of the four calibration formats of the conventions -> :class:`CameraRig`.

Formats (``shared/reference/conventions.md``, "Calibration formats"):

- ``anipose``: anipose / Pose2Sim TOML; every table but ``[metadata]`` is a camera.
- ``easymocap``: ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage).
- ``panoptic``: CMU Panoptic ``camera_parameters.json`` (translations in centimetres).
- ``surrey``: Surrey ``calibration.txt``.

A rig is always in metres. Every problem raises :class:`CalibrationError` whose
message starts with the file and names the camera (and key) where there is one.

Rotations given as matrices (Panoptic ``R``, Surrey, EasyMocap ``Rot_``) are
printed with limited precision in real files (Surrey's have 6 significant digits,
``max |R^T R - I|`` up to 1.3e-6), so those readers accept a matrix within
:data:`MATRIX_ROTATION_TOL` of a rotation and replace it by the nearest rotation
(polar decomposition by SVD); anything further off is an error.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .camera import Camera, CameraRig
from .errors import CalibrationError

__all__ = [
    "FORMATS",
    "MATRIX_ROTATION_TOL",
    "detect_format",
    "load_calibration",
    "read_anipose",
    "write_anipose",
    "read_easymocap",
    "read_panoptic",
    "read_surrey",
]

FORMATS = ("anipose", "easymocap", "panoptic", "surrey")
#: Largest ``max |R^T R - I|`` accepted for a rotation matrix read from a file.
MATRIX_ROTATION_TOL = 1e-4

PathLike = str | os.PathLike


# ---------------------------------------------------------------------------------------------
# shared helpers
# ---------------------------------------------------------------------------------------------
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
# EasyMocap intri.yml + extri.yml
# ---------------------------------------------------------------------------------------------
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


def _storage_array(fs: cv2.FileStorage, key: str, where: str) -> np.ndarray | None:
    """The numbers stored under ``key``: a matrix, a sequence or a scalar; None if absent."""
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        return None
    if node.isMap():
        try:
            mat = node.mat()
        except Exception as exc:
            raise CalibrationError(
                f"{where}: {key} is not a valid !!opencv-matrix (are all its data numbers?): {_cv_message(exc)}"
            ) from None
        if mat is None:
            raise CalibrationError(f"{where}: {key} is not a matrix")
        return np.asarray(mat, dtype=np.float64)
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


def read_easymocap(intri: PathLike, extri: PathLike) -> CameraRig:
    """Read an EasyMocap ``intri.yml`` + ``extri.yml`` pair (OpenCV FileStorage).

    Per camera ``n`` of ``names`` (intri.yml): ``K_<n>`` (3x3), ``dist_<n>``
    (or ``D_<n>``; 4 or 5 values), ``H_<n>`` and ``W_<n>`` (image height and
    width: required, a rig needs image sizes); in extri.yml ``R_<n>``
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
                raise CalibrationError(
                    f"{wi}: missing key {key!r}: the image size is needed (add H_{name} and W_{name}, in pixels)"
                )
            v = _vector(v, (1,), wi, key)
            if v[0] != round(v[0]) or v[0] <= 0:
                raise CalibrationError(f"{wi}: {key} must be a positive integer, got {v[0]!r}")
            hw.append(int(v[0]))
        size = (hw[0], hw[1])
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
            cam = _camera(epath, Camera.from_rvec, name, size, K, dist, rvec, T)
            if Rot is not None and np.abs(cam.R - Rot).max() > MATRIX_ROTATION_TOL:
                raise CalibrationError(
                    f"{we}: R_{name} (Rodrigues) and Rot_{name} (matrix) disagree by "
                    f"{np.abs(cam.R - Rot).max():.3g}"
                )
        elif Rot is not None:
            cam = _camera(epath, Camera, name, size, K, dist, Rot, T)
        else:
            raise CalibrationError(f"{we}: missing key 'R_{name}' (or 'Rot_{name}') in {epath.name}")
        cameras.append(cam)
    return _rig(ipath, cameras)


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


# ---------------------------------------------------------------------------------------------
# detection and loading
# ---------------------------------------------------------------------------------------------
def _as_paths(paths: PathLike | Sequence[PathLike]) -> list[Path]:
    if isinstance(paths, (str, os.PathLike)):
        return [Path(paths)]
    return [Path(p) for p in paths]


def _easymocap_pair(paths: list[Path]) -> tuple[Path, Path]:
    """(intri, extri) from two paths: by file name when it says, else in the order given."""
    if len(paths) != 2:
        raise CalibrationError(
            f"{', '.join(map(str, paths)) or '(no file)'}: the easymocap format needs two files, "
            f"intri.yml and extri.yml, got {len(paths)}"
        )
    a, b = paths
    if "extri" in a.name.lower() and "intri" in b.name.lower():
        return b, a
    return a, b


def detect_format(paths: PathLike | Sequence[PathLike]) -> str:
    """The calibration format of ``paths``: one of :data:`FORMATS`.

    Two ``.yml``/``.yaml`` files -> easymocap; ``.toml`` -> anipose; ``.json`` ->
    panoptic; ``.txt`` whose first line is two integers -> surrey. Files with
    other suffixes are recognised by content the same way. Otherwise a
    :class:`CalibrationError` naming the file.
    """
    ps = _as_paths(paths)
    yml = (".yml", ".yaml")
    if len(ps) == 2:
        if all(p.suffix.lower() in yml for p in ps):
            return "easymocap"
        raise CalibrationError(
            f"{ps[0]}, {ps[1]}: two calibration files must be an EasyMocap intri.yml + extri.yml pair"
        )
    if len(ps) != 1:
        raise CalibrationError(f"expected one calibration file or an intri.yml + extri.yml pair, got {len(ps)} files")
    p = ps[0]
    suffix = p.suffix.lower()
    if suffix == ".toml":
        return "anipose"
    if suffix == ".json":
        return "panoptic"
    if suffix in yml:
        raise CalibrationError(f"{p}: an EasyMocap calibration needs both intri.yml and extri.yml (give a list of two)")
    text = _read_text(p).lstrip("\ufeff")
    if _surrey_header(text) is not None:
        return "surrey"
    if suffix == ".txt":
        raise CalibrationError(f"{p}: unknown calibration format: a Surrey .txt starts with '<cameras> <frames>'")
    if text.lstrip().startswith("{"):
        return "panoptic"
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        raise CalibrationError(
            f"{p}: unknown calibration format (expected one of {', '.join(FORMATS)}; "
            "anipose .toml, panoptic .json, surrey .txt, easymocap intri.yml + extri.yml)"
        ) from None
    return "anipose"


def load_calibration(paths: PathLike | Sequence[PathLike], fmt: str | None = None) -> CameraRig:
    """Read a calibration into a :class:`CameraRig` (metres, cameras in file order).

    Parameters
    ----------
    paths : path or sequence of paths
        One file, or ``[intri.yml, extri.yml]`` for EasyMocap (either order when
        the names say which is which).
    fmt : {"anipose", "easymocap", "panoptic", "surrey"} or None
        Detected with :func:`detect_format` when None. Panoptic keeps HD cameras
        only (see :func:`read_panoptic`).
    """
    ps = _as_paths(paths)
    if fmt is None:
        fmt = detect_format(ps)
    if fmt not in FORMATS:
        raise CalibrationError(
            f"{', '.join(map(str, ps))}: unknown calibration format {fmt!r}; expected one of {', '.join(FORMATS)}"
        )
    if fmt == "easymocap":
        return read_easymocap(*_easymocap_pair(ps))
    if len(ps) != 1:
        raise CalibrationError(f"{', '.join(map(str, ps))}: the {fmt} format takes one file, got {len(ps)}")
    reader = {"anipose": read_anipose, "panoptic": read_panoptic, "surrey": read_surrey}[fmt]
    return reader(ps[0])
