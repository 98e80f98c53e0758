"""HSV conventions: float HSV of 8-bit BGR images and the 8-bit hue scale of the packed pixels.

Float HSV: hue in degrees [0, :data:`HUE_DEGREES`), s and v in [0, 1] (OpenCV's float
conversion). Packed pixels (``kernels/common.h``) quantise the hue circle to
:data:`HUE_LEVELS` levels (OpenCV's 8-bit "full" hue), :data:`HUE_SCALE` degrees each.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["HUE_DEGREES", "HUE_LEVELS", "HUE_SCALE", "to_hsv", "hue_distance"]

HUE_DEGREES = 360.0
HUE_LEVELS = 256  # hue quantised to 360 / 256 degrees (OpenCV's 8-bit "full" hue)
#: degrees per hue level, float32 (exactly 1.40625, the kernels' ``SP_HUE_SCALE``)
HUE_SCALE = np.float32(HUE_DEGREES / HUE_LEVELS)


def to_hsv(image: np.ndarray) -> np.ndarray:
    """BGR uint8 (h, w, 3) -> HSV float32 (h, w, 3): hue degrees [0, 360), s, v in [0, 1]."""
    scaled = image.astype(np.float32)
    np.multiply(scaled, np.float32(1.0 / 255.0), out=scaled)
    return cv2.cvtColor(scaled, cv2.COLOR_BGR2HSV, dst=scaled)


def hue_distance(hue: np.ndarray, centre: float) -> np.ndarray:
    """Circular distance in degrees [0, 180] between hues (...) and ``centre``."""
    d = np.abs((np.asarray(hue, dtype=np.float64) - centre) % 360.0)
    return np.minimum(d, 360.0 - d)
