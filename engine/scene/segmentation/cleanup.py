"""Cleaning a foreground mask: small components removed, holes filled (steps 4 of the chroma key).

See :mod:`stratapose.scene.segmentation.chroma`.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["clean_mask"]


def _fill_holes(fg: np.ndarray) -> np.ndarray:
    """Fill every hole of a uint8 0/1 mask in place: background pixels not 4-connected to
    the image border. A flood fill from a corner of the mask padded by one background pixel
    reaches exactly the border-connected background (the pad joins every border pixel)."""
    h, w = fg.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = fg
    cv2.floodFill(pad, None, (0, 0), 2, flags=4)
    # not reached (0: a hole, 1: foreground) -> foreground
    np.less(pad[1:-1, 1:-1], 2, out=fg.view(bool))
    return fg


def clean_mask(fg: np.ndarray, min_blob_px: int, max_hole_px: int | None = None) -> np.ndarray:
    """Remove foreground components smaller than ``min_blob_px`` and fill holes.

    Parameters
    ----------
    fg : (h, w) bool or 0/1 foreground.
    min_blob_px : smallest kept 8-connected foreground component, pixels.
    max_hole_px : fill only holes smaller than this (None: every hole).

    Returns
    -------
    (h, w) uint8 0/1.

    Both steps work on the bounding box of the foreground only (plus a one-pixel margin):
    every pixel outside it is background that reaches the image border without crossing
    the foreground, so neither the components nor the holes change.
    """
    fg = np.asarray(fg)
    fg = fg.view(np.uint8) if fg.dtype == bool else (fg != 0).view(np.uint8)
    h, w = fg.shape
    out = np.zeros((h, w), np.uint8)
    box = cv2.boundingRect(fg)
    if box[2] == 0:
        return out
    x0, y0, bw, bh = box
    crop = fg[y0:y0 + bh, x0:x0 + bw]
    if int(min_blob_px) > 1:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(crop, connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= int(min_blob_px)
        keep[0] = False
        if not keep.any():
            return out
        if keep[1:].all():
            kept = crop.copy()
        else:
            kept = keep.view(np.uint8)[labels]
            x, y = stats[keep, cv2.CC_STAT_LEFT], stats[keep, cv2.CC_STAT_TOP]
            xe = (x + stats[keep, cv2.CC_STAT_WIDTH]).max()
            ye = (y + stats[keep, cv2.CC_STAT_HEIGHT]).max()
            kx, ky = int(x.min()), int(y.min())
            kept = kept[ky:ye, kx:xe]
            x0, y0, bh, bw = x0 + kx, y0 + ky, kept.shape[0], kept.shape[1]
    else:
        kept = crop.copy()
    if max_hole_px is None:
        out[y0:y0 + bh, x0:x0 + bw] = _fill_holes(np.ascontiguousarray(kept))
        return out
    # holes smaller than max_hole_px only: background components (4-connected) of the
    # padded box that do not reach the pad
    pad = np.zeros((bh + 2, bw + 2), np.uint8)
    pad[1:-1, 1:-1] = kept
    n, labels, stats, _ = cv2.connectedComponentsWithStats(1 - pad, connectivity=4)
    hole = stats[:, cv2.CC_STAT_AREA] < max_hole_px
    hole[0] = False  # label 0 of the inverted mask is the foreground
    hole[labels[0, 0]] = False  # the border-connected background
    res = (pad.astype(bool) | hole[labels])[1:-1, 1:-1]
    out[y0:y0 + bh, x0:x0 + bw] = res
    return out
