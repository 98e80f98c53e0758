"""Per-frame inputs of the cue backends: packed images, distance transforms, occluder maps.

Built on the host once per frame and uploaded once (``backend.set_frame``):

- ``bits``: bit-packed silhouettes (overlap, edge line search),
- ``pix``: one uint32 per pixel, 8-bit HSV and the silhouette bit (colour; fused overlap+colour),
- ``dist``: pixels from each pixel to the silhouette boundary (edge-dt),
- ``occ``: per (person, camera) camera depth of the other people in metres, +inf where none,
- ``body``: per (person, camera) body-map words (``depth.body_maps``): the person's nearest
  own part at each pixel and its depth.
Layouts in ``kernels/common.h``.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial

import cv2
import numpy as np

from stratapose.backends.checks import check_array
from stratapose.backends.packing.inputs import CameraPack
from stratapose.colour.hsv import HUE_LEVELS
from stratapose.errors import InputError


@dataclass(frozen=True)
class FrameInputs:
    """Packed per-frame arrays (see the module docstring).

    Attributes
    ----------
    bits : (n_words,) uint32
    pix : (n_pix,) uint32 or None
        None when no image was given (colour unavailable).
    dist : (n_pix,) float32 or None
        None unless asked for (edge-dt).
    occ : (people, n_pix) float32 or None
        None: no occlusion between people.
    body : (people, n_pix) uint32 or None
        None: no self-occlusion (colour samples and contour points hidden by the person's own
        other parts are kept).
    """

    bits: np.ndarray
    pix: np.ndarray | None = None
    dist: np.ndarray | None = None
    occ: np.ndarray | None = None
    body: np.ndarray | None = None


def hsv_float(image_bgr: np.ndarray) -> np.ndarray:
    """HSV of an 8-bit BGR image, (h, w, 3) float32: hue in degrees [0, 360), s and v in [0, 1].

    The colour model is built with this same conversion."""
    return cv2.cvtColor(image_bgr.astype(np.float32) * np.float32(1.0 / 255.0), cv2.COLOR_BGR2HSV)


def pack_hsv(hsv: np.ndarray, silhouette: np.ndarray) -> np.ndarray:
    """One uint32 per pixel from float HSV (hue degrees, s and v in [0, 1]): hue (bits 0-7, in
    units of 360/256 degrees), s (8-15), v (16-23, both in units of 1/255), silhouette (bit 31);
    (h, w) uint32."""
    qh = np.floor(hsv[..., 0] * (HUE_LEVELS / 360.0) + 0.5).astype(np.uint32) % HUE_LEVELS
    qs = np.clip(np.floor(hsv[..., 1] * 255.0 + 0.5), 0, 255).astype(np.uint32)
    qv = np.clip(np.floor(hsv[..., 2] * 255.0 + 0.5), 0, 255).astype(np.uint32)
    return qh | (qs << 8) | (qv << 16) | (silhouette.astype(np.uint32) << 31)


def pack_bgr(image: np.ndarray, silhouette: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """:func:`pack_hsv` of an 8-bit BGR image with OpenCV's 8-bit conversion (hue over the full
    circle in 256 levels, ``COLOR_BGR2HSV_FULL``): (h, w) uint32 (written into ``out`` when
    given). About 10x faster than the float conversion, and within one level of it."""
    h, w = silhouette.shape
    hsv, rgba, s32 = _scratch((h, w))
    cv2.cvtColor(image, cv2.COLOR_BGR2HSV_FULL, dst=hsv)
    cv2.cvtColor(hsv, cv2.COLOR_RGB2RGBA, dst=rgba)  # H, S, V, 255 in bytes 0..3
    if out is None:
        out = np.empty((h, w), np.uint32)
    np.bitwise_and(rgba.view("<u4")[..., 0], np.uint32(0x00FFFFFF), out=out)
    np.left_shift(silhouette, np.uint32(31), out=s32, dtype=np.uint32, casting="unsafe")
    out |= s32
    return out


_local = threading.local()


def _scratch(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-thread scratch buffers of one image size (fresh arrays cost page faults each frame)."""
    cache = getattr(_local, "buffers", None)
    if cache is None:
        cache = _local.buffers = {}
    if shape not in cache:
        h, w = shape
        cache[shape] = (np.empty((h, w, 3), np.uint8), np.empty((h, w, 4), np.uint8), np.empty((h, w), np.uint32))
    return cache[shape]


