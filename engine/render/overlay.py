"""Drawing a person into a picture of one camera: skeleton, model outline, flagged parts, labels.

Everything is projected with the camera's lens model (``Camera.project``), mapped into the
picture by a :class:`~stratapose.render.views.View` and drawn at the picture's resolution.

The model outline comes from the body model's primitives (``BodyModel.shapes()``): each
primitive is covered by points (:func:`stratapose.body.silhouette.segment_points`, a few
centimetres apart), posed by ``BodyModel.segment_frames`` of the tracked parameters; its
projection is the convex hull of its projected points (a cone, cylinder or ellipsoid projects
to a convex region). The hulls of a part are filled together and the part's outer contour is
drawn: in the person's colour, or thicker in :data:`~stratapose.render.style.FLAGGED_COLOUR`
for a part the tracker flagged. Any body model works, built-in or a plugin's.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from stratapose.body.layout import JOINT_INDEX
from stratapose.render.style import FLAGGED_COLOUR, TRUTH_COLOUR, Style, text_box
from stratapose.render.views import View

__all__ = ["BONES", "ModelOutline", "project", "draw_skeleton", "draw_truth", "draw_outline",
           "draw_label", "OUTLINE_SPACING"]

#: Bones of the skeleton, as joint-name pairs.
BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "thorax"), ("thorax", "head"),
    ("thorax", "l_shoulder"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"),
    ("thorax", "r_shoulder"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
    ("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
    ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"),
)
_BONE_IJ = np.array([[JOINT_INDEX[a], JOINT_INDEX[b]] for a, b in BONES])
#: Metres between the points that cover a primitive for its outline.
OUTLINE_SPACING = 0.03
SHIFT = 4                    # sub-pixel bits of cv2 drawing calls
_ONE = 1 << SHIFT


def project(camera, X: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
    """Picture coordinates (..., 2) of world points ``X`` (..., 3) and whether each is drawable
    (finite and in front of the camera), (...) bool."""
    X = np.asarray(X, float)
    ok = np.isfinite(X).all(axis=-1)
    safe = np.where(ok[..., None], X, 0.0)
    ok &= camera.depth(safe) > 1e-3
    uv = view.apply(camera.project(safe))
    ok &= np.isfinite(uv).all(axis=-1) & (np.abs(uv) < 1e6).all(axis=-1)
    return uv, ok


def _fixed(p: np.ndarray) -> tuple[int, int]:
    return int(round(float(p[0]) * _ONE)), int(round(float(p[1]) * _ONE))


def draw_skeleton(img: np.ndarray, uv: np.ndarray, ok: np.ndarray, colour: tuple[int, int, int],
                  style: Style) -> None:
    """Tracked skeleton: solid bones and a filled dot on every joint of ``uv`` (J, 2) where
    ``ok``, in ``colour``."""
    for i, j in _BONE_IJ:
        if ok[i] and ok[j]:
            cv2.line(img, _fixed(uv[i]), _fixed(uv[j]), colour, style.bone, cv2.LINE_AA, shift=SHIFT)
    r = int(round(style.dot * _ONE))
    for i in np.flatnonzero(ok[: len(JOINT_INDEX)]):
        cv2.circle(img, _fixed(uv[i]), r, colour, -1, cv2.LINE_AA, shift=SHIFT)


def draw_truth(img: np.ndarray, uv: np.ndarray, ok: np.ndarray, style: Style) -> None:
    """Ground-truth skeleton: thin bones and hollow rings in :data:`TRUTH_COLOUR`."""
    for i, j in _BONE_IJ:
        if ok[i] and ok[j]:
            cv2.line(img, _fixed(uv[i]), _fixed(uv[j]), TRUTH_COLOUR, style.truth, cv2.LINE_AA, shift=SHIFT)
    r = int(round((style.dot + 1.0) * _ONE))
    for i in np.flatnonzero(ok[: len(JOINT_INDEX)]):
        cv2.circle(img, _fixed(uv[i]), r, TRUTH_COLOUR, 1, cv2.LINE_AA, shift=SHIFT)


class ModelOutline:
    """A body model's primitives as point sets, posed for outlines.

    Parameters
    ----------
    body : a body model (``stratapose.plugin.protocols.BodyModel``).
    spacing : metres between the points covering each primitive.
    """

    def __init__(self, body, spacing: float = OUTLINE_SPACING) -> None:
        from stratapose.body.silhouette import segment_points

        layout = body.layout
        self.body = body
        self.parts = tuple(layout.parts)
        points, segs, spans, prim_part = [], [], [], []
        start = 0
        for s, prims in enumerate(body.shapes()):
            for prim in prims:
                p = segment_points([[prim]], spacing)[0]
                if len(p) < 3:
                    continue
                points.append(p)
                segs.append(np.full(len(p), s))
                spans.append((start, start + len(p)))
                prim_part.append(int(layout.segment_part[s]))
                start += len(p)
        self.points = np.concatenate(points) if points else np.zeros((0, 3))
        self.segment = np.concatenate(segs) if segs else np.zeros(0, int)
        self.spans = tuple(spans)
        self.prim_part = np.array(prim_part, int)

    def posed(self, params: np.ndarray) -> np.ndarray:
        """World points (N, M, 3) of the primitives at parameters ``params`` (N, P)."""
        params = np.atleast_2d(np.asarray(params, float))
        R, t = self.body.segment_frames(params)
        R, t = R[:, self.segment], t[:, self.segment]                      # (N, M, 3, 3), (N, M, 3)
        p = self.points
        return np.stack([p[:, 0] * R[..., i, 0] + p[:, 1] * R[..., i, 1] + p[:, 2] * R[..., i, 2] + t[..., i]
                         for i in range(3)], axis=-1)


def draw_outline(img: np.ndarray, outline: ModelOutline, uv: np.ndarray, ok: np.ndarray,
                 colour: tuple[int, int, int], flagged: Sequence[str], style: Style) -> None:
    """Outline of each part of a posed model: ``uv`` (M, 2) picture coordinates of
    ``outline.points`` posed, ``ok`` (M,) drawable. Flagged parts thicker in
    :data:`FLAGGED_COLOUR`; parts drawn in part order, flagged ones last (on top)."""
    h, w = img.shape[:2]
    order = sorted(range(len(outline.parts)), key=lambda p: outline.parts[p] in flagged)
    for part in order:
        hulls = []
        for (a, b), pp in zip(outline.spans, outline.prim_part):
            if pp != part:
                continue
            sel = ok[a:b]
            if sel.sum() < 3:
                continue
            hulls.append(cv2.convexHull(uv[a:b][sel].astype(np.float32)))
        if not hulls:
            continue
        pts = np.concatenate(hulls).reshape(-1, 2)
        lo = np.floor(pts.min(axis=0)).astype(int) - 2
        hi = np.ceil(pts.max(axis=0)).astype(int) + 3
        x0, y0 = max(lo[0], 0), max(lo[1], 0)
        x1, y1 = min(hi[0], w), min(hi[1], h)
        if x1 <= x0 or y1 <= y0:
            continue
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        for hull in hulls:
            poly = np.rint((hull.reshape(-1, 2) - (x0, y0)) * _ONE).astype(np.int32)
            cv2.fillConvexPoly(mask, poly, 255, cv2.LINE_8, SHIFT)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE, offset=(x0, y0))
        if not contours:
            continue
        is_flagged = outline.parts[part] in flagged
        cv2.drawContours(img, contours, -1, FLAGGED_COLOUR if is_flagged else colour,
                         style.flagged_outline if is_flagged else style.outline, cv2.LINE_AA)


def draw_label(img: np.ndarray, text: str, uv: np.ndarray, ok: np.ndarray, colour: tuple[int, int, int],
               style: Style) -> None:
    """``text`` just above the highest drawable joint of ``uv`` (J, 2)."""
    if not ok.any():
        return
    pts = uv[ok]
    top = pts[np.argmin(pts[:, 1])]
    size = 0.8 * style.font
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, size, 1)
    x, y = int(round(top[0] - tw / 2)), int(round(top[1] - 6 * style.unit - th - 4))
    if -tw < x < img.shape[1] and -th < y < img.shape[0]:
        text_box(img, text, (x, y), colour, size)
