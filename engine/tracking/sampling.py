"""Hierarchical stochastic sampling, one frame (method notes, steps 1-7).

The driver is fixed (not a plugin): it knows layers and weights, the body model knows the
body. Every person has its own particle set; all persons of a frame share one batched
evaluation per layer. The layers come from the body model (``BodyLayout.layers``; paper-22's
are the torso, then the four limbs). The steps, named as in the notes for the root layer A
and each later layer B:

1. propagate A (the dynamics of the root layer's parts);
2. weight A by its fitness and :func:`resample` A;
3. propagate B driven by slot i's A transition (B's parameters are relative to their
   parents, so they ride on the new root);
4. weight every B part with its trunk;
5. :func:`compromise` -- resample the trunk (every layer so far) by max (or product, mean)
   over the B parts;
6. resample each B part by its own fitness;
7. :func:`recombine` -- B particles back to their parent slot where it survived step 5,
   otherwise to a random free slot.

With an adaptive budget (:mod:`stratapose.tracking.budget`), a layer whose parts fell gets
extra passes after its resampling (step 2 for the root, 7 for the others): a Metropolis move
of the parts in need, particle by particle, within the frame's fixed number of passes.

With more than two layers, steps 3-7 repeat per later layer, the trunk growing by each.
Fitness is kept in the log domain: ``log f = -(beta C)^2``. When the proposal drew some
particles from another distribution than the dynamics (the image proposals of
:mod:`stratapose.tracking.proposals`), it returns their log importance weights, which are
added to the log fitness in every resampling step (2, 5 and 6); the fitness carried to the
estimate and the confidence stay the cues' own.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from stratapose.tracking.particles import ParticleSet
from stratapose.tracking.resampling import normalise_log_weights



def resample(log_f: np.ndarray, resampler: Callable, rng: np.random.Generator) -> np.ndarray:
    """Ancestor indices (N,) from log fitness (N,)."""
    return resampler(normalise_log_weights(log_f), rng)


def compromise(log_fb: np.ndarray, mode: str = "max") -> np.ndarray:
    """Step 5 weights of A from the B parts' log fitness.

    Parameters
    ----------
    log_fb : (4, N)
    mode : "max" (the paper's best fitness amongst the B parts), "product" or "mean".

    Returns
    -------
    (N,) log weights.
    """
    if mode == "max":
        return log_fb.max(axis=0)
    if mode == "product":
        return log_fb.sum(axis=0)
    if mode == "mean":
        m = log_fb.max(axis=0)
        return m + np.log(np.mean(np.exp(log_fb - m), axis=0))
    raise ValueError(f"compromise: expected max, product or mean, got {mode!r}")


def _group_ranks(g: np.ndarray) -> np.ndarray:
    """Rank of each element among the elements with the same value, in index order."""
    n = g.size
    order = np.argsort(g, kind="stable")
    sg = g[order]
    first = np.searchsorted(sg, sg, side="left")
    ranks = np.empty(n, np.int64)
    ranks[order] = np.arange(n) - first
    return ranks


def recombine(a_parent: np.ndarray, b_parent: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Step 7: which resampled B particle goes to each slot.

    Parameters
    ----------
    a_parent : (N,) int
        Step-5 ancestor (a step-4 slot) of each A slot.
    b_parent : (N,) int
        Step-4 slot of each resampled B particle (step 6), in resampled order.
    rng
        The run's generator (the permutation of the unmatched ones).

    Returns
    -------
    (N,) int: ``order[k]`` is the index into the resampled B particles placed in slot k.
    The r-th B particle (in order) whose parent is j fills the r-th slot (in slot order)
    whose step-5 ancestor is j; the rest fill the remaining slots in a random permutation.
    """
    n = a_parent.size
    a_parent = a_parent.astype(np.int64)
    b_parent = b_parent.astype(np.int64)
    count_a = np.bincount(a_parent, minlength=n)
    count_b = np.bincount(b_parent, minlength=n)
    rank_a = _group_ranks(a_parent)
    order_b = np.argsort(b_parent, kind="stable")  # B particles by parent, in order within one
    start_b = np.concatenate([[0], np.cumsum(count_b)[:-1]])
    # slot k takes the rank_a[k]-th B particle of its ancestor, when that parent has so many
    slot_matched = rank_a < count_b[a_parent]
    b_matched = _group_ranks(b_parent) < count_a[b_parent]
    order = np.full(n, -1, np.int64)
    order[slot_matched] = order_b[start_b[a_parent[slot_matched]] + rank_a[slot_matched]]
    free = np.nonzero(~slot_matched)[0]
    rest = np.nonzero(~b_matched)[0]
    order[free] = rest[rng.permutation(rest.size)]
    return order


@dataclass(frozen=True)
class LayerFitness:
    """What the evaluator returns for one layer.

    Attributes
    ----------
    log_f : (people, L, N) float64
        Log fitness of every part of the layer for every particle.
    abstained : (people, L) bool or None
        Parts on which every cue abstained for every particle: their log fitness is 0 (the
        part follows its dynamics alone) and their confidence 0.
    """

    log_f: np.ndarray
    abstained: np.ndarray | None = None


#: ``evaluate(params_per_person, layer) -> LayerFitness`` (or a bare (people, L, N) array).
Evaluator = Callable[[Sequence[np.ndarray], int], "LayerFitness | np.ndarray"]


class Proposal(Protocol):
    """What the driver asks of the dynamics and body model (the tracker wraps both)."""

    def propagate(self, person: int, layer: int, params: np.ndarray, state: dict[str, np.ndarray],
                  rng: np.random.Generator, scale: np.ndarray) -> tuple:
        """``(proposed params (N, P), new state of the layer's parts)``, or with a third item,
        the log importance weights (N, L) of the layer's parts (None: all zero) when some
        particles were drawn from another proposal than the prior (the image proposals,
        :mod:`stratapose.tracking.proposals`)."""
        ...

    def perturb(self, person: int, layer: int, params: np.ndarray, rng: np.random.Generator,
                scale: np.ndarray) -> np.ndarray:
        """The layer's parts moved by the dynamics' noise alone (no drift, no state change),
        through the body model's constraint: (N, P). Only asked for with a budget."""
        ...


def _proposed(out: tuple) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray | None]:
    """``(params, state, log_w or None)`` of a proposal's answer (two or three items)."""
    if len(out) == 3:
        return out[0], out[1], (None if out[2] is None else np.asarray(out[2], float))
    return out[0], out[1], None


