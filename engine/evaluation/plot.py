"""Line plots drawn with OpenCV primitives (no matplotlib): values over frames.

:func:`draw_panel` draws a :class:`Panel` into a region of an image: one line per series,
axes with tick values (frames on x) and labels, a legend, shaded frame spans, a threshold as
a dashed line, and a marker on every frame flagged in a series' ``marks``. A NaN value, or a
gap in the frame numbers, breaks a line. :func:`error_plot` is one panel on an image of its
own; the figure of a whole run (``stratapose plot``) is :mod:`stratapose.evaluation.figure`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError

#: Default plot size (width, height) in pixels.
PLOT_SIZE = (960, 540)
BACKGROUND = (255, 255, 255)
#: Line colours (BGR), one per series in turn.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (180, 119, 31), (14, 127, 255), (44, 160, 44), (189, 103, 148), (75, 86, 140), (194, 119, 227),
)
THRESHOLD_COLOUR = (40, 40, 214)
#: Shaded frame spans (e.g. parts flagged by the tracker), and grey ones (e.g. absent).
SPAN_COLOUR = (205, 215, 255)
GREY_SPAN_COLOUR = (228, 228, 228)
AXIS_COLOUR = (0, 0, 0)
GRID_COLOUR = (225, 225, 225)
FONT = cv2.FONT_HERSHEY_SIMPLEX
SHIFT = 4                       # sub-pixel bits of cv2 drawing calls
MARGIN = (78, 24, 40, 58)       # left, right (plus the legend), top, bottom


@dataclass(frozen=True)
class Series:
    """One line of a plot.

    Attributes
    ----------
    label : legend text.
    frames : (F,) int, increasing.
    values : (F,) float (NaN: no value, the line breaks).
    marks : (F,) bool, frames to mark with a marker (or None).
    colour : BGR line colour (None: the panel's palette in turn).
    """

    label: str
    frames: np.ndarray
    values: np.ndarray
    marks: np.ndarray | None = None
    colour: tuple[int, int, int] | None = None


def nice_step(span: float, target: int) -> float:
    """A tick step of 1, 2, 2.5 or 5 times a power of ten giving about ``target`` ticks over ``span``."""
    raw = max(span, 1e-12) / max(target, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * power >= raw:
            return m * power
    return 10.0 * power


def _fmt(v: float) -> str:
    return f"{v:.0f}" if abs(v - round(v)) < 1e-9 else f"{v:g}"


def _text(img: np.ndarray, text: str, org: tuple[int, int], anchor: str = "left", size: float = 0.45,
          colour: tuple[int, int, int] = AXIS_COLOUR) -> None:
    """Text with its baseline at ``org``, anchored left, centre or right."""
    (tw, _), _ = cv2.getTextSize(text, FONT, size, 1)
    x = org[0] - {"left": 0, "centre": tw // 2, "right": tw}[anchor]
    cv2.putText(img, text, (int(x), int(org[1])), FONT, size, colour, 1, cv2.LINE_AA)


def _vertical_text(img: np.ndarray, text: str, centre: tuple[int, int], size: float = 0.5) -> None:
    """Text rotated 90 degrees counter-clockwise (reading upwards), centred at ``centre``."""
    (tw, th), base = cv2.getTextSize(text, FONT, size, 1)
    tile = np.full((th + base + 4, tw + 4, 3), BACKGROUND, np.uint8)
    cv2.putText(tile, text, (2, th + 2), FONT, size, AXIS_COLOUR, 1, cv2.LINE_AA)
    tile = np.ascontiguousarray(np.rot90(tile))
    h, w = tile.shape[:2]
    y0, x0 = max(0, centre[1] - h // 2), max(0, centre[0] - w // 2)
    h, w = min(h, img.shape[0] - y0), min(w, img.shape[1] - x0)
    img[y0:y0 + h, x0:x0 + w] = np.minimum(img[y0:y0 + h, x0:x0 + w], tile[:h, :w])


def _dashed_hline(img: np.ndarray, y: float, x0: int, x1: int, colour: tuple[int, int, int],
                  dash: int = 10, gap: int = 6, thickness: int = 2) -> None:
    for xa in range(x0, x1, dash + gap):
        xb = min(xa + dash, x1)
        cv2.line(img, (xa << SHIFT, int(round(y * (1 << SHIFT)))), (xb << SHIFT, int(round(y * (1 << SHIFT)))),
                 colour, thickness, cv2.LINE_AA, shift=SHIFT)


def _runs(frames: np.ndarray, values: np.ndarray) -> list[np.ndarray]:
    """Index arrays of the runs of finite values over consecutive frame numbers."""
    ok = np.isfinite(values)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    cut = np.flatnonzero((np.diff(frames[idx]) != 1) | (np.diff(idx) != 1)) + 1
    return np.split(idx, cut)


@dataclass(frozen=True)
class Panel:
    """What one panel of a figure shows (see :func:`draw_panel`).

    Attributes
    ----------
    series : the lines, colours from :data:`PALETTE` in turn unless a series has its own.
    y_range : (lo, hi) of the y axis; None: from 0 (or the data's minimum when negative) to
        the data's maximum, on tick steps.
    threshold : y value of a dashed horizontal line (None: none), and its legend text.
    spans : frame ranges ``(first, last)`` shaded in :data:`SPAN_COLOUR`, and their legend text.
    grey_spans : frame ranges shaded in :data:`GREY_SPAN_COLOUR` (e.g. frames without a pose).
    marks_label : legend text of the series' markers.
    x_range : (first, last) frame of the x axis (None: the data's).
    note : text drawn in the middle of an empty panel.
    """

    series: Sequence[Series] = ()
    title: str | None = None
    x_label: str = "frame"
    y_label: str = ""
    y_range: tuple[float, float] | None = None
    threshold: float | None = None
    threshold_label: str = "threshold"
    spans: Sequence[tuple[int, int]] = ()
    spans_label: str = ""
    grey_spans: Sequence[tuple[int, int]] = ()
    grey_spans_label: str = ""
    marks_label: str = "marked"
    x_range: tuple[float, float] | None = None
    note: str | None = None


def _colour(k: int, s: Series) -> tuple[int, int, int]:
    return s.colour if s.colour is not None else PALETTE[k % len(PALETTE)]


@dataclass(frozen=True)
class PanelArea:
    """Where a panel's axes are: the plot area ``x0, y0, x1, y1`` in image pixels (``y0`` the
    top edge) and the frames and values at its edges."""

    x0: int
    y0: int
    x1: int
    y1: int
    frames: tuple[float, float]
    values: tuple[float, float]

    def to_pixel(self, frame, value) -> np.ndarray:
        """Image coordinates (..., 2) of ``(frame, value)`` pairs (broadcast)."""
        f = (np.asarray(frame, float) - self.frames[0]) / (self.frames[1] - self.frames[0])
        v = (np.asarray(value, float) - self.values[0]) / (self.values[1] - self.values[0])
        f, v = np.broadcast_arrays(f, v)
        return np.stack([self.x0 + f * (self.x1 - self.x0), self.y1 - v * (self.y1 - self.y0)], axis=-1)


def draw_panel(img: np.ndarray, rect: tuple[int, int, int, int], panel: Panel) -> PanelArea:
    """Draw ``panel`` into the region ``rect`` = (x, y, w, h) of ``img``: axes with ticks and
    labels, shaded spans, the lines, the threshold and a legend right of the axes.

    Returns where the axes are (:class:`PanelArea`). A NaN value, or a gap in the frame
    numbers, breaks a line.
    """
    rx, ry, width, height = rect
    series = list(panel.series)
    entries = [("line", _colour(k, s), s.label) for k, s in enumerate(series)]
    if panel.threshold is not None:
        entries.append(("dash", THRESHOLD_COLOUR, panel.threshold_label))
    if panel.spans:
        entries.append(("span", SPAN_COLOUR, panel.spans_label))
    if panel.grey_spans:
        entries.append(("span", GREY_SPAN_COLOUR, panel.grey_spans_label))
    if any(s.marks is not None and np.any(s.marks) for s in series):
        entries.append(("mark", AXIS_COLOUR, panel.marks_label))
    left, right, top, bottom = MARGIN
    right += min(_legend_width(entries), width // 3)               # the legend sits right of the axes
    x0, x1, y0, y1 = rx + left, rx + width - right, ry + top, ry + height - bottom   # plot area (y0 top)
    frames = np.concatenate([np.asarray(s.frames, float) for s in series]) if series else np.zeros(0)
    values = np.concatenate([np.asarray(s.values, float) for s in series]) if series else np.zeros(0)
    if panel.x_range is not None:
        fmin, fmax = float(panel.x_range[0]), float(panel.x_range[1])
    else:
        fmin, fmax = (float(frames.min()), float(frames.max())) if frames.size else (0.0, 1.0)
    if fmax <= fmin:
        fmin, fmax = fmin - 1.0, fmax + 1.0
    if panel.y_range is not None:
        ymin, ymax = float(panel.y_range[0]), float(panel.y_range[1])
        ystep = nice_step(ymax - ymin, 6)
    else:
        finite = values[np.isfinite(values)]
        vmax = float(finite.max()) if finite.size else 0.0
        vmin = min(0.0, float(finite.min())) if finite.size else 0.0
        if panel.threshold is not None:
            vmax = max(vmax, 1.15 * panel.threshold)
        vmax = max(vmax, vmin + 1e-9)
        ystep = nice_step(vmax - vmin, 6)
        ymin, ymax = ystep * math.floor(vmin / ystep), ystep * math.ceil(vmax / ystep)
        if ymax <= ymin:
            ymax = ymin + ystep
    xstep = max(1.0, nice_step(fmax - fmin, 8))

    def px(f: np.ndarray) -> np.ndarray:
        return x0 + (np.asarray(f, float) - fmin) / (fmax - fmin) * (x1 - x0)

    def py(v: np.ndarray) -> np.ndarray:
        return y1 - (np.asarray(v, float) - ymin) / (ymax - ymin) * (y1 - y0)

    for spans, colour in ((panel.grey_spans, GREY_SPAN_COLOUR), (panel.spans, SPAN_COLOUR)):   # shading
        for a, b in spans:
            xa = int(round(float(px(max(fmin, a - 0.5)))))
            xb = int(round(float(px(min(fmax, b + 0.5)))))
            if xb > xa:
                cv2.rectangle(img, (xa, y0), (xb, y1), colour, -1)
    for v in np.arange(math.ceil(ymin / ystep - 1e-9) * ystep, ymax + ystep / 2, ystep):   # y grid, ticks
        y = int(round(float(py(v))))
        cv2.line(img, (x0, y), (x1, y), GRID_COLOUR, 1)
        cv2.line(img, (x0 - 5, y), (x0, y), AXIS_COLOUR, 1)
        _text(img, _fmt(v), (x0 - 8, y + 5), "right")
    for f in np.arange(math.ceil(fmin / xstep) * xstep, fmax + xstep / 1e6, xstep):   # x ticks
        x = int(round(float(px(f))))
        cv2.line(img, (x, y0), (x, y1), GRID_COLOUR, 1)
        cv2.line(img, (x, y1), (x, y1 + 5), AXIS_COLOUR, 1)
        _text(img, _fmt(f), (x, y1 + 20), "centre")
    cv2.rectangle(img, (x0, y0), (x1, y1), AXIS_COLOUR, 1)
    _text(img, panel.x_label, ((x0 + x1) // 2, ry + height - 12), "centre", 0.5)
    if panel.y_label:
        _vertical_text(img, panel.y_label, (rx + 16, (y0 + y1) // 2))
    if panel.title:
        _text(img, panel.title, ((x0 + x1) // 2, y0 - 14), "centre", 0.55)
    if panel.threshold is not None:
        _dashed_hline(img, float(py(panel.threshold)), x0, x1, THRESHOLD_COLOUR)
    if panel.note:
        _text(img, panel.note, ((x0 + x1) // 2, (y0 + y1) // 2), "centre", 0.5, (110, 110, 110))

    scale = 1 << SHIFT
    for k, s in enumerate(series):
        colour = _colour(k, s)
        f, v = np.asarray(s.frames, float), np.asarray(s.values, float)
        pts = np.stack([px(f), py(np.where(np.isfinite(v), v, ymin))], axis=-1)
        for run in _runs(f, v):
            ipts = np.round(pts[run] * scale).astype(np.int32)
            if run.size == 1:
                cv2.circle(img, tuple(ipts[0]), 3 * scale, colour, -1, cv2.LINE_AA, shift=SHIFT)
            else:
                cv2.polylines(img, [ipts.reshape(-1, 1, 2)], False, colour, 2, cv2.LINE_AA, shift=SHIFT)
        if s.marks is not None:
            for p in np.round(pts[np.asarray(s.marks, bool) & np.isfinite(v)]).astype(int):
                cv2.drawMarker(img, (int(p[0]), int(p[1])), colour, cv2.MARKER_TRIANGLE_DOWN, 11, 2, cv2.LINE_AA)

    _legend(img, entries, (rx + width - 8, y0))
    return PanelArea(x0, y0, x1, y1, (fmin, fmax), (ymin, ymax))


def error_plot(series: Sequence[Series], size: tuple[int, int] = PLOT_SIZE, threshold: float | None = 150.0,
               threshold_label: str = "threshold", marks_label: str = "part lost",
               x_label: str = "frame", y_label: str = "mean joint error (mm)", title: str | None = None
               ) -> np.ndarray:
    """Draw series of values over frames on an image of their own (one :func:`draw_panel`).

    Parameters
    ----------
    series : one :class:`Series` per line (colours from :data:`PALETTE` in turn).
    size : (width, height) of the image in pixels, at least 320 x 200.
    threshold : y value of the dashed horizontal line (None: no line).
    threshold_label, marks_label, x_label, y_label, title : texts.

    Returns
    -------
    (height, width, 3) uint8 BGR image.
    """
    width, height = int(size[0]), int(size[1])
    if width < 320 or height < 200:
        raise ValueError(f"plot size must be at least 320x200, got {width}x{height}")
    img = np.full((height, width, 3), BACKGROUND, np.uint8)
    draw_panel(img, (0, 0, width, height), Panel(series, title, x_label, y_label, threshold=threshold or None,
                                                 threshold_label=threshold_label, marks_label=marks_label))
    return img


LEGEND_FONT, LEGEND_ROW = 0.45, 20


def _legend_width(entries: list[tuple[str, tuple[int, int, int], str]]) -> int:
    if not entries:
        return 0
    return 44 + max(cv2.getTextSize(t, FONT, LEGEND_FONT, 1)[0][0] for _, _, t in entries) + 10 + 8


def _legend(img: np.ndarray, entries: list[tuple[str, tuple[int, int, int], str]], corner: tuple[int, int]) -> None:
    """A boxed legend whose top-right corner is ``corner``."""
    if not entries:
        return
    size, row = LEGEND_FONT, LEGEND_ROW
    w, h = _legend_width(entries) - 8, row * len(entries) + 8
    xa, ya = corner[0] - w, corner[1]
    cv2.rectangle(img, (xa, ya), (xa + w, ya + h), BACKGROUND, -1)
    cv2.rectangle(img, (xa, ya), (xa + w, ya + h), (160, 160, 160), 1)
    for i, (kind, colour, text) in enumerate(entries):
        yc = ya + 4 + row * i + row // 2
        if kind == "line":
            cv2.line(img, (xa + 8, yc), (xa + 36, yc), colour, 2, cv2.LINE_AA)
        elif kind == "dash":
            _dashed_hline(img, yc, xa + 8, xa + 36, colour, dash=7, gap=4)
        elif kind == "span":
            cv2.rectangle(img, (xa + 8, yc - 7), (xa + 36, yc + 7), colour, -1)
        else:
            cv2.drawMarker(img, (xa + 22, yc), colour, cv2.MARKER_TRIANGLE_DOWN, 11, 2, cv2.LINE_AA)
        _text(img, text, (xa + 44, yc + 5), "left", size)


def write_png(image: np.ndarray, path: str | Path) -> Path:
    """Write ``image`` (H, W[, 3]) uint8 as PNG to ``path`` (whatever its suffix); the folder must exist."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{path}: cannot write the plot: folder {path.parent} does not exist")
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise InputError(f"{path}: PNG encoding failed")
    try:
        path.write_bytes(data.tobytes())
    except OSError as exc:
        raise InputError(f"{path}: cannot write the plot: {exc}") from None
    return path


__all__ = ["PLOT_SIZE", "PALETTE", "Series", "Panel", "PanelArea", "draw_panel", "nice_step", "error_plot", "write_png",
           "SPAN_COLOUR", "GREY_SPAN_COLOUR", "THRESHOLD_COLOUR"]
