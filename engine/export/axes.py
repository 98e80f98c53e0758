"""The export frame: the scene's world turned so that its up axis is the export's, and scaled.

The scene's world frame is the calibration's, with the up axis ``scene.toml`` names
(``+x`` ... ``-z``). An export with ``--up y`` or ``--up z`` turns the world by the proper
rotation that takes the scene's up onto the export's: none when they agree, a quarter turn
about ``up_scene x up_export`` otherwise (a half turn about +x when they are opposite).
For a Z-up scene exported Y-up that is ``(x, y, z) -> (x, z, -y)``; for a Y-up scene
exported Z-up, ``(x, y, z) -> (x, -z, y)``. Without ``--up`` the world frame is kept.
"""

from __future__ import annotations

import numpy as np

from stratapose.errors import InputError

__all__ = ["UNITS", "EXPORT_UPS", "up_vector", "world_to_export", "to_export"]

#: Export units -> metres to that unit.
UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
#: The export up axes of ``--up``.
EXPORT_UPS = ("y", "z")


def up_vector(axis: str) -> np.ndarray:
    """``"+z"`` -> (0, 0, 1); ``"-y"`` -> (0, -1, 0); ``"y"`` is ``"+y"``."""
    a = axis if axis[:1] in "+-" else "+" + axis
    if len(a) != 2 or a[1] not in "xyz":
        raise InputError(f"up axis: expected one of +x -x +y -y +z -z, got {axis!r}")
    v = np.zeros(3)
    v["xyz".index(a[1])] = 1.0 if a[0] == "+" else -1.0
    return v


def world_to_export(scene_up: str, up: str | None) -> np.ndarray:
    """The rotation (3, 3) taking world coordinates to export coordinates.

    Parameters
    ----------
    scene_up : the scene's up axis (``+z``...).
    up : the export's up axis, ``"y"`` or ``"z"``; None keeps the world frame.
    """
    if up is None:
        return np.eye(3)
    if up not in EXPORT_UPS:
        raise InputError(f"--up: expected y or z, got {up!r}")
    u, t = up_vector(scene_up), up_vector(up)
    c = float(u @ t)
    if c > 0.5:
        return np.eye(3)
    if c < -0.5:
        return np.diag([1.0, -1.0, -1.0])  # a half turn about +x (u and t are y or z)
    a = np.cross(u, t)  # unit: u and t are orthogonal axes
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.rint(np.eye(3) + K + K @ K)  # a quarter turn about a


def to_export(points: np.ndarray, rotation: np.ndarray, units: str) -> np.ndarray:
    """World points (..., 3) in metres -> export coordinates (..., 3) in ``units``."""
    if units not in UNITS:
        raise InputError(f"--units: expected m, cm or mm, got {units!r}")
    return UNITS[units] * np.einsum("ij,...j->...i", rotation, points)
