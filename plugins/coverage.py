"""The ``coverage`` cue: a limb is scored by how much of the foreground within its reach it
explains (a built-in plugin, off unless a config names it; docs/recovery.md, "Coverage").

The silhouette cues (``overlap``, ``edge``) score how much of the model lies inside the
silhouettes. A limb folded against the body, or hidden inside the other leg, lies inside
them too and scores about as well as the limb where it really is, while the silhouette of
the real limb (an arm stretched out, a leg stepped far forward) is explained by nothing.
This cue scores the other direction, for the hand and foot parts (``l_arm``, ``r_arm``,
``l_leg``, ``r_leg``; every other part abstains):

1. Points. Once per frame and person (at the first evaluation of a limb layer in the frame;
   again for an evaluation of a different set of people), each limb's foreground is
   sampled as the image proposals sample it (:mod:`stratapose.tracking.proposals`): points
   on rays through ``samples`` foreground pixels per limb (over all cameras), one point per
   ray in the ball of the limb's reach about its root joint (shoulder or hip, at the mean of
   the person's particles), kept where they lie inside the silhouettes. A point is then
   dropped when

   - it is nearer the root than a third of the reach, or within ``head_clearance`` of the
     head joint (a head the body model poses stiffly, bowed in the images, leaves
     foreground no limb should be pulled to);
   - the rest of the body explains it: fewer than ``min_views`` cameras (at most all of
     them) see it outside the outline of the person's other parts and of the other people
     (the body model's surface points, ``RENDER_SPACING`` apart, posed at the particle
     nearest the mean joints, projected and grown by ``margin`` metres). A point only one
     camera leaves unexplained is most often the visual hull's phantom volume beside a hand
     or foot (inside every silhouette, beside the limb in 3D: the bye-bye wave's hand by the
     face drew the arm there and folded it), while a limb where the model is not shows in
     several cameras;
   - another of the person's limbs claims it (at the mean joints): it lies within
     ``near_limb`` of that limb and nearer to it than to this one (a leg is not pulled to a
     swinging hand whose hull the arm's model leaves partly unexplained). Between the two
     legs the body's midline decides instead (the plane through the hips' midpoint normal to
     the hip axis): a leg takes no point more than ``leg_side`` across it on the other leg's
     side, and every point more than ``leg_side`` on its own side, however near the other
     leg; only within that band does the nearer leg take it. Where the feet pass each other
     in a stride, a foot a few centimetres behind its truth leaves foreground nearer the
     other leg, which was pulled onto it until the legs swapped (a walk, seed 0: 19 mm
     without the cue, 80 with it and the nearer-limb rule alone, 19 with the midline).

   What is left is foreground only this limb can explain; at most ``max_points`` of it are
   kept (drawn at random), each weighted by ``(distance / reach)^2`` (the far end of a
   protrusion counts most).
2. Cost. A particle's cost for the part is the weighted share of those points farther than
   ``radius`` (``arm_radius`` for arms, ``leg_radius`` for legs) from both of the limb's
   segments (root-middle and middle-end joints) and outside the ball about its hand or foot
   in that particle: 0 when the limb covers all of it, 1 when none. Fewer than
   ``min_points`` points: the cue abstains for the part (nothing, or too little, to explain).

Its weight is ``[weights] coverage`` (default 1, as any cue's); like any cue that abstains,
the others' combined cost is rescaled where it does (the torso), and it is part of the
confidence, so a limb that leaves much foreground unexplained reads lower (the recovery
widens it sooner; the lost flag raises more false alarms, docs/recovery.md). Random
numbers: the points come from a generator seeded by the frame, the number of people
evaluated and the person, so the same input gives the same output; the tracker's own
generator is not touched.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

from stratapose.body.layout import JOINT_INDEX, LIMBS
from stratapose.body.silhouette import posed_points, segment_points
from stratapose.errors import InputError
from stratapose.plugin.context import CueContext, FrameData, ParticleBatch
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.protocols import ABSTAIN
from stratapose.plugin.records import CueRecord
from stratapose.tracking.proposals import LIMB_CHAINS, ImageProposals, ProposalSettings

__all__ = ["CoverageCue", "COVERAGE_DEFAULTS", "stratapose_register_cues"]

#: ``[cue.coverage]`` keys and their defaults (metres; ``samples`` pixels per limb over all cameras)
COVERAGE_DEFAULTS: dict[str, float] = {
    "arm_radius": 0.07, "leg_radius": 0.10, "samples": 2048, "margin": 0.02, "min_points": 8,
    "max_points": 64, "near_limb": 0.3, "head_clearance": 0.16, "leg_side": 0.05,
    "min_views": 2,
}
_ARMS = ("l_arm", "r_arm")
_LEGS = ("l_leg", "r_leg")
#: metres between the surface points of the rest-of-body outlines
RENDER_SPACING = 0.02


def _settings(table: Mapping[str, Any]) -> dict[str, float]:
    bad = sorted(set(table) - set(COVERAGE_DEFAULTS))
    if bad:
        raise InputError(f"config [cue.coverage]: unknown keys {bad}; expected some of {sorted(COVERAGE_DEFAULTS)}")
    out = dict(COVERAGE_DEFAULTS)
    for k, v in table.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InputError(f"config [cue.coverage] {k}: expected a number >= 0, got {v!r}")
        out[k] = float(v)
    for k in ("samples", "min_points", "max_points", "min_views"):
        if out[k] < 1 or out[k] != int(out[k]):
            raise InputError(f"config [cue.coverage] {k}: expected a whole number >= 1, got {out[k]!r}")
    return out


def segment_sq_distances(X: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances (N, M) of points X (M, 3) to the segments a[n]-b[n] (N, 3 each), by
    matrix products (float64): ``|ax|^2 - 2 t ax.ab + t^2 |ab|^2`` with ``t`` clipped to [0, 1]."""
    ab = b - a  # (N, 3)
    ab2 = np.maximum(np.einsum("nk,nk->n", ab, ab), 1e-12)  # (N,)
    x_ab = ab @ X.T  # (N, M)
    ax_ab = x_ab - np.einsum("nk,nk->n", a, ab)[:, None]
    ax2 = np.einsum("mk,mk->m", X, X)[None, :] - 2.0 * (a @ X.T) + np.einsum("nk,nk->n", a, a)[:, None]
    t = np.clip(ax_ab / ab2[:, None], 0.0, 1.0)
    return np.maximum(ax2 - 2.0 * t * ax_ab + t * t * ab2[:, None], 0.0)


