"""The built-in cues (``overlap``, ``edge``, ``edge-dt``, ``colour``), a built-in plugin.

They use nothing but the public plugin API: the :class:`~stratapose.plugin.context.CueContext`
(rig, body models, colour models, the run's compute context and config) and the per-frame
:class:`~stratapose.plugin.context.FrameData`. All built-in cues named in a config are
evaluated together by one cue backend (OpenCL kernels or the NumPy reference) on the run's
compute context, in one call per layer, so that fused kernels share their gathers; each cue
object returns its own slice. The frame is packed for the kernels in the engine's background
thread through the cue's ``pack`` method. Settings come from ``[cue.<name>]`` (see
:class:`~stratapose.backends.settings.CueSettings`) and ``tracker.occlusion_margin``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from stratapose.backends.factory import backend_for
from stratapose.backends.packing.frame import FrameInputs, pack_frame
from stratapose.backends.packing.scene import build_scene_inputs
from stratapose.backends.settings import CueSettings
from stratapose.errors import InputError
from stratapose.plugin.context import CueContext, FrameData, ParticleBatch
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import CueRecord

__all__ = ["BUILTIN_CUES", "BuiltinCue", "cue_settings", "stratapose_register_cues"]

BUILTIN_CUES = {
    "overlap": "fraction of surface points outside the silhouette in some camera",
    "edge": "multi-view line search from contour points to the visual hull's surface (the paper's)",
    "edge-dt": "distance from contour points to the silhouette boundary by distance transform",
    "colour": "fraction of camera-facing points whose HSV class differs from the colour model",
}
EDGE_CUES = ("edge", "edge-dt")
#: Settings of each built-in cue (``[cue.<name>]``).
SETTINGS_KEYS = {
    "overlap": {"k_contour"},
    "edge": {"t_max"},
    "edge-dt": {"t_max"},
    "colour": {"reading", "k_black", "k_colour", "k_hue", "k_saturation"},
}
#: Key of the built-in cues' shared state in ``CueContext.store``.
STORE_KEY = "stratapose.builtin-cues"


def cue_settings(cfg: Mapping[str, Any]) -> CueSettings:
    """The built-in cues' thresholds from ``[cue.*]`` and ``tracker.occlusion_margin``."""
    kw: dict[str, Any] = {"occlusion_margin": float(cfg["tracker"]["occlusion_margin"])}
    for cue, keys in SETTINGS_KEYS.items():
        sub = cfg["cue"].get(cue, {})
        bad = set(sub) - keys
        if bad:
            raise InputError(f"config [cue.{cue}]: unknown keys {sorted(bad)}; expected some of {sorted(keys)}")
        for k, v in sub.items():
            if k != "reading" and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise InputError(f"config [cue.{cue}] {k}: expected a finite number, got {v!r}")
            if k == "reading" and not isinstance(v, str):
                raise InputError(f"config [cue.{cue}] reading: expected \"corrected\" or \"printed\", got {v!r}")
            if k in ("k_black", "k_colour", "k_saturation") and not 0 <= v <= 1:
                raise InputError(f"config [cue.{cue}] {k}: expected a value in [0, 1], got {v!r}")
            if k == "k_hue" and not 0 < v <= 180:
                raise InputError(f"config [cue.{cue}] k_hue: expected degrees in (0, 180], got {v!r}")
            kw["colour_reading" if k == "reading" else k] = v
    try:
        return CueSettings(**kw)
    except InputError as exc:
        raise InputError(f"config [cue.*] {exc}") from None


class _BackendGroup:
    """Every built-in cue of the config, evaluated in one backend call per layer."""

    def __init__(self, context: CueContext) -> None:
        self.names = tuple(n for n in context.cue_names if n in BUILTIN_CUES)
        self.settings = cue_settings(context.config)
        self.backend = backend_for(context.compute, self.settings)
        colour = "colour" in self.names
        inputs = build_scene_inputs(context.rig, context.bodies, list(context.colour_models) if colour else None,
                                    rings=any(c in EDGE_CUES for c in self.names))
        self.backend.set_scene(inputs)
        self._batch: ParticleBatch | None = None
        self._result = None

    def pack(self, images: Sequence[np.ndarray], silhouettes: Sequence[np.ndarray]) -> FrameInputs:
        """The frame packed for the kernels (runs in the engine's background thread)."""
        return pack_frame(self.backend.scene.cameras, silhouettes, images if "colour" in self.names else None,
                          distance="edge-dt" in self.names)

    def prepare_frame(self, data: FrameData) -> None:
        inputs = data.packed[self.names[0]]
        if data.occluder_pack is not None or data.body_maps is not None:
            inputs = dataclasses.replace(inputs, occ=data.occluder_pack, body=data.body_maps)
        self.backend.set_frame(inputs)
        self._batch = None

    def get(self, batch: ParticleBatch, name: str):
        if self._batch is not batch:  # one backend call per layer serves every built-in cue
            self._result = self.backend.evaluate(self.names, batch.part_transforms(), batch.parts)
            self._batch = batch
        sums = self._result[name]
        return (np.ascontiguousarray(np.moveaxis(sums.sum, 1, 2), np.float32),
                np.ascontiguousarray(np.moveaxis(sums.count, 1, 2), np.float32))


class BuiltinCue:
    """One built-in cue; the first of the group in the config packs and uploads the frame."""

    def __init__(self, name: str, group: _BackendGroup) -> None:
        self.name = name
        self.group = group
        self.leader = group.names[0] == name

    @property
    def backend(self):
        """The cue backend shared by the run's built-in cues."""
        return self.group.backend

    def pack(self, images: Sequence[np.ndarray], silhouettes: Sequence[np.ndarray]) -> FrameInputs | None:
        return self.group.pack(images, silhouettes) if self.leader else None

    def prepare_frame(self, data: FrameData) -> None:
        if self.leader:
            self.group.prepare_frame(data)

    def evaluate(self, batch: ParticleBatch):
        return self.group.get(batch, self.name)


def _factory(name: str):
    def make(context: CueContext, settings: dict) -> BuiltinCue:
        group = context.store.get(STORE_KEY)
        if group is None:
            group = context.store[STORE_KEY] = _BackendGroup(context)
        return BuiltinCue(name, group)

    make.__name__ = f"make_{name.replace('-', '_')}"
    return make


@hookimpl
def stratapose_register_cues():
    return [CueRecord(name=n, factory=_factory(n), per_camera=False, description=d) for n, d in BUILTIN_CUES.items()]
