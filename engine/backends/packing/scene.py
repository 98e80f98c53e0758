"""Per-scene backend inputs from the body model: cameras, surface grids, colour, contour rings."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.backends.packing.inputs import PointGrid, SceneInputs, pack_rig
from stratapose.backends.packing.rings import ContourRings


def build_scene_inputs(rig, bodies: Sequence[object], colour_models: Sequence[object | None] | None = None,
                       points_per_part: int | None = None, rings: bool = True,
                       ring_spacing: float = 0.02) -> SceneInputs:
    """Build the per-scene inputs for every person.

    Parameters
    ----------
    rig
        ``stratapose.cameras.rig.CameraRig``.
    bodies
        Each person's body model (``BodyModel``: ``surface``, ``rings``), in scene order.
    colour_models
        Per person a :class:`stratapose.backends.colour_model.ColourModel` (matched to the grid
        by points) or None; None for no colour cue.
    points_per_part
        Overlap/colour grid size (default the body model's, >= 200).
    rings
        Cut contour rings for the edge cues, one every ``ring_spacing`` along each primitive.
    """
    grids = [body.surface(points_per_part) for body in bodies]
    hsv = None
    if colour_models is not None and any(m is not None for m in colour_models):
        hsv = [[np.full((len(s.points), 3), np.nan) for s in grid] if model is None else model.on_grid(grid)
               for grid, model in zip(grids, colour_models)]
    ring_set = None
    if rings:
        ring_set = ContourRings.from_bodies(bodies, ring_spacing)
    return SceneInputs(pack_rig(rig), PointGrid.from_surfaces(grids, hsv, n_segments=bodies[0].layout.n_segments), ring_set)
