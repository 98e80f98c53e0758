"""The ``[segmentation]`` table of ``scene.toml``: method, screen colour and chroma thresholds.

Keys and their meaning: :mod:`stratapose.scene.segmentation.chroma`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["METHODS", "SCREEN_HUES", "SEGMENTATION_KEYS", "ChromaSettings", "SegmentationSettings",
           "parse_segmentation"]

METHODS = ("chroma", "background", "masks")
SCREEN_HUES = {"blue": 240.0, "green": 120.0}
SEGMENTATION_KEYS = ("method", "screen", "hue", "s_min", "v_min", "min_blob_px", "border_px")


@dataclass(frozen=True)
class ChromaSettings:
    """Chroma-key settings; None means estimated from the image border (or a default)."""

    screen: str | None = None
    hue: tuple[float, float] | None = None
    s_min: float | None = None
    v_min: float | None = None
    min_blob_px: int | None = None
    border_px: int | None = None
    max_hole_px: int | None = None


@dataclass(frozen=True)
class SegmentationSettings:
    """The ``[segmentation]`` table: ``method`` and the chroma settings."""

    method: str = "chroma"
    chroma: ChromaSettings = field(default_factory=ChromaSettings)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)


def parse_segmentation(table: Any, where: str, default_method: str) -> tuple[SegmentationSettings, list[str]]:
    """Parse the ``[segmentation]`` table of ``scene.toml``.

    Parameters
    ----------
    table : the table, or None when absent.
    where : prefix for messages, e.g. ``"scene/scene.toml: segmentation"``.
    default_method : the method when the table or its ``method`` is absent.

    Returns
    -------
    (settings, problems)
    """
    problems: list[str] = []
    if table is None:
        return SegmentationSettings(default_method), problems
    if not isinstance(table, dict):
        return SegmentationSettings(default_method), [f"{where}: expected a table, got {table!r}"]
    for key in table:
        if key not in SEGMENTATION_KEYS:
            problems.append(f"{where}.{key}: unknown key (known: {', '.join(SEGMENTATION_KEYS)})")
    method = table.get("method", default_method)
    if method not in METHODS:
        problems.append(f"{where}.method: expected one of {' | '.join(METHODS)}, got {method!r}")
        method = default_method
    kw: dict[str, Any] = {}
    screen = table.get("screen")
    if screen is not None:
        if screen in SCREEN_HUES:
            kw["screen"] = screen
        else:
            problems.append(f"{where}.screen: expected \"blue\" or \"green\", got {screen!r}")
    hue = table.get("hue")
    if hue is not None:
        if (isinstance(hue, list) and len(hue) == 2 and all(_number(v) for v in hue)
                and all(0 <= v <= 360 for v in hue)):
            kw["hue"] = (float(hue[0]), float(hue[1]))
        else:
            problems.append(f"{where}.hue: expected [lo, hi] in degrees 0-360 (lo > hi wraps "
                            f"through 0), got {hue!r}")
    for key in ("s_min", "v_min"):
        v = table.get(key)
        if v is None:
            continue
        if _number(v) and 0 <= v <= 1:
            kw[key] = float(v)
        else:
            problems.append(f"{where}.{key}: expected a number in 0-1, got {v!r}")
    for key, lowest in (("min_blob_px", 0), ("border_px", 1)):
        v = table.get(key)
        if v is None:
            continue
        if isinstance(v, int) and not isinstance(v, bool) and v >= lowest:
            kw[key] = int(v)
        else:
            problems.append(f"{where}.{key}: expected an integer >= {lowest}, got {v!r}")
    return SegmentationSettings(method, ChromaSettings(**kw)), problems
