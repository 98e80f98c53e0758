"""Surrey ``calibration.txt``: :func:`read_surrey` (and :func:`surrey_header`, for format detection).

Formats' overview: see :mod:`stratapose.cameras.calibration.load`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import _where, _read_text, _rotation_matrix, _camera, _rig, PathLike

__all__ = ["read_surrey", "surrey_header"]

def surrey_header(text: str) -> tuple[int, int] | None:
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
    header = surrey_header(text)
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