def _extremity(person, limb_name: str) -> float:
    """Radius (m) of the ball about a hand or foot (``limb_name``'s extremity) that counts as
    the limb's own."""
    limb = next(limb for limb in LIMBS if limb.name == limb_name)
    return 0.6 * person.radii[limb.extremity_key][0] + 0.02 * person.height


class Outline:
    """The pixels of one camera within ``margin`` metres (at the points' nearest depth) of some
    projected points in front of it, held as a box of the image; with points ``RENDER_SPACING``
    apart this covers the surface they sample.

    Parameters
    ----------
    cam : the camera (``size``, ``K``).
    uv : (M, 2) the points' pixels (``cam.project``).
    z : (M,) their depths (``cam.depth``).
    margin : metres.
    """

    def __init__(self, cam, uv: np.ndarray, z: np.ndarray, margin: float) -> None:
        w, h = cam.size
        front = z > 1e-3
        self.box = np.zeros((0, 0), bool)
        self.u0 = self.v0 = 0
        if not front.any():
            return
        uv = uv[front]
        iu = np.floor(uv[:, 0] + 0.5).astype(np.int64)
        iv = np.floor(uv[:, 1] + 0.5).astype(np.int64)
        ok = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
        if not ok.any():
            return
        iu, iv = iu[ok], iv[ok]
        px = int(np.ceil((margin + RENDER_SPACING) * float(cam.K[0, 0]) / float(z[front].min())))
        self.u0, self.v0 = int(max(iu.min() - px, 0)), int(max(iv.min() - px, 0))
        u1, v1 = int(min(iu.max() + px, w - 1)), int(min(iv.max() + px, h - 1))
        box = np.zeros((v1 - self.v0 + 1, u1 - self.u0 + 1), np.uint8)
        box[iv - self.v0, iu - self.u0] = 1
        if px > 0:
            box = cv2.dilate(box, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * px + 1, 2 * px + 1)))
        self.box = box != 0

    def __call__(self, iv: np.ndarray, iu: np.ndarray) -> np.ndarray:
        """(M,) bool: pixels (row ``iv``, column ``iu``) inside the outline."""
        v, u = iv - self.v0, iu - self.u0
        h, w = self.box.shape
        ok = (v >= 0) & (v < h) & (u >= 0) & (u < w)
        out = np.zeros(len(iv), bool)
        out[ok] = self.box[v[ok], u[ok]]
        return out


