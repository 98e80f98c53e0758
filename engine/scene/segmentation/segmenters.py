"""The built-in segmenters ``chroma``, ``background`` and ``median`` (registered as segmenter
plugins by ``stratapose.plugins.segmenters``), following
:class:`stratapose.plugin.protocols.Segmenter`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from stratapose.errors import InputError
from stratapose.plugin.context import SegmenterContext
from stratapose.scene.segmentation.background import (ghost_regions, median_plate, read_plate, sample_frames,
                                                      subtract)
from stratapose.scene.segmentation.chroma import ChromaKeyer

log = logging.getLogger(__name__)

__all__ = ["ChromaSegmenter", "PlateSegmenter", "make_chroma", "make_background", "make_median"]


def _no_settings(name: str, settings: Mapping[str, Any]) -> None:
    if settings:
        raise InputError(f"[segmentation.{name}]: the built-in segmenter {name!r} takes its settings from "
                         f"[segmentation] itself, got {sorted(settings)}")


class ChromaSegmenter:
    """Method ``chroma``: :class:`~stratapose.scene.segmentation.chroma.ChromaKeyer`."""

    name = "chroma"

    def __init__(self, context: SegmenterContext):
        self.keyer = ChromaKeyer(context.segmentation.chroma, context.rig.names)

    def segment(self, frame: int, images: Sequence[np.ndarray]) -> list[np.ndarray]:
        return self.keyer.key(images)

    def describe(self) -> str:
        return self.keyer.describe()


class PlateSegmenter:
    """Methods ``background`` and ``median``: differencing against one plate per camera
    (:mod:`stratapose.scene.segmentation.background`).

    Parameters
    ----------
    context : the run's segmenter context.
    plates : BGR uint8 (h, w, 3) per camera in rig order.
    name : "background" or "median".
    """

    def __init__(self, context: SegmenterContext, plates: Sequence[np.ndarray], name: str):
        self.name = name
        self.settings = context.segmentation.background
        self.names = tuple(context.rig.names)
        self.plates = list(plates)

    def segment(self, frame: int, images: Sequence[np.ndarray]) -> list[np.ndarray]:
        if len(images) != len(self.plates):
            raise InputError(f"{self.name} segmenter: got {len(images)} images for {len(self.plates)} cameras")
        out = []
        for name, img, plate in zip(self.names, images, self.plates):
            if img.shape != plate.shape:
                raise InputError(f"{self.name} segmenter: camera {name}: image is {img.shape[1]}x{img.shape[0]}, "
                                 f"its plate {plate.shape[1]}x{plate.shape[0]}")
            out.append(subtract(img, plate, self.settings))
        return out

    def describe(self) -> str:
        s = self.settings
        what = "clean plates backgrounds/<camera>" if self.name == "background" else "median plates"
        return (f"{self.name}: {what}, threshold {s.threshold:g}, shadows down to {s.shadow_min:g} x the plate "
                f"within chromaticity {s.shadow_chroma:g}, gain {'on' if s.gain else 'off'}")


def _sizes(context: SegmenterContext) -> list[tuple[int, int]]:
    return [(cam.size[1], cam.size[0]) for cam in context.rig]


def make_chroma(context: SegmenterContext, settings: Mapping[str, Any]) -> ChromaSegmenter:
    """Factory of the ``chroma`` segmenter."""
    _no_settings("chroma", settings)
    return ChromaSegmenter(context)


def make_background(context: SegmenterContext, settings: Mapping[str, Any]) -> PlateSegmenter:
    """Factory of the ``background`` segmenter: reads every camera's clean plate."""
    _no_settings("background", settings)
    if context.folder is None:
        raise InputError("segmentation method 'background' needs a scene folder with backgrounds/<camera>.png")
    plates = [read_plate(context.folder, name, shape) for name, shape in zip(context.rig.names, _sizes(context))]
    return PlateSegmenter(context, plates, "background")


def make_median(context: SegmenterContext, settings: Mapping[str, Any]) -> PlateSegmenter:
    """Factory of the ``median`` segmenter: the per-pixel median of ``median_frames`` frames
    spread over the take, per camera; warns naming the cameras whose plate may hold a
    performer who stood still (:func:`~stratapose.scene.segmentation.background.ghost_regions`)."""
    _no_settings("median", settings)
    s = context.segmentation.background
    frames = sample_frames(context.frames, s.median_frames)
    if len(frames) < 3:
        raise InputError(f"segmentation method 'median' needs at least 3 frames, the scene has {len(frames)}")
    per_camera: list[list[np.ndarray]] = [[] for _ in context.rig.names]
    for f in frames:
        for c, img in enumerate(context.read(f)):
            per_camera[c].append(img)
    plates = [median_plate(imgs) for imgs in per_camera]
    doubtful = []
    for name, imgs, plate in zip(context.rig.names, per_camera, plates):
        _, share = ghost_regions(imgs, plate, s)
        if share > 0:
            doubtful.append(f"{name} ({100 * share:.1f}% of the view)")
    log.info("median plates from %d frames: %s", len(frames), ", ".join(map(str, frames)))
    if doubtful:
        log.warning("median plate: a performer may have stood still long enough to be part of the plate "
                    "of cameras %s (a second, consistent value in at least %.0f%% of the %d sampled frames): "
                    "check their masks (stratapose masks) or give clean plates (method = \"background\")",
                    ", ".join(doubtful), 100 * s.ghost_fraction, len(frames))
    seg = PlateSegmenter(context, plates, "median")
    seg.sampled = frames
    seg.doubtful = doubtful
    return seg