@dataclass
class FrameOutcome:
    """What one frame of sampling produced, per person.

    Attributes
    ----------
    sets : list of ParticleSet
        The recombined particle sets (kept for the next frame).
    confidence : (people, parts)
        Best fitness of each part at its weighting step (root at step 2, the others at
        step 4); 0 where every cue abstained.
    """

    sets: list[ParticleSet]
    confidence: np.ndarray


def _layer_fitness(out) -> tuple[np.ndarray, np.ndarray | None]:
    if isinstance(out, LayerFitness):
        return out.log_f, out.abstained
    return np.asarray(out), None


def _confidence(log_f: np.ndarray, abstained: np.ndarray | None) -> np.ndarray:
    conf = np.exp(log_f.max(axis=-1))
    return conf if abstained is None else np.where(abstained, 0.0, conf)


def sample_frame(
    sets: Sequence[ParticleSet],
    evaluate: Evaluator,
    proposal: Proposal,
    layers: Sequence[Sequence[int]],
    part_params: Sequence[Sequence[int]],
    resampler: Callable,
    rng: np.random.Generator,
    compromise_mode: str = "max",
    scales: Sequence[np.ndarray] | None = None,
    state_parts: dict[str, int] | None = None,
    weight_exponent: float = 1.0,
    budget=None,
) -> FrameOutcome:
    """Run steps 1-7 for every person.

    Parameters
    ----------
    sets
        One particle set per person, all with the same particle count N and layout.
    evaluate
        ``evaluate(params list, layer) -> LayerFitness`` with ``log_f`` (people, L, N), L the
        layer's part count, in the layer's part order.
    proposal
        ``proposal.propagate(person, layer, params, state, rng, scale)`` (dynamics, then the
        body model's constraint, then the state update).
    layers
        Part indices per layer, root first (``BodyLayout.layers``).
    part_params
        Per part, its parameter indices.
    scales
        Per person (N, parts) noise multipliers (a lost part's dynamics are widened for some).
    state_parts
        State key -> owning part (the dynamics model's ``StateSpec``).
    weight_exponent
        Particles are weighted by fitness to this power (in every resampling, the compromise
        and the fitness carried to the estimate); 1 is the paper. The confidence is the
        fitness itself (``tracker.weight_exponent``).
    budget
        The adaptive budget (:class:`stratapose.tracking.budget.Budget`: ``wanted``,
        ``spend``, ``scale``), or None: one pass per layer.
    """
    g = float(weight_exponent)
    people = len(sets)
    n_parts = sets[0].fitness.shape[1]
    owner = dict(state_parts or {})
    conf = np.zeros((people, n_parts))

    def scale_of(p: int, layer: Sequence[int], n: int) -> np.ndarray:
        if scales is None:
            return np.ones((n, len(layer)))
        return np.asarray(scales[p])[:, list(layer)]

    def corrected(log_f: np.ndarray, log_ws: list) -> np.ndarray:
        """The log weights of resampling: log fitness plus each particle's log importance
        weight (where a proposal gave one)."""
        if all(w is None for w in log_ws):
            return log_f
        out = log_f.copy()
        for p, w in enumerate(log_ws):
            if w is not None:
                out[p] += w.T
        return out

    # 1. propagate A
    root = list(layers[0])
    cols0 = [c for part in root for c in part_params[part]]
    props, news, iws = [], [], []
    for p, s in enumerate(sets):
        x, st, iw = _proposed(proposal.propagate(p, 0, s.params, s.state, rng, scale_of(p, root, s.n)))
        props.append(x)
        news.append(st)
        iws.append(iw)
    # 2. weight A, resample A
    log_f, abst = _layer_fitness(evaluate(props, 0))
    conf[:, root] = _confidence(log_f, abst)
    if g != 1.0:
        log_f = g * log_f  # log weights from here on
    log_r = corrected(log_f, iws)
    trunk: list[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]] = []
    for p, s in enumerate(sets):
        w = log_r[p, 0] if len(root) == 1 else log_r[p].sum(axis=0)
        idx = resample(w, resampler, rng)
        params = s.params.copy()  # 3. slot i keeps its own B, with the root now in slot i
        params[:, cols0] = props[p][np.ix_(idx, cols0)]
        logfit = np.zeros_like(s.fitness)  # every part is set by its own layer
        logfit[:, root] = log_f[p][:, idx].T
        state = dict(s.state)
        for key, v in news[p].items():
            state[key] = v[idx]
        trunk.append((params, logfit, state))
    if budget is not None:
        _extra_passes(0, root, trunk, conf, evaluate, proposal, part_params, budget, rng, g)
    for j in range(1, len(layers)):
        layer = list(layers[j])
        # 3. propagate B driven by slot i's A transition
        props, news, iws = [], [], []
        for p, (params, _, state) in enumerate(trunk):
            x, st, iw = _proposed(proposal.propagate(p, j, params, state, rng, scale_of(p, layer, params.shape[0])))
            props.append(x)
            news.append(st)
            iws.append(iw)
        # 4. weight every B part with its trunk
        log_f, abst = _layer_fitness(evaluate(props, j))
        conf[:, layer] = _confidence(log_f, abst)
        if g != 1.0:
            log_f = g * log_f
        log_r = corrected(log_f, iws)
        for p, (_, logfit, state) in enumerate(trunk):
            # 5. compromise resampling of the trunk
            a5 = resample(compromise(log_r[p], compromise_mode), resampler, rng)
            params = props[p][a5].copy()
            logfit = logfit[a5]
            state = {k: v[a5] for k, v in state.items()}
            for k, part in enumerate(layer):
                # 6. resample B part k by its own fitness
                b6 = resample(log_r[p, k], resampler, rng)
                # 7. recombine
                order = recombine(a5, b6, rng)
                src = b6[order]
                cols = list(part_params[part])
                params[:, cols] = props[p][src[:, None], cols]
                for key, v in news[p].items():
                    if owner.get(key) == part:
                        state[key] = v[src]
                logfit[:, part] = log_f[p, k, src]
            trunk[p] = (params, logfit, state)
        if budget is not None:
            _extra_passes(j, layer, trunk, conf, evaluate, proposal, part_params, budget, rng, g)
    new_sets = [ParticleSet(params, np.exp(logfit), state) for params, logfit, state in trunk]
    return FrameOutcome(new_sets, conf)


