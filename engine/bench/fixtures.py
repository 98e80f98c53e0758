"""Synthetic inputs for testing and timing the cue backends without a body model or scene.

A toy body per person (a cylinder torso, frustum limb segments) in closed form, a ring of
look-at cameras, silhouettes rendered by splatting dense posed surface points, and particles
as random perturbations of every segment's transform. Everything random goes through an
explicit ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from stratapose.backends.packing.inputs import CameraPack, pack_cameras


@dataclass(frozen=True)
class Surface:
    """A part's surface samples in segment coordinates (the ``PartSurface`` contract)."""

    points: np.ndarray  # (M, 3)
    normals: np.ndarray  # (M, 3)
    segment: np.ndarray  # (M,) int8


def look_at(centre: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV camera (R, t) at ``centre`` looking at ``target`` with image y down along -up."""
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ centre


def ring_cameras(n: int, sizes: list[tuple[int, int]] | None = None, radius: float = 3.0,
                 height: float = 1.3, focal: float = 0.9, rng: np.random.Generator | None = None) -> CameraPack:
    """n cameras on a circle around the origin looking at (0, 0, 1), small distortion.

    ``focal`` is the focal length in image widths; ``sizes`` (w, h) per camera (default 160x120)."""
    sizes = sizes or [(160, 120)] * n
    K, D, Rs, ts = [], [], [], []
    for i, (w, h) in enumerate(sizes):
        a = 2 * np.pi * i / n + 0.3
        R, t = look_at(np.array([radius * np.cos(a), radius * np.sin(a), height]), np.array([0.0, 0.0, 1.0]))
        f = focal * w
        K.append([[f, 0.0, (w - 1) / 2], [0.0, f * 1.01, (h - 1) / 2], [0, 0, 1]])
        k = rng.normal(0, 0.02, 5) if rng is not None else np.zeros(5)
        k[2:4] *= 0.05
        D.append(k), Rs.append(R), ts.append(t)
    return pack_cameras(np.array(K), np.array(D), np.array(Rs), np.array(ts), np.array(sizes))


def frustum_surface(z0: float, z1: float, r0: float, r1: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Lateral surface of a round frustum along z: points (M, 3) and outward unit normals."""
    nz = max(2, int(np.ceil((z1 - z0) / spacing)))
    z = z0 + (np.arange(nz) + 0.5) * (z1 - z0) / nz
    r = r0 + (r1 - r0) * (z - z0) / (z1 - z0)
    na = max(8, int(np.ceil(2 * np.pi * max(r0, r1) / spacing)))
    a = (np.arange(na) + 0.5) * 2 * np.pi / na
    Z, A = np.meshgrid(z, a, indexing="ij")
    Rr = np.broadcast_to(r[:, None], Z.shape)
    p = np.stack([Rr * np.cos(A), Rr * np.sin(A), Z], -1).reshape(-1, 3)
    k = (r1 - r0) / (z1 - z0)
    n = np.stack([np.cos(A), np.sin(A), np.full(A.shape, -k)], -1).reshape(-1, 3)
    return p, n / np.linalg.norm(n, axis=1, keepdims=True)


# segment -> (z0, z1, r0, r1); torso (0) is a cylinder along its y axis
_LIMB = {1: (0.0, 0.29, 0.05, 0.04), 2: (0.0, 0.26, 0.04, 0.03), 3: (0.0, 0.12, 0.035, 0.03),
         7: (0.0, 0.43, 0.08, 0.055), 8: (0.0, 0.42, 0.055, 0.04), 9: (0.0, 0.15, 0.04, 0.035)}
for _a, _b in ((1, 4), (2, 5), (3, 6), (7, 10), (8, 11), (9, 12)):
    _LIMB[_b] = _LIMB[_a]
PART_SEGMENTS = [(0,), (1, 2, 3), (4, 5, 6), (7, 8, 9), (10, 11, 12)]


def toy_surfaces(spacing: float = 0.03) -> list[Surface]:
    """Five part surfaces of the toy body (segment coordinates)."""
    out = []
    for segs in PART_SEGMENTS:
        ps, ns, ss = [], [], []
        for s in segs:
            if s == 0:
                p, n = frustum_surface(-0.3, 0.3, 0.15, 0.15, spacing)
                p, n = p[:, [1, 2, 0]], n[:, [1, 2, 0]]  # axis z -> y: (x, y, z) <- (y', z', x')
            else:
                p, n = frustum_surface(*_LIMB[s], spacing)
            ps.append(p), ns.append(n), ss.append(np.full(len(p), s, np.int8))
        out.append(Surface(np.concatenate(ps), np.concatenate(ns), np.concatenate(ss)))
    return out


def _frame_along(d: np.ndarray) -> np.ndarray:
    z = d / np.linalg.norm(d)
    x = np.cross([0.0, 1.0, 0.0], z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def toy_pose(offset: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Segment transforms of a standing toy body at ``offset`` (x, y): R (13, 3, 3), t (13, 3)."""
    R = np.zeros((13, 3, 3))
    t = np.zeros((13, 3))
    R[0] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # torso y -> world z
    t[0] = [offset[0], offset[1], 1.0]
    chains = {(1, 2, 3): ([0.22, 0.0, 1.25], [0.3, 0.1, -1.0]), (4, 5, 6): ([-0.22, 0.0, 1.25], [-0.3, 0.1, -1.0]),
              (7, 8, 9): ([0.09, 0.0, 0.7], [0.05, 0.05, -1.0]), (10, 11, 12): ([-0.09, 0.0, 0.7], [-0.05, -0.05, -1.0])}
    for segs, (start, d) in chains.items():
        p = np.array(start) + [offset[0], offset[1], 0.0]
        d = np.array(d) / np.linalg.norm(d)
        for s in segs:
            R[s], t[s] = _frame_along(d), p
            p = p + d * _LIMB[s][1]
            d = d + np.array([0.0, 0.15, 0.0])
            d /= np.linalg.norm(d)
    return R, t


def rodrigues(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3), float64."""
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    k = np.where(th > 0, w / np.where(th > 0, th, 1), 0.0)
    Kx = np.zeros(w.shape[:-1] + (3, 3))
    Kx[..., 0, 1], Kx[..., 0, 2], Kx[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    Kx = Kx - np.swapaxes(Kx, -1, -2)
    th = th[..., None]
    return np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * (Kx @ Kx)


def pack(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(…, 13, 3, 3), (…, 13, 3) -> (…, 13, 12) float32: R row-major then t."""
    return np.ascontiguousarray(np.concatenate([R.reshape(R.shape[:-2] + (9,)), t], -1), np.float32)


def particles(R: np.ndarray, t: np.ndarray, n: int, rng: np.random.Generator, sigma_t: float = 0.02,
              sigma_r: float = 0.08) -> np.ndarray:
    """n particles around a pose: every segment rotated about its origin and shifted at random.

    Returns (n, 13, 12) float32; particle 0 is the pose itself."""
    dR = rodrigues(rng.normal(0, sigma_r, (n, 13, 3)))
    dt = rng.normal(0, sigma_t, (n, 13, 3))
    dR[0], dt[0] = np.eye(3), 0.0
    return pack(dR @ R[None], t[None] + dt)


def posed_points(surfaces: list[Surface], R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """World points (M, 3) of all parts under one pose (float64)."""
    pts = []
    for s in surfaces:
        g = s.segment.astype(int)
        pts.append(np.einsum("mij,mj->mi", R[g], s.points) + t[g])
    return np.concatenate(pts)


def splat_silhouettes(cameras: CameraPack, points: np.ndarray, dilate: int = 2) -> list[np.ndarray]:
    """Per camera a (h, w) uint8 silhouette: dense points projected with OpenCV, dilated."""
    out = []
    for c in range(cameras.n_cameras):
        f = cameras.cam_f[c].astype(np.float64)
        w, h = cameras.sizes[c]
        K = np.array([[f[0], f[1], f[2]], [0, f[3], f[4]], [0, 0, 1]])
        R, tc = f[10:19].reshape(3, 3), f[19:22]
        z = points @ R[2] + tc[2]
        uv, _ = cv2.projectPoints(points[z > 0], cv2.Rodrigues(R)[0], tc, K, f[5:10])
        uv = np.floor(uv.reshape(-1, 2) + 0.5).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        sil = np.zeros((h, w), np.uint8)
        sil[uv[ok, 1], uv[ok, 0]] = 1
        if dilate:
            sil = cv2.dilate(sil, np.ones((2 * dilate + 1, 2 * dilate + 1), np.uint8))
        out.append(sil)
    return out


# -- the real body model ------------------------------------------------------------------
@dataclass
class BodyCase:
    """A ready-to-evaluate case on the real body model (see :func:`body_case`).

    Attributes
    ----------
    rig
        ``CameraRig``.
    persons
        ``Person`` per person.
    params : (people, 22)
        True poses.
    true_transforms : (people, 13, 12) float32
    transforms : (people, P, 13, 12) float32
        Particles around the true poses (particle 0 is the true pose).
    scene, frame
        ``SceneInputs`` and ``FrameInputs``.
    silhouettes, images
        Per camera (h, w) uint8 and (h, w, 3) uint8 BGR.
    """

    rig: object
    persons: list
    params: np.ndarray
    true_transforms: np.ndarray
    transforms: np.ndarray
    scene: object
    frame: object
    silhouettes: list
    images: list


def perturb_params(params: np.ndarray, n: int, rng: np.random.Generator, scale: float = 1.0,
                   sd: np.ndarray | None = None) -> np.ndarray:
    """n parameter vectors around ``params`` (22,): Gaussian noise of standard deviations ``sd``
    (22,) (default: torso 3 cm / 0.05 rad, hands and feet 4 cm, swivels 0.2 rad), times
    ``scale``; row 0 is ``params`` itself. (n, 22)."""
    if sd is None:
        sd = np.r_[[0.03] * 3, [0.05] * 3, np.tile([0.04, 0.04, 0.04, 0.2], 4)]
    sd = np.asarray(sd, float) * scale
    out = params[None] + rng.normal(0.0, 1.0, (n, 22)) * sd
    out[0] = params
    return out


def body_case(people: int = 1, cameras: int = 5, particles: int = 97, size: tuple[int, int] = (173, 131),
              rng: np.random.Generator | None = None, colour: bool = True, rings: bool = True,
              odd_camera: bool = True) -> BodyCase:
    """Real body model (synth motion ``walk`` or ``bump``), synth camera ring, silhouettes
    splatted from dense posed surfaces, random images and colour model; particles around the
    true poses. With ``odd_camera`` camera 2 gets a different image size (offsets differ)."""
    from stratapose.body import kinematics
    from stratapose.body import shapes
    from stratapose.backends.packing.frame import pack_frame
    from stratapose.backends.packing.inputs import pack_rig
    from stratapose.backends.packing.scene import build_scene_inputs
    from stratapose.cameras.camera import Camera
    from stratapose.cameras.rig import CameraRig
    from stratapose.synth.motions import make_motion
    from stratapose.synth.names import default_motion
    from stratapose.synth.studio import camera_ring

    rng = rng or np.random.default_rng(0)
    rig = camera_ring(cameras, size=size, rng=rng)
    if odd_camera and cameras > 2:
        c = rig[2]
        s = 0.87
        K = np.array(c.K) * [[s], [s], [1]]
        K[2] = [0, 0, 1]
        w, h = int(round(size[0] * s)) | 1, int(round(size[1] * s)) | 1
        cams = list(rig)
        cams[2] = Camera(c.name, (w, h), K, c.dist, c.R, c.t)
        rig = CameraRig(cams)
    motion = make_motion(default_motion(people), people, 1, 25.0, rng)
    params = np.asarray(motion.params[0])
    persons = list(motion.persons)
    models = None
    if colour:
        from stratapose.backends.colour_model import ColourModel

        models = []
        for person in persons:
            grid = shapes.surface_grid(person)
            hsv = []
            for surf in grid:
                n = len(surf.points)
                c = np.column_stack([rng.uniform(0, 360, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)])
                c[rng.random(n) < 0.15] = np.nan
                hsv.append(c.astype(np.float32))
            models.append(ColourModel(tuple(s.segment for s in grid), tuple(s.points.astype(np.float32) for s in grid),
                                      tuple(hsv)))
    from stratapose.body.models.paper22 import Paper22

    scene = build_scene_inputs(rig, [Paper22(p) for p in persons], colour_models=models, rings=rings)
    true_T, T, dense_world = [], [], []
    for i, person in enumerate(persons):
        R, t = kinematics.segment_transforms(params[i][None], person)
        true_T.append(kinematics.packed_transforms(R, t)[0])
        pr = perturb_params(params[i], particles, rng)
        Rp, tp = kinematics.segment_transforms(pr, person)
        T.append(kinematics.packed_transforms(Rp, tp))
        for surf in shapes.surface_grid(person, 3000):
            g = surf.segment.astype(int)
            dense_world.append(np.einsum("mij,mj->mi", R[0][g], surf.points) + t[0][g])
    sils = splat_silhouettes(pack_rig(rig), np.concatenate(dense_world), dilate=1)
    images = [rng.integers(0, 256, (c.size[1], c.size[0], 3), dtype=np.uint8) for c in rig]
    frame = pack_frame(scene.cameras, sils, images if colour else None, distance=rings)
    return BodyCase(rig, persons, params, np.ascontiguousarray(np.stack(true_T)),
                    np.ascontiguousarray(np.stack(T)), scene, frame, sils, images)
