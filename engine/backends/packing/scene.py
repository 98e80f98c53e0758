"""Per-scene backend inputs from the body model: cameras, surface grids, colour, contour rings."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.backends.packing.inputs import PointGrid, SceneInputs, pack_rig
from stratapose.backends.packing.rings import ContourRings


def build_scene_inputs(rig, persons: Sequence[object], colour_models: Sequence[object | None] | None = None,
                       points_per_part: int | None = None, rings: bool = True,
                       ring_spacing: float = 0.02) -> SceneInputs:
    """Build the per-scene inputs for every person.

    Parameters
    ----------
    rig
        ``stratapose.cameras.camera.CameraRig``.
    persons
        ``stratapose.body.person.Person`` per person, in scene order.
    colour_models
        Per person a :class:`stratapose.backends.colour_model.ColourModel` (matched to the grid by
        points) or None; None for no colour cue.
    points_per_part
        Overlap/colour grid size (``shapes.surface_grid``; default its default, >= 200).
    rings
        Cut contour rings for the edge cues, one every ``ring_spacing`` along each primitive.
    """
    from stratapose.body import shapes
    from stratapose.body.layout import NUM_SEGMENTS

    grids = [shapes.surface_grid(p, points_per_part) if points_per_part else shapes.surface_grid(p)
             for p in persons]
    hsv = None
    if colour_models is not None and any(m is not None for m in colour_models):
        hsv = [[np.full((len(s.points), 3), np.nan) for s in grid] if model is None else model.on_grid(grid)
               for grid, model in zip(grids, colour_models)]
    ring_set = None
    if rings:
        ring_set = ContourRings.from_persons(persons, ring_spacing)
    return SceneInputs(pack_rig(rig), PointGrid.from_surfaces(grids, hsv, n_segments=NUM_SEGMENTS), ring_set)
