"""Sampling some of the people of a frame: the others are not sampled (absent, or held still).

The fixed driver (:func:`stratapose.tracking.sampling.sample_frame`) samples whatever particle
sets it is given, numbering them 0, 1, ...; the cues and their backends evaluate every person
of the scene at once. :func:`sample_subset` gives the driver the sets of the people in
``active`` only, maps its person numbers back to the scene's for the dynamics, and fills the
evaluation of every other person with their last estimate repeated (evaluated, never used).

The people not sampled keep their particle sets as they were and get confidence 0. Used for
a person reported absent (:mod:`stratapose.tracking.reacquire`) and, during a re-acquisition
search, for the people held while one person is searched for.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from stratapose.tracking.sampling import FrameOutcome, LayerFitness

__all__ = ["sample_subset", "SubsetProposal", "subset_evaluator"]


class SubsetProposal:
    """The tracker's proposal for the driver's person ``k`` = scene person ``active[k]``."""

    def __init__(self, proposal, active: Sequence[int]) -> None:
        self.proposal = proposal
        self.active = list(active)

    def propagate(self, person: int, layer: int, params: np.ndarray, state: dict[str, np.ndarray],
                  rng: np.random.Generator, scale: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        return self.proposal.propagate(self.active[person], layer, params, state, rng, scale)

    def perturb(self, person: int, layer: int, params: np.ndarray, rng: np.random.Generator,
                scale: np.ndarray) -> np.ndarray:
        return self.proposal.perturb(self.active[person], layer, params, rng, scale)


def subset_evaluator(evaluate: Callable, active: Sequence[int], held: Sequence[np.ndarray]) -> Callable:
    """``evaluate(params list, layer)`` for the people ``active``, from the evaluator of every
    person: the others' rows are their ``held`` parameters (P,) repeated.

    Returns
    -------
    callable ``(params of the active people, layer) -> LayerFitness`` with ``log_f``
    (len(active), L, N).
    """
    active = list(active)

    def run(params_list: Sequence[np.ndarray], layer: int) -> LayerFitness:
        n = params_list[0].shape[0]
        full = [np.repeat(np.asarray(h, float)[None], n, axis=0) for h in held]
        for k, p in enumerate(active):
            full[p] = params_list[k]
        out = evaluate(full, layer)
        log_f, abstained = (out.log_f, out.abstained) if isinstance(out, LayerFitness) else (np.asarray(out), None)
        return LayerFitness(log_f[active], None if abstained is None else abstained[active])

    return run


def sample_subset(sample: Callable, sets: Sequence, evaluate: Callable, proposal, active: Sequence[int],
                  held: Sequence[np.ndarray], scales: Sequence[np.ndarray] | None) -> FrameOutcome:
    """One frame of sampling for the people ``active`` only.

    Parameters
    ----------
    sample : ``sample(sets, evaluate, proposal, scales) -> FrameOutcome``, the tracker's call of
        the driver with its settings.
    sets : every person's particle set.
    evaluate : the tracker's evaluator of every person.
    proposal : the tracker (its ``propagate`` takes scene person numbers).
    active : scene person numbers to sample (others keep their sets).
    held : every person's parameters (P,) for the evaluation of those not sampled.
    scales : every person's (N, parts) noise multipliers, or None.

    Returns
    -------
    FrameOutcome
        Every person's set (the new ones of ``active``, the others unchanged) and confidence
        (people, parts), 0 for the people not sampled.
    """
    active = list(active)
    n_parts = sets[0].fitness.shape[1]
    conf = np.zeros((len(sets), n_parts))
    new_sets = list(sets)
    if not active:
        return FrameOutcome(new_sets, conf)
    out = sample([sets[p] for p in active], subset_evaluator(evaluate, active, held),
                 SubsetProposal(proposal, active), None if scales is None else [scales[p] for p in active])
    for k, p in enumerate(active):
        new_sets[p] = out.sets[k]
        conf[p] = out.confidence[k]
    return FrameOutcome(new_sets, conf)