class CoverageCue:
    """The ``coverage`` cue of one run (module docstring)."""

    def __init__(self, context: CueContext, settings: Mapping[str, Any]) -> None:
        self.s = _settings(settings)
        self.bodies = context.bodies
        self.rig = list(context.rig)
        layout = context.layout
        self.chains = {i: LIMB_CHAINS[n] for i, n in enumerate(layout.parts) if n in LIMB_CHAINS}
        self.radius = {i: self.s["arm_radius"] if layout.parts[i] in _ARMS else self.s["leg_radius"]
                       for i in self.chains}
        self.names = layout.parts
        self.legs = {i for i in self.chains if self.names[i] in _LEGS}
        # per person and part: the radius of the ball about the hand or foot that counts as the limb's
        self.extremity = [{i: _extremity(b.person, self.names[i]) for i in self.chains} for b in self.bodies]
        self.points = ImageProposals(ProposalSettings(fraction=0.0), context.rig, layout)
        # per person, per segment: surface points (segment frame) for the rest-of-body outlines
        self.surface = [segment_points(b.shapes(), spacing=RENDER_SPACING) for b in self.bodies]
        self.segment_part = np.asarray(layout.segment_part)
        self.frame = 0
        self._cache: dict[tuple, Any] = {}

    def prepare_frame(self, data: FrameData) -> None:
        self.frame = int(data.frame)
        self.points.prepare_frame(data.silhouettes, [])  # the rays and the hull test read them
        self._cache = {}

    def part_masks(self, poses: list[np.ndarray]) -> list[list[list[Outline]]]:
        """Per person, per part, per camera: the :class:`Outline` of that part of the body at
        ``poses`` (params (P,) per person), grown by ``margin``; once per frame and set of
        people (cached)."""
        key = ("masks", len(poses))
        if key in self._cache:
            return self._cache[key]
        out = []
        for o, x in enumerate(poses):
            R, t = self.bodies[o].segment_frames(x[None])
            X = posed_points(self.surface[o], R[0], t[0])  # every part's, projected once per camera
            part = np.repeat(self.segment_part, [len(p) for p in self.surface[o]])
            per_part = [[None] * len(self.rig) for _ in self.names]
            for c, cam in enumerate(self.rig):
                uv, z = cam.project(X), cam.depth(X)
                for k in range(len(self.names)):
                    sel = part == k
                    per_part[k][c] = Outline(cam, uv[sel], z[sel], self.s["margin"])
            out.append(per_part)
        self._cache[key] = out
        return out

    def foreground(self, q: int, means: list[np.ndarray], poses: list[np.ndarray], rng: np.random.Generator
                   ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Per limb part of person ``q``: the points (M, 3) only that part can explain and their
        weights (M,) summing to 1 (module docstring, 1.), from the people's mean joints
        ``means`` (15, 3 each) and representative parameters ``poses``."""
        J = means[q]
        per_camera = max(1, int(self.s["samples"]) // max(1, len(self.rig)))
        reach, pts, label = {}, [], []
        for part, (root, mid, end) in self.chains.items():
            a, b, c = (JOINT_INDEX[j] for j in (root, mid, end))
            reach[part] = (J[a], float(np.linalg.norm(J[b] - J[a]) + np.linalg.norm(J[c] - J[b])))
        drawn = self.points.ray_points(list(reach.values()), per_camera, rng)
        for part, X in zip(reach, drawn):
            d = np.linalg.norm(X - reach[part][0], axis=1)
            X = X[d >= reach[part][1] / 3.0]
            pts.append(X)
            label.append(np.full(len(X), part))
        out: dict[int, tuple[np.ndarray, np.ndarray]] = {p: (np.zeros((0, 3)), np.zeros(0)) for p in self.chains}
        X, label = np.concatenate(pts), np.concatenate(label)
        if not len(X):
            return out
        pix = self.points.pixels(X)  # projected once, for the hull's rule and the outlines
        inside = self.points.inside_pixels(pix)
        inside &= np.linalg.norm(X - J[JOINT_INDEX["head"]], axis=1) >= self.s["head_clearance"]
        X, label = X[inside], label[inside]  # the rest only for the points inside the hull
        pix = [(seen[inside], iv[inside], iu[inside]) for seen, iv, iu in pix]
        if not len(X):
            return out
        masks = self.part_masks(poses)
        others = [np.zeros(len(X), bool) for _ in self.rig]
        own = [[None] * len(self.rig) for _ in self.names]
        for o in range(len(poses)):
            for part in range(len(self.names)):
                for c, (seen, iv, iu) in enumerate(pix):
                    hit = masks[o][part][c](iv, iu)
                    if o == q:
                        own[part][c] = hit
                    else:
                        others[c] |= hit
        limbs = list(self.chains)
        seg_a, seg_b = [], []  # every limb's two segments at the mean joints, limb by limb
        for chain in self.chains.values():
            a, b, c = (J[JOINT_INDEX[j]] for j in chain)
            seg_a += [a, b]
            seg_b += [b, c]
        limb_d2 = segment_sq_distances(X, np.array(seg_a), np.array(seg_b)).reshape(len(limbs), 2, -1).min(axis=1)
        near2 = self.s["near_limb"] ** 2
        for part, (r, rch) in reach.items():
            views = np.zeros(len(X), np.int32)  # cameras that see the point unexplained
            for c, (seen, _, _) in enumerate(pix):
                rest = others[c].copy()
                for other_part in range(len(self.names)):
                    if other_part != part:
                        rest |= own[other_part][c]
                views += seen & ~rest
            explained = views < min(int(self.s["min_views"]), len(self.rig))
            own_d2 = limb_d2[limbs.index(part)]

            def claimed(rivals: list[int]) -> np.ndarray:
                """A point within ``near_limb`` of one of the limbs ``rivals`` (rows of ``limb_d2``)
                and nearer to it than to this one is that limb's (a leg is not pulled to a swinging hand)."""
                if not rivals:
                    return np.zeros(len(X), bool)
                nearest = limb_d2[rivals].min(axis=0)
                return (nearest < own_d2) & (nearest < near2)

            rivals = [k for k, limb in enumerate(limbs) if limb != part]
            clear = ~claimed(rivals)
            if part in self.legs:  # the midline, not the nearer leg, parts the legs' points
                side = self._side(X, J, self.names[part])
                not_legs = [k for k in rivals if limbs[k] not in self.legs]
                clear = np.where(side >= self.s["leg_side"], ~claimed(not_legs), clear)
                clear &= side > -self.s["leg_side"]
            idx = np.flatnonzero((label == part) & ~explained & clear)
            if len(idx) > self.s["max_points"]:
                idx = np.sort(rng.choice(idx, int(self.s["max_points"]), replace=False))
            w = (np.linalg.norm(X[idx] - r, axis=1) / rch) ** 2
            out[part] = (X[idx], w / w.sum() if len(w) else w)
        return out

    @staticmethod
    def _side(X: np.ndarray, J: np.ndarray, leg: str) -> np.ndarray:
        """(M,) metres of the points X (M, 3) towards ``leg``'s side of the body's midline: the
        plane through the hips' midpoint normal to the hip axis, at the joints J (15, 3)."""
        lh, rh = J[JOINT_INDEX["l_hip"]], J[JOINT_INDEX["r_hip"]]
        axis = (lh - rh) / max(float(np.linalg.norm(lh - rh)), 1e-9)
        lateral = (X - 0.5 * (lh + rh)) @ axis  # + towards the left hip
        return lateral if leg == "l_leg" else -lateral

    def evaluate(self, batch: ParticleBatch) -> tuple[np.ndarray, np.ndarray]:
        people, n = batch.params.shape[:2]
        L = len(batch.parts)
        sums = np.zeros((people, n, L), np.float32)
        counts = np.full((people, n, L), ABSTAIN, np.float32)
        limbs = [(k, p) for k, p in enumerate(batch.parts) if p in self.chains]
        if not limbs:
            return sums, counts
        joints = [np.asarray(self.bodies[q].joints(batch.params[q]), np.float64)[:, :15] for q in range(people)]
        if any((people, q) not in self._cache for q in range(people)):  # once per frame: the first evaluation's pose
            means = [j.mean(axis=0) for j in joints]
            # each person's particle nearest the mean joints stands for the pose
            poses = [batch.params[q][int(np.argmin(np.sum((joints[q] - means[q]) ** 2, axis=(1, 2))))]
                     for q in range(people)]
            for q in range(people):
                if (people, q) not in self._cache:
                    self._cache[(people, q)] = self.foreground(q, means, poses,
                                                               np.random.default_rng([self.frame, people, q]))
        for q in range(people):
            key = (people, q)
            for k, part in limbs:
                X, w = self._cache[key][part]
                if len(X) < self.s["min_points"]:
                    continue
                root, mid, end = (JOINT_INDEX[j] for j in self.chains[part])
                J = joints[q]
                r2, e2 = self.radius[part] ** 2, self.extremity[q][part] ** 2
                covered = segment_sq_distances(X, J[:, root], J[:, mid]) <= r2
                covered |= segment_sq_distances(X, J[:, mid], J[:, end]) <= r2
                d_end = J[:, end, None, :] - X[None]  # (N, M, 3): to the hand or foot
                covered |= np.einsum("nmk,nmk->nm", d_end, d_end) <= e2  # the ball about it
                uncovered = (~covered).astype(np.float64) @ w  # (N,) weighted share in [0, 1]
                sums[q, :, k] = np.clip(uncovered, 0.0, 1.0) * len(X)
                counts[q, :, k] = len(X)
        return sums, counts


@hookimpl
def stratapose_register_cues():
    return [CueRecord(name="coverage", factory=CoverageCue, per_camera=False,
                      description="share of the foreground within a limb's reach, unexplained by the rest "
                                  "of the body, that the limb leaves uncovered (NumPy; off unless named)")]
