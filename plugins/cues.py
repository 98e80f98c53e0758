"""The built-in cues (``overlap``, ``edge``, ``edge-dt``, ``colour``), a built-in plugin.

All built-in cues named in a config are evaluated together by the engine's cue
backend (OpenCL kernels or the NumPy reference) in one call per layer, so that
fused kernels share their gathers; each cue object returns its own slice. Their
settings come from ``[cue.<name>]`` (see :class:`~stratapose.backends.settings.CueSettings`).
"""

from __future__ import annotations

import weakref

import numpy as np

from stratapose.plugin.context import CueContext, FrameData, ParticleBatch
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import CueRecord

BUILTIN_CUES = {
    "overlap": "fraction of surface points outside the silhouette in some camera",
    "edge": "multi-view line search from contour points to the visual hull's surface (the paper's)",
    "edge-dt": "distance from contour points to the silhouette boundary by distance transform",
    "colour": "fraction of camera-facing points whose HSV class differs from the colour model",
}


class _BackendGroup:
    """Evaluates every built-in cue of the config in one backend call per layer."""

    def __init__(self, context: CueContext) -> None:
        self.backend = context.backend
        self.names = tuple(n for n in context.cue_names if n in BUILTIN_CUES)
        self._batch: ParticleBatch | None = None
        self._result = None

    def prepare_frame(self, data: FrameData) -> None:
        self.backend.set_frame(data.inputs)
        self._batch = None

    def get(self, batch: ParticleBatch, name: str):
        if self._batch is not batch:  # one backend call per layer serves every built-in cue
            self._result = self.backend.evaluate(self.names, batch.part_transforms(), batch.parts)
            self._batch = batch
        sums = self._result[name]
        return (np.ascontiguousarray(np.moveaxis(sums.sum, 1, 2), np.float32),
                np.ascontiguousarray(np.moveaxis(sums.count, 1, 2), np.float32))


class BuiltinCue:
    """One built-in cue; the first of the group in the config drives the backend."""

    def __init__(self, name: str, group: _BackendGroup) -> None:
        self.name = name
        self.group = group
        self.leader = group.names[0] == name

    def prepare_frame(self, data: FrameData) -> None:
        if self.leader:
            self.group.prepare_frame(data)

    def evaluate(self, batch: ParticleBatch):
        return self.group.get(batch, self.name)


#: One group per engine backend (i.e. per run), shared by that run's built-in cues; a context on
#: the same backend with other built-in cue names (``stratapose bench kernels --cue``) makes a new one.
_GROUPS: "weakref.WeakKeyDictionary[object, _BackendGroup]" = weakref.WeakKeyDictionary()


def _factory(name: str):
    def make(context: CueContext, settings: dict) -> BuiltinCue:
        group = _GROUPS.get(context.backend)
        names = tuple(n for n in context.cue_names if n in BUILTIN_CUES)
        if group is None or group.names != names:  # a context with other cues gets its own group
            group = _GROUPS[context.backend] = _BackendGroup(context)
        return BuiltinCue(name, group)

    make.__name__ = f"make_{name.replace('-', '_')}"
    return make


@hookimpl
def stratapose_register_cues():
    return [CueRecord(name=n, factory=_factory(n), per_camera=False, description=d) for n, d in BUILTIN_CUES.items()]
