"""A z-buffered, vectorised ray-casting renderer of people in the synthetic studio.

For each camera the unit world ray of every pixel centre (lens distortion
included, ``Camera.rays``) is computed once. To draw a person, each of the
segments' bounding boxes is projected to a pixel rectangle; only the rays in
that rectangle are moved into the segment frame and intersected in closed form
with the segment's primitives (``ray_intersect``). The nearest hit per pixel
over all parts and people wins (depth buffer of ray distances) and is shaded:
Lambertian plus ambient under a fixed light, with per-person clothing
(:class:`Clothing`). The background is a saturated blue screen
with mild vignetting; Gaussian sensor noise is added to every pixel.

No Python loop runs per pixel: loops are over cameras, people, segments and
primitives only.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: Blue-screen colour, BGR in [0, 1] (hue about 217 degrees, saturation 0.9).
SCREEN_BGR = np.array([0.80, 0.36, 0.08])
#: Fraction of brightness lost in the image corners (vignetting).
VIGNETTE = 0.25
#: Direction towards the light (world, +z up), normalised at use.
LIGHT_DIR = np.array([0.35, -0.45, 1.0])
AMBIENT = 0.38
DIFFUSE = 0.62
#: Standard deviation of the sensor noise, in 8-bit grey levels.
NOISE_SIGMA = 2.0
#: Rays starting closer than this (m) to a surface are ignored.
_T_MIN = 1e-6

#: Segment indices (layout.SEGMENTS order) by garment.
SHIRT_SEGMENTS = (0, 1, 4)  # torso (with neck and head), upper arms
SKIN_SEGMENTS = (2, 3, 5, 6)  # forearms, hands
TROUSER_SEGMENTS = (7, 8, 10, 11)  # thighs, shins
SHOE_SEGMENTS = (9, 12)  # feet
#: neck-25's head segment (neck and head; the studio renders with it): skin and hair.
HEAD_SEGMENT = 13

#: Clothing palettes, BGR in [0, 1]: shirt, shirt stripe, trousers, skin, hair, shoes.
#: No garment is blue, so the blue screen keys cleanly.
PALETTES = (
    ((0.16, 0.16, 0.78), (0.80, 0.82, 0.85), (0.22, 0.22, 0.25), (0.55, 0.66, 0.86), (0.08, 0.13, 0.22), (0.10, 0.10, 0.11)),
    ((0.20, 0.66, 0.52), (0.08, 0.32, 0.22), (0.40, 0.42, 0.44), (0.33, 0.45, 0.64), (0.05, 0.05, 0.06), (0.10, 0.20, 0.36)),
    ((0.15, 0.62, 0.92), (0.10, 0.30, 0.55), (0.30, 0.30, 0.32), (0.50, 0.60, 0.80), (0.10, 0.25, 0.45), (0.20, 0.20, 0.20)),
    ((0.55, 0.25, 0.70), (0.85, 0.85, 0.85), (0.15, 0.25, 0.35), (0.42, 0.52, 0.72), (0.05, 0.08, 0.10), (0.30, 0.30, 0.30)),
)


@dataclass(frozen=True)
class Clothing:
    """Colours (BGR, [0, 1], each (3,)) and texture of one person.

    ``stripe_period`` (m) sets the shirt's stripes; ``waves (3, 3)`` (rad/m)
    and ``phases (4,)`` set the low-frequency shading noise on the trousers
    and the stripes' phase.
    """

    shirt: np.ndarray
    stripe: np.ndarray
    trousers: np.ndarray
    skin: np.ndarray
    hair: np.ndarray
    shoes: np.ndarray
    stripe_period: float
    waves: np.ndarray
    phases: np.ndarray


def clothing_for(index: int, rng: np.random.Generator) -> Clothing:
    """Distinct clothing for the person at ``index`` (0-based): palette ``index mod 4``.

    The rng varies the stripe period and the texture phases only, so people
    at different indices (below 4) always differ in colour.
    """
    shirt, stripe, trousers, skin, hair, shoes = (np.array(c) for c in PALETTES[index % len(PALETTES)])
    directions = rng.normal(size=(3, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    waves = directions * rng.uniform(2 * np.pi / 0.4, 2 * np.pi / 0.15, (3, 1))
    return Clothing(
        shirt=shirt, stripe=stripe, trousers=trousers, skin=skin, hair=hair, shoes=shoes,
        stripe_period=float(rng.uniform(0.05, 0.09)), waves=waves, phases=rng.uniform(0, 2 * np.pi, 4),
    )


def head_primitive(prims: Sequence[object]) -> int:
    """Index of the head in a segment's primitives (paper-22's torso, neck-25's head): the ellipsoid
    highest on +y, or -1."""
    best, best_y = -1, -np.inf
    for k, prim in enumerate(prims):
        c = getattr(prim, "centre", None)
        if c is not None and getattr(prim, "semi_axes", None) is not None and c[1] > best_y:
            best, best_y = k, float(c[1])
    return best


def albedo(body: "Body", seg: int, p: np.ndarray, which: np.ndarray, prims: Sequence[object]) -> np.ndarray:
    """Surface colour (K, 3) BGR in [0, 1] of segment ``seg`` at points ``p (K, 3)`` (segment frame).

    ``which (K,)`` is the index of the primitive hit at each point.
    """
    c = body.clothing
    k = len(p)
    noise = np.sin(p @ c.waves.T + c.phases[:3]).mean(axis=1)  # (K,) in [-1, 1], smooth
    if seg in SKIN_SEGMENTS:
        return np.broadcast_to(c.skin, (k, 3)) * (1.0 + 0.04 * noise)[:, None]
    if seg in TROUSER_SEGMENTS:
        return np.broadcast_to(c.trousers, (k, 3)) * (1.0 + 0.15 * noise)[:, None]
    if seg in SHOE_SEGMENTS:
        return np.broadcast_to(c.shoes, (k, 3)) * (1.0 + 0.1 * noise)[:, None]
    if seg == HEAD_SEGMENT:
        # origin at the thorax: the hair's texture in the torso frame at zero head rotation, so
        # a head on the torso's axis looks as it did as part of the torso segment
        noise = np.sin((p + [0.0, body.neck_y, 0.0]) @ c.waves.T + c.phases[:3]).mean(axis=1)
        return _head_albedo(c, p, which, prims, np.array(np.broadcast_to(c.skin, (k, 3))), noise)
    along = p[:, 1] if seg == 0 else p[:, 2]
    s = np.clip(2.5 * np.sin(2 * np.pi * along / c.stripe_period + c.phases[3]), -1.0, 1.0) * 0.5 + 0.5
    out = (1.0 - s)[:, None] * c.shirt + s[:, None] * c.stripe
    if seg != 0:
        return out
    # Neck and head: the torso segment's primitives that start at or above the thorax.
    skin_prims = [i for i, prim in enumerate(prims) if primitive_bounds(prim)[0][1] >= body.neck_y - 1e-9]
    out[np.isin(which, skin_prims)] = c.skin
    if head_primitive(prims) not in skin_prims:  # a torso without its head (neck-25's)
        return out
    return _head_albedo(c, p, which, prims, out, noise)


def _head_albedo(c: Clothing, p: np.ndarray, which: np.ndarray, prims: Sequence[object], out: np.ndarray,
                 noise: np.ndarray) -> np.ndarray:
    """``out (K, 3)`` with the head primitive's points (``head_primitive``) skin and hair."""
    h = head_primitive(prims)
    if h >= 0:
        on_head = which == h
        q = (p - np.asarray(prims[h].centre, float)) / np.asarray(prims[h].semi_axes, float)
        hair = on_head & ((q[:, 1] > 0.15) | ((q[:, 2] < -0.25) & (q[:, 1] > -0.55)))
        out[on_head] = c.skin
        out[hair] = c.hair * (1.0 + 0.08 * noise[hair])[:, None]
    return out


