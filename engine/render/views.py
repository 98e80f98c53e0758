"""Where a camera's image goes in a picture: the affine :class:`View`, fitting, crop windows
that follow the people, and the mosaic grid.

Pixel centres are integer coordinates, in the footage and in the picture alike. A view maps a
footage pixel ``(u, v)`` to picture pixel ``(sx u + tx, sy v + ty)``; the footage is resampled
by exactly that map (:func:`warp`) and every overlay is drawn at the mapped coordinates, so
drawings sit on the footage at any zoom.

Crop windows (:func:`crop_windows`): per frame, the box around every drawn person's joints
seen by the camera, padded by :data:`BODY_PAD` metres at each joint's depth (the body's
width and the head above its centre) and by :data:`CROP_MARGIN` of its size, widened to the
picture's aspect. The window's centre and height are smoothed over time with a Gaussian of
:data:`SMOOTH_S` seconds (the height after a running maximum over the same span, so the
window grows ahead of the people rather than cutting them), then enlarged where a frame's
box would still stick out. Frames where nobody is seen take the nearest frame's window; a
camera that never sees anyone shows its whole image.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from stratapose.render.style import BACKGROUND

__all__ = ["View", "fit_view", "window_view", "warp", "crop_windows", "person_box", "grid", "Grid",
           "BODY_PAD", "CROP_MARGIN", "SMOOTH_S", "MAX_ZOOM", "GAP"]

#: Metres around each joint that the crop keeps (half a body width; the head's top).
BODY_PAD = 0.18
#: Extra room around the people's box, as a fraction of its larger side.
CROP_MARGIN = 0.08
#: Standard deviation in seconds of the Gaussian that smooths crop windows over time.
SMOOTH_S = 0.4
#: A crop never magnifies the footage more than this.
MAX_ZOOM = 4.0
#: Pixels between the tiles of a mosaic or sheet.
GAP = 4


@dataclass(frozen=True)
class View:
    """An axis-aligned affine map of footage pixels into a picture of ``size`` (w, h):
    ``u' = sx u + tx``, ``v' = sy v + ty``."""

    sx: float
    sy: float
    tx: float
    ty: float
    size: tuple[int, int]

    def apply(self, uv: np.ndarray) -> np.ndarray:
        """Picture coordinates (..., 2) of footage pixels ``uv`` (..., 2)."""
        uv = np.asarray(uv, float)
        return np.stack([uv[..., 0] * self.sx + self.tx, uv[..., 1] * self.sy + self.ty], axis=-1)

    @property
    def matrix(self) -> np.ndarray:
        """(2, 3) float64, as ``cv2.warpAffine`` takes it."""
        return np.array([[self.sx, 0.0, self.tx], [0.0, self.sy, self.ty]])


def fit_view(image_size: tuple[int, int], size: tuple[int, int]) -> View:
    """The whole image scaled to fit ``size`` (w, h), centred (letterboxed where the aspects
    differ). The scaled image covers whole picture pixels, so :func:`warp` resizes it."""
    w, h = image_size
    W, H = size
    s = min(W / w, H / h)
    pw, ph = max(1, min(W, int(round(w * s)))), max(1, min(H, int(round(h * s))))
    left, top = (W - pw) // 2, (H - ph) // 2
    sx, sy = pw / w, ph / h
    return View(sx, sy, left + 0.5 * sx - 0.5, top + 0.5 * sy - 0.5, (int(W), int(H)))


def window_view(centre: tuple[float, float], height: float, size: tuple[int, int]) -> View:
    """The footage window centred on ``centre`` (footage pixels), ``height`` footage pixels
    tall and of the picture's aspect, filling a picture of ``size`` (w, h)."""
    W, H = size
    s = H / float(height)
    return View(s, s, (W - 1) / 2.0 - s * centre[0], (H - 1) / 2.0 - s * centre[1], (int(W), int(H)))


