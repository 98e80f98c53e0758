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

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from stratapose.errors import PluginError

if TYPE_CHECKING:  # pragma: no cover
    from stratapose.backends.colour_model import ColourModel
    from stratapose.backends.compute import Compute
    from stratapose.body.layout import BodyLayout
    from stratapose.body.person import Person
    from stratapose.cameras.rig import CameraRig
    from stratapose.plugin.opencl import DeviceFrame
    from stratapose.plugin.protocols import BodyModel
    from stratapose.scene.segmentation.settings import SegmentationSettings


__all__ = ["CueContext", "DynamicsContext", "SegmenterContext", "FrameData", "ParticleBatch", "CueOutput", "check_cue_output"]

@dataclass(frozen=True)
class CueContext:
    """Given to cue factories once per run.

    Attributes
    ----------
    rig : CameraRig
        The cameras, in the order of every per-camera array.
    bodies : tuple of BodyModel
        Each person's body model, in scene order (layout, shapes, surfaces, rings).
    person_ids : tuple of str
    fps : float
    cue_names : tuple of str
        The cues named in the config, in order.
    compute : Compute
        The run's compute context: ``backend`` ("opencl" or "numpy"), ``device`` and, for
        OpenCL, ``cl_context``, ``cl_queue`` (shared by every cue of the run).
    config : mapping
        The run's effective config (read it, do not change it).
    colour_models : tuple of ColourModel or None
        Each person's colour model when the config has a colour cue (else None entries).
    store : dict
        Per-run space the cues of one plugin may share (key it by your plugin's name).
    device : DeviceFrame or None
        On OpenCL: the engine's device buffers of the cameras and of each frame's bit-packed
        silhouettes (:class:`stratapose.plugin.opencl.DeviceFrame`; the silhouettes are
        uploaded the first time a cue reads them in a frame). None on the NumPy backend.
    """

    rig: CameraRig
    bodies: tuple[BodyModel, ...]
    person_ids: tuple[str, ...]
    fps: float
    cue_names: tuple[str, ...]
    compute: Compute
    config: Mapping[str, Any] = field(default_factory=dict)
    colour_models: tuple[ColourModel | None, ...] = ()
    store: dict[str, Any] = field(default_factory=dict, compare=False)
    device: DeviceFrame | None = None

    @property
    def layout(self) -> BodyLayout:
        """The body layout every person shares."""
        return self.bodies[0].layout

    @property
    def persons(self) -> list[Person]:
        """Each person's dimensions (``body.person``), in scene order."""
        return [b.person for b in self.bodies]

    @property
    def cl_context(self) -> object | None:
        """The run's OpenCL context (None on the NumPy backend)."""
        return self.compute.cl_context

    @property
    def cl_queue(self) -> object | None:
        """The run's OpenCL queue (None on the NumPy backend)."""
        return self.compute.cl_queue


@dataclass(frozen=True)
class DynamicsContext:
    """Given to dynamics factories once per run.

    Attributes
    ----------
    fps : float
        The scene's frame rate (noise settings are per frame at 25 fps).
    layout : BodyLayout
        The body model's layout (parameter groups, parts, layers).
    person_ids : tuple of str
    """

    fps: float
    layout: BodyLayout
    person_ids: tuple[str, ...] = ()


@dataclass(frozen=True)
class SegmenterContext:
    """Given to segmenter factories once per run (plugin API 2).

    Attributes
    ----------
    rig : CameraRig
        The cameras, in the order of ``images`` and of the returned masks.
    folder : Path or None
        The scene folder (None for an in-memory source).
    frames : sequence of int
        The scene's frames (e.g. to sample the take for a plate).
    segmentation : SegmentationSettings
        The parsed ``[segmentation]`` table (``method``, ``chroma``, ``background``, ...).
    read : callable
        ``read(frame) -> list of BGR uint8 (h, w, 3)``, one per camera in rig order.
    people : int
        How many people the scene has (labels 1..people).
    """

    rig: CameraRig
    folder: Path | None
    frames: Sequence[int]
    segmentation: SegmentationSettings
    read: Callable[[int], list[np.ndarray]]
    people: int = 1


