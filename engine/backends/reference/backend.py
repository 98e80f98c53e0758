"""The NumPy reference backend: the cue kernels' twins in vectorised float32 NumPy.

Same inputs (the packed arrays of :mod:`stratapose.backends.packing.inputs` and
:mod:`stratapose.backends.packing.frame`), same order of float32 operations, so overlap and colour
sums and counts equal the kernels' exactly, and edge values per contour point too (the edge
sums may differ in the last bits: the reference totals per particle in float64).
Vectorised over particles and points; Python loops only over people, layer parts, cameras
and (edge search) steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.backends.reference import ops
from stratapose.backends.base import CueBackend
from stratapose.backends.costs import CueSums
from stratapose.backends.reference.edge import edge_part
from stratapose.backends.settings import CueSettings

F = np.float32


class NumpyBackend(CueBackend):
    """Cue evaluation in NumPy (``--backend numpy``); see :class:`CueBackend`."""

    name = "numpy"

    def __init__(self, settings: CueSettings | None = None) -> None:
        super().__init__(settings)
        self.device = "numpy"

    def _upload_scene(self) -> None:  # nothing to upload
        pass

    def _upload_frame(self) -> None:
        pass

    # -- overlap and colour ---------------------------------------------------------------
    def _posed(self, transforms: np.ndarray, person: int, part: int):
        g = self.scene.grid
        k = g.n_parts * person + part
        s, e = int(g.part_start[k]), int(g.part_start[k + 1])
        idx = s + np.nonzero(g.valid[s:e] > 0)[0]  # the padding of the 16-point blocks is not a point
        T = transforms[person][:, g.seg[idx], :]  # (P, M, 12)
        px, py, pz, nx, ny, nz = (g.grid[k, idx] for k in range(6))
        X, Y, Z = ops.pose(T, px, py, pz)
        NX, NY, NZ = ops.rotate(T, nx, ny, nz)
        return (X, Y, Z, NX, NY, NZ), g.hsv[:, idx]

    def _overlap_colour(self, transforms: np.ndarray, parts: Sequence[int], want_o: bool,
                        want_c: bool, st: CueSettings) -> tuple[CueSums | None, CueSums | None]:
        people, P = transforms.shape[0], transforms.shape[1]
        L = len(parts)
        shape = (people, L, P)
        o_sum, o_cnt = np.full(shape, np.nan, F), np.full(shape, np.nan, F)
        c_sum, c_cnt = np.full(shape, np.nan, F), np.full(shape, np.nan, F)
        cams, cami = self.scene.cameras.cam_f, self.scene.cameras.cam_i
        fr = self.frame
        kc2 = F(st.k_contour) * F(st.k_contour)
        margin = F(st.occlusion_margin)
        for person in range(people):
            for li, part in enumerate(parts):
                (X, Y, Z, NX, NY, NZ), hsv = self._posed(transforms, person, part)
                mh, ms, mv = hsv[0], hsv[1], hsv[2]
                has_colour = mv >= F(0.0)
                tested = np.zeros(X.shape, bool)
                out = np.zeros(X.shape, bool)
                bad = np.zeros(P, np.int64)
                sampled = np.zeros(P, np.int64)
                for c in range(cams.shape[0]):
                    cam = cams[c]
                    dx, dy, dz = X - cam[22], Y - cam[23], Z - cam[24]
                    nd = NX * dx + NY * dy + NZ * dz
                    dd = dx * dx + dy * dy + dz * dz
                    ok, ix, iy, zc = ops.project(cam, X, Y, Z)
                    q = cami[c, 2] + iy * cami[c, 0] + ix
                    if want_o:
                        t = ok & ~(nd * nd < kc2 * dd)
                        inside = ops.sil_bit(fr.bits, cami[c], ix, iy)
                        out |= t & ~inside
                        tested |= t
                    if want_c:
                        t = ok & has_colour & (nd < F(0.0))
                        if fr.occ is not None:
                            with np.errstate(invalid="ignore"):
                                t &= ~(zc > fr.occ[person][q] + margin)
                        if fr.body is not None:
                            t &= ~ops.body_hides(fr.body[person][q], part, zc, margin)
                        h, s, v = ops.unpack(fr.pix[q])
                        match = ops.colour_match(h, s, v, mh, ms, mv, st.k_black, st.k_colour,
                                                 st.k_hue, st.k_saturation, st.printed)
                        sampled += t.sum(axis=1)
                        bad += (t & ~match).sum(axis=1)
                o_sum[person, li], o_cnt[person, li] = out.sum(axis=1), tested.sum(axis=1)
                c_sum[person, li], c_cnt[person, li] = bad, sampled
        o = CueSums(o_sum.astype(np.float64), o_cnt.astype(np.float64)) if want_o else None
        c = CueSums(c_sum.astype(np.float64), c_cnt.astype(np.float64)) if want_c else None
        return o, c

    # -- edge -----------------------------------------------------------------------------
    def _edge(self, transforms: np.ndarray, parts: Sequence[int], mode: str, st: CueSettings) -> CueSums:
        people, P = transforms.shape[0], transforms.shape[1]
        C = self.scene.cameras.n_cameras
        shape = (people, len(parts), C, P)
        s_out, n_out = np.full(shape, np.nan, F), np.full(shape, np.nan, F)
        for person in range(people):
            for li, part in enumerate(parts):
                for c in range(C):
                    s, n = edge_part(self.scene, self.frame, transforms[person], person, part, c, mode, st)
                    s_out[person, li, c], n_out[person, li, c] = s, n
        return CueSums.from_per_camera(s_out, n_out)

    def _evaluate(self, cues: tuple[str, ...], transforms: np.ndarray, parts: tuple[int, ...],
                  st: CueSettings) -> dict[str, CueSums]:
        out: dict[str, CueSums] = {}
        want_o, want_c = "overlap" in cues, "colour" in cues
        if want_o or want_c:
            o, c = self._overlap_colour(transforms, parts, want_o, want_c, st)
            if o is not None:
                out["overlap"] = o
            if c is not None:
                out["colour"] = c
        if "edge" in cues:
            out["edge"] = self._edge(transforms, parts, "search", st)
        if "edge-dt" in cues:
            out["edge-dt"] = self._edge(transforms, parts, "dt", st)
        return {cue: out[cue] for cue in cues}
