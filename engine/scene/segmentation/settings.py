"""The ``[segmentation]`` table of ``scene.toml``: method, chroma, background and hole settings,
garbage mattes.

Keys and their meaning: :mod:`stratapose.scene.segmentation.chroma` (chroma keying),
:mod:`stratapose.scene.segmentation.background` (clean plates and the median plate),
:mod:`stratapose.scene.segmentation.mattes` (garbage mattes) and docs/formats.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["METHODS", "BUILTIN_SEGMENTERS", "SCREEN_HUES", "SEGMENTATION_KEYS", "ChromaSettings",
           "BackgroundSettings", "SegmentationSettings", "parse_segmentation"]

#: Built-in segmenters (registered as segmenter plugins by ``stratapose.plugins.segmenters``).
BUILTIN_SEGMENTERS = ("chroma", "background", "median")
#: Methods a scene may name without a plugin; any other name must be a registered segmenter.
METHODS = BUILTIN_SEGMENTERS + ("masks",)
SCREEN_HUES = {"blue": 240.0, "green": 120.0}
SEGMENTATION_KEYS = ("method", "screen", "hue", "s_min", "v_min", "min_blob_px", "border_px", "max_hole_px",
                     "threshold", "shadow_min", "shadow_chroma", "gain", "gain_margin_px", "median_frames",
                     "ghost_fraction", "mattes")
_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")


@dataclass(frozen=True)
class ChromaSettings:
    """Chroma-key settings; None means estimated from the image border (or a default).
    ``max_hole_px``: fill only holes smaller than this (None: every hole)."""

    screen: str | None = None
    hue: tuple[float, float] | None = None
    s_min: float | None = None
    v_min: float | None = None
    min_blob_px: int | None = None
    border_px: int | None = None
    max_hole_px: int | None = None


@dataclass(frozen=True)
class BackgroundSettings:
    """Settings of the ``background`` and ``median`` methods (see
    :mod:`stratapose.scene.segmentation.background`); None: the documented default."""

    threshold: float = 25.0
    shadow_min: float = 0.6
    shadow_chroma: float = 0.04
    gain: bool = True
    gain_margin_px: int | None = None
    median_frames: int = 25
    ghost_fraction: float = 0.3
    min_blob_px: int | None = None
    max_hole_px: int | None = None


@dataclass(frozen=True)
class SegmentationSettings:
    """The ``[segmentation]`` table.

    Attributes
    ----------
    method : ``chroma``, ``background``, ``median``, ``masks`` or a segmenter plugin's name.
    chroma : the chroma settings.
    background : the ``background`` / ``median`` settings.
    mattes : camera -> polygons (each (n, 2) float64 pixel coordinates) of
        ``[segmentation.mattes]``; a camera absent here may have ``mattes/<camera>.png``.
    plugin : the ``[segmentation.<method>]`` table, given to a plugin segmenter's factory.
    """

    method: str = "chroma"
    chroma: ChromaSettings = field(default_factory=ChromaSettings)
    background: BackgroundSettings = field(default_factory=BackgroundSettings)
    mattes: dict[str, tuple[np.ndarray, ...]] = field(default_factory=dict)
    plugin: dict[str, Any] = field(default_factory=dict)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)


def _integer(value: Any, lowest: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= lowest


def _polygons(value: Any, where: str, problems: list[str]) -> tuple[np.ndarray, ...]:
    """Polygons of one camera: a list of polygons, each a list of at least 3 [x, y] pairs."""
    want = "a list of polygons, each a list of at least three [x, y] pixel coordinates"
    if not isinstance(value, list) or not value:
        problems.append(f"{where}: expected {want}, got {value!r}")
        return ()
    out = []
    for i, poly in enumerate(value):
        ok = (isinstance(poly, list) and len(poly) >= 3
              and all(isinstance(p, list) and len(p) == 2 and all(_number(v) for v in p) for p in poly))
        if not ok:
            problems.append(f"{where}[{i}]: expected at least three [x, y] pixel coordinates, got {poly!r}")
            continue
        out.append(np.asarray(poly, dtype=np.float64))
    return tuple(out)


def _chroma(table: dict, where: str, problems: list[str]) -> dict[str, Any]:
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
    _integers(table, (("min_blob_px", 0), ("border_px", 1), ("max_hole_px", 0)), where, problems, kw)
    return kw


def _background(table: dict, chroma: dict[str, Any], where: str, problems: list[str]) -> BackgroundSettings:
    kw: dict[str, Any] = {k: chroma[k] for k in ("min_blob_px", "max_hole_px") if k in chroma}
    ranges = {"threshold": (1.0, 255.0), "shadow_min": (0.0, 1.0), "shadow_chroma": (0.0, 1.0),
              "ghost_fraction": (0.0, 1.0)}
    for key, (lo, hi) in ranges.items():
        v = table.get(key)
        if v is None:
            continue
        if _number(v) and lo <= v <= hi:
            kw[key] = float(v)
        else:
            problems.append(f"{where}.{key}: expected a number in {lo:g}-{hi:g}, got {v!r}")
    v = table.get("gain")
    if v is not None:
        if isinstance(v, bool):
            kw["gain"] = v
        else:
            problems.append(f"{where}.gain: expected true or false, got {v!r}")
    _integers(table, (("gain_margin_px", 0), ("median_frames", 3)), where, problems, kw)
    return BackgroundSettings(**kw)


def _integers(table: dict, keys, where: str, problems: list[str], kw: dict[str, Any]) -> None:
    """Each ``(key, lowest)`` present in ``table`` into ``kw`` as an int >= lowest, or a problem."""
    for key, lowest in keys:
        v = table.get(key)
        if v is None:
            continue
        if _integer(v, lowest):
            kw[key] = int(v)
        else:
            problems.append(f"{where}.{key}: expected an integer >= {lowest}, got {v!r}")


def parse_segmentation(table: Any, where: str, default_method: str) -> tuple[SegmentationSettings, list[str]]:
    """Parse the ``[segmentation]`` table of ``scene.toml``.

    Parameters
    ----------
    table : the table, or None when absent.
    where : prefix for messages, e.g. ``"scene/scene.toml: segmentation"``.
    default_method : the method when the table or its ``method`` is absent.

    Returns
    -------
    (settings, problems) : a method that is not built in is only checked to be a valid plugin
        name here; the scene loader checks that a segmenter plugin of that name exists.
    """
    problems: list[str] = []
    if table is None:
        return SegmentationSettings(default_method), problems
    if not isinstance(table, dict):
        return SegmentationSettings(default_method), [f"{where}: expected a table, got {table!r}"]
    method = table.get("method", default_method)
    if not isinstance(method, str) or not _NAME.match(method):
        problems.append(f"{where}.method: expected one of {' | '.join(METHODS)} or a segmenter plugin's "
                        f"name, got {method!r}")
        method = default_method
    for key in table:
        if key not in SEGMENTATION_KEYS and not (key == method and method not in METHODS):
            problems.append(f"{where}.{key}: unknown key (known: {', '.join(SEGMENTATION_KEYS)}, and a "
                            f"[segmentation.<plugin>] table for method = \"<plugin>\")")
    plugin = table.get(method, {}) if method not in METHODS else {}
    if not isinstance(plugin, dict):
        problems.append(f"{where}.{method}: expected a table of the segmenter's settings, got {plugin!r}")
        plugin = {}
    kw = _chroma(table, where, problems)
    background = _background(table, kw, where, problems)
    mattes: dict[str, tuple[np.ndarray, ...]] = {}
    given = table.get("mattes")
    if given is not None:
        if isinstance(given, dict):
            for cam, polys in given.items():
                mattes[str(cam)] = _polygons(polys, f"{where}.mattes.{cam}", problems)
        else:
            problems.append(f"{where}.mattes: expected a table camera = [[[x, y], ...], ...], got {given!r}")
    return SegmentationSettings(method, ChromaSettings(**kw), background, mattes, dict(plugin)), problems
