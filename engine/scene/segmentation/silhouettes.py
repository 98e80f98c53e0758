"""Silhouettes of a loaded scene per frame, as its ``[segmentation]`` says: from a segmenter
(``chroma``, ``background``, ``median`` or a segmenter plugin) or read from the mask files
(``masks``), then cut by the camera's garbage matte
(:mod:`stratapose.scene.segmentation.mattes`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from stratapose.errors import InputError, PluginError, StrataposeError
from stratapose.scene.reader import FrameReader
from stratapose.scene.segmentation.chroma import ChromaKeyer
from stratapose.scene.segmentation.mattes import apply_matte, load_matte
from stratapose.scene.segmentation.settings import BUILTIN_SEGMENTERS, SegmentationSettings

if TYPE_CHECKING:
    from stratapose.plugin.registry import Registry
    from stratapose.scene.model import Scene

__all__ = ["Silhouettes", "segment", "segmenter_record"]


def segment(images: Sequence[np.ndarray], rig, settings: SegmentationSettings,
            keyer: ChromaKeyer | None = None) -> list[np.ndarray]:
    """Chroma-keyed silhouettes of one frame from its colour images (no scene needed; no
    garbage mattes: they belong to a scene folder).

    Parameters
    ----------
    images : BGR uint8 (h, w, 3), one per camera in rig order, at the calibration sizes.
    rig : the scene's ``CameraRig``.
    settings : segmentation settings, method ``chroma`` (the other methods need the scene:
        use :class:`Silhouettes`).
    keyer : a keyer to reuse across frames (thresholds estimated once); a new
        one when None.

    Returns
    -------
    list of (h, w) uint8 0/1, one per camera.
    """
    if settings.method != "chroma":
        raise InputError(f"segment: segmentation method {settings.method!r} needs the scene (clean plates, "
                         f"frames, mask files or a plugin): use Silhouettes(scene).masks(frame)")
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


def segmenter_record(method: str, registry: "Registry | None" = None):
    """The :class:`~stratapose.plugin.records.SegmenterRecord` of ``method``: a built-in's
    without building the registry, else the registry's (built when None)."""
    if method in BUILTIN_SEGMENTERS and registry is None:
        from stratapose.plugins.segmenters import BUILTIN_RECORDS

        return {r.name: r for r in BUILTIN_RECORDS}[method]
    if registry is None:
        from stratapose.plugin.registry import load_registry

        registry = load_registry()
    return registry.segmenter(method)


class Silhouettes:
    """The silhouettes of a scene, per frame, as its ``[segmentation]`` says.

    Parameters
    ----------
    scene : a loaded :class:`~stratapose.scene.model.Scene`.
    reader : the frame reader to use (a new one when None).
    registry : the plugin registry to find a segmenter plugin in (built when needed).
    """

    def __init__(self, scene: "Scene", reader: "FrameReader | None" = None, registry: "Registry | None" = None):
        from stratapose.plugin.context import SegmenterContext

        self.scene = scene
        self.settings = scene.segmentation
        self.reader = reader if reader is not None else FrameReader(scene)
        self.folder = getattr(scene, "folder", None)
        self.mattes = [load_matte(self.folder, cam.name, (cam.size[1], cam.size[0]),
                                  self.settings.mattes.get(cam.name, ())) for cam in scene.rig]
        self.segmenter: Any = None
        if self.settings.method == "masks":
            return
        record = segmenter_record(self.settings.method, registry)
        context = SegmenterContext(rig=scene.rig, folder=self.folder, frames=scene.frames,
                                   segmentation=self.settings, read=self.reader.read,
                                   people=len(scene.people))
        builtin = self.settings.method in BUILTIN_SEGMENTERS
        try:
            self.segmenter = record.factory(context, dict(self.settings.plugin))
        except StrataposeError:
            raise
        except Exception as exc:
            if builtin:
                raise
            raise PluginError(f"segmenter {record.name!r}: its factory failed: {type(exc).__name__}: {exc}") from exc
        if not callable(getattr(self.segmenter, "segment", None)):
            raise PluginError(f"segmenter {record.name!r}: its factory returned {type(self.segmenter).__name__}, "
                              f"which has no segment(frame, images) method")

    @property
    def method(self) -> str:
        return self.settings.method

    @property
    def keyer(self) -> ChromaKeyer | None:
        """The chroma keyer (method ``chroma``), else None."""
        return getattr(self.segmenter, "keyer", None)

    def _check(self, what: str, out: Any) -> list[np.ndarray]:
        rig = self.scene.rig
        if not isinstance(out, (list, tuple)) or len(out) != len(rig):
            raise PluginError(f"segmenter {self.method!r}: {what} returned {type(out).__name__} of length "
                              f"{len(out) if hasattr(out, '__len__') else '?'}, expected a list of {len(rig)} masks")
        res = []
        for cam, m in zip(rig, out):
            m = np.asarray(m)
            w, h = cam.size
            if m.shape != (h, w):
                raise PluginError(f"segmenter {self.method!r}: {what}: camera {cam.name}: mask shape {m.shape}, "
                                  f"expected ({h}, {w})")
            res.append(m)
        return res

    def masks(self, frame: int, images: Sequence[np.ndarray] | None = None) -> list[np.ndarray]:
        """Silhouettes (h, w) uint8 0/1 per camera at ``frame``, cut by the garbage mattes;
        ``images`` (BGR, rig order) avoids decoding the frame again."""
        if self.segmenter is None:
            raw = [(lab != 0).astype(np.uint8) for lab in self.reader.read_masks(frame)]
        else:
            if images is None:
                images = self.reader.read(frame)
            raw = self._check("segment", self.segmenter.segment(frame, images))
            raw = [m if m.dtype == np.uint8 and m.max(initial=0) <= 1 else (m != 0).astype(np.uint8)
                   for m in raw]
        return [apply_matte(m, a) for m, a in zip(raw, self.mattes)]

    def labels(self, frame: int, images: Sequence[np.ndarray] | None = None) -> list[np.ndarray]:
        """Label masks (h, w) uint8 per camera, cut by the garbage mattes: 0 background,
        1..P people (``masks`` method, or a segmenter with ``labels``), 255 an unlabelled
        person (every other segmenter's foreground)."""
        if self.segmenter is None:
            raw = self.reader.read_masks(frame)
        elif callable(getattr(self.segmenter, "labels", None)):
            if images is None:
                images = self.reader.read(frame)
            raw = [np.asarray(m).astype(np.uint8) for m in self._check("labels", self.segmenter.labels(frame, images))]
        else:
            return [m * np.uint8(255) for m in self.masks(frame, images)]
        return [apply_matte(m, a) for m, a in zip(raw, self.mattes)]

    def describe(self) -> str:
        """For logs: the method and, for chroma, the thresholds per camera."""
        if self.segmenter is None:
            return f"masks from {self.scene.folder / 'masks'}"
        describe = getattr(self.segmenter, "describe", None)
        return describe() if callable(describe) else f"segmenter {self.method}"