def _extra_passes(j: int, layer: Sequence[int], trunk: list, conf: np.ndarray, evaluate: Evaluator,
                  proposal: Proposal, part_params: Sequence[Sequence[int]], budget, rng: np.random.Generator,
                  g: float) -> None:
    """The budget's passes of layer ``j`` (:mod:`stratapose.tracking.budget`), in place.

    Parameters
    ----------
    trunk : per person ``(params (N, P), weighted log fitness (N, parts), state)``; the moves
        taken replace rows of the parts' columns and log fitness.
    conf : (people, parts) the frame's confidence, read only: the passes leave it as the
        weighting step gave it (the recovery and the lost flag judge the frame by it); the
        need of a further pass is judged by the best fitness so far, the passes' included.
    """
    layer = list(layer)
    best = conf[:, layer].copy()
    while True:
        need = budget.wanted(layer, best)
        if not need.any():
            return
        budget.spend(need)
        props = []
        for p, (params, _, _) in enumerate(trunk):
            if not need[p].any():
                props.append(params)  # evaluated with the others, never used
                continue
            n = params.shape[0]
            scale = np.repeat(np.where(need[p], float(budget.scale), 0.0)[None], n, axis=0)
            x = np.array(proposal.perturb(p, j, params, rng, scale), float, copy=True)
            for k, part in enumerate(layer):
                if not need[p, k]:  # the parts not in need keep their particles exactly
                    cols = list(part_params[part])
                    x[:, cols] = params[:, cols]
            props.append(x)
        log_f, abst = _layer_fitness(evaluate(props, j))
        for p, (params, logfit, _) in enumerate(trunk):
            for k, part in enumerate(layer):
                if not need[p, k] or (abst is not None and abst[p, k]):
                    continue
                new = g * log_f[p, k]
                take = new - logfit[:, part] > np.log1p(-rng.random(new.size))
                cols = list(part_params[part])
                params[np.ix_(take, cols)] = props[p][np.ix_(take, cols)]
                logfit[take, part] = new[take]
                best[p, k] = max(best[p, k], float(np.exp(log_f[p, k].max())))
