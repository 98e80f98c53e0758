"""Contact sheets: every view of a scene at one frame, with skeletons and model outlines.

A sheet is a grid of the camera images (downscaled so the sheet stays under
``max_width`` pixels wide), each labelled with its camera name. Drawn on top:

- the ground-truth skeleton of every person: the 15 joints projected with
  ``Camera.project`` and joined by :data:`BONES` (one colour per person);
- optionally the tracked model: per person and part, the posed surface points
  of the person's body model (``BodyModel.surface`` posed by
  ``BodyModel.segment_frames`` of its parameters; paper-22 or any other)
  projected, the convex hull of each segment's points filled per part and the
  part's outer contour drawn; parts listed in ``lost`` are drawn in red and
  labelled "flagged: <parts>" (the tracker's lost flag).
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import cv2
import numpy as np

from stratapose.body.layout import JOINT_INDEX, JOINTS

#: Bones of the skeleton drawing, as joint-name pairs.
BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "thorax"), ("thorax", "head"),
    ("thorax", "l_shoulder"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"),
    ("thorax", "r_shoulder"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
    ("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
    ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"),
)
#: Skeleton colours per person (BGR), cycled.
PERSON_COLOURS = ((0, 255, 0), (0, 255, 255), (255, 0, 255), (255, 255, 0))
#: Tracked-outline colour (BGR) of a part that is tracked, and of a lost part.
OUTLINE_COLOUR = (255, 255, 255)
LOST_COLOUR = (0, 0, 255)
MAX_WIDTH = 2000
GAP = 4


def sheet_layout(sizes: Sequence[tuple[int, int]], max_width: int = MAX_WIDTH) -> tuple[int, float, int, int]:
    """Grid of the sheet: ``(columns, scale, tile_w, tile_h)``.

    ``columns = ceil(sqrt(C))``; every view is scaled by the same factor (at
    most 1) so that ``columns`` tiles of the widest view and the gaps fit in
    ``max_width``.
    """
    n = len(sizes)
    cols = max(1, math.ceil(math.sqrt(n)))
    w = max(s[0] for s in sizes)
    h = max(s[1] for s in sizes)
    scale = min(1.0, (max_width - GAP * (cols + 1)) / (cols * w))
    return cols, scale, max(1, int(round(w * scale))), max(1, int(round(h * scale)))


def _to_tile(uv: np.ndarray, scale: float) -> np.ndarray:
    """Pixel coordinates of the full image -> of the scaled tile (pixel centres are integers)."""
    return (uv + 0.5) * scale - 0.5


def _joint_array(joints: Mapping[str, object]) -> np.ndarray:
    """(15, 3) from a frame object's ``joints`` mapping; NaN where missing or null."""
    out = np.full((len(JOINTS), 3), np.nan)
    for name, value in joints.items():
        if name in JOINT_INDEX and value is not None:
            out[JOINT_INDEX[name]] = np.asarray(value, float)
    return out


def draw_skeleton(tile: np.ndarray, camera, joints: np.ndarray, scale: float, colour: tuple[int, int, int]) -> None:
    """Draw the skeleton of ``joints (15, 3)`` (NaN = missing) seen by ``camera`` into ``tile``."""
    ok = np.isfinite(joints).all(axis=1)
    safe = np.where(ok[:, None], joints, 0.0)
    ok &= camera.depth(safe) > 0
    uv = _to_tile(camera.project(safe), scale)
    ok &= np.isfinite(uv).all(axis=1)
    pts = np.rint(uv * 16).astype(np.int64)  # 4 fractional bits for cv2's sub-pixel drawing
    thick = 1
    for a, b in BONES:
        i, j = JOINT_INDEX[a], JOINT_INDEX[b]
        if ok[i] and ok[j]:
            cv2.line(tile, tuple(pts[i]), tuple(pts[j]), colour, thick, cv2.LINE_AA, shift=4)
    for i in np.nonzero(ok)[0]:
        cv2.circle(tile, tuple(pts[i]), 24, colour, -1, cv2.LINE_AA, shift=4)


def posed_surfaces(params: np.ndarray, body) -> list[tuple[np.ndarray, np.ndarray]]:
    """World surface points of a body model at ``params (P,)``.

    Parameters
    ----------
    params : (P,) the body model's parameters.
    body : a body model (``stratapose.plugin.protocols.BodyModel``), or a Person
        (paper-22's model of it).

    Returns
    -------
    list of (points (M, 3), segment (M,) int)
        Per part, in the layout's part order.
    """
    from stratapose.body.person import Person
    from stratapose.body.surface import pose_points

    if isinstance(body, Person):
        from stratapose.body.models.paper22 import Paper22

        body = Paper22(body)
    R, t = body.segment_frames(np.asarray(params, float).reshape(1, -1))
    out = []
    for surf in body.surface():
        pts = pose_points(surf.points, surf.segment, R, t)[0]
        out.append((pts, np.asarray(surf.segment, int)))
    return out