@dataclass(frozen=True)
class Body:
    """One person posed for rendering at one frame.

    Attributes
    ----------
    shapes : sequence of S sequences of primitives
        Per segment, primitives in segment coordinates with ``ray_intersect`` and a
        bounding box: paper-22's 13 (``shapes.segment_shapes(person)``) or neck-25's 14
        (``Neck25.shapes()``, segment :data:`HEAD_SEGMENT` the neck and head).
    R : (S, 3, 3)
        Segment-to-world linear maps (``p_world = R p + t``): rotations, or
        rotations whose z column is scaled (bones stretched to measured joints).
    t : (S, 3)
        Segment origins in the world.
    clothing : Clothing
        Colours and texture of this person.
    label : int
        Mask label of this person, 1..255.
    neck_y : float
        Torso-frame y of the thorax (half the torso length): the torso
        segment's primitives whose bounding box starts at or above it (neck,
        head) show skin, and hair on the head; the head segment's hair texture is taken
        this far up.
    """

    shapes: Sequence[Sequence[object]]
    R: np.ndarray
    t: np.ndarray
    clothing: Clothing
    label: int
    neck_y: float


@dataclass(frozen=True)
class Rendered:
    """The output of one camera.

    Attributes
    ----------
    image : (h, w, 3) uint8
        BGR colour image.
    labels : (h, w) uint8
        0 background, else the ``label`` of the visible person.
    depth : (h, w) float32
        Camera z (metres) of the visible surface; ``inf`` on the background.
    """

    image: np.ndarray
    labels: np.ndarray
    depth: np.ndarray


