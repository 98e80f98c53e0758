"""Scene folders: reading and validating them, frame objects, frame sources, silhouettes.

The public names are here; the modules, lowest first: :mod:`~stratapose.scene.frame_objects`,
:mod:`~stratapose.scene.sources` (where each camera's frames are),
:mod:`~stratapose.scene.segmentation` (settings, chroma keyer, silhouettes),
:mod:`~stratapose.scene.model` (the :class:`Scene` value), :mod:`~stratapose.scene.load`
(:func:`load_scene`), :mod:`~stratapose.scene.reader` (decoding frames).
"""

from __future__ import annotations

from stratapose.scene.frame_objects import check_frame_object, joints_array, read_frame_objects
from stratapose.scene.load import load_scene
from stratapose.scene.model import Scene, ScenePerson

__all__ = ["Scene", "ScenePerson", "load_scene", "read_frame_objects", "check_frame_object", "joints_array"]
