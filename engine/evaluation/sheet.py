"""Contact sheets: every view of a scene at one frame, cropped to the people, with a legend.

A sheet is a grid of tiles, one per camera (``ceil(sqrt(C))`` columns, tiles of the largest
view's size scaled so the sheet stays under ``max_width`` pixels wide), each labelled with its
camera name, and a legend strip below. With ``crop`` (the default) each tile shows the window
of its camera's footage around the people drawn (:func:`stratapose.render.views.crop_windows`
for a single frame), else the whole view. Drawn on top, with the drawing of
:mod:`stratapose.render.overlay`:

- the ground-truth skeleton of every person: thin white bones and hollow joint rings;
- the tracked pose (``poses``): per person in their colour (:data:`PERSON_COLOURS`, in the
  order of ``persons``) the model outline of the tracked parameters and the tracked skeleton
  (solid bones, filled dots); the outline of the parts the tracker flagged (``lost``) in red, listed in the
  first tile; a person reported ``"absent"`` is not drawn;
- each person's id above the head, in their colour.

The legend names the people by colour, the truth and tracked symbols and the flagged colour
(only what the sheet shows).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from stratapose.body.layout import JOINT_INDEX, JOINTS
from stratapose.render.overlay import BONES, ModelOutline, draw_label, draw_outline, draw_skeleton, draw_truth, project
from stratapose.render.style import (FLAGGED_COLOUR, PERSON_COLOURS, Style, draw_legend, legend_entries,
                                     legend_height, person_colour, text_box)
from stratapose.render.views import GAP, View, crop_windows, fit_view, grid, person_box, warp, window_view

__all__ = ["contact_sheet", "compose_sheet", "Sheet", "SheetTile", "sheet_layout", "BONES", "PERSON_COLOURS",
           "MAX_WIDTH", "GAP"]

MAX_WIDTH = 2000
#: Sheet background (BGR).
SHEET_BACKGROUND = (32, 32, 32)


@dataclass(frozen=True)
class SheetTile:
    """Where a camera's view is in a sheet: ``camera`` name, ``origin`` (x, y) of its tile and
    the :class:`~stratapose.render.views.View` from footage pixels into the tile."""

    camera: str
    origin: tuple[int, int]
    view: View


@dataclass(frozen=True)
class Sheet:
    """A contact sheet: ``image`` (H, W, 3) uint8 BGR, its ``tiles``, and ``legend_top``, the
    first row of the legend strip (``image.shape[0]`` when there is no legend)."""

    image: np.ndarray
    tiles: tuple[SheetTile, ...]
    legend_top: int


def sheet_layout(sizes: Sequence[tuple[int, int]], max_width: int = MAX_WIDTH) -> tuple[int, float, int, int]:
    """Grid of the sheet: ``(columns, scale, tile_w, tile_h)`` (scale of the largest view)."""
    g = grid(sizes, max_width=max_width)
    return g.cols, g.tile[0] / max(s[0] for s in sizes), g.tile[0], g.tile[1]


def _joint_array(joints: Mapping[str, object]) -> np.ndarray:
    """(15, 3) from a frame object's ``joints`` mapping; NaN where missing or null."""
    out = np.full((len(JOINTS), 3), np.nan)
    for name, value in (joints or {}).items():
        if name in JOINT_INDEX and value is not None:
            out[JOINT_INDEX[name]] = np.asarray(value, float)
    return out


def _tracked(poses: Mapping | None, persons: Mapping[str, object] | None, order: list[str]) -> dict:
    """Per tracked person present: (joints (15, 3), outline points or None, flagged, outline)."""
    out = {}
    if poses is None:
        return out
    for pid, entry in poses.get("people", {}).items():
        if not isinstance(entry, dict) or entry.get("absent") is True:
            continue
        body = (persons or {}).get(pid)
        if body is not None and not hasattr(body, "layout"):
            from stratapose.body.models.paper22 import Paper22

            body = Paper22(body)
        outline = ModelOutline(body) if body is not None else None
        params = entry.get("params")
        pts = outline.posed(np.asarray(params, float)[None])[0] if outline is not None and params else None
        parts = tuple(body.layout.parts) if body is not None else ()
        out[pid] = (_joint_array(entry.get("joints", {})), pts, list(entry.get("lost", [])), outline, parts)
        if pid not in order:
            order.append(pid)
    return out


