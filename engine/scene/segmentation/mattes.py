"""Garbage mattes: where a camera's view may hold a performer.

A camera's matte comes from ``mattes/<camera>.png`` in the scene folder (8-bit, one channel
or colour read as grey, at the calibration's image size: 0 = never a performer, non-zero =
may hold one) and/or from ``[segmentation.mattes]``::

    [segmentation.mattes]
    cam0 = [[[0, 0], [1919, 0], [1919, 120], [0, 120]]]   # polygons that never hold a performer

Each polygon is a list of at least three ``[x, y]`` pixel coordinates (x right, y down,
pixel centres at integer coordinates); vertices are rounded to the nearest pixel and the
polygon is filled with its edges included (``cv2.fillPoly``). Polygons mark *garbage*
(never a performer): the same meaning as the zeros of the PNG. With both, a pixel may hold
a performer when the PNG says so and no polygon covers it. The matte is applied after every
segmentation method (foreground outside it becomes background, before nothing else: the
small-blob and hole cleaning of the method have already run).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError

__all__ = ["polygon_mask", "matte_path", "load_matte", "check_mattes", "apply_matte"]


def polygon_mask(shape: tuple[int, int], polygons: Sequence[np.ndarray]) -> np.ndarray:
    """(h, w) bool, True inside (and on the edges of) any of ``polygons`` ((n, 2) x, y each)."""
    out = np.zeros(shape, np.uint8)
    pts = [np.round(np.asarray(p, np.float64)).astype(np.int32).reshape(-1, 1, 2) for p in polygons]
    for poly in pts:  # one call per polygon: a single fillPoly call would cut overlaps out as holes
        cv2.fillPoly(out, [poly], 1)
    return out.astype(bool)


def matte_path(folder: Path | None, camera: str) -> Path | None:
    """``folder/mattes/<camera>.png`` when that file exists, else None."""
    if folder is None:
        return None
    path = Path(folder) / "mattes" / f"{camera}.png"
    return path if path.is_file() else None


def load_matte(folder: Path | None, camera: str, shape: tuple[int, int],
               polygons: Sequence[np.ndarray] = ()) -> np.ndarray | None:
    """(h, w) bool, True where camera ``camera`` may hold a performer; None without a matte.

    Raises
    ------
    InputError : the PNG cannot be read or its size is not ``shape`` (h, w).
    """
    path = matte_path(folder, camera)
    if path is None and not polygons:
        return None
    allowed = np.ones(shape, bool)
    if path is not None:
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise InputError(f"{path}: cannot read the garbage matte of camera {camera}")
        if img.shape != tuple(shape):
            raise InputError(f"{path}: garbage matte is {img.shape[1]}x{img.shape[0]}, camera {camera}'s "
                             f"images are {shape[1]}x{shape[0]}")
        allowed &= img != 0
    if polygons:
        allowed &= ~polygon_mask(shape, polygons)
    return allowed


def check_mattes(folder: Path, rig, mattes: dict[str, tuple[np.ndarray, ...]], where: str) -> list[str]:
    """Problems of a scene's mattes: ``[segmentation.mattes]`` naming a camera not in the rig,
    unreadable or wrongly sized ``mattes/<camera>.png``."""
    problems = []
    for cam in mattes:
        if cam not in rig.names:
            problems.append(f"{where}.mattes.{cam}: not a camera of the scene (cameras: {', '.join(rig.names)})")
    for cam in rig:
        w, h = cam.size
        try:
            load_matte(folder, cam.name, (h, w))
        except InputError as exc:
            problems.append(str(exc))
    return problems


def apply_matte(mask: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
    """``mask`` (h, w) uint8 with every pixel outside ``allowed`` set to 0 (a copy; ``mask``
    itself when ``allowed`` is None)."""
    if allowed is None:
        return mask
    return np.where(allowed, mask, np.zeros((), mask.dtype)).astype(mask.dtype)
