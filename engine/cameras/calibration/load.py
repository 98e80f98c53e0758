"""Detecting and loading the calibration formats -> :class:`CameraRig`.

Formats (README and docs/formats.md, "Calibration formats"):

- ``anipose``: anipose / Pose2Sim TOML; every table but ``[metadata]`` is a camera.
- ``easymocap``: ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage).
- ``panoptic``: CMU Panoptic ``camera_parameters.json`` (translations in centimetres).
- ``surrey``: Surrey ``calibration.txt``.
- ``bouguet``: Bouguet toolbox / PARSEC ``.cal``, one camera per file (millimetres; no image size).
- ``qualisys``: Qualisys ``.qca.txt`` XML (millimetres, sensor units of 1/64 pixel).
- ``opencv``: OpenCV FileStorage YAML / XML, one file per camera or a ``cameras`` map.

Formats without an image size (bouguet; opencv and easymocap files that lack one) take it
from the ``size`` argument of :func:`load_calibration`.

A rig is always in metres. Every problem raises :class:`CalibrationError` whose
message starts with the file and names the camera (and key) where there is one.

Rotations given as matrices (Panoptic ``R``, Surrey, EasyMocap ``Rot_``) are
printed with limited precision in real files (Surrey's have 6 significant digits,
``max |R^T R - I|`` up to 1.3e-6), so those readers accept a matrix within
:data:`~stratapose.cameras.calibration.common.MATRIX_ROTATION_TOL` of a rotation and replace it by the nearest rotation
(polar decomposition by SVD); anything further off is an error.

The readers live in one module per format (:mod:`~stratapose.cameras.calibration.anipose`
with its writer, :mod:`~stratapose.cameras.calibration.easymocap`,
:mod:`~stratapose.cameras.calibration.panoptic`, :mod:`~stratapose.cameras.calibration.surrey`,
:mod:`~stratapose.cameras.calibration.bouguet`, :mod:`~stratapose.cameras.calibration.qualisys`,
:mod:`~stratapose.cameras.calibration.opencv`),
their shared checks in :mod:`~stratapose.cameras.calibration.common`; this module detects
the format and loads a rig.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

from stratapose.cameras.calibration.anipose import read_anipose
from stratapose.cameras.calibration.bouguet import read_bouguet
from stratapose.cameras.calibration.common import UNITS, PathLike, SizeSource, _read_text
from stratapose.cameras.calibration.easymocap import read_easymocap
from stratapose.cameras.calibration.opencv import opencv_layout, read_opencv
from stratapose.cameras.calibration.panoptic import read_panoptic
from stratapose.cameras.calibration.qualisys import qualisys_root, read_qualisys
from stratapose.cameras.calibration.surrey import read_surrey, surrey_header
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError

__all__ = ["FORMATS", "SIZELESS_FORMATS", "detect_format", "load_calibration"]

FORMATS = ("anipose", "easymocap", "panoptic", "surrey", "bouguet", "qualisys", "opencv")
#: Formats whose files may lack the image size (then ``size`` must give it).
SIZELESS_FORMATS = ("bouguet", "easymocap", "opencv")
_FILESTORAGE = (".yml", ".yaml", ".xml")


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


def _is_opencv_camera_file(p: Path) -> bool:
    return p.is_file() and opencv_layout(p) == "camera"


def detect_format(paths: PathLike | Sequence[PathLike]) -> str:
    """The calibration format of ``paths``: one of :data:`FORMATS`.

    ``.cal`` files (one or more) -> bouguet; two files each holding one OpenCV camera
    (``camera_matrix`` at the top level) -> opencv, else two ``.yml``/``.yaml`` -> easymocap;
    several ``.yml``/``.yaml``/``.xml`` files, or one such file with ``camera_matrix`` or a
    ``cameras`` map -> opencv; ``.qca.txt``, or XML with a ``<calibration>`` root ->
    qualisys; ``.toml`` -> anipose; ``.json`` -> panoptic; ``.txt`` whose first line is two
    integers -> surrey. Files with other suffixes are recognised by content the same way.
    Otherwise a :class:`CalibrationError` naming the file.
    """
    ps = _as_paths(paths)
    yml = (".yml", ".yaml")
    if ps and all(p.suffix.lower() == ".cal" for p in ps):
        return "bouguet"
    if len(ps) == 2 and all(p.suffix.lower() in _FILESTORAGE for p in ps):
        if all(_is_opencv_camera_file(p) for p in ps):
            return "opencv"
        if all(p.suffix.lower() in yml for p in ps):
            return "easymocap"
    if len(ps) > 2 and all(p.suffix.lower() in _FILESTORAGE for p in ps):
        return "opencv"
    if len(ps) == 2:
        raise CalibrationError(
            f"{ps[0]}, {ps[1]}: two calibration files must be an EasyMocap intri.yml + extri.yml pair, "
            "Bouguet .cal files or OpenCV .yml/.xml files (one camera each)"
        )
    if len(ps) != 1:
        raise CalibrationError(
            f"{', '.join(map(str, ps)) or '(no file)'}: expected one calibration file, an intri.yml + extri.yml "
            f"pair, or one file per camera (.cal, or OpenCV .yml/.xml); got {len(ps)} files"
        )
    p = ps[0]
    suffix = p.suffix.lower()
    if suffix == ".toml":
        return "anipose"
    if suffix == ".json":
        return "panoptic"
    if p.name.lower().endswith(".qca.txt"):
        return "qualisys"
    if suffix in _FILESTORAGE:
        if p.is_file() and opencv_layout(p) is not None:
            return "opencv"
        if suffix in yml:
            raise CalibrationError(
                f"{p}: neither an OpenCV calibration (camera_matrix, ..., or a 'cameras' map) nor a complete "
                "EasyMocap calibration: an EasyMocap calibration needs both intri.yml and extri.yml (give a list of two)"
            )
    text = _read_text(p).lstrip("\ufeff")
    if qualisys_root(text) is not None:
        return "qualisys"
    if surrey_header(text) is not None:
        return "surrey"
    if suffix == ".txt":
        raise CalibrationError(
            f"{p}: unknown calibration format: a Surrey .txt starts with '<cameras> <frames>', "
            "a Qualisys .qca.txt is XML with a <calibration> root"
        )
    if text.lstrip().startswith("{"):
        return "panoptic"
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        raise CalibrationError(
            f"{p}: unknown calibration format (expected one of {', '.join(FORMATS)}; "
            "anipose .toml, panoptic .json, surrey .txt, easymocap intri.yml + extri.yml, bouguet .cal, "
            "qualisys .qca.txt, opencv .yml/.xml)"
        ) from None
    return "anipose"


def load_calibration(
    paths: PathLike | Sequence[PathLike],
    fmt: str | None = None,
    size: SizeSource = None,
    units: str | None = None,
) -> CameraRig:
    """Read a calibration into a :class:`CameraRig` (metres, cameras in file order).

    Parameters
    ----------
    paths : path or sequence of paths
        One file; ``[intri.yml, extri.yml]`` for EasyMocap (either order when the names
        say which is which); or one file per camera for bouguet and opencv.
    fmt : one of :data:`FORMATS`, or None
        Detected with :func:`detect_format` when None. Panoptic keeps HD cameras
        only (see :func:`read_panoptic`).
    size : (w, h), mapping or callable camera name -> (w, h) or None, or None
        Image sizes for files that do not state them (:data:`SIZELESS_FORMATS`); a size in
        the file wins. Ignored by the other formats.
    units : {"m", "cm", "mm"} or None
        Unit of the translations of opencv files (default metres); the other formats fix
        their units, so giving it for them is an error.
    """
    ps = _as_paths(paths)
    if fmt is None:
        fmt = detect_format(ps)
    if fmt not in FORMATS:
        raise CalibrationError(
            f"{', '.join(map(str, ps))}: unknown calibration format {fmt!r}; expected one of {', '.join(FORMATS)}"
        )
    if units is not None and fmt != "opencv":
        if units not in UNITS:
            raise CalibrationError(f"{', '.join(map(str, ps))}: units must be one of {', '.join(UNITS)}, got {units!r}")
        raise CalibrationError(
            f"{', '.join(map(str, ps))}: units {units!r} given, but the {fmt} format fixes its units "
            "(units apply to the opencv format only)"
        )
    if fmt in ("easymocap", "opencv"):
        import cv2

        try:
            if fmt == "easymocap":
                return read_easymocap(*_easymocap_pair(ps), size=size)
            return read_opencv(ps, size, units)
        except cv2.error as exc:  # OpenCV's FileStorage on a damaged file
            raise CalibrationError(f"{', '.join(map(str, ps))}: not a readable OpenCV FileStorage calibration "
                                   f"({str(exc).strip().splitlines()[-1]})") from None
    if fmt == "bouguet":
        return read_bouguet(ps, size)
    if len(ps) != 1:
        raise CalibrationError(f"{', '.join(map(str, ps))}: the {fmt} format takes one file, got {len(ps)}")
    reader = {"anipose": read_anipose, "panoptic": read_panoptic, "surrey": read_surrey, "qualisys": read_qualisys}[fmt]
    return reader(ps[0])