def compose_sheet(
    images: Sequence[np.ndarray],
    cameras: Sequence,
    truth: Mapping | None = None,
    poses: Mapping | None = None,
    persons: Mapping[str, object] | None = None,
    title: str | None = None,
    max_width: int = MAX_WIDTH,
    crop: bool = True,
    truth_label: str = "truth",
) -> Sheet:
    """A contact sheet of all views at one frame.

    Parameters
    ----------
    images : sequence of C (h, w, 3) uint8
        BGR images, one per camera (grey (h, w) images are converted).
    cameras : sequence of C Camera
        The cameras, in the same order.
    truth : frame object, optional
        ``{"frame", "people": {id: {"joints": {name: [x, y, z] | null}}}}``; drawn as the truth.
    poses : frame object, optional
        A ``poses.jsonl`` line: per person ``joints``, ``params``, ``lost`` (or ``"absent":
        true``); drawn as the tracked pose.
    persons : mapping id -> body model or Person
        Each person's body model (a Person: paper-22's of it), in the scene's order (which
        fixes the colours); needed for the outlines of ``poses``.
    title : str, optional
        Text in the first tile's bottom-left corner (e.g. the frame number).
    max_width : int
        Upper bound of the sheet width in pixels.
    crop : bool
        Each tile shows the footage around the people drawn (when any is seen by its camera).
    truth_label : str
        The legend's name of the ``truth`` skeletons (``init`` draws its start pose there).

    Returns
    -------
    Sheet
    """
    if len(images) != len(cameras) or not images:
        raise ValueError(f"contact_sheet: {len(images)} images for {len(cameras)} cameras")
    order = list(persons or {})
    tracked = _tracked(poses, persons, order)
    truths = {}
    for pid, entry in (truth or {}).get("people", {}).items():
        if isinstance(entry, dict) and isinstance(entry.get("joints"), dict):
            truths[pid] = _joint_array(entry["joints"])
            if pid not in order:
                order.append(pid)
    colours = {pid: person_colour(i) for i, pid in enumerate(order)}
    layout = grid([c.size for c in cameras], max_width=max_width)
    tw, th = layout.tile
    entries = legend_entries([p for p in order if p in tracked or p in truths], bool(truths), bool(tracked),
                             any(t[2] for t in tracked.values()), truth_label)
    grid_h = GAP + layout.rows * (th + GAP)
    width = GAP + layout.cols * (tw + GAP)
    leg_h = legend_height(entries, width)
    sheet = np.full((grid_h + leg_h, width, 3), SHEET_BACKGROUND, np.uint8)
    style = Style(th)
    tiles = []
    for k, (img, cam) in enumerate(zip(images, cameras)):
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        view = fit_view(cam.size, (tw, th))
        seen = [t[0] for t in tracked.values()] + list(truths.values())
        if crop and seen:
            win = crop_windows(person_box(cam, np.concatenate(seen))[None], cam.size, tw / th, 1.0, smooth=False)
            if win is not None:
                view = window_view((win[0, 0], win[0, 1]), win[0, 2], (tw, th))
        tile = warp(img, view)
        for pid, (joints, pts, lost, outline, _) in tracked.items():
            if pts is not None:
                uv, ok = project(cam, pts, view)
                draw_outline(tile, outline, uv, ok, colours[pid], lost, style)
        for pid, joints in truths.items():
            uv, ok = project(cam, joints, view)
            draw_truth(tile, uv, ok, style)
        for pid, (joints, _, _, _, _) in tracked.items():
            uv, ok = project(cam, joints, view)
            draw_skeleton(tile, uv, ok, colours[pid], style)
        for pid in order:
            joints = tracked[pid][0] if pid in tracked else truths.get(pid)
            if joints is not None:
                uv, ok = project(cam, joints, view)
                draw_label(tile, pid, uv, ok, colours[pid], style)
        y = 3 + text_box(tile, cam.name, (3, 3), (255, 255, 255), style.font)
        if k == 0:  # the tracker's flagged parts, once per person
            for pid, (_, _, lost, _, _) in tracked.items():
                if lost:
                    y += text_box(tile, f"{pid} flagged: {', '.join(lost)}", (3, y), FLAGGED_COLOUR, style.font)
        if title and k == 0:
            text_box(tile, title, (3, tile.shape[0] - int(round(20 * style.unit))), (255, 255, 255), style.font)
        r, c = divmod(k, layout.cols)
        y0, x0 = GAP + r * (th + GAP), GAP + c * (tw + GAP)
        sheet[y0: y0 + th, x0: x0 + tw] = tile
        tiles.append(SheetTile(cam.name, (x0, y0), view))
    if entries:
        draw_legend(sheet, entries, grid_h)
    return Sheet(sheet, tuple(tiles), grid_h if entries else sheet.shape[0])


def contact_sheet(images: Sequence[np.ndarray], cameras: Sequence, truth: Mapping | None = None,
                  poses: Mapping | None = None, persons: Mapping[str, object] | None = None,
                  title: str | None = None, max_width: int = MAX_WIDTH, crop: bool = True,
                  truth_label: str = "truth") -> np.ndarray:
    """:func:`compose_sheet`'s image, (H, W, 3) uint8 BGR with ``W <= max_width``; the skeletons
    of ``truth`` are named ``truth_label`` in the legend."""
    return compose_sheet(images, cameras, truth, poses, persons, title, max_width, crop, truth_label).image

