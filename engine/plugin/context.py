"""What a cue (built-in or third-party) receives and returns.

A cue is a Python object made once per run by its record's factory,
``factory(context: CueContext, settings: dict) -> cue``, with two methods:

``prepare_frame(data: FrameData) -> None``
    Once per frame, before any layer: the frame's images, silhouettes, cameras
    and per-frame maps.
``evaluate(batch: ParticleBatch) -> (sums, counts)``
    Once per layer (never per particle): float32 arrays shaped
    (people, particles, parts) — or (people, particles, parts, cameras) when
    the record says ``per_camera=True`` — where ``parts`` are the layer's parts
    (``batch.parts``). The engine forms the cost of a part as total sum / total
    count (over cameras), 1 where the count is 0, so a cost per sample lies in
    [0, 1].

A cue may run its own OpenCL kernel on the engine's context and queue
(``context.cl_context``, ``context.cl_queue``; None on the NumPy backend) or
use NumPy. See ``docs/plugins.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stratapose.errors import PluginError


__all__ = ["CueContext", "FrameData", "ParticleBatch", "check_cue_output"]

@dataclass(frozen=True)
class CueContext:
    """Given to cue factories once per run.

    Attributes
    ----------
    rig : stratapose.cameras.camera.CameraRig
    persons : list of stratapose.body.person.Person, in scene order
    person_ids : list of str
    fps : float
    backend : the engine's cue backend (built-in cues evaluate through it)
    cl_context, cl_queue : pyopencl objects, or None on the NumPy backend
    cue_names : the cues named in the config, in order
    """

    rig: Any
    persons: list
    person_ids: list
    fps: float
    backend: Any
    cl_context: Any
    cl_queue: Any
    cue_names: tuple


@dataclass(frozen=True)
class FrameData:
    """One frame's data, given to every cue once per frame.

    Attributes
    ----------
    frame : int
    images : list of (h, w, 3) uint8 BGR, rig order
    silhouettes : list of (h, w) uint8 0/1, rig order
    inputs : the packed per-frame inputs of the built-in backend (FrameInputs)
    occluders : per person, per camera (h, w) float32 depth of the other people, or None
    """

    frame: int
    images: list
    silhouettes: list
    inputs: Any
    occluders: Any = None


class ParticleBatch:
    """One layer's particles of every person.

    Attributes
    ----------
    layer : "A" (torso) or "B" (limbs)
    parts : tuple of part indices (0 torso, 1..4 l_arm r_arm l_leg r_leg)
    params : (people, N, 22) float64
    transforms : (people, N, 13, 12) float32 C-contiguous segment transforms
        (R row-major then t, segment to world), every segment; computed on first access
        when the batch was made with a ``build`` function.

    :meth:`part_transforms` gives the same layout with only the segments of the layer's parts
    guaranteed (the torso layer then needs no limb kinematics); the built-in cues use it.
    """

    def __init__(self, layer: str, parts, params: np.ndarray, transforms: np.ndarray | None = None, *,
                 build=None, build_parts=None) -> None:
        if transforms is None and build is None:
            raise PluginError("ParticleBatch: give transforms or a build function")
        self.layer = layer
        self.parts = tuple(parts)
        self.params = params
        self._transforms = transforms
        self._build = build
        self._build_parts = build_parts
        self._part_transforms = None

    @property
    def transforms(self) -> np.ndarray:
        if self._transforms is None:
            self._transforms = self._build()
        return self._transforms

    def part_transforms(self) -> np.ndarray:
        """(people, N, 13, 12) float32 with the segments of ``parts`` (others may be zero)."""
        if self._transforms is not None or self._build_parts is None:
            return self.transforms
        if self._part_transforms is None:
            self._part_transforms = self._build_parts()
        return self._part_transforms


def check_cue_output(name: str, out: Any, batch: ParticleBatch, per_camera: bool, cameras: int):
    """Validate a cue's ``(sums, counts)``; returns them as float64 totals (people, L, N).

    Raises
    ------
    PluginError
        Naming the cue, the expected and the actual shape or dtype.
    """
    people, n = batch.params.shape[:2]
    L = len(batch.parts)
    want = (people, n, L, cameras) if per_camera else (people, n, L)
    try:
        sums, counts = out
    except (TypeError, ValueError):
        raise PluginError(f"cue {name!r}: evaluate must return (sums, counts), got {type(out).__name__}") from None
    for label, a in (("sums", sums), ("counts", counts)):
        if not isinstance(a, np.ndarray) or a.dtype != np.float32 or a.shape != want:
            got = f"{a.dtype} {a.shape}" if isinstance(a, np.ndarray) else type(a).__name__
            raise PluginError(f"cue {name!r}: {label} must be float32 {want}, got {got}")
        if not np.all(np.isfinite(a)):
            raise PluginError(f"cue {name!r}: {label} has non-finite values")
    if np.any(counts < 0) or np.any(sums < 0):
        raise PluginError(f"cue {name!r}: sums and counts must be >= 0")
    s = sums.astype(np.float64)
    c = counts.astype(np.float64)
    if per_camera:
        s, c = s.sum(axis=3), c.sum(axis=3)
    return np.moveaxis(s, 1, 2), np.moveaxis(c, 1, 2)
