"""The cue backend interface (selection: :func:`stratapose.backends.factory.make_backend`).

Usage (both backends)::

    backend = make_backend("auto", CueSettings())        # or "opencl" / "numpy"
    backend.set_scene(SceneInputs(pack_rig(rig), PointGrid.from_surfaces(...),
                                  ContourRings.from_persons(...)))    # once per scene
    backend.set_frame(pack_frame(scene.cameras, silhouettes, images, distance=True,
                                 occluders=maps))                      # once per frame
    sums = backend.evaluate(["overlap", "edge-dt", "colour"], transforms, parts=(0,))
    costs = {cue: part_costs(s) for cue, s in sums.items()}            # (people, L, P)

``transforms`` is (people, P, S, 12) float32 (R row-major then t per segment, as
``kinematics.packed_transforms`` gives per person), C-contiguous, with S = ``scene.n_segments``;
``parts`` a layer of part indices 0..``scene.n_parts`` - 1, e.g. ``(0,)`` for the torso and
``(1, 2, 3, 4)`` for the limbs of today's body model. The backends take the body layout from
the scene inputs only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.backends.checks import check_array
from stratapose.backends.costs import CueSums
from stratapose.backends.packing.frame import FrameInputs
from stratapose.backends.packing.inputs import SceneInputs
from stratapose.backends.packing.rings import N_COEFFS
from stratapose.backends.settings import CueSettings, check_cues
from stratapose.errors import InputError


class CueBackend:
    """Common validation; subclasses implement ``_upload_scene``, ``_upload_frame`` and
    ``_evaluate``."""

    name = "base"

    def __init__(self, settings: CueSettings | None = None) -> None:
        self.settings = settings or CueSettings()
        self.scene: SceneInputs | None = None
        self.frame: FrameInputs | None = None

    # -- inputs ---------------------------------------------------------------------------
    def set_scene(self, scene: SceneInputs) -> None:
        """Take the per-scene inputs (cameras, point grids, colour model, rings) and upload them."""
        if not isinstance(scene, SceneInputs):
            raise InputError(f"set_scene: expected SceneInputs, got {type(scene).__name__}")
        if scene.rings is not None:
            r = scene.rings
            check_array("rings.coeffs", r.coeffs, np.float32, (N_COEFFS, r.n_rings))
            check_array("rings.seg", r.seg, np.int32, (r.n_rings,))
            check_array("rings.part_start", r.part_start, np.int32, (scene.n_parts * scene.n_people + 1,))
        self.scene = scene
        self.frame = None
        self._upload_scene()

    def set_frame(self, frame: FrameInputs) -> None:
        """Take one frame's packed images and maps and upload them."""
        if self.scene is None:
            raise InputError("set_frame: call set_scene first")
        cams = self.scene.cameras
        check_array("frame.bits", frame.bits, np.uint32, (cams.n_words,))
        if frame.pix is not None:
            check_array("frame.pix", frame.pix, np.uint32, (cams.n_pix,))
        if frame.dist is not None:
            check_array("frame.dist", frame.dist, np.float32, (cams.n_pix,))
        if frame.occ is not None:
            check_array("frame.occ", frame.occ, np.float32, (self.scene.n_people, cams.n_pix))
        if frame.body is not None:
            check_array("frame.body", frame.body, np.uint32, (self.scene.n_people, cams.n_pix))
        self.frame = frame
        self._upload_frame()

    # -- evaluation -----------------------------------------------------------------------
    def evaluate(self, cues: Sequence[str], transforms: np.ndarray, parts: Sequence[int],
                 settings: CueSettings | None = None) -> dict[str, CueSums]:
        """Evaluate cues for every (person, part of the layer, particle).

        Parameters
        ----------
        cues
            Names from ``settings.CUES``.
        transforms : (people, P, S, 12) float32
            Per-particle segment transforms of every person (S = ``scene.n_segments``).
        parts
            Part indices of the layer, 0..``scene.n_parts`` - 1.
        settings
            Overrides the backend's settings for this call.

        Returns
        -------
        dict
            cue -> :class:`CueSums` with ``sum``, ``count`` of shape (people, len(parts), P).
        """
        if self.scene is None or self.frame is None:
            raise InputError("evaluate: call set_scene and set_frame first")
        cues = check_cues(cues)
        people = self.scene.n_people
        n_parts = self.scene.n_parts
        check_array("transforms", transforms, np.float32, (people, None, self.scene.n_segments, 12))
        if transforms.shape[1] < 1:
            raise InputError("transforms: expected at least one particle, got 0")
        parts = tuple(int(p) for p in parts)
        if not parts or len(set(parts)) != len(parts) or not all(0 <= p < n_parts for p in parts):
            raise InputError(f"parts: expected distinct part indices 0..{n_parts - 1}, got {list(parts)}")
        if "colour" in cues:
            if not self.scene.grid.has_colour:
                raise InputError("colour cue: the scene inputs have no colour model")
            if self.frame.pix is None:
                raise InputError("colour cue: the frame was packed without images")
        if ("edge" in cues or "edge-dt" in cues) and self.scene.rings is None:
            raise InputError("edge cues: the scene inputs have no contour rings")
        if "edge-dt" in cues and self.frame.dist is None:
            raise InputError("edge-dt cue: the frame was packed without boundary distances (pack_frame(..., "
                             "distance=True))")
        return self._evaluate(cues, transforms, parts, settings or self.settings)

    def _upload_scene(self) -> None:
        raise NotImplementedError

    def _upload_frame(self) -> None:
        raise NotImplementedError

    def _evaluate(self, cues, transforms, parts, settings) -> dict[str, CueSums]:
        raise NotImplementedError
