"""The ``chroma`` keyer: HSV thresholds per camera, estimated from the image border.

Chroma keying (method ``chroma``), per camera:

1. The image is converted to HSV in float (hue in degrees [0, 360), s and v
   in [0, 1]; :func:`stratapose.colour.hsv.to_hsv`).
2. Thresholds not given in ``scene.toml`` are estimated once, from the
   first frame keyed, from the pixels of a ``border_px`` wide frame around
   the image (assumed mostly screen): the screen hue is ``screen``'s nominal
   hue (blue 240, green 120) or, when ``screen`` is absent, the mode of a
   10-degree hue histogram of the saturated border pixels; the candidate
   screen pixels are the saturated border pixels within 60 degrees of it;
   the hue range is their circular mean +- (1.25 x the 99th percentile of
   their hue distance + 5), clipped to 12..60 degrees; ``s_min`` and
   ``v_min`` are half the 2nd percentile of their s and v (at least 0.08
   and 0.06), so that shadows on the screen stay background while dark or
   unsaturated things (hair, white clothing, a dark blue shape) do not.
3. Background = hue in range and s >= s_min and v >= v_min; foreground =
   the rest.
4. Foreground components (8-connected) smaller than ``min_blob_px`` are
   removed; then holes are filled: background components (4-connected) that
   do not touch the image border (what a flood fill from the border on the
   inverted mask does not reach). Python callers may keep large holes with
   ``ChromaSettings.max_hole_px`` (not a scene.toml key).

Defaults when absent: ``border_px`` = max(4, 1 % of the shorter image side),
``min_blob_px`` = max(10, 1e-4 x image area).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from stratapose.colour.hsv import hue_distance, to_hsv
from stratapose.errors import InputError
from stratapose.scene.segmentation.cleanup import clean_mask
from stratapose.scene.segmentation.settings import SCREEN_HUES, ChromaSettings

log = logging.getLogger(__name__)

__all__ = ["ChromaThresholds", "ChromaKeyer", "estimate_thresholds", "border_mask", "default_border_px",
           "default_min_blob_px"]

#: border pixels with s and v at least these may be screen (before estimating)
_CANDIDATE_S, _CANDIDATE_V = 0.15, 0.08
_SEARCH_DEG = 60.0


def border_mask(shape: tuple[int, int], border_px: int) -> np.ndarray:
    """(h, w) bool: True in the ``border_px`` wide frame around the image."""
    h, w = shape
    b = max(1, min(int(border_px), h // 2, w // 2))
    m = np.zeros((h, w), dtype=bool)
    m[:b] = m[-b:] = True
    m[:, :b] = m[:, -b:] = True
    return m


def default_border_px(shape: tuple[int, int]) -> int:
    """Default border width for an image of shape (h, w)."""
    return max(4, int(round(0.01 * min(shape))))


def default_min_blob_px(shape: tuple[int, int]) -> int:
    """Default smallest kept foreground component for an image of shape (h, w)."""
    return max(10, int(round(1e-4 * shape[0] * shape[1])))


@dataclass(frozen=True)
class ChromaThresholds:
    """Thresholds of one camera: background iff hue in [hue_lo, hue_hi] (degrees,
    circular: lo > hi wraps through 0) and s >= s_min and v >= v_min.
    ``screen_fraction``: the share of border pixels taken as screen when estimating."""

    hue_lo: float
    hue_hi: float
    s_min: float
    v_min: float
    screen_fraction: float = 1.0

    def background(self, hsv: np.ndarray) -> np.ndarray:
        """(h, w) bool from HSV float32 (h, w, 3) (bounds inclusive)."""
        return self._in_range(hsv).astype(bool)

    def foreground(self, hsv: np.ndarray) -> np.ndarray:
        """(h, w) bool, the complement of :meth:`background`, from HSV float32 (h, w, 3)."""
        return np.equal(self._in_range(hsv), 0)

    def _in_range(self, hsv: np.ndarray) -> np.ndarray:
        """(h, w) uint8, 255 where background, else 0."""
        hsv = np.asarray(hsv, dtype=np.float32)
        lo, hi = float(self.hue_lo) % 360.0, float(self.hue_hi) % 360.0
        s_min, v_min = float(self.s_min), float(self.v_min)
        if lo <= hi:
            return cv2.inRange(hsv, (lo, s_min, v_min), (hi, 2.0, 2.0))
        # the window wraps through 0 degrees
        m = cv2.inRange(hsv, (lo, s_min, v_min), (360.0, 2.0, 2.0))
        m |= cv2.inRange(hsv, (0.0, s_min, v_min), (hi, 2.0, 2.0))
        return m

    def describe(self) -> str:
        return (f"hue {self.hue_lo:.0f}-{self.hue_hi:.0f} deg, s >= {self.s_min:.2f}, "
                f"v >= {self.v_min:.2f}")


def estimate_thresholds(image: np.ndarray, settings: ChromaSettings, where: str = "image") -> ChromaThresholds:
    """Estimate the screen thresholds of one camera from its image border.

    Parameters
    ----------
    image : BGR uint8 (h, w, 3).
    settings : values given there are used as they are; the others are estimated.
    where : camera / file named in errors.
    """
    if settings.hue is not None and settings.s_min is not None and settings.v_min is not None:
        return ChromaThresholds(settings.hue[0], settings.hue[1], settings.s_min, settings.v_min)
    hsv = to_hsv(image)
    border = settings.border_px or default_border_px(image.shape[:2])
    px = hsv[border_mask(image.shape[:2], border)]
    hue, sat, val = px[:, 0], px[:, 1], px[:, 2]
    coloured = (sat >= _CANDIDATE_S) & (val >= _CANDIDATE_V)
    if settings.hue is not None:
        lo, hi = settings.hue
        cand = ChromaThresholds(lo, hi, 0.0, 0.0).background(px[None])[0] & coloured
    else:
        if settings.screen is not None:
            centre0 = SCREEN_HUES[settings.screen]
        elif coloured.any():
            hist = np.bincount((hue[coloured] // 10).astype(np.int64) % 36, minlength=36)
            centre0 = 10.0 * float(np.argmax(hist)) + 5.0
        else:
            centre0 = SCREEN_HUES["blue"]
        cand = coloured & (hue_distance(hue, centre0) <= _SEARCH_DEG)
    n = int(cand.sum())
    fraction = n / max(1, len(px))
    if n < 50:
        raise InputError(f"{where}: cannot estimate the chroma key: only {n} of the {len(px)} border "
                         f"pixels ({border} px wide) look like a coloured screen; set hue, s_min and "
                         f"v_min in [segmentation] of scene.toml")
    if fraction < 0.5:
        log.warning("%s: only %.0f%% of the image border looks like screen; the chroma key "
                    "estimate may be poor", where, 100 * fraction)
    if settings.hue is not None:
        lo, hi = settings.hue
    else:
        rad = np.deg2rad(hue[cand].astype(np.float64))
        centre = float(np.rad2deg(np.arctan2(np.sin(rad).mean(), np.cos(rad).mean())) % 360.0)
        spread = float(np.percentile(hue_distance(hue[cand], centre), 99))
        half = float(np.clip(1.25 * spread + 5.0, 12.0, 60.0))
        lo, hi = (centre - half) % 360.0, (centre + half) % 360.0
    s_min = settings.s_min if settings.s_min is not None else max(0.08, 0.5 * float(np.percentile(sat[cand], 2)))
    v_min = settings.v_min if settings.v_min is not None else max(0.06, 0.5 * float(np.percentile(val[cand], 2)))
    return ChromaThresholds(float(lo), float(hi), float(s_min), float(v_min), fraction)


class ChromaKeyer:
    """Chroma keyer for a rig: thresholds estimated per camera at the first frame
    keyed, then reused for every later frame.

    Parameters
    ----------
    settings : chroma settings (given values override the estimates).
    names : camera names, in the order images are given to :meth:`key`.
    """

    def __init__(self, settings: ChromaSettings, names: Sequence[str]):
        self.settings = settings
        self.names = tuple(names)
        self.thresholds: dict[str, ChromaThresholds] = {}

    def estimate(self, images: Sequence[np.ndarray]) -> None:
        """(Re-)estimate every camera's thresholds from ``images`` (BGR (h, w, 3) each)."""
        self._check(images)
        for name, img in zip(self.names, images):
            self.thresholds[name] = estimate_thresholds(img, self.settings, f"camera {name}")

    def key_one(self, index: int, image: np.ndarray) -> np.ndarray:
        """Silhouette (h, w) uint8 0/1 of camera ``index`` from its BGR image (h, w, 3)."""
        name = self.names[index]
        th = self.thresholds.get(name)
        if th is None:
            th = self.thresholds[name] = estimate_thresholds(image, self.settings, f"camera {name}")
        fg = th.foreground(to_hsv(image))
        s = self.settings
        blob = s.min_blob_px if s.min_blob_px is not None else default_min_blob_px(image.shape[:2])
        return clean_mask(fg, blob, s.max_hole_px)

    def key(self, images: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Silhouettes, one (h, w) uint8 0/1 per camera, from BGR images (h, w, 3)."""
        self._check(images)
        return [self.key_one(i, img) for i, img in enumerate(images)]

    def _check(self, images: Sequence[np.ndarray]) -> None:
        if len(images) != len(self.names):
            raise InputError(f"chroma keyer: got {len(images)} images for {len(self.names)} cameras")

    def describe(self) -> str:
        """One line per camera with its thresholds (or "not estimated yet")."""
        lines = []
        for name in self.names:
            th = self.thresholds.get(name)
            lines.append(f"{name}: " + (th.describe() if th else "not estimated yet"))
        return "chroma key: " + "; ".join(lines)
