"""The synthetic studio's camera ring.

``camera_ring`` places N calibrated cameras evenly on a horizontal ring above
the floor, each looking at a point above the ring's centre, in the OpenCV
convention of the conventions (``x_cam = R X + t``, x right, y down, z
forward). World up is +z and the floor is z = 0.
"""

from __future__ import annotations

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import InputError

#: Radius (m) of the action circle that every camera must see whole.
ACTION_RADIUS = 1.5
#: Extra radius (m) for a body's extent (arms, shoulders) beyond its centre.
BODY_MARGIN = 0.35
#: Highest point (m) a person may reach (hands above the head).
BODY_TOP = 2.3
#: Radius (m) of the studio's backdrop, an opaque cylinder about the z axis outside the camera
#: ring: a person beyond it is seen by no camera (``synth --motion exit`` walks out through it).
WALL_RADIUS = 5.0


def look_at_rotation(centre: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """World-to-camera rotation of a camera at ``centre`` looking at ``target``.

    Parameters
    ----------
    centre, target, up : (3,)
        Camera centre, the point seen at the image centre, world up direction.

    Returns
    -------
    (3, 3)
        ``R`` whose rows are the camera x (right), y (down), z (forward) axes
        in world coordinates.
    """
    z = np.asarray(target, float) - np.asarray(centre, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    n = np.linalg.norm(x)
    if n < 1e-9:
        raise InputError("camera_ring: a camera looks straight along the up axis; no right direction")
    x /= n
    y = np.cross(z, x)
    return np.stack([x, y, z])


def _needed_focal(
    R: np.ndarray, t: np.ndarray, size: tuple[int, int], cx: float, cy: float
) -> float:
    """Largest focal length (px) for which the action volume stays inside the image.

    The action volume is sampled as a cylinder of radius ``ACTION_RADIUS +
    BODY_MARGIN`` from the floor to ``BODY_TOP``; its points are projected
    without distortion (the barrel distortion used here only pulls points
    towards the centre, so this is conservative).
    """
    ang = np.linspace(0.0, 2 * np.pi, 181)
    heights = np.linspace(0.0, BODY_TOP, 12)
    radius = ACTION_RADIUS + BODY_MARGIN
    a, hgt = np.meshgrid(ang, heights)
    pts = np.stack([radius * np.cos(a), radius * np.sin(a), hgt], axis=-1).reshape(-1, 3)
    cam = pts @ R.T + t
    if np.any(cam[:, 2] <= 0.1):
        raise InputError("camera_ring: the action volume reaches behind a camera; enlarge the radius")
    x = cam[:, 0] / cam[:, 2]
    y = cam[:, 1] / cam[:, 2]
    w, h = size
    # Pixel centres are integer coordinates: the image spans [-0.5, w - 0.5).
    fx = min((cx + 0.5) / max(-x.min(), 1e-9), (w - 0.5 - cx) / max(x.max(), 1e-9))
    fy = min((cy + 0.5) / max(-y.min(), 1e-9), (h - 0.5 - cy) / max(y.max(), 1e-9))
    return float(min(fx, fy))


def camera_ring(
    n: int,
    size: tuple[int, int] = (640, 480),
    radius: float = 4.0,
    height: float = 2.5,
    look_at: tuple[float, float, float] = (0.0, 0.0, 1.0),
    rng: np.random.Generator | None = None,
) -> CameraRig:
    """N calibrated cameras evenly spaced on a ring, looking at its centre.

    Camera ``i`` (named ``cam00``, ``cam01``, ...) sits at azimuth
    ``2 pi i / n`` (plus a small jitter) on a circle of ``radius`` about the
    world z axis at ``height`` above the floor, and looks at ``look_at``
    (also jittered by a few centimetres). The focal length is the largest
    that keeps a person anywhere in the action circle (radius
    ``ACTION_RADIUS``) inside the image, times 0.95. Distortion is mild
    barrel: k1 in [-0.1, -0.05], k2 in [0, 0.02], |p1|, |p2| < 5e-4, k3 = 0.

    Parameters
    ----------
    n : int
        Number of cameras, at least 1.
    size : (w, h)
        Image size in pixels.
    radius, height : float
        Ring radius and camera height in metres.
    look_at : (3,)
        The point every camera aims at (world, metres).
    rng : numpy.random.Generator
        Source of the jitter; ``None`` means no jitter and fixed mid-range
        distortion (a deterministic ring).

    Returns
    -------
    CameraRig
        ``n`` cameras in ring order.
    """
    if int(n) != n or n < 1:
        raise InputError(f"camera_ring: the number of cameras must be an integer >= 1, got {n!r}")
    w, h = int(size[0]), int(size[1])
    if w < 16 or h < 16:
        raise InputError(f"camera_ring: image size must be at least 16x16 pixels, got {w}x{h}")
    if radius <= ACTION_RADIUS + BODY_MARGIN + 0.5:
        raise InputError(
            f"camera_ring: radius must exceed {ACTION_RADIUS + BODY_MARGIN + 0.5} m "
            f"(the action circle plus a margin), got {radius}"
        )
    up = np.array([0.0, 0.0, 1.0])
    target0 = np.asarray(look_at, float)
    cams = []
    for i in range(int(n)):
        if rng is None:
            jit_az, jit_pos, jit_tgt = 0.0, np.zeros(3), np.zeros(3)
            k1, k2, p1, p2 = -0.075, 0.01, 0.0, 0.0
            dc = np.zeros(2)
            aspect = 1.0
        else:
            jit_az = rng.uniform(-0.03, 0.03)
            jit_pos = rng.normal(0.0, 0.03, 3)
            jit_tgt = rng.normal(0.0, 0.03, 3)
            k1 = rng.uniform(-0.1, -0.05)
            k2 = rng.uniform(0.0, 0.02)
            p1, p2 = rng.uniform(-5e-4, 5e-4, 2)
            dc = rng.uniform(-0.01, 0.01, 2) * np.array([w, h])
            aspect = 1.0 + rng.uniform(-0.003, 0.003)
        az = 2.0 * np.pi * i / n + jit_az
        centre = np.array([radius * np.cos(az), radius * np.sin(az), height]) + jit_pos
        R = look_at_rotation(centre, target0 + jit_tgt, up)
        t = -R @ centre
        cx = (w - 1) / 2.0 + dc[0]
        cy = (h - 1) / 2.0 + dc[1]
        f = 0.95 * _needed_focal(R, t, (w, h), cx, cy)
        K = np.array([[f, 0.0, cx], [0.0, f * aspect, cy], [0.0, 0.0, 1.0]])
        dist = np.array([k1, k2, p1, p2, 0.0])
        cams.append(Camera(f"cam{i:02d}", (w, h), K, dist, R, t))
    return CameraRig(tuple(cams))