@dataclass(frozen=True)
class FrameData:
    """One frame's data, given to every cue once per frame.

    Attributes
    ----------
    frame : int
    images : list of (h, w, 3) uint8 BGR, rig order
    silhouettes : list of (h, w) uint8 0/1, rig order
    occluders : list or None
        Per person, per camera (h, w) float32 camera depth of the other people's previous
        estimates (metres, +inf where none), or None when occlusion is off.
    occluder_pack : (people, n_pix) float32 or None
        The same maps packed: per person, every camera's (h, w) map raveled in rig order.
    body_maps : (people, n_pix) uint32 or None
        With ``tracker.self_occlusion``: per person and pixel the nearest own part of the
        previous estimate and its depth (``stratapose.backends.depth``'s word layout).
    packed : dict
        Cue name -> what that cue's ``pack(images, silhouettes)`` returned for this frame
        (run in the engine's background thread while the previous frame is tracked).
    device : DeviceFrame or None
        ``CueContext.device`` holding this frame's silhouettes (OpenCL only).
    """

    frame: int
    images: list[np.ndarray]
    silhouettes: list[np.ndarray]
    occluders: list[list[np.ndarray]] | None = None
    occluder_pack: np.ndarray | None = None
    body_maps: np.ndarray | None = None
    packed: dict[str, Any] = field(default_factory=dict)
    device: DeviceFrame | None = None


class ParticleBatch:
    """One layer's particles of every person.

    Attributes
    ----------
    layer : int
        Index into ``layout.layers``.
    parts : tuple of int
        The layer's part indices (into ``layout.parts``).
    params : (people, N, P) float64
        Read-only.
    transforms : (people, N, S, 12) float32 C-contiguous segment transforms (R row-major
        then t, segment to world), every segment; computed on first access.
    layout : BodyLayout

    :meth:`part_transforms` gives the same layout with only the segments of the layer's parts
    guaranteed (a root layer then needs no limb kinematics); the built-in cues use it.
    """

    def __init__(self, layer: int, parts, params: np.ndarray, transforms: np.ndarray | None = None, *,
                 build=None, build_parts=None, layout: BodyLayout | None = None) -> None:
        if transforms is None and build is None:
            raise PluginError("ParticleBatch: give transforms or a build function")
        self.layer = layer
        self.parts = tuple(int(p) for p in parts)
        self.params = params
        self.layout = layout
        self._transforms = transforms
        self._build = build
        self._build_parts = build_parts
        self._part_transforms = None

    @property
    def part_names(self) -> tuple[str, ...]:
        return tuple(self.layout.parts[p] for p in self.parts) if self.layout is not None else ()

    @property
    def transforms(self) -> np.ndarray:
        if self._transforms is None:
            self._transforms = self._build()
            self._transforms.setflags(write=False)
        return self._transforms

    def part_transforms(self) -> np.ndarray:
        """(people, N, S, 12) float32 with the segments of ``parts`` (others may be zero)."""
        if self._transforms is not None or self._build_parts is None:
            return self.transforms
        if self._part_transforms is None:
            self._part_transforms = self._build_parts()
            self._part_transforms.setflags(write=False)
        return self._part_transforms


@dataclass(frozen=True)
class CueOutput:
    """A cue's checked totals for one layer.

    Attributes
    ----------
    sums, counts : (people, L, N) float64
        Over the cameras that did not abstain.
    abstain : (people, L, N) bool or None
        Where the cue abstained (every camera, for a per-camera cue); None when nowhere.
    """

    sums: np.ndarray
    counts: np.ndarray
    abstain: np.ndarray | None = None


def check_cue_output(name: str, out: Any, batch: ParticleBatch, per_camera: bool, cameras: int) -> CueOutput:
    """Validate a cue's ``(sums, counts)``; returns the totals (people, L, N).

    A negative count (``ABSTAIN``) means no evidence for that element (or camera).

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
    abst = counts < 0
    if np.any(sums[~abst] < 0):
        raise PluginError(f"cue {name!r}: sums must be >= 0 (a negative count abstains)")
    s = sums.astype(np.float64)
    c = counts.astype(np.float64)
    any_abstain = bool(abst.any())
    if any_abstain:
        s = np.where(abst, 0.0, s)
        c = np.where(abst, 0.0, c)
    if per_camera:
        s, c = s.sum(axis=3), c.sum(axis=3)
        if any_abstain:
            abst = abst.all(axis=3)
    ab = np.moveaxis(abst, 1, 2) if any_abstain and abst.any() else None
    return CueOutput(np.moveaxis(s, 1, 2), np.moveaxis(c, 1, 2), ab)
