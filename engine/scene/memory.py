"""Frame sources other than a scene folder: the :class:`FrameSource` protocol and
:class:`MemorySource`, frames given in memory (a live feed, a custom reader, a test).

A frame source gives the tracker what a scene folder gives: a camera rig, the people (each a
``Person`` or a ready body model), an init pose (a frame object), the frame numbers, and per
frame the colour images of every camera and, optionally, masks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from stratapose.body.person import Person
from stratapose.cameras.rig import CameraRig
from stratapose.errors import InputError
from stratapose.scene.frame_objects import check_frame_object, joints_array
from stratapose.scene.segmentation.settings import SegmentationSettings

__all__ = ["FrameSource", "SourcePerson", "MemorySource"]

#: ``frame -> list of per-camera arrays`` or a mapping frame -> list.
Frames = Callable[[int], Sequence[np.ndarray]] | Mapping[int, Sequence[np.ndarray]]


@runtime_checkable
class FrameSource(Protocol):
    """What the tracker reads from (a :class:`~stratapose.scene.model.Scene` is one too)."""

    rig: CameraRig
    people: Sequence[Any]  # each with .id (str) and .person (Person or a BodyModel)
    fps: float
    frames: range
    init: dict
    segmentation: SegmentationSettings

    @property
    def init_frame(self) -> int: ...

    def init_joints(self) -> np.ndarray: ...

    def read(self, frame: int) -> list[np.ndarray]:
        """BGR uint8 (h, w, 3) images, one per camera in rig order."""
        ...

    def read_masks(self, frame: int) -> list[np.ndarray]:
        """uint8 (h, w) masks per camera: 0 background, 1..P people, other non-zero a person."""
        ...


@dataclass(frozen=True)
class SourcePerson:
    """One person of a frame source: an id and a ``Person`` (or a body model)."""

    id: str
    person: Any


@dataclass
class MemorySource:
    """Frames given in memory.

    Parameters
    ----------
    rig : CameraRig
        The cameras (images must have their calibration sizes).
    people : sequence of (id, Person, person-file path or body model)
        In the order of the init pose's people and of mask labels.
    init : dict
        A frame object with all 15 joints of every person; its ``frame`` is the first
        tracked frame.
    images : callable or mapping
        ``images(frame)`` or ``images[frame]``: BGR uint8 (h, w, 3) per camera, rig order.
    masks : callable, mapping or None
        Likewise uint8 (h, w) masks per camera; when given, silhouettes are the masks
        (``method = "masks"``), otherwise the colour images are chroma keyed.
    fps : float
    frames : range or None
        The frame numbers available; default from ``init["frame"]`` on without end (the
        caller then says which frames to track).
    segmentation : SegmentationSettings or None
        Chroma settings when there are no masks (default: estimated from the first frame).
    """

    rig: CameraRig
    people: Sequence[Any]
    init: dict
    images: Frames
    masks: Frames | None = None
    fps: float = 25.0
    frames: range | None = None
    segmentation: SegmentationSettings | None = None
    folder: None = field(default=None, init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.rig, CameraRig):
            raise InputError(f"MemorySource: rig must be a CameraRig, got {type(self.rig).__name__}")
        people = []
        for i, item in enumerate(self.people):
            try:
                pid, person = (item.id, item.person) if isinstance(item, SourcePerson) else item
            except (TypeError, ValueError):
                raise InputError(f"MemorySource: people[{i}] must be (id, Person or body model), got {item!r}") from None
            if not isinstance(pid, str) or not pid:
                raise InputError(f"MemorySource: people[{i}]: the id must be a non-empty string, got {pid!r}")
            if isinstance(person, (str, Path)):  # a person file
                person = Person.load(person)
            if not isinstance(person, Person) and not hasattr(person, "layout"):
                raise InputError(f"MemorySource: person {pid!r}: expected a Person or a body model, got "
                                 f"{type(person).__name__}")
            people.append(SourcePerson(pid, person))
        if not people:
            raise InputError("MemorySource: no people")
        if len({p.id for p in people}) != len(people):
            raise InputError(f"MemorySource: person ids must be distinct, got {[p.id for p in people]}")
        self.people = tuple(people)
        problems = check_frame_object(self.init, "MemorySource init", [p.id for p in people], complete=True)
        if problems:
            raise InputError("\n".join(problems))
        if not (isinstance(self.fps, (int, float)) and np.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"MemorySource: fps must be a number > 0, got {self.fps!r}")
        if self.frames is None:
            self.frames = range(self.init_frame, 2**62)
        if self.init_frame not in self.frames:
            raise InputError(f"MemorySource: the init frame {self.init_frame} is not in frames {self.frames}")
        if self.segmentation is None:
            self.segmentation = SegmentationSettings(method="masks" if self.masks is not None else "chroma")

    @property
    def init_frame(self) -> int:
        return int(self.init["frame"])

    @property
    def person_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.people)

    def init_joints(self) -> np.ndarray:
        """(P, 15, 3) float64: the init joints of every person."""
        return np.stack([joints_array(self.init, p.id) for p in self.people])

    def _get(self, table: Frames, frame: int, what: str, channels: int | None) -> list[np.ndarray]:
        try:
            got = table(frame) if callable(table) else table[frame]
        except KeyError:
            raise InputError(f"MemorySource: no {what} for frame {frame}") from None
        got = list(got)
        if len(got) != len(self.rig):
            raise InputError(f"MemorySource: frame {frame}: {len(got)} {what} for {len(self.rig)} cameras")
        out = []
        for cam, a in zip(self.rig, got):
            a = np.asarray(a)
            w, h = cam.size
            want = (h, w, channels) if channels else (h, w)
            if a.dtype != np.uint8 or a.shape != want:
                raise InputError(f"MemorySource: frame {frame}, camera {cam.name}: {what} must be uint8 {want}, "
                                 f"got {a.dtype} {a.shape}")
            out.append(np.ascontiguousarray(a))
        return out

    def read(self, frame: int) -> list[np.ndarray]:
        return self._get(self.images, frame, "images", 3)

    def read_masks(self, frame: int) -> list[np.ndarray]:
        if self.masks is None:
            raise InputError("MemorySource: no masks were given (segmentation method 'masks')")
        return self._get(self.masks, frame, "masks", None)
