"""Per-frame inputs of the cue backends: packed images, distance transforms, occluder maps.

Built on the host once per frame and uploaded once (``backend.set_frame``):

- ``bits``: bit-packed silhouettes (overlap, edge line search),
- ``pix``: one uint32 per pixel, 8-bit HSV and the silhouette bit (colour; fused overlap+colour),
- ``dist``: pixels from each pixel to the silhouette boundary (edge-dt),
- ``occ``: per (person, camera) camera depth of the other people in metres, +inf where none.
Layouts in ``kernels/common.h``.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from stratapose.backends.checks import check_array
from stratapose.backends.inputs import CameraPack
from stratapose.errors import InputError

HUE_LEVELS = 256  # hue quantised to 360 / 256 degrees (OpenCV's 8-bit "full" hue)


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
    """

    bits: np.ndarray
    pix: np.ndarray | None = None
    dist: np.ndarray | None = None
    occ: np.ndarray | None = None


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


def pack_bgr(image: np.ndarray, silhouette: np.ndarray) -> np.ndarray:
    """:func:`pack_hsv` of an 8-bit BGR image with OpenCV's 8-bit conversion (hue over the full
    circle in 256 levels, ``COLOR_BGR2HSV_FULL``): (h, w) uint32. About 10x faster than the
    float conversion, and within one level of it."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV_FULL)
    rgba = cv2.cvtColor(hsv, cv2.COLOR_RGB2RGBA)  # H, S, V, 255 in bytes 0..3
    packed = rgba.view("<u4")[..., 0].astype(np.uint32) & np.uint32(0x00FFFFFF)
    return packed | (silhouette.astype(np.uint32) << np.uint32(31))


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


def boundary_distance(silhouette: np.ndarray) -> np.ndarray:
    """Pixels from each pixel centre to the silhouette boundary, (h, w) float32.

    Inside: distance to the nearest background pixel; outside: to the nearest silhouette
    pixel (OpenCV's 5x5-mask approximation of the Euclidean distance, within about 2 %, three
    times faster than the exact transform); minus half a pixel (the boundary lies between pixel centres). With an
    empty silhouette every pixel gets a distance far beyond any cap."""
    sil = (silhouette != 0).astype(np.uint8)
    if not sil.any():
        return np.full(sil.shape, 1e9, np.float32)
    if sil.all():
        return np.full(sil.shape, 1e9, np.float32)
    inside = cv2.distanceTransform(sil, cv2.DIST_L2, cv2.DIST_MASK_5)
    outside = cv2.distanceTransform(1 - sil, cv2.DIST_L2, cv2.DIST_MASK_5)
    return (np.where(sil != 0, inside, outside) - np.float32(0.5)).astype(np.float32)


def pack_frame(cameras: CameraPack, silhouettes: Sequence[np.ndarray],
               images: Sequence[np.ndarray] | None = None, hsv: Sequence[np.ndarray] | None = None,
               distance: bool = False, occluders: Sequence[Sequence[np.ndarray]] | np.ndarray | None = None,
               threads: int = 2) -> FrameInputs:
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
        Build the boundary distance transforms (needed by ``edge-dt``), in a thread pool.
    occluders
        Per person, per camera (h, w) float32 camera depth in metres of the other people,
        +inf where none; None for no occlusion between people.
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
    pix = None
    if images is not None or hsv is not None:
        if images is not None:
            if len(images) != C:
                raise InputError(f"images: expected {C} cameras, got {len(images)}")
            for c, (im, (w, h)) in enumerate(zip(images, sizes)):
                if im.shape != (h, w, 3) or im.dtype != np.uint8:
                    raise InputError(f"images[{c}]: expected ({h}, {w}, 3) uint8 BGR, got {im.shape} {im.dtype}")
            pix = np.concatenate([pack_bgr(im, s).ravel() for im, s in zip(images, sils)])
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
        with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
            dist = np.concatenate([d.ravel() for d in pool.map(boundary_distance, sils)])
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
    return FrameInputs(np.ascontiguousarray(bits, np.uint32), pix, dist, occ)
