"""Detecting and loading the four calibration formats of the conventions -> :class:`CameraRig`.

Formats (conventions, "Calibration formats"):

- ``anipose``: anipose / Pose2Sim TOML; every table but ``[metadata]`` is a camera.
- ``easymocap``: ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage).
- ``panoptic``: CMU Panoptic ``camera_parameters.json`` (translations in centimetres).
- ``surrey``: Surrey ``calibration.txt``.

A rig is always in metres. Every problem raises :class:`CalibrationError` whose
message starts with the file and names the camera (and key) where there is one.

Rotations given as matrices (Panoptic ``R``, Surrey, EasyMocap ``Rot_``) are
printed with limited precision in real files (Surrey's have 6 significant digits,
``max |R^T R - I|`` up to 1.3e-6), so those readers accept a matrix within
:data:`~stratapose.cameras.calibration.common.MATRIX_ROTATION_TOL` of a rotation and replace it by the nearest rotation
(polar decomposition by SVD); anything further off is an error.

The readers live in one module per format (:mod:`~stratapose.cameras.calibration.anipose`
with its writer, :mod:`~stratapose.cameras.calibration.easymocap`,
:mod:`~stratapose.cameras.calibration.panoptic`, :mod:`~stratapose.cameras.calibration.surrey`),
their shared checks in :mod:`~stratapose.cameras.calibration.common`; this module detects
the format and loads a rig.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

from stratapose.cameras.calibration.anipose import read_anipose
from stratapose.cameras.calibration.common import PathLike, _read_text
from stratapose.cameras.calibration.easymocap import read_easymocap
from stratapose.cameras.calibration.panoptic import read_panoptic
from stratapose.cameras.calibration.surrey import read_surrey, surrey_header
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError

__all__ = ["FORMATS", "detect_format", "load_calibration"]

FORMATS = ("anipose", "easymocap", "panoptic", "surrey")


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
    if surrey_header(text) is not None:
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