def unpack_hsv(pix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`pack_hsv` in the kernels' float32 arithmetic: (h, s, v) arrays."""
    h = (pix & np.uint32(255)).astype(np.float32) * np.float32(360.0 / HUE_LEVELS)
    s = ((pix >> np.uint32(8)) & np.uint32(255)).astype(np.float32) / np.float32(255.0)
    v = ((pix >> np.uint32(16)) & np.uint32(255)).astype(np.float32) / np.float32(255.0)
    return h, s, v


def pack_bits(silhouette: np.ndarray) -> np.ndarray:
    """Bit-pack a (h, w) silhouette: (h, ceil(w / 32)) uint32, pixel x at bit x & 31 of word x >> 5."""
    h, w = silhouette.shape
    wpr = (w + 31) // 32
    padded = np.zeros((h, wpr * 32), np.uint8)
    padded[:, :w] = silhouette
    return np.packbits(padded, axis=1, bitorder="little").view("<u4").astype(np.uint32)


#: Boundary distances are computed within this many pixels of the silhouette's bounding box;
#: farther pixels get DIST_MARGIN + 1 (a lower bound). edge-dt caps at t_max f / z pixels,
#: under 64 for t_max = 5 cm unless a camera is closer than f / 1280 metres.
DIST_MARGIN = 64


def boundary_distance(silhouette: np.ndarray, margin: int = DIST_MARGIN, out: np.ndarray | None = None) -> np.ndarray:
    """Pixels from each pixel centre to the silhouette boundary, (h, w) float32.

    Inside: distance to the nearest background pixel; outside: to the nearest silhouette
    pixel (OpenCV's 5x5-mask approximation of the Euclidean distance, within about 2 %, three
    times faster than the exact transform); minus half a pixel (the boundary lies between
    pixel centres). Computed within ``margin`` pixels of the silhouette's bounding box; other
    pixels get ``margin + 1``. With an empty (or full) silhouette every pixel gets a distance
    far beyond any cap. Written into ``out`` (h, w) float32 when given."""
    sil = (np.asarray(silhouette) != 0).astype(np.uint8)
    h, w = sil.shape
    if out is None:
        out = np.empty(sil.shape, np.float32)
    rows, cols = np.flatnonzero(sil.any(1)), np.flatnonzero(sil.any(0))
    if not len(rows) or sil.all():
        out[...] = 1e9
        return out
    y0, y1 = max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)
    x0, x1 = max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)
    out[...] = np.float32(margin + 1 - 0.5)
    crop = sil[y0:y1, x0:x1]
    inside = cv2.distanceTransform(crop, cv2.DIST_L2, cv2.DIST_MASK_5)
    outside = cv2.distanceTransform(1 - crop, cv2.DIST_L2, cv2.DIST_MASK_5)
    np.copyto(inside, outside, where=crop == 0)
    inside -= np.float32(0.5)
    out[y0:y1, x0:x1] = inside
    return out


_POOLS: dict[int, ThreadPoolExecutor] = {}


def _pool(threads: int) -> ThreadPoolExecutor:
    """A persistent pool of ``threads`` workers (made at first use: a pool per call costs more
    than it saves)."""
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="stratapose-pack")
    return _POOLS[threads]


