"""The scene value: :class:`Scene` (a validated scene folder) and its :class:`ScenePerson` entries.

Reading and validating a folder into a :class:`Scene` is :func:`stratapose.scene.load.load_scene`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.body.person import Person
from stratapose.cameras.rig import CameraRig
from stratapose.scene.frame_objects import joints_array, read_frame_objects
from stratapose.scene.segmentation.settings import SegmentationSettings
from stratapose.errors import InputError
from stratapose.scene.sources import CameraSource, frame_ranges

__all__ = ["Scene", "ScenePerson"]


@dataclass(frozen=True)
class ScenePerson:
    """One ``[[people]]`` entry: ``id``, the model file and the loaded ``Person``."""

    id: str
    model_path: Path
    person: Person


@dataclass(frozen=True)
class Scene:
    """A validated scene folder.

    Attributes
    ----------
    folder : the scene folder.
    config : the parsed ``scene.toml``.
    name, fps, up, size_policy : from ``scene.toml``.
    rig : the ``CameraRig``, selected and ordered by ``cameras``.
    people : the people in ``[[people]]`` order.
    frames : the scene's frame numbers: a ``range`` when contiguous, else a sorted tuple
        (commands that track need contiguous frames).
    sources : camera name -> :class:`~stratapose.scene.sources.CameraSource`, in rig order
        (with its ``[sync]`` offset).
    segmentation : the ``[segmentation]`` settings.
    init : the ``init.json`` frame object, None when the scene has none yet.
    groundtruth_path : ``groundtruth.jsonl`` when present.
    padded_cameras : cameras whose first image is smaller than the calibration (policy ``pad``).
    mask_sources : camera name -> mask source from ``[masks]``; empty when masks, if any, are
        ``masks/<camera>/<frame:06d>.png``.
    """

    folder: Path
    config: Mapping[str, Any]
    name: str
    fps: float
    up: str
    rig: CameraRig
    people: tuple[ScenePerson, ...]
    frames: range | tuple[int, ...]
    sources: Mapping[str, CameraSource]
    segmentation: SegmentationSettings
    size_policy: str
    init: dict | None
    groundtruth_path: Path | None = None
    padded_cameras: tuple[str, ...] = field(default=())
    mask_sources: Mapping[str, CameraSource] = field(default_factory=dict)

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(self.rig.names)

    @property
    def person_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.people)

    @property
    def init_frame(self) -> int:
        """``init.json``'s frame; the first frame when there is no ``init.json``."""
        if self.init is None:
            return int(self.frames[0])
        return int(self.init["frame"])

    @property
    def contiguous(self) -> bool:
        """True when the frames have no gap."""
        return isinstance(self.frames, range) or self.frames[-1] - self.frames[0] + 1 == len(self.frames)

    def person(self, person_id: str) -> Person:
        """The ``Person`` of ``person_id``."""
        for p in self.people:
            if p.id == person_id:
                return p.person
        raise KeyError(person_id)

    def init_joints(self) -> np.ndarray:
        """(P, 15, 3) float64: the init joints of every person, in ``[[people]]`` order."""
        if self.init is None:
            raise InputError(f"{self.folder / 'init.json'}: missing: the scene has no start pose")
        return np.stack([joints_array(self.init, p.id) for p in self.people])

    def groundtruth(self) -> list[dict]:
        """The ``groundtruth.jsonl`` frame objects (empty when the file is absent)."""
        if self.groundtruth_path is None:
            return []
        return read_frame_objects(self.groundtruth_path, self.person_ids)

    def describe(self) -> str:
        """A short summary: cameras, frames, people, segmentation method."""
        return (f"scene {self.name!r} ({self.folder}): {len(self.rig)} cameras "
                f"({', '.join(self.rig.names)}), frames {frame_ranges(self.frames)} "
                f"({len(self.frames)}), {len(self.people)} people ({', '.join(self.person_ids)}), "
                f"segmentation {self.segmentation.method}, "
                + (f"init frame {self.init_frame}" if self.init is not None else "no init.json"))
