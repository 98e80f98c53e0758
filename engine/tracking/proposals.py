"""Limb proposals from the images: hands and feet drawn from the silhouettes as well as from
the previous pose, with importance weights (docs/motion.md, "Image proposals").

The dynamics propose each limb part from its own previous particles. A limb that moved
faster than the dynamics' noise (a punch, a kick) or that was caught in a wrong place is
then only found again by chance. Here a share of a limb's particles is drawn instead from
where the images say a hand or foot can be:

1. Candidates. Points in the ball of the limb's reach around its root joint (shoulder or
   hip, at the mean of the person's current particles), drawn on the rays through random
   foreground pixels of each camera (one point per ray, uniform along its chord through the
   ball), are kept where they lie inside every camera's silhouette (one miss allowed with
   six cameras or more): a point-sampled visual hull. Points in the person's own torso core, within
   ``torso_clearance`` of the pelvis-thorax-head line, within ``other_clearance`` of
   another person's, or within ``limb_clearance`` of the person's other limbs (as the
   particles have them: one arm is not proposed where the other is), are dropped, and so are points nearer to the root than a third of the
   reach. The rest are weighted by ``(distance / reach) ** 2``: a hand or foot is at the
   far end of its limb, so the ends of the silhouette's protrusions count most.
2. Draws. ``fraction`` of the part's particles (their rows picked at random) get their end
   joint (wrist or ankle) at a candidate plus Gaussian noise of ``spread`` metres per axis,
   or, for ``uniform`` of them, anywhere in the reach ball; the body model turns the moved
   joint into the part's parameters (``params_from_joints`` on the particle's own joints,
   only the part's parameters taken; its swivel angle kept), and its constraint clamps
   the end into reach. Their velocities restart at zero.
3. Weights. The part's particles are now a sample of the mixture
   ``q = (1 - a) p + a (( 1 - u) g + u U)``, where ``p`` is the dynamics' proposal (estimated by
   a kernel density of the end joints the dynamics proposed, Silverman's bandwidth), ``g``
   the candidates' Gaussian mixture, ``U`` uniform in the reach ball and ``a`` the fraction.
   The prior they are weighed against is the dynamics with a small chance of a jump,
   ``pi = (1 - e) p + e U``: ``e`` is ``jump`` while the part is tracked and ``jump_lost``
   while its confidence was below ``tracker.lost_fitness`` at the last frame. Every particle
   of the part (drawn either way) gets the log importance weight ``log pi - log q`` added
   to its log fitness in the sampler's resampling steps (the compromise and the part's own),
   so the sampler stays a sampler: a hypothesis from the images that the dynamics would
   not have made must earn its place by fitting the images better, by a margin that is
   small while the part is lost. The confidence and the fitness carried to the estimate
   stay the cues' own.

Which joints make a limb comes from the part names the conventions fix (``l_arm`` is the
left shoulder, elbow and wrist; ``l_leg`` hip, knee, ankle); a body model's part of another
name gets no proposals. ``trigger`` says when a part gets them, and which parts count as
lost for ``jump_lost``: ``"always"`` (every frame; lost = below ``tracker.lost_fitness`` at
the last frame), ``"lost"`` (only the parts below ``lost_fitness`` at the last frame) or
``"flagged"`` (only the parts the reported lost flag, :mod:`stratapose.tracking.lost`,
flagged at the last frame). With ``"lost"`` and ``"flagged"`` nothing is spent on frames
that need no recovery.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stratapose.body.layout import JOINT_INDEX
from stratapose.errors import InputError

__all__ = ["LIMB_CHAINS", "ProposalSettings", "ImageProposals", "settings_from_config", "log_kde", "log_mixture"]

#: part name -> (root, middle, end) joint of the conventions' 15
LIMB_CHAINS: dict[str, tuple[str, str, str]] = {
    "l_arm": ("l_shoulder", "l_elbow", "l_wrist"),
    "r_arm": ("r_shoulder", "r_elbow", "r_wrist"),
    "l_leg": ("l_hip", "l_knee", "l_ankle"),
    "r_leg": ("r_hip", "r_knee", "r_ankle"),
}
_CORE = ("pelvis", "thorax", "head")
TRIGGERS = ("always", "lost", "flagged")


@dataclass(frozen=True)
class ProposalSettings:
    """The ``[proposals]`` settings (module docstring).

    Attributes
    ----------
    fraction : share ``a`` of a limb part's particles drawn from the images (0: off).
    trigger : ``"always"`` or ``"lost"``.
    jump, jump_lost : the prior's jump probability ``e`` while tracked / while lost.
    uniform : share of the image draws made uniform in the reach ball.
    samples : points tried in the reach ball per part and frame.
    spread : metres, the noise about a candidate.
    torso_clearance, other_clearance, limb_clearance : metres (module docstring).
    min_candidates : fewer candidates than this: the part's draws are all uniform.
    """

    fraction: float = 0.0
    trigger: str = "always"
    jump: float = 0.02
    jump_lost: float = 0.3
    uniform: float = 0.2
    samples: int = 1024
    spread: float = 0.04
    torso_clearance: float = 0.12
    other_clearance: float = 0.25
    limb_clearance: float = 0.08
    min_candidates: int = 4

    @property
    def active(self) -> bool:
        return self.fraction > 0.0


DEFAULTS = {k: getattr(ProposalSettings, k) for k in ProposalSettings.__dataclass_fields__}


def settings_from_config(table: dict, source: str = "config") -> ProposalSettings:
    """The settings of a ``[proposals]`` table (keys as :class:`ProposalSettings`).

    Raises
    ------
    InputError
        An unknown key or a value out of range, named with ``source``.
    """
    from stratapose.tracking.config import settings_table

    s = settings_table(ProposalSettings, table, "proposals", source)
    problems = []
    for key in ("fraction", "jump", "jump_lost", "uniform"):
        v = getattr(s, key)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= v <= 1.0):
            problems.append(f"{source}: proposals.{key} must be a number in [0, 1], got {v!r}")
    if isinstance(s.fraction, (int, float)) and s.fraction >= 1.0:
        problems.append(f"{source}: proposals.fraction must be below 1 (some particles follow the dynamics), "
                        f"got {s.fraction}")
    for key, positive in (("spread", True), ("torso_clearance", False), ("other_clearance", False),
                          ("limb_clearance", False)):
        v = getattr(s, key)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                and (v > 0.0 if positive else v >= 0.0)):
            problems.append(f"{source}: proposals.{key} must be a number {'>' if positive else '>='} 0 (metres), "
                            f"got {v!r}")
    for key, lo in (("samples", 16), ("min_candidates", 1)):
        v = getattr(s, key)
        if not (isinstance(v, int) and not isinstance(v, bool) and v >= lo):
            problems.append(f"{source}: proposals.{key} must be an integer >= {lo}, got {v!r}")
    if s.trigger not in TRIGGERS:
        problems.append(f"{source}: proposals.trigger must be one of {list(TRIGGERS)}, got {s.trigger!r}")
    if problems:
        raise InputError("\n".join(problems))
    return s


def log_mixture(y: np.ndarray, centres: np.ndarray, weights: np.ndarray, sd: float) -> np.ndarray:
    """Log density (N,) at points ``y`` (N, 3) of the isotropic Gaussian mixture with
    ``centres`` (M, 3), ``weights`` (M,) summing to 1 and standard deviation ``sd``."""
    c0 = centres.mean(axis=0)  # centred: the expanded square loses nothing to cancellation
    yc, cc = y - c0, centres - c0
    d2 = np.maximum((yc * yc).sum(axis=1)[:, None] - 2.0 * (yc @ cc.T) + (cc * cc).sum(axis=1)[None, :], 0.0)
    logk = -0.5 * d2 / sd ** 2 + np.log(np.maximum(weights, 1e-300))[None, :]
    m = logk.max(axis=1)
    return m + np.log(np.exp(logk - m[:, None]).sum(axis=1)) - 1.5 * np.log(2 * np.pi * sd ** 2)


def log_kde(y: np.ndarray, sources: np.ndarray, min_bandwidth: float = 0.01, max_sources: int = 64) -> np.ndarray:
    """Log of a Gaussian kernel density (N,) of the points ``sources`` (S, 3) at ``y``
    (N, 3): Silverman's bandwidth for three dimensions, ``sigma (4 / (5 S)) ** (1/7)`` with
    sigma the sources' root-mean-square spread per axis, at least ``min_bandwidth``; at most
    ``max_sources`` sources, evenly spaced."""
    if len(sources) > max_sources:
        sources = sources[np.linspace(0, len(sources) - 1, max_sources).astype(np.int64)]
    s = len(sources)
    sigma = float(np.sqrt(np.mean(np.var(sources, axis=0))))
    h = max(min_bandwidth, sigma * (4.0 / (5.0 * s)) ** (1.0 / 7.0))
    return log_mixture(y, sources, np.full(s, 1.0 / s), h)


def _ball(rng: np.random.Generator, n: int, centre: np.ndarray, radius: float) -> np.ndarray:
    """(n, 3) points uniform in a ball."""
    d = rng.standard_normal((n, 3))
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return centre + d * (radius * rng.random((n, 1)) ** (1.0 / 3.0))


def _segment_distance(X: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M,) distance of points X (M, 3) to the segment a-b."""
    ab = b - a
    t = np.clip(((X - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(X - (a + t[:, None] * ab), axis=1)


class ImageProposals:
    """Image-driven limb proposals of one run (module docstring).

    Parameters
    ----------
    settings : ProposalSettings
    rig : the scene's cameras (``project``, ``depth``, ``size`` as :class:`~stratapose.cameras.camera.Camera`).
    layout : the body model's layout (parts by name; :data:`LIMB_CHAINS`).
    """

    def __init__(self, settings: ProposalSettings, rig, layout) -> None:
        self.settings = settings
        self.rig = list(rig)
        self.layout = layout
        self.parts = {layout.parts.index(name): chain for name, chain in LIMB_CHAINS.items() if name in layout.parts}
        self.sils: list[np.ndarray] | None = None
        self.misses = 1 if len(self.rig) >= 6 else 0
        self.need = max(min(2, len(self.rig)), (len(self.rig) + 1) // 2)
        self.others: list[np.ndarray] = []

    def prepare_frame(self, sils: Sequence[np.ndarray], estimates: Sequence[np.ndarray]) -> None:
        """The frame's silhouettes (per camera (h, w)) and every person's last joints (J, 3)."""
        self.sils = [np.asarray(s) != 0 for s in sils]
        self.others = [np.asarray(e, float) for e in estimates]

    def pixels(self, X: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per camera: (seen (M,) bool: in front and inside the image, row (M,), column (M,))
        of the points X (M, 3), the pixel clipped into the image."""
        out = []
        for cam in self.rig:
            w, h = cam.size
            uv = cam.project(X)
            pu, pv = uv[:, 0] + 0.5, uv[:, 1] + 0.5
            seen = (cam.depth(X) > 0) & (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
            out.append((seen, np.clip(pv, 0, h - 1).astype(np.int64), np.clip(pu, 0, w - 1).astype(np.int64)))
        return out

    def inside_pixels(self, pix: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
        """(M,) bool: the hull's rule on :meth:`pixels` of some points."""
        missed = np.zeros(len(pix[0][0]), np.int32)
        seen_n = np.zeros(len(pix[0][0]), np.int32)
        for (seen, iv, iu), sil in zip(pix, self.sils):
            missed += seen & ~sil[iv, iu]
            seen_n += seen
        return (missed <= self.misses) & (seen_n - missed >= self.need)

    def inside(self, X: np.ndarray) -> np.ndarray:
        """(M,) bool: the points X (M, 3) lie inside the silhouettes (the hull's rule)."""
        return self.inside_pixels(self.pixels(X))

    def ray_points(self, balls: Sequence[tuple[np.ndarray, float]], n: int, rng: np.random.Generator
                   ) -> list[np.ndarray]:
        """Per ball (``centre`` (3,), ``radius``): points (M, 3) in it on rays through foreground
        pixels: ``n`` pixels drawn from each camera's silhouette inside the ball's image, one
        point per ray uniform along its chord through the ball (the rest of the hull test is
        :meth:`inside`). The rays of a camera's draws for every ball are made in one call (the
        undistortion is the costly part); the random numbers are drawn per camera, the pixels
        of every ball first, then the places along the chords, ball by ball."""
        out: list[list[np.ndarray]] = [[] for _ in balls]
        for cam, sil in zip(self.rig, self.sils):
            w, h = cam.size
            picks = []  # (ball, pixel columns, pixel rows)
            for k, (centre, radius) in enumerate(balls):
                depth = float(cam.depth(centre[None])[0])
                if depth <= radius:
                    continue  # the camera inside or too near the ball
                u, v = cam.project(centre[None])[0]
                r_px = radius * float(cam.K[0, 0]) / depth * 1.2
                x0, x1 = int(max(0, np.floor(u - r_px))), int(min(w, np.ceil(u + r_px) + 1))
                y0, y1 = int(max(0, np.floor(v - r_px))), int(min(h, np.ceil(v + r_px) + 1))
                if x1 <= x0 or y1 <= y0:
                    continue
                ys, xs = np.nonzero(sil[y0:y1, x0:x1])
                if len(xs) == 0:
                    continue
                pick = rng.integers(0, len(xs), n)
                picks.append((k, xs[pick] + x0, ys[pick] + y0))
            if not picks:
                continue
            uv = np.concatenate([np.stack([xs, ys], axis=-1) for _, xs, ys in picks]).astype(np.float64)
            rays = cam.rays(uv)
            o = cam.centre
            for j, (k, _, _) in enumerate(picks):
                centre, radius = balls[k]
                d = rays[j * n:(j + 1) * n]
                b = d @ (o - centre)
                c = float((o - centre) @ (o - centre)) - radius ** 2
                disc = b * b - c
                ok = np.isfinite(disc) & (disc > 0)
                if not ok.any():
                    continue
                sq = np.sqrt(disc[ok])
                t = (-b[ok] - sq) + rng.random(int(ok.sum())) * (2 * sq)
                out[k].append(o + t[:, None] * d[ok])
        return [np.concatenate(x) if x else np.zeros((0, 3)) for x in out]

    def candidates(self, person: int, mean_joints: np.ndarray, part: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Candidate end points (M, 3) and weights (M,) of ``part``, its root (3,) and reach."""
        s = self.settings
        root, mid, end = (JOINT_INDEX[j] for j in self.parts[part])
        r = mean_joints[root]
        reach = float(np.linalg.norm(mean_joints[mid] - r) + np.linalg.norm(mean_joints[end] - mean_joints[mid]))
        X = self.ray_points([(r, reach)], max(1, s.samples // max(1, len(self.rig))), rng)[0]
        d = np.linalg.norm(X - r, axis=1)
        keep = d >= reach / 3.0
        core = [mean_joints[JOINT_INDEX[j]] for j in _CORE]
        for a, b in zip(core[:-1], core[1:]):
            keep &= _segment_distance(X, a, b) >= s.torso_clearance
        for q, other in enumerate(self.others):
            if q != person:
                oc = [other[JOINT_INDEX[j]] for j in _CORE]
                for a, b in zip(oc[:-1], oc[1:]):
                    keep &= _segment_distance(X, a, b) >= s.other_clearance
        if s.limb_clearance > 0:  # where the person's other limbs are (an arm not put on the other)
            for other_part, chain in self.parts.items():
                if other_part == part:
                    continue
                pts = [mean_joints[JOINT_INDEX[j]] for j in chain]
                for a, b in zip(pts[:-1], pts[1:]):
                    keep &= _segment_distance(X, a, b) >= s.limb_clearance
        X, d = X[keep], d[keep]
        if len(X):
            ins = self.inside(X)
            X, d = X[ins], d[ins]
        w = (d / reach) ** 2
        return X, (w / w.sum() if len(w) else w), r, reach

    def propose(self, person: int, body, x: np.ndarray, parts: Sequence[int], lost: np.ndarray,
                rng: np.random.Generator, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                                   np.ndarray]:
        """Draw image proposals into one layer's proposed parameters.

        Parameters
        ----------
        person : index of the person (their own estimate is not an "other").
        body : the person's body model (``joints``, ``params_from_joints``, ``constrain``).
        x : (N, P) the layer's parameters as the dynamics proposed them (constrained).
        parts : the layer's part indices.
        lost : (parts,) bool, the parts judged lost at the last frame (their prior's jump
            probability is ``jump_lost``).
        active : (parts,) bool, the parts to draw for (default: all with ``trigger =
            "always"``, else the lost ones).

        Returns
        -------
        x : (N, P) with some rows of the limb parts replaced (constrained).
        log_w : (N, L) log importance weight of every particle of each of the layer's parts
            (0 for a part without proposals).
        moved : (N, L) bool, the rows drawn from the images (their velocities restart).
        """
        s = self.settings
        n = x.shape[0]
        L = len(parts)
        log_w = np.zeros((n, L))
        moved = np.zeros((n, L), bool)
        if active is None:
            active = np.ones(len(lost), bool) if s.trigger == "always" else np.asarray(lost, bool)
        todo = [k for k, part in enumerate(parts) if part in self.parts and active[part]]
        if not todo or s.fraction <= 0.0 or self.sils is None:
            return x, log_w, moved
        J = np.asarray(body.joints(x), float)  # (N, J, 3)
        mean_joints = J.mean(axis=0)
        out = x.copy()
        rows_of, cand_of = {}, {}
        all_rows, all_joints = [], []
        for k in todo:
            part = parts[k]
            root, mid, end = (JOINT_INDEX[j] for j in self.parts[part])
            C, w, r, reach = self.candidates(person, mean_joints, part, rng)
            m = int(rng.binomial(n, s.fraction))
            if m == 0 or (len(C) < s.min_candidates and s.uniform <= 0.0):
                continue  # nothing drawn: the part keeps the dynamics' proposals alone
            rows = np.sort(rng.choice(n, m, replace=False))
            uniform = rng.random(m) < s.uniform
            if len(C) < s.min_candidates:
                uniform[:] = True
            y = np.empty((m, 3))
            if (~uniform).any():
                pick = rng.choice(len(C), int((~uniform).sum()), p=w)
                y[~uniform] = C[pick] + rng.normal(0.0, s.spread, (len(pick), 3))
            if uniform.any():
                y[uniform] = _ball(rng, int(uniform.sum()), r, reach)
            joints = J[rows, :15].copy()
            joints[:, end] = y
            joints[:, mid] = 0.5 * (joints[:, root] + y)  # the swivel is the particle's own (below)
            rows_of[k], cand_of[k] = rows, (C, w, r, reach)
            all_rows.append(rows)
            all_joints.append(joints)
        if not all_rows:
            return x, log_w, moved
        fitted = np.asarray(body.params_from_joints(np.concatenate(all_joints)), float)
        drawn = np.unique(np.concatenate(all_rows))
        trial = x[drawn].copy()  # the drawn rows with their new parts, then made valid
        start, where = 0, {}
        for k, rows in rows_of.items():
            cols = [i for g in self.layout.part_groups(parts[k]) if g.kind != "angle" for i in g.index]
            at = np.searchsorted(drawn, rows)
            trial[np.ix_(at, cols)] = fitted[start:start + len(rows)][:, cols]
            start += len(rows)
            where[k] = at
        trial = np.asarray(body.constrain(trial, None), float)
        for k, rows in rows_of.items():  # only each drawn part's own columns change
            cols = list(self.layout.part_params(parts[k]))
            out[np.ix_(rows, cols)] = trial[np.ix_(where[k], cols)]
            moved[rows, k] = True
        J2 = J.copy()
        J2[drawn] = np.asarray(body.joints(out[drawn]), float)  # the other rows did not move
        for k, rows in rows_of.items():
            part = parts[k]
            end = JOINT_INDEX[self.parts[part][2]]
            C, w, r, reach = cand_of[k]
            a = s.fraction  # each row is drawn from the images with this chance (a binomial count)
            y_dyn = np.delete(J[:, end], rows, axis=0)  # the dynamics' own proposals of the part
            y = J2[:, end]
            log_p = log_kde(y, y_dyn if len(y_dyn) >= 2 else J[:, end])
            log_u = np.full(n, -np.log(4.0 / 3.0 * np.pi * reach ** 3))
            if len(C) >= s.min_candidates:
                log_g = np.logaddexp(np.log1p(-s.uniform) + log_mixture(y, C, w, s.spread), np.log(s.uniform) + log_u) \
                    if s.uniform > 0 else log_mixture(y, C, w, s.spread)
            else:
                log_g = log_u
            e = s.jump_lost if lost[part] else s.jump
            log_pi = np.logaddexp(np.log1p(-e) + log_p, np.log(e) + log_u) if e > 0 else np.log1p(-e) + log_p
            log_q = np.logaddexp(np.log1p(-a) + log_p, np.log(a) + log_g)
            log_w[:, k] = log_pi - log_q
        return out, log_w, moved
