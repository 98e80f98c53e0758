"""A rig at a glance: each camera's facts (:func:`camera_facts`), the world's up axis guessed from
the cameras (:func:`detect_up`) and a plan of the rig seen from above (:func:`plan_image`).

Used by ``stratapose calib show``. Drawn with OpenCV primitives (no matplotlib).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from stratapose.cameras.rig import CameraRig
from stratapose.errors import InputError

__all__ = ["CameraFacts", "UP_AXES", "PLAN_SIZE", "camera_facts", "detect_up", "up_vector", "plan_axes",
           "plan_image", "write_plan"]

UP_AXES = ("+x", "-x", "+y", "-y", "+z", "-z")
#: Size (w, h) in pixels of the plan image.
PLAN_SIZE = (900, 900)
#: Smallest component of the cameras' mean optical axis along a world axis for :func:`detect_up`
#: to take that axis as down.
LOOK_DOWN = 0.25
#: Smallest component of the cameras' mean image-up direction for :func:`detect_up` to trust it.
UP_AGREEMENT = 0.5

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_INK = (40, 40, 40)
_CAMERA = (180, 105, 30)
_CENTRE = (40, 40, 200)
_GRID = (232, 232, 232)


@dataclass(frozen=True)
class CameraFacts:
    """What ``calib show`` prints about one camera (metres, world coordinates).

    Attributes
    ----------
    name, size : the camera's name and image size (w, h).
    focal, principal : (fx, fy) and (cx, cy) in pixels.
    dist : (5,) k1 k2 p1 p2 k3.
    position : (3,) camera centre.
    direction : (3,) unit viewing direction (the optical axis).
    elevation : degrees of the optical axis above the horizontal plane (negative: looking down).
    to_centre : distance to the rig centre (mean of the camera centres).
    to_others : distance to the mean of the other cameras' centres (NaN for a one-camera rig).
    """

    name: str
    size: tuple[int, int]
    focal: tuple[float, float]
    principal: tuple[float, float]
    dist: np.ndarray
    position: np.ndarray
    direction: np.ndarray
    elevation: float
    to_centre: float
    to_others: float


def up_vector(up: str) -> np.ndarray:
    """The unit world vector (3,) of an axis name such as ``"+z"``."""
    if up not in UP_AXES:
        raise InputError(f"up axis must be one of {' '.join(UP_AXES)}, got {up!r}")
    v = np.zeros(3)
    v["xyz".index(up[1])] = 1.0 if up[0] == "+" else -1.0
    return v


def _axis_name(v: np.ndarray) -> tuple[str, float]:
    k = int(np.argmax(np.abs(v)))
    return ("+" if v[k] > 0 else "-") + "xyz"[k], float(abs(v[k]))


def detect_up(rig: CameraRig) -> tuple[str, str]:
    """The world's up axis as the cameras suggest it.

    Two cues: studio cameras look down at the people (the mean optical axis points
    down), and their images are usually upright (the mean image "up", camera -y, points
    up). The first is used when the mean optical axis has a component of at least
    :data:`LOOK_DOWN` along one world axis; else the second when its mean reaches
    :data:`UP_AGREEMENT`; else ``"+z"``. (A rig whose images are upside down, such as
    PARSEC's bodytrack cameras, fools the second cue only.)

    Returns
    -------
    (axis, how) : axis one of :data:`UP_AXES`; ``how`` says which cue decided, for messages.
    """
    down, strength = _axis_name(-np.mean([cam.R[2] for cam in rig], axis=0))
    upright, agreement = _axis_name(np.mean([-cam.R[1] for cam in rig], axis=0))
    if strength >= LOOK_DOWN:
        how = "detected: the cameras look down along it"
        if agreement >= UP_AGREEMENT and upright != down:
            how += f"; their images' up points to {upright} (upside-down images?)"
        return down, how
    if agreement >= UP_AGREEMENT:
        return upright, "detected: the cameras' images are upright along it"
    return "+z", "not detected (the cameras agree on no axis): default"


def camera_facts(rig: CameraRig, up: str) -> list[CameraFacts]:
    """:class:`CameraFacts` of every camera, in rig order, with ``up`` naming the world's up axis."""
    u = up_vector(up)
    centres = np.array([cam.centre for cam in rig])
    centre = centres.mean(axis=0)
    out = []
    for i, cam in enumerate(rig):
        axis = np.array(cam.R[2])
        others = np.delete(centres, i, axis=0)
        to_others = float(np.linalg.norm(centres[i] - others.mean(axis=0))) if len(others) else math.nan
        out.append(CameraFacts(
            name=cam.name, size=cam.size, focal=(float(cam.K[0, 0]), float(cam.K[1, 1])),
            principal=(float(cam.K[0, 2]), float(cam.K[1, 2])), dist=np.array(cam.dist),
            position=centres[i], direction=axis,
            elevation=math.degrees(math.asin(float(np.clip(axis @ u, -1.0, 1.0)))),
            to_centre=float(np.linalg.norm(centres[i] - centre)), to_others=to_others,
        ))
    return out


def plan_axes(up: str) -> np.ndarray:
    """(2, 3) world directions of the plan's right and top, seen from above (not mirrored)."""
    u = up_vector(up)
    k = int(np.argmax(np.abs(u)))
    a, b = np.zeros(3), np.zeros(3)
    a[(k + 1) % 3], b[(k + 2) % 3] = 1.0, 1.0
    if u[k] < 0:
        b = -b  # keeps (right, top, up) right-handed
    return np.stack([a, b])


def _nice_metres(span: float) -> float:
    """A scale-bar length of 1, 2 or 5 times a power of ten, about a fifth of ``span``."""
    raw = max(span / 5.0, 1e-3)
    power = 10.0 ** math.floor(math.log10(raw))
    return next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw)


