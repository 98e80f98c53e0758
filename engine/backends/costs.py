"""Per-part costs from the kernels' sums and sample counts (method notes, Cues).

Each cue's kernel returns, per (person, layer part[, camera], particle), a sum and a sample
count. The cost of a part is total sum / total count over cameras (the paper's "proportion of
sampled pixels"), and 1 when the part has no samples at all.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stratapose.errors import InputError


@dataclass(frozen=True)
class CueSums:
    """One cue's sums for one layer evaluation.

    Attributes
    ----------
    sum, count : (people, L, P) float64
        Totals over cameras (for overlap: points outside, points counted; colour: mismatched
        samples, samples; edge cues: sum of min(|t|, t_max) / t_max, contour points).
    per_camera_sum, per_camera_count : (people, L, C, P) float32 or None
        The raw per-camera outputs of the edge kernels (None for overlap and colour, whose
        kernels total over cameras inside the work item).
    """

    sum: np.ndarray
    count: np.ndarray
    per_camera_sum: np.ndarray | None = None
    per_camera_count: np.ndarray | None = None

    @classmethod
    def from_per_camera(cls, s: np.ndarray, n: np.ndarray) -> CueSums:
        """Total (people, L, C, P) outputs over cameras (float64, camera order)."""
        return cls(s.sum(axis=2, dtype=np.float64), n.sum(axis=2, dtype=np.float64), s, n)


def part_costs(sums: CueSums) -> np.ndarray:
    """Cost per (person, part, particle): sum / count, 1 where count is 0; (people, L, P) float64."""
    count = sums.count
    out = np.ones(count.shape, np.float64)
    np.divide(sums.sum, count, out=out, where=count > 0)
    return out


def total_cost(costs: Mapping[str, np.ndarray], weights: Mapping[str, float]) -> np.ndarray:
    """C = sum over cues of lambda_cue * C_cue; every cue in ``costs`` needs a weight."""
    missing = [c for c in costs if c not in weights]
    if missing:
        raise InputError(f"cue weights: no weight for {missing}")
    total = None
    for cue, c in costs.items():
        term = float(weights[cue]) * c
        total = term if total is None else total + term
    if total is None:
        raise InputError("cue weights: no cue evaluated")
    return total


def weighted_cost_abstaining(costs: Mapping[str, np.ndarray], weights: Mapping[str, float],
                             abstain: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """C where some cues abstained: the weighted sum over the cues that did not, rescaled by
    (sum of all weights) / (sum of their weights), so that C keeps the scale of
    :func:`total_cost` whichever cues speak.

    Parameters
    ----------
    costs : cue -> (people, L, P) costs.
    weights : cue -> lambda.
    abstain : cue -> (people, L, P) bool, True where that cue abstained (cues absent: none).

    Returns
    -------
    total : (people, L, P) float64 (0 where every cue abstained).
    none_left : (people, L, P) bool, where every cue abstained.
    """
    missing = [c for c in costs if c not in weights]
    if missing:
        raise InputError(f"cue weights: no weight for {missing}")
    shape = next(iter(costs.values())).shape
    num = np.zeros(shape)
    spoke = np.zeros(shape)
    lam_all = 0.0
    for cue, c in costs.items():
        lam = float(weights[cue])
        lam_all += lam
        ok = ~abstain[cue] if cue in abstain else np.ones(shape, bool)
        num += np.where(ok, lam * c, 0.0)
        spoke += np.where(ok, lam, 0.0)
    none_left = spoke <= 0
    total = np.where(none_left, 0.0, num * (lam_all / np.where(none_left, 1.0, spoke)))
    return total, none_left


def fitness(cost: np.ndarray, beta: Sequence[float] | np.ndarray) -> np.ndarray:
    """f = exp(-(beta C)^2) with beta per layer part.

    Parameters
    ----------
    cost : (people, L, P)
    beta : (L,)
    """
    beta = np.asarray(beta, np.float64)
    if beta.shape != (cost.shape[1],):
        raise InputError(f"beta: expected one value per layer part ({cost.shape[1]}), got {beta.shape}")
    return np.exp(-np.square(beta[None, :, None] * cost))
