"""Limb re-search: a limb lost for a while is searched for again on the current frame with
the start-pose search's limb restarts, the torso held (docs/recovery.md, "Limb re-search").

Called by the tracker once per frame after sampling and re-acquisition (:meth:`LimbSearch.step`).

Trigger
    A limb part (any part outside the body model's root layer) of a present person whose
    confidence has been below ``tracker.lost_fitness`` for ``tracker.limb_search_patience``
    frames in a row (the tracker's recovery counter ``lost_run``). After each search the
    part waits ``patience`` frames, doubling after every further search up to
    :data:`MAX_BACKOFF` times, until its confidence rises above ``lost_fitness`` again
    (some parts, such as a thin arm seen small, read below it even when aligned: they are
    searched again less and less often).

Search (of one person, the others held at their estimates, :mod:`stratapose.tracking.subset`)
    1. The person's current particle set is sampled on the frame again ``scored`` times with
       the noise at ``end_scale`` times the dynamics': its score per part is the summed log
       confidence of those steps.
    2. ``restarts`` times: every limb is drawn again from ``stratapose init``'s wide prior
       (hands and feet near hanging for half the particles, anywhere within reach for the
       other half), the torso kept, and annealed over ``steps`` steps from ``start_scale``
       to ``end_scale`` (the torso's noise at ``end_scale`` throughout), with the run's cues
       plus the init search's anatomy prior (knees forward, elbows back); scored as in 1.
    3. Each lost limb is taken from the restart where its score beats the current one by
       ``tracker.limb_search_margin`` (in summed log confidence over the ``scored`` steps: 3
       is a confidence e times higher at each); every other part keeps the particles of the
       set of step 1. The velocities of a limb taken restart at zero. When no limb is taken
       the person's particle set stays as sampling left it.

No new random stream: the tracker's generator draws everything, so a run is repeatable.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from stratapose.tracking.estimate import mean_pose
from stratapose.tracking.hull import Blob, floor_frame
from stratapose.tracking.particles import ParticleSet
from stratapose.tracking.subset import sample_subset

log = logging.getLogger(__name__)

__all__ = ["LimbSearchSettings", "LimbSearch", "MAX_BACKOFF"]

#: A part's repeated searches back off to at most this many times the patience.
MAX_BACKOFF = 8


@dataclass(frozen=True)
class LimbSearchSettings:
    """Settings of one limb re-search (module docstring)."""

    restarts: int = 2
    steps: int = 12
    scored: int = 3
    start_scale: float = 4.0
    end_scale: float = 0.5


DEFAULT_SETTINGS = LimbSearchSettings()


class LimbSearch:
    """The limb re-search of one tracker (``tracker.limb_search``); its waits go into the
    checkpoint (:meth:`state`, :meth:`restore`)."""

    def __init__(self, tracker, settings: LimbSearchSettings | None = None) -> None:
        self.tracker = tracker
        self.settings = settings or DEFAULT_SETTINGS
        self.patience = int(tracker.cfg["tracker"]["limb_search_patience"])
        self.margin = float(tracker.cfg["tracker"]["limb_search_margin"])
        shape = (len(tracker.ids), tracker.layout.n_parts)
        self.wait = np.zeros(shape, np.int64)
        self.fails = np.zeros(shape, np.int64)  # searches of a part since it was last above lost_fitness
        root = set(tracker.layout.layers[0])
        self.limbs = [part for part in range(tracker.layout.n_parts) if part not in root]
        self.floor = floor_frame(getattr(tracker.scene, "up", "+z"))
        self.stats = {"searches": 0, "search_s": 0.0, "improved": 0}
        self._evaluators: dict[int, object] = {}

    def state(self) -> dict[str, np.ndarray]:
        return {"limb_search_wait": self.wait.copy(), "limb_search_fails": self.fails.copy()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.wait = np.array(state.get("limb_search_wait", np.zeros_like(self.wait)), np.int64)
        self.fails = np.array(state.get("limb_search_fails", np.zeros_like(self.fails)), np.int64)

    def step(self, frame: int, confidence: np.ndarray) -> np.ndarray:
        """Search the limbs due (module docstring); returns the confidence (people, parts)
        with each limb taken from a search replaced by its search's."""
        tr = self.tracker
        self.wait = np.maximum(self.wait - 1, 0)
        absent = getattr(tr, "absent", np.zeros(len(tr.ids), bool))
        due = np.zeros_like(self.wait, bool)
        due[:, self.limbs] = (tr.lost_run[:, self.limbs] >= self.patience) & (self.wait[:, self.limbs] == 0)
        due[absent] = False
        self.fails[tr.lost_run == 0] = 0
        if not due.any():
            return confidence
        confidence = np.array(confidence, float, copy=True)
        for p in np.flatnonzero(due.any(axis=1)):
            parts = [int(k) for k in np.flatnonzero(due[p])]
            taken, conf = self._search(int(p), parts)
            for part in parts:
                if part in taken:
                    confidence[p, part] = conf[part]
                    self.stats["improved"] += 1
                self.fails[p, part] += 1
                self.wait[p, part] = self.patience * min(2 ** int(self.fails[p, part] - 1), MAX_BACKOFF)
            log.info("frame %d: %s: limbs %s searched again; taken: %s", frame, tr.ids[p],
                     ", ".join(tr.layout.parts[k] for k in parts), ", ".join(tr.layout.parts[k] for k in taken) or "none")
        return confidence

    def _evaluator(self, p: int):
        """The run's evaluation with the init search's anatomy prior on person ``p``."""
        if p not in self._evaluators:
            from stratapose.tracking.reacquire import Reacquisition

            source = self.tracker.reacquire or Reacquisition(self.tracker)
            self._evaluators[p] = source._evaluator(p)
        return self._evaluators[p]

    def _search(self, p: int, parts: list[int]) -> tuple[list[int], np.ndarray]:
        """Search person ``p``'s limbs; replaces its particle set where a lost limb in
        ``parts`` improved. Returns the parts taken and the confidence (parts,) of the set
        kept at its last step."""
        from stratapose.tracking.init_search import InitSettings, _prior_params

        t0 = time.perf_counter()
        tr = self.tracker
        s = self.settings
        layout = tr.layout
        body = tr.bodies[p]
        n, n_parts = tr.n, layout.n_parts
        held = [b.constrain(mean_pose(layout, sq)[None], None)[0] for b, sq in zip(tr.bodies, tr.sets)]
        evaluate = self._evaluator(p)
        is_root = np.isin(np.arange(n_parts), list(layout.layers[0]))

        def anneal(ps: ParticleSet, scales) -> tuple[ParticleSet, np.ndarray, np.ndarray]:
            scales = list(scales)
            conf, score = np.zeros(n_parts), np.zeros(n_parts)
            for k, scale in enumerate(scales):
                sets = list(tr.sets)
                sets[p] = ps
                noise = [None] * len(sets)
                noise[p] = np.broadcast_to(np.asarray(scale, float), (n, n_parts)).copy()
                out = sample_subset(tr._sample, sets, evaluate, tr, [p], held, noise)
                ps, conf = out.sets[p], out.confidence[p]
                if k >= len(scales) - s.scored:
                    score += np.log(np.maximum(conf, 1e-9))
            return ps, conf, score

        current, conf, score = anneal(tr.sets[p].copy(), [s.end_scale] * s.scored)
        pelvis = np.asarray(body.joints(held[p]), float)[layout.joints.index("pelvis")] \
            if "pelvis" in layout.joints else held[p][:3]
        fa, fb, _ = self.floor.to_floor(pelvis)
        blob = Blob(self.floor.to_world(fa, fb, 0.0), np.array([fa, fb]), body.person.height, 0.0)
        prior = InitSettings(particles=n)
        cols = [c for part in self.limbs for c in layout.part_params(part)]
        schedule = [np.where(is_root, s.end_scale, x) for x in np.geomspace(s.start_scale, s.end_scale, s.steps)]
        taken: list[int] = []
        for _ in range(s.restarts):
            draw = _prior_params(tr, p, body.person, blob, self.floor, tr.rng, prior)
            x = current.params.copy()
            x[:, cols] = draw[:, cols]
            zero = {k: np.zeros_like(v) for k, v in current.state.items()}
            new, new_conf, new_score = anneal(ParticleSet(body.constrain(x, None), current.fitness.copy(), zero),
                                              schedule)
            better = [part for part in parts if new_score[part] > score[part] + self.margin]
            for part in better:  # take the limb (its particles, fitness and zeroed state)
                pc = list(layout.part_params(part))
                current.params[:, pc] = new.params[:, pc]
                current.fitness[:, part] = new.fitness[:, part]
                for key, owner in tr.state_parts.items():
                    if owner == part:
                        current.state[key] = np.zeros_like(current.state[key])
                score[part], conf[part] = new_score[part], new_conf[part]
                if part not in taken:
                    taken.append(part)
        if taken:
            tr.sets[p] = current
        self.stats["searches"] += 1
        self.stats["search_s"] += time.perf_counter() - t0
        return sorted(taken), conf