def _is_fit(view: View, image_size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """``(left, top, w, h)`` when ``view`` is a plain resize of the whole image onto whole
    picture pixels (what :func:`fit_view` makes), else None."""
    w, h = image_size
    pw, ph = view.sx * w, view.sy * h
    left, top = view.tx - 0.5 * view.sx + 0.5, view.ty - 0.5 * view.sy + 0.5
    vals = (left, top, pw, ph)
    if all(abs(v - round(v)) < 1e-9 for v in vals):
        left, top, pw, ph = (int(round(v)) for v in vals)
        if left >= 0 and top >= 0 and left + pw <= view.size[0] and top + ph <= view.size[1] and pw > 0 and ph > 0:
            return left, top, pw, ph
    return None


def warp(image: np.ndarray, view: View, out: np.ndarray | None = None) -> np.ndarray:
    """The picture (h, w, 3) uint8 of ``image`` (h0, w0, 3) under ``view`` (area resampling
    when shrinking below 2/3, bilinear otherwise; outside the footage :data:`BACKGROUND`).

    ``out``, when given, is a (h, w, 3) uint8 array written in place and returned.
    """
    W, H = view.size
    h0, w0 = image.shape[:2]
    if out is None:
        out = np.empty((H, W, 3), np.uint8)
    fit = _is_fit(view, (w0, h0))
    if fit is not None:
        left, top, pw, ph = fit
        if (left, top, pw, ph) != (0, 0, W, H):
            out[:] = BACKGROUND
        if (pw, ph) == (w0, h0):
            out[top:top + ph, left:left + pw] = image
        else:   # area averaging where it matters (below 2/3), bilinear otherwise (much faster)
            interp = cv2.INTER_AREA if 1.5 * pw < w0 else cv2.INTER_LINEAR
            out[top:top + ph, left:left + pw] = cv2.resize(image, (pw, ph), interpolation=interp)
        return out
    sx, sy, tx, ty = view.sx, view.sy, view.tx, view.ty
    src = image
    f = int(math.floor(1.0 / min(sx, sy)))
    if f >= 2:  # shrink by an integer factor with area averaging first, then warp the rest
        small = cv2.resize(image, (max(1, int(round(w0 / f))), max(1, int(round(h0 / f)))),
                           interpolation=cv2.INTER_AREA)
        kx, ky = small.shape[1] / w0, small.shape[0] / h0
        # u = (u_small + 0.5) / kx - 0.5
        tx, ty = tx + sx * (0.5 / kx - 0.5), ty + sy * (0.5 / ky - 0.5)
        sx, sy = sx / kx, sy / ky
        src = small
    M = np.array([[sx, 0.0, tx], [0.0, sy, ty]])
    cv2.warpAffine(src, M, (W, H), dst=out, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                   borderValue=BACKGROUND)
    return out


# --------------------------------------------------------------------------------------------
# crop windows
# --------------------------------------------------------------------------------------------
def person_box(camera, joints: np.ndarray) -> np.ndarray:
    """``(u0, v0, u1, v1)`` footage box of ``joints`` (N, 3) (NaN rows ignored) seen by
    ``camera``, each joint padded by :data:`BODY_PAD` metres at its depth; NaN when no joint is
    in front of the camera."""
    X = np.asarray(joints, float).reshape(-1, 3)
    X = X[np.isfinite(X).all(axis=1)]
    if X.size == 0:
        return np.full(4, np.nan)
    z = camera.depth(X)
    X, z = X[z > 1e-3], z[z > 1e-3]
    if X.size == 0:
        return np.full(4, np.nan)
    uv = camera.project(X)
    r = BODY_PAD * float(max(camera.K[0, 0], camera.K[1, 1])) / z
    return np.array([(uv[:, 0] - r).min(), (uv[:, 1] - r).min(), (uv[:, 0] + r).max(), (uv[:, 1] + r).max()])


def _gauss(x: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0 or x.size < 2:
        return x.copy()
    half = int(math.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()
    padded = np.pad(x, half, mode="edge")
    return np.convolve(padded, k, mode="valid")


def _running_max(x: np.ndarray, half: int) -> np.ndarray:
    if half <= 0 or x.size < 2:
        return x.copy()
    padded = np.pad(x, half, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)


def _fill(x: np.ndarray) -> np.ndarray:
    """NaN entries replaced by the nearest finite entry (x has at least one)."""
    ok = np.isfinite(x)
    idx = np.flatnonzero(ok)
    nearest = idx[np.clip(np.searchsorted(idx, np.arange(x.size)), 0, idx.size - 1)]
    before = idx[np.clip(np.searchsorted(idx, np.arange(x.size)) - 1, 0, idx.size - 1)]
    choose = np.where(np.abs(before - np.arange(x.size)) <= np.abs(nearest - np.arange(x.size)), before, nearest)
    return np.where(ok, x, x[choose])


def crop_windows(boxes: np.ndarray, image_size: tuple[int, int], aspect: float, fps: float,
                 smooth: bool = True, top_room: float = 0.0) -> np.ndarray | None:
    """Smoothed crop windows of one camera over F frames.

    Parameters
    ----------
    boxes : (F, 4) footage boxes ``(u0, v0, u1, v1)`` of the people per frame, NaN rows where
        nobody is seen.
    image_size : the footage (w, h); windows are at least ``h / MAX_ZOOM`` tall.
    aspect : the picture's width / height.
    fps : frames per second (the smoothing span is :data:`SMOOTH_S` seconds).
    smooth : False: each frame's own window (a single picture).
    top_room : fraction (< 0.5) of the window's height kept free above the people (for text).

    Returns
    -------
    (F, 3) ``(centre u, centre v, height)`` in footage pixels, or None when no frame has a box.
    """
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    ok = np.isfinite(boxes).all(axis=1)
    if not ok.any():
        return None
    cu = 0.5 * (boxes[:, 0] + boxes[:, 2])
    cv = 0.5 * (boxes[:, 1] + boxes[:, 3])
    bw, bh = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    need = np.maximum(bh, bw / aspect)
    need = need + 2 * CROP_MARGIN * np.maximum(bw, bh)
    cu, cv, need = _fill(np.where(ok, cu, np.nan)), _fill(np.where(ok, cv, np.nan)), _fill(np.where(ok, need, np.nan))
    if smooth:
        sigma = SMOOTH_S * fps
        cu_s, cv_s = _gauss(cu, sigma), _gauss(cv, sigma)
        h = _gauss(_running_max(need, int(math.ceil(sigma))), sigma)
        # where a frame's box still sticks out of the smoothed window, grow the window
        bwf, bhf = _fill(np.where(ok, bw, np.nan)), _fill(np.where(ok, bh, np.nan))
        grow_u = 2 * (np.abs(cu - cu_s) + 0.5 * bwf) / aspect
        grow_v = 2 * (np.abs(cv - cv_s) + 0.5 * bhf)
        h = np.maximum(h, _gauss(_running_max(np.maximum(grow_u, grow_v), int(math.ceil(sigma / 2))), sigma / 2))
        h = np.maximum(h, np.maximum(grow_u, grow_v))
        cu, cv = cu_s, cv_s
    else:
        h = need
    h = np.maximum(h, image_size[1] / MAX_ZOOM)
    if top_room > 0:
        f = min(float(top_room), 0.5)
        h = h / (1.0 - f)
        cv = cv - 0.5 * f * h
    return np.stack([cu, cv, h], axis=-1)


# --------------------------------------------------------------------------------------------
# the mosaic grid
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Grid:
    """Tiles of ``tile`` (w, h) in ``cols`` columns, :data:`GAP` pixels apart and around;
    ``size`` (w, h) the whole picture (at least the tiles need)."""

    n: int
    cols: int
    rows: int
    tile: tuple[int, int]
    size: tuple[int, int]

    def origin(self, k: int) -> tuple[int, int]:
        """Top-left pixel of tile ``k`` (row-major)."""
        r, c = divmod(k, self.cols)
        used_w = GAP + self.cols * (self.tile[0] + GAP)
        used_h = GAP + self.rows * (self.tile[1] + GAP)
        x0 = (self.size[0] - used_w) // 2
        y0 = (self.size[1] - used_h) // 2
        return x0 + GAP + c * (self.tile[0] + GAP), y0 + GAP + r * (self.tile[1] + GAP)


def grid(sizes: Sequence[tuple[int, int]], max_width: int | None = None, size: tuple[int, int] | None = None,
         even: bool = False) -> Grid:
    """A grid of ``ceil(sqrt(C))`` columns for C views of ``sizes`` (w, h).

    Tiles have the largest view's aspect. ``size``: the whole picture is exactly this and the
    tiles as large as fit; else tiles of the largest view's size, scaled (never enlarged) so
    the picture is at most ``max_width`` wide. ``even``: the picture's sides are even
    (H.264 needs it).
    """
    n = len(sizes)
    cols = max(1, math.ceil(math.sqrt(n)))
    rows = max(1, math.ceil(n / cols))
    w = max(s[0] for s in sizes)
    h = max(s[1] for s in sizes)
    if size is not None:
        W, H = size
        s = min((W - GAP * (cols + 1)) / (cols * w), (H - GAP * (rows + 1)) / (rows * h))
        tile = (max(1, int(w * s)), max(1, int(h * s)))
        return Grid(n, cols, rows, tile, (int(W), int(H)))
    s = 1.0 if max_width is None else min(1.0, (max_width - GAP * (cols + 1)) / (cols * w))
    tile = (max(1, int(round(w * s))), max(1, int(round(h * s))))
    W, H = GAP + cols * (tile[0] + GAP), GAP + rows * (tile[1] + GAP)
    if even:
        if W % 2 and max_width is not None and W + 1 > max_width:   # one pixel less per tile, then pad
            tile = (tile[0] - 1, tile[1])
            W = GAP + cols * (tile[0] + GAP)
        W, H = W + W % 2, H + H % 2
    return Grid(n, cols, rows, tile, (W, H))
