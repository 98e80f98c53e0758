"""Bouguet toolbox / PARSEC ``.cal`` files, one camera per file: :func:`read_bouguet`, :func:`write_bouguet`.

Formats' overview: see :mod:`stratapose.cameras.calibration.load`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import (
    MATRIX_ROTATION_TOL, PathLike, SizeSource, _camera, _given_size, _read_text, _rig, _rotation_matrix, _where,
)

__all__ = ["read_bouguet", "write_bouguet", "BOUGUET_FIELDS"]

#: The 25 numbers of a ``.cal`` file, in order: (name, count).
BOUGUET_FIELDS = (("fx fy", 2), ("cx cy", 2), ("skew", 1), ("k1 k2 p1 p2 k3", 5), ("R", 9), ("T", 3), ("rvec", 3))
_COUNT = sum(n for _, n in BOUGUET_FIELDS)


def _numbers(path: Path, where: str) -> list[float]:
    """The numbers of a ``.cal`` file, one per non-empty line (checked: 25, finite)."""
    values: list[float] = []
    for no, line in enumerate(_read_text(path).lstrip("\ufeff").splitlines(), 1):
        for token in line.split():
            try:
                v = float(token)
            except ValueError:
                raise CalibrationError(f"{where}: line {no}: {token!r} is not a number") from None
            if not np.isfinite(v):
                raise CalibrationError(f"{where}: line {no}: non-finite value {token!r}")
            values.append(v)
    if len(values) != _COUNT:
        order = ", ".join(f"{name} ({n})" for name, n in BOUGUET_FIELDS)
        raise CalibrationError(f"{where}: expected {_COUNT} numbers ({order}), got {len(values)}")
    return values


def read_bouguet_camera(path: PathLike, size: SizeSource = None) -> Camera:
    """One camera from a Bouguet / PARSEC ``.cal`` file, named after the file's stem.

    Parameters
    ----------
    path : path
        25 numbers, one per line: ``fx fy``, ``cx cy``, skew (must be 0), ``k1 k2 p1 p2 k3``,
        R row-major (9, world to camera), T (3, millimetres), the Rodrigues vector of R (3).
    size : (w, h), mapping or callable name -> (w, h), or None
        The image size, which the file does not hold; None is an error.

    Returns
    -------
    Camera
        ``x_cam = R X + T / 1000`` (metres). R and the Rodrigues vector must agree to
        :data:`~stratapose.cameras.calibration.common.MATRIX_ROTATION_TOL`.
    """
    path = Path(path)
    name = path.stem
    where = _where(path, name)
    v = np.array(_numbers(path, where))
    fx, fy, cx, cy, skew = v[:5]
    if skew != 0:
        raise CalibrationError(f"{where}: skew (line 5) must be 0 (OpenCV's model has none), got {skew!r}")
    dist = v[5:10]
    R = _rotation_matrix(v[10:19].reshape(3, 3), where, "R (lines 11-19)")
    T = v[19:22] / 1000.0
    rvec = v[22:25]
    off = float(np.abs(cv2.Rodrigues(rvec)[0] - R).max())
    if off > MATRIX_ROTATION_TOL:
        raise CalibrationError(
            f"{where}: rvec (lines 23-25) and R (lines 11-19) disagree by {off:.3g} "
            f"(tolerance {MATRIX_ROTATION_TOL:g}): the Rodrigues vector must be the same rotation"
        )
    wh = _given_size(size, name, where, "a .cal file does not store it")
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return _camera(path, Camera, name, wh, K, dist, R, T)


def read_bouguet(paths: PathLike | Sequence[PathLike], size: SizeSource = None) -> CameraRig:
    """A rig of one camera per ``.cal`` file (in the order given): see :func:`read_bouguet_camera`."""
    ps = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    if not ps:
        raise CalibrationError("the bouguet format needs at least one .cal file, got none")
    cameras = [read_bouguet_camera(p, size) for p in ps]
    return _rig(ps[0] if len(ps) == 1 else Path(", ".join(map(str, ps))), cameras)


def write_bouguet(camera: Camera, path: PathLike) -> None:
    """Write ``camera`` as a ``.cal`` file (T in millimetres; the image size is not stored)."""
    path = Path(path)
    K = camera.K
    values = [K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0.0, *camera.dist, *camera.R.reshape(-1),
              *(camera.t * 1000.0), *cv2.Rodrigues(np.asarray(camera.R))[0].reshape(3)]
    try:
        path.write_text("".join(f"{float(x):.17g}\n" for x in values), encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot write calibration file: {exc.strerror or exc}") from None
