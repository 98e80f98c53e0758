"""How pictures of a take look: colours, line widths, text, the legend.

One colour per person (:data:`PERSON_COLOURS`, BGR, cycled in ``[[people]]`` order) for the
tracked skeleton (solid bones, filled joint dots) and the tracked model's outline; the
ground truth (contact sheets only) as thin white bones with hollow joint rings; the parts the
tracker flagged (the ``lost`` list of ``poses.jsonl``) with their outline and bones in
:data:`FLAGGED_COLOUR`. Sizes grow with the picture (:class:`Style`), so a 1080-line video
and a 240-line tile read alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["PERSON_COLOURS", "FLAGGED_COLOUR", "TRUTH_COLOUR", "BACKGROUND", "Style", "person_colour", "text_box",
           "legend_entries", "draw_legend", "legend_height"]

#: Person colours (BGR): green, yellow, magenta, cyan, orange, light violet; cycled.
PERSON_COLOURS: tuple[tuple[int, int, int], ...] = (
    (0, 255, 0), (0, 255, 255), (255, 0, 255), (255, 255, 0), (0, 150, 255), (255, 160, 200),
)
#: Parts the tracker flagged (red).
FLAGGED_COLOUR = (0, 0, 255)
#: The ground-truth skeleton.
TRUTH_COLOUR = (255, 255, 255)
#: Letterbox and padding around the footage.
BACKGROUND = (32, 32, 32)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def person_colour(index: int) -> tuple[int, int, int]:
    """The colour of the ``index``-th person of the scene."""
    return PERSON_COLOURS[index % len(PERSON_COLOURS)]


@dataclass(frozen=True)
class Style:
    """Line widths and text size for a picture ``height`` pixels tall."""

    height: int

    @property
    def unit(self) -> float:
        return max(1.0, self.height / 360.0)

    @property
    def bone(self) -> int:
        """Tracked bones, pixels."""
        return max(2, int(round(2 * self.unit)))

    @property
    def dot(self) -> float:
        """Radius of a tracked joint's dot, pixels."""
        return max(2.5, 2.5 * self.unit)

    @property
    def outline(self) -> int:
        return max(1, int(round(self.unit)))

    @property
    def flagged_outline(self) -> int:
        return max(2, int(round(2 * self.unit)))

    @property
    def truth(self) -> int:
        return max(1, int(round(self.unit)))

    @property
    def font(self) -> float:
        return max(0.35, 0.42 * self.unit)


def text_box(img: np.ndarray, text: str, org: tuple[int, int], colour: tuple[int, int, int] = (255, 255, 255),
             size: float = 0.45) -> int:
    """Text on a dark box with its top-left corner near ``org``, kept inside the image.

    Returns the height in pixels of the box (to stack lines).
    """
    thick = 1 if size < 0.8 else 2
    (tw, th), base = cv2.getTextSize(text, FONT, size, thick)
    x = int(np.clip(org[0], 0, max(0, img.shape[1] - tw - 2)))
    y = int(np.clip(org[1] + th + 2, th + 2, max(th + 2, img.shape[0] - base - 1)))
    x0, y0 = max(0, x - 2), max(0, y - th - 3)
    x1, y1 = min(img.shape[1], x + tw + 3), min(img.shape[0], y + base + 2)
    if x1 > x0 and y1 > y0:   # a translucent box: the footage shows through
        img[y0:y1, x0:x1] = (img[y0:y1, x0:x1] * 0.35).astype(np.uint8)
    cv2.putText(img, text, (x, y), FONT, size, colour, thick, cv2.LINE_AA)
    return th + base + 5


# --------------------------------------------------------------------------------------------
# the legend of a contact sheet
# --------------------------------------------------------------------------------------------
def legend_entries(people: Sequence[str], truth: bool, tracked: bool, flagged: bool,
                   truth_label: str = "truth") -> list[tuple[str, object, str]]:
    """The entries ``(kind, colour, text)`` of a legend: one swatch per person, then the truth
    (named ``truth_label``: e.g. the start pose found by ``init``) and tracked symbols and the
    flagged-part colour when the picture shows them."""
    out: list[tuple[str, object, str]] = [("swatch", person_colour(i), pid) for i, pid in enumerate(people)]
    if truth:
        out.append(("truth", TRUTH_COLOUR, truth_label))
    if tracked:
        out.append(("tracked", (200, 200, 200), "tracked skeleton and model outline"))
    if flagged:
        out.append(("flagged", FLAGGED_COLOUR, "part flagged by the tracker"))
    return out


def _entry_width(text: str, size: float) -> int:
    return 40 + cv2.getTextSize(text, FONT, size, 1)[0][0] + 18


def _rows(entries, width: int, size: float) -> list[list]:
    rows: list[list] = [[]]
    used = 8
    for e in entries:
        w = _entry_width(e[2], size)
        if rows[-1] and used + w > width:
            rows.append([])
            used = 8
        rows[-1].append(e)
        used += w
    return rows


def legend_height(entries, width: int, size: float = 0.45, row: int = 22) -> int:
    """Pixels a legend of ``entries`` needs in a strip ``width`` wide."""
    return 0 if not entries else row * len(_rows(entries, width, size)) + 8


def draw_legend(img: np.ndarray, entries, top: int, size: float = 0.45, row: int = 22) -> None:
    """Draw ``entries`` (from :func:`legend_entries`) in rows from ``top`` across ``img``."""
    y = top + 4
    for line in _rows(entries, img.shape[1], size):
        x = 8
        yc = y + row // 2
        for kind, colour, text in line:
            a, b = (x + 2, yc), (x + 30, yc)
            if kind == "swatch":
                cv2.rectangle(img, (x + 4, yc - 7), (x + 28, yc + 7), colour, -1)
            elif kind == "truth":
                cv2.line(img, a, b, colour, 1, cv2.LINE_8)
                for p in (a, b):
                    cv2.circle(img, p, 3, colour, 1, cv2.LINE_AA)
            elif kind == "tracked":
                cv2.ellipse(img, ((x + 16), yc), (13, 8), 0, 0, 360, colour, 1, cv2.LINE_AA)
                cv2.line(img, a, b, colour, 2, cv2.LINE_8)
                for p in (a, b):
                    cv2.circle(img, p, 3, colour, -1, cv2.LINE_AA)
            else:
                cv2.ellipse(img, ((x + 16), yc), (13, 8), 0, 0, 360, colour, 2, cv2.LINE_AA)
                cv2.line(img, a, b, colour, 2, cv2.LINE_AA)
            cv2.putText(img, text, (x + 38, yc + 5), FONT, size, (235, 235, 235), 1, cv2.LINE_AA)
            x += _entry_width(text, size)
        y += row
