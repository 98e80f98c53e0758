"""Background differencing against a plate: methods ``background`` (clean plates) and
``median`` (the per-pixel temporal median of a sample of the take).

Plates. Method ``background`` reads ``backgrounds/<camera>.<suffix>`` (suffix png, jpg,
jpeg, bmp, tif or tiff, in any case; exactly one per camera, at the calibration's size).
Method ``median`` builds each camera's plate once, as the per-pixel median of
``median_frames`` (default 25) frames spread evenly over the scene's frames (all of them
when there are fewer). A performer who stands still in more than half of those frames is in
that plate; see :func:`ghost_regions` for the warning.

Per pixel, with I the frame and B the plate (BGR, 0-255):

1. Gain (``gain = true``, default): B is first multiplied, per channel, by the median of
   I/B over the pixels farther than ``gain_margin_px`` (default 2 % of the shorter image
   side) from a first foreground estimate whose plate value is at least 16; the first
   estimate uses the median of I/B over the whole view (performers cover less than half
   of it); the gain is clipped to 0.5-2. This absorbs small global lighting drift and
   auto-exposure; it is estimated per camera and frame.
2. Match: max over channels of |I - B| <= ``threshold`` (default 25) -> background.
3. Shadow: a shadow darkens the plate without changing its chromaticity much. With
   brightness S = B+G+R: when S(I) / S(B) lies in [``shadow_min``, 1] (default 0.6) and
   the chromaticities (each channel divided by S) differ by at most ``shadow_chroma``
   (default 0.04, max over channels), and S(I) >= 30 (darker pixels have no reliable
   chromaticity), the pixel is a shadow -> background.
4. Everything else is foreground; then components smaller than ``min_blob_px`` are removed
   and holes smaller than ``max_hole_px`` are filled (default max(64, 2.5e-4 x image
   area)); larger holes, such as the gap between an arm and the body where the plate shows
   through, stay open.

A performer wearing the plate's colour, only darker (dark grey in front of a light grey
wall) reads as a shadow: raise ``shadow_min`` for such takes. The defaults (threshold 25,
shadow_min 0.6) were chosen on the CMU Panoptic snapshots (grey dome, people in dark and
light clothes, JPEG): darker shadows are then foreground.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError
from stratapose.scene.segmentation.chroma import default_min_blob_px
from stratapose.scene.segmentation.cleanup import clean_mask
from stratapose.scene.segmentation.settings import BackgroundSettings

log = logging.getLogger(__name__)

__all__ = ["PLATE_SUFFIXES", "plate_files", "read_plate", "default_max_hole_px", "estimate_gain",
           "foreground", "subtract", "sample_frames", "median_plate", "ghost_regions"]

PLATE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_MIN_PLATE = 16.0  # plate values below this give no gain estimate
_MIN_SHADOW_SUM = 30.0


def plate_files(folder: Path, camera: str) -> list[Path]:
    """Every ``folder/backgrounds/<camera>.<suffix>`` that exists (suffix in any case)."""
    d = Path(folder) / "backgrounds"
    if not d.is_dir():
        return []
    return sorted(p for p in d.iterdir() if p.is_file() and p.stem == camera
                  and p.suffix.lower() in PLATE_SUFFIXES)


def read_plate(folder: Path, camera: str, shape: tuple[int, int]) -> np.ndarray:
    """The clean plate of ``camera``, BGR uint8 (h, w, 3) of ``shape`` (h, w).

    Raises
    ------
    InputError : no plate, two plates, unreadable, or not ``shape``.
    """
    files = plate_files(folder, camera)
    where = Path(folder) / "backgrounds" / f"{camera}.png"
    if not files:
        raise InputError(f"{where}: missing: segmentation method 'background' needs a clean plate "
                         f"backgrounds/{camera}.<png|jpg|jpeg|bmp|tif|tiff>")
    if len(files) > 1:
        raise InputError(f"{files[0]}: camera {camera} has {len(files)} clean plates "
                         f"({', '.join(p.name for p in files)}); keep one")
    img = cv2.imread(str(files[0]), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{files[0]}: cannot read the clean plate of camera {camera}")
    if img.shape[:2] != tuple(shape):
        raise InputError(f"{files[0]}: clean plate is {img.shape[1]}x{img.shape[0]}, camera {camera}'s "
                         f"images are {shape[1]}x{shape[0]}")
    return img


def default_max_hole_px(shape: tuple[int, int]) -> int:
    """Default largest filled hole of the plate methods for an image of shape (h, w)."""
    return max(64, int(round(2.5e-4 * shape[0] * shape[1])))


def _raw_foreground(img: np.ndarray, plate: np.ndarray, s: BackgroundSettings) -> np.ndarray:
    """(h, w) bool foreground of float32 BGR ``img`` against float32 BGR ``plate`` (steps 2-3)."""
    diff = np.abs(img - plate).max(axis=2)
    fg = diff > s.threshold
    si, sb = img.sum(axis=2), plate.sum(axis=2)
    ratio = si / np.maximum(sb, 1.0)
    ci = img / np.maximum(si, 1.0)[..., None]
    cb = plate / np.maximum(sb, 1.0)[..., None]
    dchroma = np.abs(ci - cb).max(axis=2)
    shadow = (ratio >= s.shadow_min) & (ratio <= 1.0) & (dchroma <= s.shadow_chroma) & (si >= _MIN_SHADOW_SUM)
    return fg & ~shadow


def estimate_gain(img: np.ndarray, plate: np.ndarray, fg: np.ndarray, margin: int) -> np.ndarray:
    """(3,) per-channel gain: median of img/plate over pixels farther than ``margin`` from
    ``fg`` with plate >= 16, clipped to 0.5-2 (1 where there are fewer than 100 such pixels)."""
    if margin > 0 and fg.any():
        k = 2 * int(margin) + 1
        near = cv2.dilate(fg.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    else:
        near = fg
    far = ~near
    gain = np.ones(3, np.float32)
    for c in range(3):
        sel = far & (plate[..., c] >= _MIN_PLATE)
        if int(sel.sum()) >= 100:
            gain[c] = float(np.clip(np.median(img[..., c][sel] / plate[..., c][sel]), 0.5, 2.0))
    return gain


def foreground(image: np.ndarray, plate: np.ndarray, settings: BackgroundSettings) -> tuple[np.ndarray, np.ndarray]:
    """Raw foreground (h, w) bool of BGR uint8 ``image`` against ``plate`` (steps 1-3) and the gain (3,)."""
    img = image.astype(np.float32)
    pl = plate.astype(np.float32)
    gain = np.ones(3, np.float32)
    if settings.gain:
        gain = estimate_gain(img, pl, np.zeros(image.shape[:2], bool), 0)
        fg0 = _raw_foreground(img, pl * gain, settings)
        margin = settings.gain_margin_px
        if margin is None:
            margin = max(2, int(round(0.02 * min(image.shape[:2]))))
        gain = estimate_gain(img, pl, fg0, margin)
        pl = pl * gain
    return _raw_foreground(img, pl, settings), gain


def subtract(image: np.ndarray, plate: np.ndarray, settings: BackgroundSettings) -> np.ndarray:
    """Silhouette (h, w) uint8 0/1 of BGR uint8 ``image`` against ``plate`` (steps 1-4)."""
    fg, _ = foreground(image, plate, settings)
    shape = image.shape[:2]
    blob = settings.min_blob_px if settings.min_blob_px is not None else default_min_blob_px(shape)
    hole = settings.max_hole_px if settings.max_hole_px is not None else default_max_hole_px(shape)
    return clean_mask(fg, blob, hole)


def sample_frames(frames: Sequence[int], count: int) -> list[int]:
    """``count`` frames spread evenly over ``frames`` (first and last included; all when fewer)."""
    frames = list(frames)
    if len(frames) <= count:
        return frames
    idx = np.unique(np.round(np.linspace(0, len(frames) - 1, count)).astype(int))
    return [frames[i] for i in idx]


def median_plate(images: Sequence[np.ndarray], rows: int = 64) -> np.ndarray:
    """Per-pixel, per-channel median (uint8, the lower middle value for an even count) of BGR
    uint8 images of one shape, computed ``rows`` image rows at a time."""
    if not images:
        raise InputError("median plate: no images")
    shape = images[0].shape
    for img in images:
        if img.shape != shape:
            raise InputError(f"median plate: images of shapes {shape} and {img.shape}")
    n = len(images)
    k = (n - 1) // 2
    out = np.empty(shape, np.uint8)
    for y in range(0, shape[0], rows):
        stack = np.stack([img[y:y + rows] for img in images])
        out[y:y + rows] = np.partition(stack, k, axis=0)[k]
    return out


def ghost_regions(images: Sequence[np.ndarray], plate: np.ndarray, settings: BackgroundSettings,
                  scale: int = 4) -> tuple[np.ndarray, float]:
    """Where the median plate may hold a performer who stood still.

    Test (at 1/``scale`` resolution): a pixel is doubtful when, of the sampled frames that
    differ from the plate there (max channel difference > ``threshold``), at least
    ``ghost_fraction`` of all samples agree with one another (within ``threshold`` of their
    per-pixel median): a second, consistent value that the median lost by a few frames,
    typically the true background behind a performer who stood still. A performer still in
    every sampled frame leaves no trace and is not found.

    Returns
    -------
    (doubtful, fraction) : (h/scale, w/scale) bool after removing components smaller than
        0.1 % of its area, and its share of the image.
    """
    h, w = plate.shape[:2]
    size = (max(1, w // scale), max(1, h // scale))
    small = [cv2.resize(img, size, interpolation=cv2.INTER_AREA).astype(np.float32) for img in images]
    pl = cv2.resize(plate, size, interpolation=cv2.INTER_AREA).astype(np.float32)
    stack = np.stack(small)  # (n, h', w', 3)
    differs = np.abs(stack - pl).max(axis=3) > settings.threshold
    masked = np.where(differs[..., None], stack, np.nan)
    with np.errstate(all="ignore"):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mode = np.nanmedian(masked, axis=0)
    agree = differs & (np.abs(stack - mode).max(axis=3) <= settings.threshold)
    doubtful = agree.sum(axis=0) >= max(2.0, settings.ghost_fraction * len(images))
    area = doubtful.shape[0] * doubtful.shape[1]
    doubtful = clean_mask(doubtful, max(2, int(round(1e-3 * area))), 0).astype(bool)
    return doubtful, float(doubtful.mean())