def draw_model(
    tile: np.ndarray, camera, surfaces: Sequence[tuple[np.ndarray, np.ndarray]], lost: Sequence[str], scale: float,
    parts: Sequence[str] | None = None,
) -> None:
    """Draw the outline of each part (``surfaces`` from :func:`posed_surfaces`) into ``tile``.

    Each segment's projected points (in front of the camera) are filled as a
    convex hull into a per-part mask, whose outer contour is drawn; lost
    parts in :data:`LOST_COLOUR` (named once per person in the sheet's first view).
    ``parts``: the part names of ``surfaces`` (default paper-22's).
    """
    if parts is None:
        from stratapose.body.layout import PARTS as parts
    h, w = tile.shape[:2]
    for part, (pts, seg) in zip(parts, surfaces):
        front = camera.depth(pts) > 0
        uv = _to_tile(camera.project(pts), scale)
        mask = np.zeros((h, w), np.uint8)
        for s in np.unique(seg):
            sel = front & (seg == s) & np.isfinite(uv).all(axis=1)
            if sel.sum() < 3:
                continue
            hull = cv2.convexHull(np.rint(uv[sel]).astype(np.int32).reshape(-1, 1, 2))
            cv2.fillConvexPoly(mask, hull, 255)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            continue
        is_lost = part in lost
        colour = LOST_COLOUR if is_lost else OUTLINE_COLOUR
        cv2.drawContours(tile, contours, -1, colour, 1, cv2.LINE_AA)


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour: tuple[int, int, int], size: float = 0.45) -> None:
    """Text with a dark box behind it, clipped to the image."""
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, size, 1)
    x = int(np.clip(org[0], 0, max(0, img.shape[1] - tw - 2)))
    y = int(np.clip(org[1], th + 2, img.shape[0] - base - 1))
    cv2.rectangle(img, (x - 1, y - th - 2), (x + tw + 1, y + base), (0, 0, 0), -1)
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, size, colour, 1, cv2.LINE_AA)


def contact_sheet(
    images: Sequence[np.ndarray],
    cameras: Sequence,
    truth: Mapping | None = None,
    poses: Mapping | None = None,
    persons: Mapping[str, object] | None = None,
    title: str | None = None,
    max_width: int = MAX_WIDTH,
) -> np.ndarray:
    """A contact sheet of all views at one frame.

    Parameters
    ----------
    images : sequence of C (h, w, 3) uint8
        BGR images, one per camera (grey (h, w) images are converted).
    cameras : sequence of C Camera
        The cameras, in the same order.
    truth : frame object, optional
        ``{"frame", "people": {id: {"joints": {name: [x, y, z] | null}}}}``;
        its skeletons are drawn.
    poses : frame object, optional
        A ``poses.jsonl`` line: per person ``params`` and ``lost`` (part
        names); the tracked model's outlines are drawn.
    persons : mapping id -> body model or Person
        Each person's body model (a Person: paper-22's of it); needed with
        ``poses``.
    title : str, optional
        Text in the first tile's bottom-left corner (e.g. the frame number).
    max_width : int
        Upper bound of the sheet width in pixels.

    Returns
    -------
    (H, W, 3) uint8
        The sheet, BGR, ``W <= max_width``.
    """
    if len(images) != len(cameras) or not images:
        raise ValueError(f"contact_sheet: {len(images)} images for {len(cameras)} cameras")
    cols, scale, tw, th = sheet_layout([c.size for c in cameras], max_width)
    rows = math.ceil(len(images) / cols)
    sheet = np.full((GAP + rows * (th + GAP), GAP + cols * (tw + GAP), 3), 32, np.uint8)
    models = {}
    if poses is not None:
        for pid, entry in poses.get("people", {}).items():
            body = persons[pid]
            parts = getattr(getattr(body, "layout", None), "parts", None)
            models[pid] = (posed_surfaces(entry["params"], body), list(entry.get("lost", [])), parts)
    for k, (img, cam) in enumerate(zip(images, cameras)):
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        w, h = cam.size
        tile = cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
        for surfaces, lost, parts in models.values():
            draw_model(tile, cam, surfaces, lost, scale, parts)
        if truth is not None:
            for i, entry in enumerate(truth.get("people", {}).values()):
                joints = _joint_array(entry.get("joints", {}))
                draw_skeleton(tile, cam, joints, scale, PERSON_COLOURS[i % len(PERSON_COLOURS)])
        _text(tile, cam.name, (3, 14), (255, 255, 255))
        if k == 0:  # the tracker's lost parts, once per person
            for i, (pid, (_, lost, _)) in enumerate(models.items()):
                if lost:
                    _text(tile, f"{pid} flagged: {', '.join(lost)}", (3, 32 + 16 * i), LOST_COLOUR)
        if title and k == 0:
            _text(tile, title, (3, tile.shape[0] - 4), (255, 255, 255))
        r, c = divmod(k, cols)
        y0, x0 = GAP + r * (th + GAP), GAP + c * (tw + GAP)
        sheet[y0 : y0 + tile.shape[0], x0 : x0 + tile.shape[1]] = tile[:th, :tw]
    return sheet
