"""Hierarchical stochastic sampling, one frame (method notes, steps 1-7).

The driver is fixed (not a plugin). Every person has its own particle set;
all persons of a frame share one batched evaluation per layer: layer A (the
torso) and layer B (the four limbs). The steps are named as in the notes:

1. :func:`propagate_a` — torso dynamics h_a;
2. weight A by f_a and :func:`resample` A;
3. :func:`propagate_b` — each limb of slot i driven by slot i's A transition
   (B parameters are torso-relative numbers, so they ride on the new torso);
4. weight every B part with its torso;
5. :func:`compromise` — resample A by max (or product, mean) over the B parts;
6. resample each B part by its own fitness;
7. :func:`recombine` — B particles back to their parent A slot where it
   survived step 5, otherwise to a random free slot.

Fitness is kept in the log domain: ``log f = -(beta C)^2``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from stratapose.tracking.particles import N_LIMBS, ParticleSet
from stratapose.tracking.resampling import normalise_log_weights

#: ``evaluate(params_per_person, layer) -> log fitness (people, L, N)``; layer "A" or "B".
Evaluator = Callable[[Sequence[np.ndarray], str], np.ndarray]

LIMB_PARAM_INDEX = np.array([[6 + 4 * k + j for j in range(4)] for k in range(N_LIMBS)])  # (4, 4)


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


@dataclass
class FrameOutcome:
    """What one frame of sampling produced, per person.

    Attributes
    ----------
    sets : list of ParticleSet
        The recombined particle sets (kept for the next frame).
    confidence : (people, 5)
        Best fitness of each part at its weighting step (torso at step 2, limbs at step 4).
    """

    sets: list[ParticleSet]
    confidence: np.ndarray


def sample_frame(
    sets: Sequence[ParticleSet],
    evaluate: Evaluator,
    dynamics,
    resampler: Callable,
    rng: np.random.Generator,
    compromise_mode: str = "max",
    torso_scale: np.ndarray | None = None,
    limb_scale: np.ndarray | None = None,
    constrain: Callable[[int, np.ndarray], np.ndarray] | None = None,
    weight_exponent: float = 1.0,
) -> FrameOutcome:
    """Run steps 1-7 for every person.

    Parameters
    ----------
    sets
        One particle set per person, all with the same particle count N.
    evaluate
        Layer evaluator: ``evaluate(params list, "A" | "B") -> log fitness (people, L, N)``
        with L = 1 for A and 4 for B.
    dynamics
        Object with ``propagate_torso``, ``propagate_limbs``, ``update_velocity``.
    torso_scale, limb_scale : per person (N,) and (N, 4) arrays, or None
        Noise multipliers per particle (a lost part's dynamics are widened for some).
    constrain
        ``constrain(person, params (N, 22)) -> params``, applied after step 3 (the body
        model clamps hand and foot targets into reach).
    weight_exponent
        Particles are weighted by fitness to this power (in every resampling, the compromise
        and the fitness carried to the estimate); 1 is the paper. The confidence is the
        fitness itself, so the sampler's selectivity and the reported confidence can be set
        apart (``tracker.weight_exponent``).
    """
    g = float(weight_exponent)
    people = len(sets)
    ts = [1.0] * people if torso_scale is None else torso_scale
    ls = [None] * people if limb_scale is None else limb_scale

    # 1. propagate A
    prop_a = [dynamics.propagate_torso(s.params, rng, ts[p], s.torso_velocity) for p, s in enumerate(sets)]
    # 2. weight A, resample A
    log_fa = evaluate(prop_a, "A")  # (people, 1, N)
    conf = np.zeros((people, 5))
    conf[:, 0] = np.exp(log_fa[:, 0].max(axis=-1))
    if g != 1.0:
        log_fa = g * log_fa  # log weights from here on
    b_input, a_fit, a_vel = [], [], []
    for p, s in enumerate(sets):
        idx = resample(log_fa[p, 0], resampler, rng)
        combined = s.params.copy()  # 3. slot i keeps its own B, with the torso now in slot i
        combined[:, 0:6] = prop_a[p][idx, 0:6]
        b_input.append(combined)
        a_fit.append(log_fa[p, 0, idx])
        a_vel.append(dynamics.update_torso_velocity(s.params, prop_a[p])[idx])
    # 3. propagate B driven by slot i's A transition
    prop_b = [dynamics.propagate_limbs(b_input[p], s.velocity, rng, ls[p]) for p, s in enumerate(sets)]
    if constrain is not None:
        prop_b = [constrain(p, x) for p, x in enumerate(prop_b)]
    # 4. weight every B part with its torso
    log_fb = evaluate(prop_b, "B")  # (people, 4, N)
    conf[:, 1:] = np.exp(log_fb.max(axis=-1))
    if g != 1.0:
        log_fb = g * log_fb
    new_sets = []
    for p, s in enumerate(sets):
        # 5. compromise resampling of A
        a5 = resample(compromise(log_fb[p], compromise_mode), resampler, rng)
        params = prop_b[p][a5].copy()
        f_torso = np.exp(a_fit[p][a5])
        velocity = np.empty_like(s.velocity)
        f_limbs = np.empty((s.n, N_LIMBS))
        new_vel = dynamics.update_velocity(s.params, prop_b[p])  # (N, 4, 3) per step-4 slot
        for k in range(N_LIMBS):
            # 6. resample B part k by its own fitness
            b6 = resample(log_fb[p, k], resampler, rng)
            # 7. recombine
            order = recombine(a5, b6, rng)
            src = b6[order]
            cols = LIMB_PARAM_INDEX[k]
            params[:, cols] = prop_b[p][src[:, None], cols]
            velocity[:, k] = new_vel[src, k]
            f_limbs[:, k] = np.exp(log_fb[p, k, src])
        new_sets.append(ParticleSet(params, velocity, f_torso, f_limbs, a_vel[p][a5]))
    return FrameOutcome(new_sets, conf)
