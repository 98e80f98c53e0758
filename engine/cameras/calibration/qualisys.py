"""Qualisys ``.qca.txt`` calibrations (XML, as exported by QTM): :func:`read_qualisys`.

Read as Pose2Sim's Qualisys conversion reads them, so that a rig from a ``.qca.txt`` and
the TOML Pose2Sim writes from it project points to the same pixels:

- ``<transform>`` holds the camera's position ``x y z`` in the world (millimetres) and a
  matrix ``M = [[r11 r12 r13], [r21 r22 r23], [r31 r32 r33]]`` whose rows are the camera's
  axes in the world with Qualisys' camera frame (y up, looking along -z). Turned into
  OpenCV's camera frame (y down, looking along +z) by a half turn about the camera x axis:
  ``R = diag(1, -1, -1) M``, ``t = -R C`` with ``C`` in metres.
- ``<intrinsic>`` gives ``focalLengthU/V`` and ``centerPointU/V`` in sensor units of 1/64
  pixel; the principal point is relative to the sensor, so the video window's
  ``<fov_video>`` ``left`` / ``top`` is subtracted. The distortion coefficients
  (``radialDistortion1..3``, ``tangentalDistortion1..2``) are divided by 64 as Pose2Sim does.
- The image size is the video window, ``right - left + 1`` by ``bottom - top + 1``; a
  ``video_resolution`` attribute such as ``"720p"`` scales sizes, focal lengths and the
  principal point by ``720 / 1080``.
- Only video cameras are kept (``model`` ``Miqus Video``, ``Miqus Video UnderWater`` or
  ``none``): marker-only cameras have no images to track in. Cameras are in file order
  and named by their ``serial``. A camera with ``viewrotation`` other than 0 (an image
  turned in QTM) is an error: it is not known how QTM turns the intrinsics.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError
from stratapose.cameras.calibration.common import PathLike, _camera, _read_text, _rig, _rotation_matrix, _where

__all__ = ["read_qualisys", "qualisys_root", "VIDEO_MODELS", "SUBPIXELS"]

#: ``model`` attributes of the cameras that record video.
VIDEO_MODELS = ("Miqus Video", "Miqus Video UnderWater", "none")
#: Sensor units per pixel of the ``<intrinsic>`` focal lengths and principal point.
SUBPIXELS = 64.0


def qualisys_root(text: str) -> ET.Element | None:
    """The ``<calibration>`` element if ``text`` is a Qualisys calibration XML, else None."""
    head = text.lstrip("\ufeff").lstrip()
    if not head.startswith("<"):
        return None
    try:
        root = ET.fromstring(head.encode("utf-8"))
    except ET.ParseError:
        return None
    return root if root.tag == "calibration" and root.find("cameras") is not None else None


def _attr(el: ET.Element | None, key: str, where: str, tag: str) -> float:
    if el is None:
        raise CalibrationError(f"{where}: missing element <{tag}>")
    if key not in el.attrib:
        raise CalibrationError(f"{where}: <{tag}> lacks the attribute {key!r}")
    try:
        v = float(el.attrib[key])
    except ValueError:
        raise CalibrationError(f"{where}: <{tag}> {key}={el.attrib[key]!r} is not a number") from None
    if not np.isfinite(v):
        raise CalibrationError(f"{where}: <{tag}> {key}={el.attrib[key]!r} is not finite")
    return v


def _scale(el: ET.Element, where: str) -> float:
    """Pixels of the video per pixel of the calibration (from ``video_resolution``)."""
    res = el.attrib.get("video_resolution")
    if res is None:
        return 1.0
    digits = res[:-1] if res.lower().endswith("p") else res
    if not digits.isdigit() or int(digits) <= 0:
        raise CalibrationError(f"{where}: video_resolution={res!r} is not like '1080p'")
    return int(digits) / 1080.0


def _qualisys_camera(path: Path, el: ET.Element, index: int) -> Camera:
    name = el.attrib.get("serial") or f"camera{index}"
    where = _where(path, name)
    rotation = el.attrib.get("viewrotation", "0")
    if rotation.strip() not in ("0", "0.0", ""):
        raise CalibrationError(
            f"{where}: viewrotation={rotation!r}: cameras whose image is turned in QTM are not supported "
            "(export the calibration with viewrotation 0)"
        )
    scale = _scale(el, where)
    fov, intr, tr = el.find("fov_video"), el.find("intrinsic"), el.find("transform")
    left, top = _attr(fov, "left", where, "fov_video"), _attr(fov, "top", where, "fov_video")
    right, bottom = _attr(fov, "right", where, "fov_video"), _attr(fov, "bottom", where, "fov_video")
    w, h = (right - left + 1) * scale, (bottom - top + 1) * scale
    if w != round(w) or h != round(h) or w <= 0 or h <= 0:
        raise CalibrationError(f"{where}: <fov_video> gives an image size {w:g}x{h:g}, not positive integers")
    a = {k: _attr(intr, k, where, "intrinsic") for k in (
        "focalLengthU", "focalLengthV", "centerPointU", "centerPointV", "radialDistortion1",
        "radialDistortion2", "tangentalDistortion1", "tangentalDistortion2")}
    k3 = _attr(intr, "radialDistortion3", where, "intrinsic") if "radialDistortion3" in intr.attrib else 0.0
    skew = float(intr.attrib.get("skew", "0") or 0)
    if skew != 0:
        raise CalibrationError(f"{where}: <intrinsic> skew={skew!r}: OpenCV's model has no skew")
    fx, fy = a["focalLengthU"] / SUBPIXELS * scale, a["focalLengthV"] / SUBPIXELS * scale
    cx = (a["centerPointU"] / SUBPIXELS - left) * scale
    cy = (a["centerPointV"] / SUBPIXELS - top) * scale
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    dist = np.array([a["radialDistortion1"], a["radialDistortion2"], a["tangentalDistortion1"],
                     a["tangentalDistortion2"], k3]) / SUBPIXELS
    M = np.array([[_attr(tr, f"r{i}{j}", where, "transform") for j in (1, 2, 3)] for i in (1, 2, 3)])
    M = _rotation_matrix(M, where, "<transform> r11..r33")
    C = np.array([_attr(tr, k, where, "transform") for k in ("x", "y", "z")]) / 1000.0
    R = np.diag([1.0, -1.0, -1.0]) @ M
    return _camera(path, Camera, name, (int(round(w)), int(round(h))), K, dist, R, -R @ C)


def read_qualisys(path: PathLike) -> CameraRig:
    """Read a Qualisys ``.qca.txt`` calibration (see the module's notes for the conventions).

    Returns
    -------
    CameraRig
        The video cameras, in file order, named by ``serial``; metres.
    """
    path = Path(path)
    text = _read_text(path)
    try:
        root = ET.fromstring(text.lstrip("\ufeff").lstrip().encode("utf-8"))
    except ET.ParseError as exc:
        raise CalibrationError(f"{path}: not valid XML: {exc}") from None
    if root.tag != "calibration" or root.find("cameras") is None:
        raise CalibrationError(f"{path}: not a Qualisys calibration (expected <calibration><cameras>...)")
    cameras = []
    for i, el in enumerate(root.find("cameras").findall("camera")):
        if el.attrib.get("model", "none") not in VIDEO_MODELS:
            continue
        cameras.append(_qualisys_camera(path, el, i))
    if not cameras and root.find("cameras").findall("camera"):
        raise CalibrationError(f"{path}: no video camera (model one of {', '.join(VIDEO_MODELS)})")
    return _rig(path, cameras)