def pack_frame(cameras: CameraPack, silhouettes: Sequence[np.ndarray],
               images: Sequence[np.ndarray] | None = None, hsv: Sequence[np.ndarray] | None = None,
               distance: bool = False, occluders: Sequence[Sequence[np.ndarray]] | np.ndarray | None = None,
               threads: int = 1, body: np.ndarray | None = None) -> FrameInputs:
    """Pack one frame.

    Parameters
    ----------
    cameras
        The scene's packed cameras (sizes and offsets).
    silhouettes
        Per camera a (h, w) array, nonzero = silhouette (a union over people).
    images
        Per camera (h, w, 3) uint8 BGR; or give ``hsv`` directly, per camera (h, w, 3) float
        (hue degrees, s, v in [0, 1]). Neither: no colour cue this frame.
    distance
        Build the boundary distance transforms (needed by ``edge-dt``).
    threads
        Pack the cameras' pixels and distance transforms in a persistent pool of this many
        threads (1: in this thread). OpenCV releases the GIL, so 2 threads about halve the wall
        time on 2 idle cores; the tracker packs in its background thread with 1.
    occluders
        Per person, per camera (h, w) float32 camera depth in metres of the other people,
        +inf where none; None for no occlusion between people.
    body
        (people, n_pix) uint32 body-map words (``depth.body_maps``); None for no self-occlusion.
    """
    C = cameras.n_cameras
    sizes = cameras.sizes
    if len(silhouettes) != C:
        raise InputError(f"silhouettes: expected {C} cameras, got {len(silhouettes)}")
    sils = []
    for c, (s, (w, h)) in enumerate(zip(silhouettes, sizes)):
        s = np.asarray(s)
        if s.shape != (h, w):
            raise InputError(f"silhouettes[{c}]: expected shape ({h}, {w}) (h, w), got {s.shape}")
        sils.append(s != 0)
    bits = np.concatenate([pack_bits(s).ravel() for s in sils])
    jobs = []  # per camera, the packing calls: run here or in the pool
    pix = None
    if images is not None or hsv is not None:
        if images is not None:
            if len(images) != C:
                raise InputError(f"images: expected {C} cameras, got {len(images)}")
            for c, (im, (w, h)) in enumerate(zip(images, sizes)):
                if im.shape != (h, w, 3) or im.dtype != np.uint8:
                    raise InputError(f"images[{c}]: expected ({h}, {w}, 3) uint8 BGR, got {im.shape} {im.dtype}")
            pix = np.empty(cameras.n_pix, np.uint32)
            jobs += [partial(pack_bgr, im, s, out=pix[int(cameras.cam_i[c, 2]):int(cameras.cam_i[c, 2]) + w * h]
                             .reshape(h, w)) for c, (im, s, (w, h)) in enumerate(zip(images, sils, sizes))]
        else:
            hsvs = list(hsv)
            if len(hsvs) != C:
                raise InputError(f"hsv: expected {C} cameras, got {len(hsvs)}")
            for c, (im, (w, h)) in enumerate(zip(hsvs, sizes)):
                if np.shape(im) != (h, w, 3):
                    raise InputError(f"hsv[{c}]: expected shape ({h}, {w}, 3), got {np.shape(im)}")
            pix = np.concatenate([pack_hsv(np.asarray(x), s).ravel() for x, s in zip(hsvs, sils)])
    dist = None
    if distance:
        dist = np.empty(cameras.n_pix, np.float32)
        views = [dist[int(cameras.cam_i[c, 2]):int(cameras.cam_i[c, 2]) + w * h].reshape(h, w)
                 for c, (w, h) in enumerate(sizes)]
        jobs += [partial(boundary_distance, sv, out=v) for sv, v in zip(sils, views)]
    if threads > 1 and len(jobs) > 1:
        for f in [_pool(threads).submit(job) for job in jobs]:
            f.result()
    else:
        for job in jobs:
            job()
    occ = None
    if occluders is not None:
        occ_rows = []
        for i, person in enumerate(occluders):
            if len(person) != C:
                raise InputError(f"occluders[{i}]: expected {C} cameras, got {len(person)}")
            row = []
            for c, (m, (w, h)) in enumerate(zip(person, sizes)):
                check_array(f"occluders[{i}][{c}]", np.asarray(m) if not isinstance(m, np.ndarray) else m,
                            np.float32, (h, w))
                row.append(m.ravel())
            occ_rows.append(np.concatenate(row))
        occ = np.ascontiguousarray(np.stack(occ_rows), np.float32)
    if body is not None:
        check_array("body", body, np.uint32, (None, cameras.n_pix))
    return FrameInputs(np.ascontiguousarray(bits, np.uint32), pix, dist, occ, body)
