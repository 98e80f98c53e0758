"""Occluder and body maps of the previous estimates (method notes, Several people).

Per frame, before the cues: per (person, camera) the camera depth of the *other* people's
previous estimates (occluder maps), and with ``tracker.self_occlusion`` per (person,
camera) the person's own nearest part and its depth (body maps), splatted from each body
model's surface grid.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.backends.depth import OccluderBuffer, body_maps, occluders_from_body, splat_spacing

__all__ = ["OcclusionMaps", "OCCLUDER_POINTS", "BODY_MAP_POINTS"]

OCCLUDER_POINTS = 400  # surface points per part splatted into the occluder depth maps
BODY_MAP_POINTS = 1000  # surface points per part splatted into the body maps


class OcclusionMaps:
    """The maps of one run.

    Parameters
    ----------
    rig : CameraRig
    bodies : each person's body model.
    occlusion : occluder maps between people (needs two people or more).
    self_occlusion : body maps (and the occluder maps from them).
    """

    def __init__(self, rig, bodies: Sequence[object], occlusion: bool, self_occlusion: bool) -> None:
        self.rig = rig
        self.bodies = list(bodies)
        self.occlusion = bool(occlusion)
        self.self_occlusion = bool(self_occlusion)
        self._body_cache: dict[int, tuple[list, list, list]] = {}
        self._occluder_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._occ_buffer: OccluderBuffer | None = None

    def prepare(self) -> None:
        """The surface grids of the maps, once (not in the first frame)."""
        for body in self.bodies:
            if self.self_occlusion:
                self._body_surface(body)
            elif self.occlusion:
                self._occluder_surface(body)

    def maps(self, estimates: Sequence[np.ndarray], present: np.ndarray | None = None
             ) -> tuple[list | None, np.ndarray | None, np.ndarray | None]:
        """``(occluders, occluder_pack, body_maps)`` of the previous estimates (P,) per person;
        None where that map is off. ``present`` (people,) bool: a person not present (reported
        absent) has no surface in any map (None: everyone is present)."""
        occ = occ_pack = body = None
        if self.self_occlusion:  # body maps of every person's previous estimate, and from them
            body = self._body_maps(estimates, present)  # the occluder maps
            if self.occlusion:
                occ, occ_pack = occluders_from_body(body, self.rig)
        elif self.occlusion:  # the occluder maps alone: one splat of each whole body (cheaper)
            occ, occ_pack = self._occluders(estimates, present)
        return occ, occ_pack, body

    def _occluders(self, estimates, present=None) -> tuple[list, np.ndarray]:
        """Per person, per camera depth maps of the other people's previous estimates, and
        the same maps packed (people, sum over cameras of h w) float32 (the maps are views of
        it; one persistent buffer, see ``depth.OccluderBuffer``)."""
        pts = []
        for p, (body, est) in enumerate(zip(self.bodies, estimates)):
            if present is not None and not present[p]:
                pts.append(np.zeros((0, 3)))
                continue
            R, t = body.segment_frames(est[None])
            points, g = self._occluder_surface(body)
            pts.append(np.einsum("mij,mj->mi", R[0, g], points) + t[0, g])
        if self._occ_buffer is None:
            self._occ_buffer = OccluderBuffer(self.rig, len(pts))
        return self._occ_buffer.update(pts, spacing=0.03)

    def _occluder_surface(self, body) -> tuple[np.ndarray, np.ndarray]:
        """The body's occluder surface points (M, 3) in segment coordinates and their segment
        indices (M,) int64, all parts concatenated; computed once per body."""
        cache = self._occluder_cache
        if id(body) not in cache:
            surf = body.surface(OCCLUDER_POINTS)
            cache[id(body)] = (np.concatenate([s.points for s in surf]),
                               np.concatenate([s.segment.astype(np.int64) for s in surf]))
        return cache[id(body)]

    def _body_surface(self, body) -> tuple[list, list, list]:
        """Per part: the body-map surface points (M, 3) in segment coordinates, their segment
        indices (M,) and the splat spacing; computed once per body."""
        cache = self._body_cache
        if id(body) not in cache:
            surf = body.surface(BODY_MAP_POINTS)
            cache[id(body)] = ([s.points for s in surf], [s.segment.astype(np.int64) for s in surf],
                               [splat_spacing(s.points) for s in surf])
        return cache[id(body)]

    def _body_maps(self, estimates, present=None) -> np.ndarray:
        """Body maps (people, n_pix) uint32 of every person's previous estimate (depth.body_maps)."""
        parts, spacing = [], []
        for q, (body, est) in enumerate(zip(self.bodies, estimates)):
            R, t = body.segment_frames(est[None])
            pts, segs, sp = self._body_surface(body)
            if present is not None and not present[q]:
                parts.append([np.zeros((0, 3)) for _ in pts])
                spacing.append(sp)
                continue
            parts.append([np.einsum("mij,mj->mi", R[0, g], p) + t[0, g] for p, g in zip(pts, segs)])
            spacing.append(sp)
        return body_maps(self.rig, parts, spacing)
