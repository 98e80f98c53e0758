"""Per-scene backend inputs from the body model: cameras, surface grids, colour, contour rings."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.backends.inputs import PointGrid, SceneInputs, pack_rig
from stratapose.backends.rings import ContourRings

#: Points per part of the dense grids the contour rings are cut from.
RING_GRID_POINTS = 4000


def build_scene_inputs(rig, persons: Sequence[object], colour_models: Sequence[object | None] | None = None,
                       points_per_part: int | None = None, rings: bool = True,
                       ring_spacing: float = 0.02, ring_samples: int = 16,
                       ring_grid_points: int = RING_GRID_POINTS) -> SceneInputs:
    """Build the per-scene inputs for every person.

    Parameters
    ----------
    rig
        ``stratapose.camera.CameraRig``.
    persons
        ``stratapose.person.Person`` per person, in scene order.
    colour_models
        Per person a :class:`stratapose.colour_model.ColourModel` (matched to the grid by
        points) or None; None for no colour cue.
    points_per_part
        Overlap/colour grid size (``shapes.surface_grid``; default its default, >= 200).
    rings
        Cut contour rings for the edge cues (from dense grids of ``ring_grid_points``).
    """
    from stratapose import shapes

    grids = [shapes.surface_grid(p, points_per_part) if points_per_part else shapes.surface_grid(p)
             for p in persons]
    hsv = None
    if colour_models is not None and any(m is not None for m in colour_models):
        hsv = [[np.full((len(s.points), 3), np.nan) for s in grid] if model is None else model.on_grid(grid)
               for grid, model in zip(grids, colour_models)]
    ring_set = None
    if rings:
        dense = [shapes.surface_grid(p, ring_grid_points) for p in persons]
        ring_set = ContourRings.from_surfaces(dense, ring_spacing, ring_samples)
    return SceneInputs(pack_rig(rig), PointGrid.from_surfaces(grids, hsv), ring_set)
