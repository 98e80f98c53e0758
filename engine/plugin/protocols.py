"""What a plugin implements: typed protocols for body models, dynamics models, cues and segmenters.

A record's factory returns an object that follows one of these protocols (checked with
``isinstance`` against the runtime-checkable protocol when the object is made, then by the
shape checks of every call). Shapes: N particles, P parameters, S segments, J joints (the
model's ``layout``), L the parts of one sampling layer.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from stratapose.body.layout import BodyLayout
    from stratapose.body.person import Person
    from stratapose.body.surface import PartSurface
    from stratapose.plugin.context import FrameData, ParticleBatch

__all__ = ["BodyModel", "Dynamics", "Cue", "Segmenter", "Initialiser", "StateSpec", "ABSTAIN"]

#: The count a cue returns for a (person, particle, part) -- or, for a per-camera cue, a
#: camera of it -- on which it has no evidence: the part's fitness then comes from the other
#: cues; when every cue abstains on a part for every particle, the part follows its dynamics
#: alone and is flagged lost. Any negative count reads as an abstention.
ABSTAIN = -1.0


@dataclass(frozen=True)
class StateSpec:
    """One per-particle state variable of a dynamics model.

    Attributes
    ----------
    name : str
        Key in the state mapping (unique within the model).
    part : str
        The body part it belongs to: it is resampled and recombined with that part's
        particles.
    shape : tuple of int
        Per particle; the array is (N, *shape) float64, zero at the first frame.
    """

    name: str
    part: str
    shape: tuple[int, ...] = ()


@runtime_checkable
class BodyModel(Protocol):
    """A body model of one person (made by ``BodyModelRecord.factory(person, settings)``).

    The model owns the layout: the parameter vector, parts, sampling layers, segments,
    shapes and joints. Everything else in the engine takes them from here.
    """

    #: The registered name (e.g. ``"paper-22"``).
    name: str
    #: The static structure (:class:`stratapose.body.layout.BodyLayout`).
    layout: BodyLayout
    #: The performer's dimensions.
    person: Person

    def joints(self, params: np.ndarray) -> np.ndarray:
        """World joints (..., J, 3) of parameters (..., P); the first 15 are the conventions'."""
        ...

    def params_from_joints(self, joints: np.ndarray) -> np.ndarray:
        """Parameters (..., P) fitted to world joints (..., 15, 3) (the start pose), valid for
        :meth:`constrain`."""
        ...

    def constrain(self, params: np.ndarray, layer: int | None) -> np.ndarray:
        """Parameters (N, P) after the dynamics moved layer ``layer``'s parts, made valid
        (e.g. hand targets clamped into reach); ``layer=None``: every part (the estimate, a
        weighted mean, goes through this). May return its argument unchanged."""
        ...

    def segment_frames(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment frames ``(R (N, S, 3, 3), t (N, S, 3))`` of parameters (N, P): a point p in
        segment coordinates is at ``R p + t`` in the world."""
        ...

    def transforms(self, params: np.ndarray, layer: int | None = None) -> np.ndarray:
        """Packed float32 transforms (N, S, 12), C-contiguous (R row-major, then t). With
        ``layer``, only the segments of that layer's parts need be filled (others may be
        zero), so a root layer needs no limb kinematics."""
        ...

    def segment_frames_from_joints(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment frames ``(R (N, S, 3, 3), t (N, S, 3))`` that put the shapes on measured
        joints (N, J or 15, 3) (the synthetic studio renders truth this way)."""
        ...

    def shapes(self) -> list[list[object]]:
        """Per segment, its primitives (``stratapose.body.primitives`` Frustum, EllipticCylinder,
        Ellipsoid) in the segment frame."""
        ...

    def surface(self, points_per_part: int | None = None) -> list[PartSurface]:
        """Per part, the outer-surface sample points, normals and segment indices (segment
        coordinates); deterministic."""
        ...

    def rings(self, spacing: float = 0.02) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per part, contour rings ``(coeffs (R, 21), segment (R,))`` of the edge cues
        (see ``stratapose.backends.packing.rings``)."""
        ...


@runtime_checkable
class Dynamics(Protocol):
    """A dynamics model (made once per run by ``DynamicsRecord.factory(settings, context)``).

    The driver calls, for each layer in the body model's order and each person::

        proposal = dynamics.propagate(layer, params, state, rng, scale)
        proposal = body.constrain(proposal, layer)
        new_state = dynamics.update_state(layer, params, proposal, state)

    and checks every output's shape and finiteness (a wrong one is a ``PluginError``).

    Optional: ``perturb(layer, params, rng, scale) -> (N, P)``, the layer's parts moved by
    the noise of one frame alone (no drift, no state read or written), for the adaptive
    budget's passes (``[budget] passes``, :mod:`stratapose.tracking.budget`). A model without
    it runs as before; a config that turns the budget on with it is refused.
    """

    name: str

    def state_spec(self) -> Sequence[StateSpec]:
        """The per-particle state this model keeps (may be empty)."""
        ...

    def propagate(self, layer: int, params: np.ndarray, state: Mapping[str, np.ndarray],
                  rng: np.random.Generator, scale: np.ndarray) -> np.ndarray:
        """New parameters (N, P): the layer's parts moved, every other parameter unchanged.

        Parameters
        ----------
        layer : index into ``body.layout.layers``.
        params : (N, P) float64; do not modify.
        state : key -> (N, *shape) arrays of :meth:`state_spec`; do not modify.
        rng : the run's generator (the only randomness allowed).
        scale : (N, L) float64 noise multipliers, per particle and part of the layer (the
            tracker widens a lost part's noise).
        """
        ...

    def update_state(self, layer: int, before: np.ndarray, after: np.ndarray,
                     state: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The new values of the state owned by the layer's parts (key -> (N, *shape)), from
        the parameters before (N, P) and after (N, P) this layer's propagation."""
        ...


@runtime_checkable
class Cue(Protocol):
    """An image cue (made once per run by ``CueRecord.factory(context, settings)``).

    Optionally a cue also has ``pack(images, silhouettes) -> object``: called once per frame
    in the engine's background thread (while the previous frame is tracked), its result
    reaches :meth:`prepare_frame` as ``data.packed[<cue name>]`` (the built-in cues pack their
    kernels' inputs this way).
    """

    def prepare_frame(self, data: FrameData) -> None:
        """Once per frame, before any layer."""
        ...

    def evaluate(self, batch: ParticleBatch) -> tuple[np.ndarray, np.ndarray]:
        """``(sums, counts)`` float32 (people, N, L) -- or (people, N, L, cameras) for a
        per-camera record -- once per layer; cost = total sum / total count per part; a
        count of :data:`ABSTAIN` means no evidence."""
        ...


@runtime_checkable
class Segmenter(Protocol):
    """A segmenter (made once per run by ``SegmenterRecord.factory(context, settings)``, with
    :class:`stratapose.plugin.context.SegmenterContext` and the ``[segmentation.<name>]``
    table as a dict; plugin API 2).

    Optionally a segmenter also has ``labels(frame, images) -> list of (h, w) uint8``: 0
    background, 1..P the people in ``[[people]]`` order, 255 a person without a label; without
    it the labels are the silhouettes x 255. The garbage mattes are applied to what either
    returns.
    """

    def segment(self, frame: int, images: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Silhouettes, one (h, w) uint8 0/1 per camera in rig order, of ``images`` (BGR uint8
        (h, w, 3) per camera in rig order) at scene frame ``frame``; called once per frame, in
        frame order within a run."""
        ...


@runtime_checkable
class Initialiser(Protocol):
    """A start-pose initialiser (made by ``InitialiserRecord.factory(settings)``)."""

    def find(self, scene, config: dict, *, frame: int | None = None, seed: int = 0, backend: str = "auto",
             device: str | None = None, threads: int | None = None):
        """The start pose of every person of ``scene`` at ``frame`` (default its first): an
        object with ``frame_object`` (all 15 joints of every person), ``matched`` (person id
        -> where it was found, or anything with ``centre`` and ``height``), ``blobs`` (what
        was found) and ``confidence`` (person id -> part -> float). It must not read the
        scene's init.json or groundtruth.jsonl."""
        ...