def plan_image(rig: CameraRig, up: str, size: tuple[int, int] = PLAN_SIZE) -> np.ndarray:
    """A plan of the rig seen from above: (h, w, 3) uint8 BGR image.

    Cameras are dots with an arrow along their optical axis (projected onto the floor
    plane) and their name; the rig centre is a red cross; a bar at the bottom left gives
    the scale (labelled in metres); the plan's axes are named at the bottom right.
    """
    w, h = size
    axes = plan_axes(up)
    centres = np.array([cam.centre for cam in rig])
    centre = centres.mean(axis=0)
    xy = (centres - centre) @ axes.T  # (C, 2) metres, right / top
    extent = max(float(np.abs(xy).max()) if len(xy) else 0.0, 0.5)
    margin = 90
    scale = (min(w, h) / 2 - margin) / extent  # pixels per metre

    def px(p: np.ndarray) -> tuple[int, int]:
        return int(round(w / 2 + p[0] * scale)), int(round(h / 2 - p[1] * scale))

    img = np.full((h, w, 3), 255, np.uint8)
    step = _nice_metres(2 * extent)
    n = int(math.ceil(max(w, h) / 2 / scale / step)) + 1
    for i in range(-n, n + 1):  # a grid every scale step, through the rig centre
        x, y = px(np.array([i * step, 0.0]))[0], px(np.array([0.0, i * step]))[1]
        cv2.line(img, (x, 0), (x, h), _GRID, 1)
        cv2.line(img, (0, y), (w, y), _GRID, 1)
    c = px(np.zeros(2))
    cv2.drawMarker(img, c, _CENTRE, cv2.MARKER_CROSS, 22, 2)
    cv2.putText(img, "rig centre", (c[0] + 10, c[1] + 22), _FONT, 0.45, _CENTRE, 1, cv2.LINE_AA)
    arrow = 0.25 * extent
    for cam, p in zip(rig, xy):
        d = np.array(cam.R[2]) @ axes.T
        a, b = px(p), px(p + d * arrow)
        cv2.arrowedLine(img, a, b, _CAMERA, 2, cv2.LINE_AA, tipLength=0.25)
        cv2.circle(img, a, 6, _CAMERA, -1, cv2.LINE_AA)
        off = -d / (np.linalg.norm(d) + 1e-9)  # label behind the camera, away from its arrow
        tw, th = cv2.getTextSize(cam.name, _FONT, 0.55, 1)[0]
        lx = int(a[0] + off[0] * 22 - tw / 2)
        ly = int(a[1] - off[1] * 22 + th / 2)
        cv2.putText(img, cam.name, (min(max(lx, 2), w - tw - 2), min(max(ly, th + 2), h - 4)),
                    _FONT, 0.55, _INK, 1, cv2.LINE_AA)
    bar = int(round(step * scale))
    x0, y0 = 30, h - 30
    cv2.line(img, (x0, y0), (x0 + bar, y0), _INK, 3)
    for x in (x0, x0 + bar):
        cv2.line(img, (x, y0 - 7), (x, y0 + 7), _INK, 2)
    cv2.putText(img, f"{step:g} m", (x0, y0 - 12), _FONT, 0.55, _INK, 1, cv2.LINE_AA)
    names = [("+" if v.sum() > 0 else "-") + "xyz"[int(np.argmax(np.abs(v)))] for v in axes]
    label = f"seen from {up}: right {names[0]}, up {names[1]}"
    tw = cv2.getTextSize(label, _FONT, 0.5, 1)[0][0]
    cv2.putText(img, label, (w - tw - 20, h - 24), _FONT, 0.5, _INK, 1, cv2.LINE_AA)
    return img


def write_plan(rig: CameraRig, up: str, path: str | Path, size: tuple[int, int] = PLAN_SIZE) -> np.ndarray:
    """Draw :func:`plan_image` and write it to ``path`` (.png); returns the image."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"-o {path}: the plan is written as .png, got {path.suffix or 'no suffix'!r}")
    img = plan_image(rig, up, size)
    try:
        ok = cv2.imwrite(str(path), img)
    except cv2.error:
        ok = False
    if not ok:
        raise InputError(f"{path}: cannot write the plan image (does the folder exist?)")
    return img
