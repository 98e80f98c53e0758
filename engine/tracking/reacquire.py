"""Re-acquisition: a person whose torso is lost is found again in the visual hull of the
frame, and a person who left the volume is reported absent until they come back.

Called by the tracker once per frame, after sampling (:meth:`Reacquisition.step`).

Trigger
    A present person whose torso (every part of the body model's root layer) has had a
    confidence below ``tracker.lost_fitness`` (the tracker's recovery trigger) for
    ``tracker.reacquire_patience`` frames in a row, counted from the end of the
    ``flag_warmup`` frames after the init frame (the pose is right there: it comes from
    ``init.json``); every absent person, all together,
    every :data:`CHECK_EVERY` frames; and a person brought back, :data:`LOOKS` frames after
    (10 frames, then 20 more: found at the edge of the views, seen by two or three cameras
    and partly hidden, the first search may have them facing the wrong way or a leg astray).
    On any other frame nothing here runs but the bookkeeping of a few counters.

Search
    The silhouettes of the frame are carved into a visual hull (:func:`~stratapose.tracking.hull.carve`,
    :data:`CELL` m cells, coarse to fine; the volume reaches :data:`REACH` m beyond the box of
    the camera centres and a cell needs :data:`MIN_VIEWS` cameras, so that a person walking in
    at the edge, seen by two cameras, is found) when at least :data:`MIN_VIEWS` cameras hold
    :data:`MIN_PIXELS` silhouette pixels; else there is no blob. A blob within
    :data:`CLAIM_RADIUS` m (floor distance) of the pelvis of a person who is present and not
    searched for is theirs. The people searched for are matched to the other blobs by height
    (person file, within :data:`HEIGHT_TOLERANCE` m of the blob's) and, where a colour model
    exists (the run's, or ``people/<id>.colour.npz``), by colour
    (:func:`~stratapose.tracking.init_search.match_blobs`). On its blob a person's particles
    are drawn from ``stratapose init``'s wide prior and the frame is sampled again and again
    for that person alone, the others held at their estimate (:mod:`stratapose.tracking.subset`),
    the noise annealed from ``start_scale`` to ``end_scale`` times the dynamics'
    (:class:`ReacquireSettings`), with the run's cues plus the init search's anatomy prior;
    then the pose found and its front-back twin are each refined and their limbs searched
    again from the prior with the torso held, and the better of the two is kept (as ``init``
    does). The dynamics state (velocities) is zero throughout and after. The search draws
    from its own generator, seeded from the run's seed, the frame and the person, never from
    the run's: a search that is not kept leaves the run exactly as it would have been.

Keeping a search
    For an absent person, the new particle set is kept when its torso confidence reaches the
    person's threshold: ``lost_fitness``, or lower for a person whose torso reads lower from
    the start (half of ``flag_confidence_drop`` below the mean log confidence of the run's
    frames 2 .. ``flag_warmup`` + 1; small images and real footage read lower everywhere).
    A search on someone else's blob fits badly, so the threshold also guards identity. For a
    person still present (lost, or a look after a return) it replaces their set only when it
    fits clearly better: its torso at least twice as confident, or the whole body better
    (summed log confidence over the parts) with the torso at least half as confident. (Where
    the torso reads low all along, as on small images and real footage, the trigger fires
    again and again; the searches cost time, backing off, but change nothing unless better.)

Absent rule
    A present person searched for with no blob left for them is reported absent from this
    frame on (``{"absent": true}`` in ``poses.jsonl``; not sampled, not an occluder of the
    others), except when their pelvis is on a blob another person claims (two people merged
    in the hull), or when the silhouettes still show someone where they are estimated (in
    :data:`MIN_VIEWS` cameras the box of their projected joints is at least
    :data:`IN_VIEW_FILL` silhouette: the hull of poor masks may not close on a person who is
    there): they keep being tracked. An absent person whose search is kept is present
    again from that frame. A present person whose search fails is searched for again after
    ``reacquire_patience`` frames, doubling up to 16 times that while it keeps failing.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from stratapose.plugin.context import ParticleBatch
from stratapose.tracking.estimate import mean_pose
from stratapose.tracking.hull import Blob, blobs, carve, floor_frame
from stratapose.tracking.particles import ParticleSet
from stratapose.tracking.subset import sample_subset
from stratapose.tracking.sampling import LayerFitness

log = logging.getLogger(__name__)

__all__ = ["ReacquireSettings", "Reacquisition", "CELL", "REACH", "MIN_VIEWS", "MIN_PIXELS", "CLAIM_RADIUS",
           "HEIGHT_TOLERANCE", "CHECK_EVERY", "LOOKS"]

#: Hull cell (m); below 4 cm the hull is carved at four times this first, then refined.
CELL = 0.035
#: How far (m) the hull's volume reaches beyond the box of the camera centres.
REACH = 1.0
#: Cameras that must see a kept cell (and hold this many silhouette pixels for a carve).
MIN_VIEWS = 2
MIN_PIXELS = 50
#: A blob this close (m, on the floor) to a present person's pelvis is theirs.
CLAIM_RADIUS = 0.5
#: The share of the box of a person's projected joints that silhouette pixels must fill in a
#: view for the person to count as still seen there (:meth:`Reacquisition._in_view`).
IN_VIEW_FILL = 0.1
#: The largest |person height - blob height| (m) of a match (loose: a person coming in through
#: the edge of the views reads short in the hull; who is who is then the colours' call).
HEIGHT_TOLERANCE = 0.5
#: An absent person is looked for every this many frames.
CHECK_EVERY = 2
#: A present person's failed searches back off to at most this many times the patience.
MAX_BACKOFF = 16
#: After a return to the volume the person is searched for again this many frames later, then
#: this many after that look, and so on (each look kept only when the whole body fits better).
LOOKS = (10, 20)


def _score(confidence: np.ndarray) -> float:
    """Summed log confidence over the parts (how well the whole body fits)."""
    return float(np.log(np.maximum(np.asarray(confidence, float), 1e-9)).sum())


def _better(new: np.ndarray, old: np.ndarray, root: list[int]) -> bool:
    """Whether a search's confidence ``new`` (parts,) beats a present person's ``old``: the
    torso at least twice as confident (found again), or the whole body fitting better with
    the torso at least half as confident."""
    t_new, t_old = float(np.min(new[root])), float(np.min(old[root]))
    return t_new >= 2.0 * t_old or (_score(new) > _score(old) and t_new >= 0.5 * t_old)


@dataclass(frozen=True)
class ReacquireSettings:
    """The short start-pose search of a re-acquisition (the tracker's particle count).

    Attributes
    ----------
    iterations : annealing steps from the wide prior.
    start_scale, end_scale : the dynamics noise multiplier at the first and last step.
    refine, refine_scale : steps refining the pose found and its front-back twin, from
        ``refine_scale`` down to ``end_scale``.
    limb_restarts, restart : searches of the limbs from their prior with the torso held, of
        ``restart`` steps each (each limb kept from a restart only where it fits better).
    anatomy_weight : weight of the init search's prior cue (knees forward, elbows back).
    """

    iterations: int = 20
    start_scale: float = 4.0
    end_scale: float = 0.5
    refine: int = 8
    refine_scale: float = 2.0
    limb_restarts: int = 2
    restart: int = 12
    anatomy_weight: float = 0.5


#: The search settings of a run (one place, so that a test can make the search shorter).
DEFAULT_SETTINGS = ReacquireSettings()


def _pelvis_index(layout) -> int | None:
    return layout.joints.index("pelvis") if "pelvis" in layout.joints else None


class Reacquisition:
    """The re-acquisition of one tracker (``tracker.reacquire``); its state goes into the
    tracker's checkpoint (:meth:`state`, :meth:`restore`)."""

    def __init__(self, tracker, settings: ReacquireSettings | None = None) -> None:
        t = tracker.cfg["tracker"]
        self.tracker = tracker
        self.settings = settings or DEFAULT_SETTINGS
        self.patience = int(t["reacquire_patience"])
        self.accept = float(t["lost_fitness"])
        self.floor = floor_frame(getattr(tracker.scene, "up", "+z"))
        people = len(tracker.ids)
        self.wait = np.zeros(people, np.int64)  # frames before the next search of a person
        self.fails = np.zeros(people, np.int64)  # a present person's failed searches in a row
        self.confirm = np.zeros(people, np.int64)  # frames to the next look after a return (0: none)
        self.looks = np.zeros(people, np.int64)  # looks taken since the return
        self.warmup = int(t["flag_warmup"])
        self.drop = float(t["flag_confidence_drop"])
        self.seen = np.zeros(people, np.int64)  # frames tracked (for the torso's own level)
        self.level = np.zeros(people)  # mean log torso confidence of frames 2 .. warmup + 1
        self.run = np.zeros(people, np.int64)  # frames in a row the torso is under lost_fitness
        self.root = list(tracker.layout.layers[0])
        self.stats = {"carves": 0, "carve_s": 0.0, "searches": 0, "search_s": 0.0, "found": 0, "absent": 0}
        self._anatomy = None
        self._hull = None  # the hull of the last carve (its blobs' colours are sampled from it)

    # -- checkpoint -------------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        return {"reacquire_wait": self.wait.copy(), "reacquire_fails": self.fails.copy(),
                "reacquire_confirm": self.confirm.copy(), "reacquire_looks": self.looks.copy(),
                "reacquire_seen": self.seen.copy(), "reacquire_run": self.run.copy(),
                "reacquire_level": self.level.copy()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        people = len(self.tracker.ids)
        self.wait = np.array(state.get("reacquire_wait", np.zeros(people)), np.int64)
        self.fails = np.array(state.get("reacquire_fails", np.zeros(people)), np.int64)
        self.confirm = np.array(state.get("reacquire_confirm", np.zeros(people)), np.int64)
        self.looks = np.array(state.get("reacquire_looks", np.zeros(people)), np.int64)
        self.seen = np.array(state.get("reacquire_seen", np.zeros(people)), np.int64)
        self.level = np.array(state.get("reacquire_level", np.zeros(people)), float)
        self.run = np.array(state.get("reacquire_run", np.zeros(people)), np.int64)

    def threshold(self, p: int) -> float:
        """The torso confidence a search must reach to bring person ``p`` back:
        ``lost_fitness``, or less for a person whose torso reads lower from the start (half of
        ``flag_confidence_drop`` in log confidence below its mean over the frames
        2 .. ``flag_warmup`` + 1 of the run)."""
        if self.seen[p] <= self.warmup:
            return self.accept
        return min(self.accept, float(np.exp(self.level[p] - 0.5 * self.drop)))

    # -- per frame --------------------------------------------------------------------------
    def step(self, frame: int, images, sils, confidence: np.ndarray) -> np.ndarray:
        """After sampling: search for the people lost for ``reacquire_patience`` frames, the
        absent people due a look and the people due another look after coming back (module
        docstring); may replace their particle sets and change ``tracker.absent``.
        Returns the confidence (people, parts) with each person found replaced by their
        search's and 0 for the absent."""
        tr = self.tracker
        people = len(tr.ids)
        absent = tr.absent.copy()
        torso_now = np.asarray(confidence, float)[:, self.root].min(axis=1)
        warm = ~absent & (self.seen >= 1) & (self.seen <= self.warmup)
        self.level = np.where(warm, self.level + np.log(np.maximum(torso_now, 1e-9)) / self.warmup, self.level)
        self.seen = np.where(absent, self.seen, self.seen + 1)
        counted = ~absent & (self.seen > self.warmup + 1)  # not in the first frames: the pose is right there
        self.run = np.where(counted & (torso_now < self.accept), self.run + 1, 0)
        self.wait = np.maximum(self.wait - 1, 0)
        confirm = [p for p in range(people) if self.confirm[p] == 1 and not absent[p]]
        self.confirm = np.maximum(self.confirm - 1, 0)
        for p in confirm:  # the next look after this one
            self.looks[p] += 1
            self.confirm[p] = LOOKS[self.looks[p]] if self.looks[p] < len(LOOKS) else 0
        for p in np.flatnonzero(~absent & (self.run == 0)):
            self.fails[p] = 0  # the torso was found again: searches start from the patience
        lost = [p for p in range(people) if not absent[p] and self.wait[p] == 0 and self.run[p] >= self.patience]
        due = [p for p in range(people) if absent[p]]
        if all(self.wait[p] > 0 for p in due):  # every absent person is looked for together
            due = []
        confirm = [p for p in confirm if p not in lost]
        if not lost and not due and not confirm:
            return confidence
        confidence = np.array(confidence, float, copy=True)
        seekers = sorted(lost + due + confirm)
        found = self._blobs(sils)
        joints = self._joints()
        pelvis = self._pelvis_floor(joints)
        claimers = [q for q in range(people) if not absent[q] and q not in seekers]
        claimed = [any(np.hypot(*(b.floor_xy - pelvis[q])) <= CLAIM_RADIUS for q in claimers) for b in found]
        free = [b for b, c in zip(found, claimed) if not c]
        matched = self._match(seekers, free, images, sils) if free else {}
        for p in seekers:
            blob = matched.get(p)
            if blob is not None:
                new, conf = self._search(p, blob, frame)
                torso = float(conf[self.root].min())
                if absent[p]:  # a return: the torso must be found
                    ok = torso >= self.threshold(p)
                else:  # still present (lost, or another look): kept when it fits clearly better
                    ok = _better(conf, confidence[p], self.root)
                log.info("frame %d: %s searched for on the blob at %s (%.2f m)%s: torso confidence %.3f, %s",
                         frame, tr.ids[p], np.round(blob.floor_xy, 2).tolist(), blob.height,
                         f" (look {self.looks[p]} after the return)" if p in confirm else "", torso,
                         "kept" if ok else "not kept")
                if ok:
                    new.state = {k: np.zeros_like(v) for k, v in new.state.items()}  # velocities zeroed
                    tr.sets[p] = new
                    tr.absent[p] = False
                    confidence[p] = conf
                    self.stats["found"] += 1
                    if absent[p]:
                        self.confirm[p] = LOOKS[0]  # found at the edge of the views: look again later
                        self.looks[p] = 0
                    if torso >= self.threshold(p):
                        tr.lost_run[p] = 0
                        tr.lost[p] = False
                        self.run[p] = 0
                        self.fails[p] = 0
                    else:
                        self._back_off(p)
                    continue
            if absent[p]:
                self.wait[p] = CHECK_EVERY
            elif p in confirm:
                continue
            elif blob is None and not self._on_claimed(pelvis[p], found, claimed) \
                    and not self._in_view(joints[p], sils):
                tr.absent[p] = True
                self.wait[np.flatnonzero(tr.absent)] = CHECK_EVERY  # the absent are looked for together
                self.fails[p] = 0
                self.confirm[p] = 0
                self.stats["absent"] += 1
                log.info("frame %d: %s is absent (no free blob in the visual hull)", frame, tr.ids[p])
            else:
                self._back_off(p)
        confidence[tr.absent] = 0.0
        self.run[tr.absent] = 0
        tr.lost_run[tr.absent] = 0  # no recovery widening (and no draws) for the absent
        tr.lost[tr.absent] = False
        return confidence

    def _back_off(self, p: int) -> None:
        self.fails[p] += 1
        self.wait[p] = self.patience * min(2 ** int(self.fails[p] - 1), MAX_BACKOFF)

    @staticmethod
    def _on_claimed(xy: np.ndarray, found: list[Blob], claimed: list[bool]) -> bool:
        return any(c and np.hypot(*(b.floor_xy - xy)) <= CLAIM_RADIUS for b, c in zip(found, claimed))

    def _blobs(self, sils) -> list[Blob]:
        """The floor-plan blobs of the frame (none without silhouette pixels in
        :data:`MIN_VIEWS` cameras)."""
        views = sum(int(np.count_nonzero(s)) >= MIN_PIXELS for s in sils)
        if views < min(MIN_VIEWS, len(sils)):
            return []
        t0 = time.perf_counter()
        hull = carve(self.tracker.scene.rig, sils, getattr(self.tracker.scene, "up", "+z"), cell=CELL,
                     margin=-REACH, min_views=min(MIN_VIEWS, len(sils)))
        out = blobs(hull)
        self._hull = hull
        self.stats["carves"] += 1
        self.stats["carve_s"] += time.perf_counter() - t0
        return out

    def _joints(self) -> list[np.ndarray]:
        """Each person's joints (J, 3) of the mean of their current particle set."""
        tr = self.tracker
        return [np.asarray(body.joints(body.constrain(mean_pose(tr.layout, s)[None], None)[0]), float)
                for body, s in zip(tr.bodies, tr.sets)]

    def _pelvis_floor(self, joints: list[np.ndarray]) -> np.ndarray:
        """(people, 2) floor coordinates of each person's pelvis (the mean joint for a body
        model without one)."""
        k = _pelvis_index(self.tracker.layout)
        return np.stack([self.floor.to_floor(j[k] if k is not None else j.mean(axis=0))[:2] for j in joints])

    def _in_view(self, joints: np.ndarray, sils) -> bool:
        """Whether the silhouettes still show someone where the person is estimated: in at
        least :data:`MIN_VIEWS` cameras the box of the projected joints (widened by a fifth)
        holds :data:`MIN_PIXELS` silhouette pixels and :data:`IN_VIEW_FILL` of its area. A
        person whose hull blob is missing but who is still seen there (masks with holes, a
        hull that does not close on real footage) is not reported absent."""
        views = 0
        for cam, sil in zip(self.tracker.scene.rig, sils):
            front = cam.depth(joints) > 0
            if not front.any():
                continue
            uv = cam.project(joints[front])
            lo, hi = uv.min(axis=0), uv.max(axis=0)
            pad = 0.1 * (hi - lo) + 2.0
            h, w = np.asarray(sil).shape[:2]
            u0, v0 = (int(np.clip(np.floor(x), 0, m)) for x, m in zip(lo - pad, (w, h)))
            u1, v1 = (int(np.clip(np.ceil(x), 0, m)) for x, m in zip(hi + pad, (w, h)))
            if u1 <= u0 or v1 <= v0:
                continue
            count = int(np.count_nonzero(np.asarray(sil)[v0:v1, u0:u1]))
            if count >= MIN_PIXELS and count >= IN_VIEW_FILL * (u1 - u0) * (v1 - v0):
                views += 1
        return views >= min(MIN_VIEWS, len(sils))

    def _match(self, seekers: list[int], free: list[Blob], images, sils) -> dict[int, Blob]:
        """Seeker -> blob by height and colour (:func:`match_blobs`, partial)."""
        from stratapose.tracking.init_search import match_blobs

        tr = self.tracker
        people = [(p, tr.bodies[p].person.height) for p in seekers]
        colour = None
        if len(free) > 1 or len(seekers) > 1:
            sigs = self._signatures(seekers)
            if any(s is not None for s in sigs):
                from stratapose.tracking.blob_colour import blob_colour_costs

                colour = blob_colour_costs(tr.scene.rig, images, sils, self._hull, free, sigs)
        return match_blobs(people, free, colour, partial=True, tolerance=HEIGHT_TOLERANCE)

    def _signatures(self, seekers: list[int]) -> list:
        """Each seeker's colour signature: from the run's colour model, else the scene's
        ``people/<id>.colour.npz``, else None."""
        from stratapose.tracking.blob_colour import load_signature, person_signature

        tr = self.tracker
        out = []
        for p in seekers:
            model = tr.colour_models[p] if p < len(tr.colour_models) else None
            if model is not None:
                out.append(person_signature(model, list(tr.layout.parts)))
                continue
            path = tr.colour_path(tr.ids[p])
            out.append(load_signature(path) if path is not None else None)
        return out

    # -- the search ---------------------------------------------------------------------------
    def _anatomy_cue(self):
        if self._anatomy is None:
            from stratapose.tracking.init_search import AnatomyCue

            tr = self.tracker
            self._anatomy = AnatomyCue(SimpleNamespace(layout=tr.layout, bodies=tr.bodies), {})
        return self._anatomy

    def _evaluator(self, p: int):
        """The tracker's evaluation with the anatomy prior added to person ``p``'s cost:
        ``log f = -(beta C + beta w A)^2`` (C the run's cost, A the prior's)."""
        from stratapose.plugin.protocols import ABSTAIN

        tr = self.tracker
        w = float(self.settings.anatomy_weight)
        cue = self._anatomy_cue()

        def evaluate(params_list, layer: int) -> LayerFitness:
            out = tr._evaluate(params_list, layer)
            parts = tuple(tr.layout.layers[layer])
            if w <= 0 or not any(g.kind == "angle" and g.part in parts for g in tr.layout.groups):
                return out
            params = np.stack(params_list)

            def build():
                return np.ascontiguousarray(np.stack([b.transforms(x, None) for b, x in zip(tr.bodies, params_list)]),
                                            np.float32)

            sums, counts = cue.evaluate(ParticleBatch(layer, parts, params, build=build, layout=tr.layout))
            prior = np.where(counts[p] > ABSTAIN / 2, sums[p], 0.0).T.astype(float)  # (L, N)
            beta = tr.beta[list(parts)][:, None]
            log_f = out.log_f.copy()
            log_f[p] = -np.square(np.sqrt(-log_f[p]) + beta * w * prior)
            return LayerFitness(log_f, out.abstained)

        return evaluate

    def _search(self, p: int, blob: Blob, frame: int) -> tuple[ParticleSet, np.ndarray]:
        """Person ``p``'s particle set found on ``blob`` in this frame and its confidence
        (parts,) at the last step; the others held at their estimates. The steps of
        ``stratapose init``'s search, shorter: anneal from the wide prior, refine the pose found
        and its front-back twin and keep the better, then search the limbs again from their
        prior with the torso held, keeping each limb where it fits better."""
        from stratapose.tracking.init_search import InitSettings, _prior_params, mirror_labels

        t0 = time.perf_counter()
        tr = self.tracker
        s = self.settings
        layout = tr.layout
        body = tr.bodies[p]
        n, n_parts = tr.n, layout.n_parts
        held = [body_q.constrain(mean_pose(layout, sq)[None], None)[0] for body_q, sq in zip(tr.bodies, tr.sets)]
        evaluate = self._evaluator(p)
        prior = InitSettings(particles=n)
        zero = {k: np.zeros((n,) + tuple(v)) for k, v in tr.state_shapes.items()}
        # the search's own generator, from the run's seed, the frame and the person: the run's
        # stream is not drawn from, so a search that is not kept changes nothing
        rng = np.random.default_rng([tr.seed, int(frame), int(p)])

        def anneal(ps: ParticleSet, scales, scored: int = 0) -> tuple[ParticleSet, np.ndarray, np.ndarray]:
            """``ps`` sampled on the frame once per noise scale (a float or (parts,)); the last
            set, its confidence (parts,) and the summed log confidence of the last ``scored``
            steps (parts,)."""
            scales = list(scales)
            conf = np.zeros(n_parts)
            score = np.zeros(n_parts)
            for k, scale in enumerate(scales):
                ps = ParticleSet(ps.params, ps.fitness, {key: np.zeros_like(v) for key, v in ps.state.items()})
                sets = list(tr.sets)
                sets[p] = ps
                noise = [None] * len(sets)
                noise[p] = np.broadcast_to(np.asarray(scale, float), (n, n_parts)).copy()
                out = sample_subset(lambda *a: tr._sample(*a, rng=rng), sets, evaluate, tr, [p], held, noise)
                ps, conf = out.sets[p], out.confidence[p]
                if k >= len(scales) - scored:
                    score += np.log(np.maximum(conf, 1e-9))
            return ps, conf, score

        def estimate(ps: ParticleSet) -> np.ndarray:
            return body.constrain(mean_pose(layout, ps)[None], None)[0]

        start = ParticleSet(body.constrain(_prior_params(tr, p, body.person, blob, self.floor, rng, prior), None),
                            np.ones((n, n_parts)), dict(zero))
        ps, _, _ = anneal(start, np.geomspace(s.start_scale, s.end_scale, s.iterations))
        twin_joints = mirror_labels(np.asarray(body.joints(estimate(ps)), float)[:15])
        twin = body.constrain(np.asarray(body.params_from_joints(twin_joints[None]), float), None)[0]
        refine = np.geomspace(s.refine_scale, s.end_scale, s.refine)
        root = self.root
        limbs = [part for part in range(n_parts) if part not in root]
        cols = [c for part in limbs for c in layout.part_params(part)]
        is_root = np.isin(np.arange(n_parts), root)
        restart = [np.where(is_root, s.end_scale, x) for x in np.geomspace(s.start_scale, s.end_scale, s.restart)]

        def polish(ps: ParticleSet) -> tuple[ParticleSet, np.ndarray, np.ndarray]:
            """Refine, then restart the limbs ``limb_restarts`` times (each limb kept from a
            restart only where its score improved)."""
            ps, conf, score = anneal(ps, refine, min(3, s.refine))
            for _ in range(s.limb_restarts):
                draw = _prior_params(tr, p, body.person, blob, self.floor, rng, prior)
                x = ps.params.copy()
                x[:, cols] = draw[:, cols]
                new, new_conf, new_score = anneal(ParticleSet(body.constrain(x, None), ps.fitness.copy(), dict(zero)),
                                                  restart, min(3, s.restart))
                for part in limbs:
                    if new_score[part] > score[part]:
                        score[part], conf[part] = new_score[part], new_conf[part]
                        continue
                    pc = list(layout.part_params(part))
                    new.params[:, pc] = ps.params[:, pc]
                    new.fitness[:, part] = ps.fitness[:, part]
                ps = new
            return ps, conf, score

        # the pose found and its front-back twin, each polished; the better is kept
        runs = [polish(begin) for begin in (ps, ParticleSet.at(twin, n, n_parts, tr.state_shapes))]
        ps, conf, _ = max(runs, key=lambda r: float(r[2].sum()))
        self.stats["searches"] += 1
        self.stats["search_s"] += time.perf_counter() - t0
        return ps, conf
