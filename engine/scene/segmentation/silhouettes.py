"""Silhouettes of a loaded scene per frame, as its ``[segmentation]`` says: chroma keyed or read
from ``masks/<camera>/<frame:06d>.png``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from stratapose.errors import InputError
from stratapose.scene.reader import FrameReader
from stratapose.scene.segmentation.chroma import ChromaKeyer
from stratapose.scene.segmentation.settings import SegmentationSettings

if TYPE_CHECKING:
    from stratapose.scene.model import Scene

__all__ = ["Silhouettes", "segment"]


def _background_not_implemented() -> InputError:
    return InputError("segmentation method 'background' (clean plates in backgrounds/<camera>.png) is "
                      "not implemented yet; use method = \"chroma\" or \"masks\" in [segmentation]")


def segment(images: Sequence[np.ndarray], rig, settings: SegmentationSettings,
            keyer: ChromaKeyer | None = None) -> list[np.ndarray]:
    """Silhouettes of one frame from its colour images.

    Parameters
    ----------
    images : BGR uint8 (h, w, 3), one per camera in rig order, at the calibration sizes.
    rig : the scene's ``CameraRig``.
    settings : segmentation settings (method ``chroma``; ``masks`` needs the
        mask files, see :class:`Silhouettes`; ``background`` is not implemented).
    keyer : a keyer to reuse across frames (thresholds estimated once); a new
        one when None.

    Returns
    -------
    list of (h, w) uint8 0/1, one per camera.
    """
    if settings.method == "background":
        raise _background_not_implemented()
    if settings.method == "masks":
        raise InputError("segmentation method 'masks' reads masks/<camera>/<frame>.png, not colour "
                         "images: use Silhouettes(scene).masks(frame)")
    names = list(rig.names)
    if len(images) != len(names):
        raise InputError(f"segment: got {len(images)} images for the {len(names)} cameras of the rig")
    for cam, img in zip(rig, images):
        w, h = cam.size
        if img.shape[:2] != (h, w):
            raise InputError(f"segment: camera {cam.name}: image is {img.shape[1]}x{img.shape[0]}, "
                             f"the calibration says {w}x{h}")
    if keyer is None:
        keyer = ChromaKeyer(settings.chroma, names)
    return keyer.key(images)


class Silhouettes:
    """The silhouettes of a scene, per frame, as its ``[segmentation]`` says.

    Parameters
    ----------
    scene : a loaded :class:`~stratapose.scene.model.Scene`.
    reader : the frame reader to use (a new one when None).
    """

    def __init__(self, scene: "Scene", reader: "FrameReader | None" = None):
        self.scene = scene
        self.settings = scene.segmentation
        self.reader = reader if reader is not None else FrameReader(scene)
        if self.settings.method == "background":
            raise _background_not_implemented()
        self.keyer = (ChromaKeyer(self.settings.chroma, scene.rig.names)
                      if self.settings.method == "chroma" else None)

    @property
    def method(self) -> str:
        return self.settings.method

    def masks(self, frame: int, images: Sequence[np.ndarray] | None = None) -> list[np.ndarray]:
        """Silhouettes (h, w) uint8 0/1 per camera at ``frame``; ``images`` (BGR, rig
        order) avoids decoding the frame again for ``chroma``."""
        if self.keyer is not None:
            if images is None:
                images = self.reader.read(frame)
            return segment(images, self.scene.rig, self.settings, self.keyer)
        return [(lab != 0).astype(np.uint8) for lab in self.reader.read_masks(frame)]

    def labels(self, frame: int, images: Sequence[np.ndarray] | None = None) -> list[np.ndarray]:
        """Label masks (h, w) uint8 per camera: 0 background, 1..P people (``masks``
        method), 255 an unlabelled person (every keyed foreground pixel)."""
        if self.keyer is None:
            return self.reader.read_masks(frame)
        return [m * np.uint8(255) for m in self.masks(frame, images)]

    def describe(self) -> str:
        """For logs: the method and, for chroma, the thresholds per camera."""
        if self.keyer is not None:
            return self.keyer.describe()
        return f"masks from {self.scene.folder / 'masks'}"