def primitive_bounds(prim) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box ``(lo (3,), hi (3,))`` of a primitive, segment coordinates."""
    for name in ("bounds", "bbox", "bounding_box"):
        b = getattr(prim, name, None)
        if b is not None:
            lo, hi = b() if callable(b) else b
            return np.asarray(lo, float), np.asarray(hi, float)
    raise TypeError(f"primitive {type(prim).__name__} has no bounding box")


def primitive_normal(prim, p: np.ndarray) -> np.ndarray:
    """Outward unit normals ``(K, 3)`` of ``prim`` at surface points ``p (K, 3)``."""
    n = np.asarray(prim.normal(p), float)
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)


def segment_bounds(prims: Sequence[object]) -> tuple[np.ndarray, np.ndarray] | None:
    """Union bounding box of a segment's primitives, or ``None`` when it has none."""
    if not prims:
        return None
    boxes = [primitive_bounds(p) for p in prims]
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return lo, hi


def _box_samples(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(27, 3) corners, edge midpoints, face centres and centre of a box.

    Edge midpoints matter: under barrel distortion a straight edge bows outwards.
    """
    f = np.array([0.0, 0.5, 1.0])
    g = np.stack(np.meshgrid(f, f, f, indexing="ij"), axis=-1).reshape(-1, 3)
    return lo + g * (hi - lo)


#: Pixel arrays of the last few cameras rendered (a take's renderers, the same studio in the
#: next take), up to this many pixels in all (the default studio: 5 cameras of 640x480, about 45 MB).
_PIXEL_CACHE_PIXELS = 5 * 640 * 480
_pixel_cache: OrderedDict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
_pixel_cache_lock = threading.Lock()


def _pixel_arrays(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Read-only per-pixel arrays of a camera: unit world rays (h, w, 3) float32, the pixels
    whose undistortion converged (h, w) bool, camera z per metre of ray (h, w) float32 and the
    vignetted blue screen (h, w, 3) float32 (0..255). They depend on the image size, ``K``,
    ``dist`` and ``R`` only, so cameras equal in those share them (kept for the last few; only
    for :class:`~stratapose.cameras.camera.Camera` itself, whose ``rays`` is known)."""
    from stratapose.cameras.camera import Camera

    w, h = int(camera.size[0]), int(camera.size[1])
    R = np.asarray(camera.R, float)
    key = None
    if type(camera) is Camera:
        key = (w, h, np.asarray(camera.K, float).tobytes(), np.asarray(camera.dist, float).tobytes(), R.tobytes())
        with _pixel_cache_lock:
            hit = _pixel_cache.get(key)
            if hit is not None:
                _pixel_cache.move_to_end(key)
                return hit
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    rays = np.asarray(camera.rays(np.stack([u, v], axis=-1)), float)  # (h, w, 3)
    # Pixels where undistortion does not converge (none with mild distortion) see nothing.
    valid = np.isfinite(rays).all(axis=-1)
    rays[~valid] = R[2]
    cos_z = (rays @ R[2]).astype(np.float32)  # camera z per metre of ray
    # float32 halves the memory of large rigs; direction errors ~1e-7 rad (< 1 um at 5 m).
    rays32 = rays.astype(np.float32)
    r2 = ((u - (w - 1) / 2) ** 2 + (v - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    background = ((255.0 * (1.0 - VIGNETTE * r2))[..., None] * SCREEN_BGR).astype(np.float32)
    out = (rays32, valid, cos_z, background)
    for a in out:
        a.flags.writeable = False
    if key is not None and w * h <= _PIXEL_CACHE_PIXELS:
        with _pixel_cache_lock:
            _pixel_cache[key] = out
            while sum(k[0] * k[1] for k in _pixel_cache) > _PIXEL_CACHE_PIXELS:
                _pixel_cache.popitem(last=False)
    return out


class Renderer:
    """Renders bodies as seen by one camera.

    Parameters
    ----------
    camera : Camera
        The camera (``size``, ``centre``, ``R``, ``project``, ``depth``, ``rays``).
    margin : int
        Pixels added on every side of a segment's projected bounding box.
    wall_radius : float, optional
        The studio's backdrop as an opaque vertical cylinder of this radius (m) about the
        world z axis, the camera inside it: a body surface point whose horizontal distance
        from the axis exceeds it is hidden (a person walking out through the backdrop
        disappears part by part). None (default): no wall. Segments wholly inside the
        cylinder are drawn exactly as without a wall.
    """

    def __init__(self, camera, margin: int = 3, wall_radius: float | None = None):
        self.camera = camera
        self.wall_radius = None if wall_radius is None else float(wall_radius)
        self.width, self.height = int(camera.size[0]), int(camera.size[1])
        self.rays, self.valid, self.cos_z, self.background = _pixel_arrays(camera)
        self.origin = np.asarray(camera.centre, float)
        self.margin = int(margin)
        self.light = LIGHT_DIR / np.linalg.norm(LIGHT_DIR)

    def rectangle(self, lo: np.ndarray, hi: np.ndarray, R: np.ndarray, t: np.ndarray):
        """Pixel rectangle ``(u0, u1, v0, v1)`` (half-open) covering a segment box, or ``None``."""
        world = _box_samples(lo, hi) @ R.T + t
        z = self.camera.depth(world)
        if np.all(z <= 0.05):
            return None
        if np.any(z <= 0.05):
            return 0, self.width, 0, self.height
        uv = self.camera.project(world)
        m = self.margin
        u0 = max(int(np.floor(uv[:, 0].min())) - m, 0)
        u1 = min(int(np.ceil(uv[:, 0].max())) + m + 1, self.width)
        v0 = max(int(np.floor(uv[:, 1].min())) - m, 0)
        v1 = min(int(np.ceil(uv[:, 1].max())) + m + 1, self.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, u1, v0, v1

    def render(self, bodies: Sequence[Body], rng: np.random.Generator, noise: bool = True) -> Rendered:
        """Render ``bodies`` with a depth buffer.

        Parameters
        ----------
        bodies : sequence of Body
            The people, any number; each with its own label.
        rng : numpy.random.Generator
            Source of the sensor noise.
        noise : bool
            Add Gaussian sensor noise (``NOISE_SIGMA`` grey levels).

        Returns
        -------
        Rendered
            Image (h, w, 3) uint8 BGR, labels (h, w) uint8, depth (h, w) float32.
        """
        h, w = self.height, self.width
        zbuf = np.full((h, w), np.inf)
        labels = np.zeros((h, w), np.uint8)
        colour = self.background.copy()  # float32 (h, w, 3), 0..255
        for body in bodies:
            for seg, prims in enumerate(body.shapes):
                box = segment_bounds(prims)
                if box is None:
                    continue
                R = np.asarray(body.R[seg], float)
                t = np.asarray(body.t[seg], float)
                rect = self.rectangle(box[0], box[1], R, t)
                if rect is None:
                    continue
                u0, u1, v0, v1 = rect
                wall = self.wall_radius is not None and bool(
                    np.max(np.hypot(*(_box_samples(box[0], box[1]) @ R.T + t)[:, :2].T)) > self.wall_radius)
                self._draw_segment(body, seg, prims, R, t, (slice(v0, v1), slice(u0, u1)), zbuf, labels, colour,
                                   wall)
        if noise:
            colour += rng.standard_normal(colour.shape, dtype=np.float32) * np.float32(NOISE_SIGMA)
        np.clip(colour, 0.0, 255.0, out=colour)
        colour += np.float32(0.5)
        image = colour.astype(np.uint8)  # rounds half up
        depth = (zbuf * self.cos_z).astype(np.float32)  # inf stays inf on the background
        return Rendered(image=image, labels=labels, depth=depth)

    def _draw_segment(self, body, seg, prims, R, t, window, zbuf, labels, colour, wall: bool = False) -> None:
        """Intersect one segment's primitives inside ``window`` and update the buffers in place;
        ``wall``: the segment reaches beyond ``wall_radius``, whose hits there are dropped."""
        # R may scale a bone along its z axis (stretched to measured joints): use the true inverse.
        # A ray o + s d in the world is o_s + s d_s in the segment, with the same parameter s.
        Rinv = np.linalg.inv(R)
        d_s = self.rays[window] @ Rinv.T  # float64 (hh, ww, 3), unit only when R is a rotation
        o_s = np.broadcast_to(Rinv @ (self.origin - t), d_s.shape)
        best = np.full(d_s.shape[:2], np.inf)
        which = np.full(d_s.shape[:2], -1, np.int16)
        for k, prim in enumerate(prims):
            t_near, _ = prim.ray_intersect(o_s, d_s)
            t_near = np.asarray(t_near, float)
            hit = np.isfinite(t_near) & (t_near > _T_MIN)
            closer = hit & (t_near < best)
            best = np.where(closer, t_near, best)
            which[closer] = k
        win = (best < zbuf[window]) & self.valid[window]
        if wall:  # the world hit point origin + s ray (unit world rays, same s) behind the backdrop
            hit_xy = self.origin[:2] + np.where(np.isfinite(best), best, 0.0)[..., None] * self.rays[window][..., :2]
            win &= np.hypot(hit_xy[..., 0], hit_xy[..., 1]) <= self.wall_radius
        if not win.any():
            return
        iy, ix = np.nonzero(win)
        tt = best[iy, ix]
        zbuf[window][iy, ix] = tt
        labels[window][iy, ix] = body.label
        d_hit = d_s[iy, ix]
        p_s = o_s[iy, ix] + tt[:, None] * d_hit
        normals = np.empty_like(p_s)
        kk = which[iy, ix]
        for k in np.unique(kk):
            sel = kk == k
            normals[sel] = primitive_normal(prims[k], p_s[sel])
        # Face the camera (a ray can graze an inner cap of a union); the sign of n.d is the same
        # in both frames because normals map with the inverse transpose.
        flip = np.einsum("ij,ij->i", normals, d_hit) > 0
        normals[flip] = -normals[flip]
        n_world = normals @ Rinv
        n_world /= np.maximum(np.linalg.norm(n_world, axis=1, keepdims=True), 1e-12)
        lambert = np.clip(n_world @ self.light, 0.0, None)
        shade = AMBIENT + DIFFUSE * lambert
        base = albedo(body, seg, p_s, kk, prims)
        colour[window][iy, ix] = 255.0 * base * shade[:, None]
