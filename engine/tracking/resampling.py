"""Resampling schemes as small pure functions (in the manner of filterpy).

Each function takes normalised weights ``(N,)`` and an explicit
``numpy.random.Generator`` and returns ``(N,)`` int64 ancestor indices, sorted
ascending for systematic and residual (so that a slot's descendant stays near
it). Weights are normalised by :func:`normalise_log_weights` from the log
domain; the cumulative sum is guarded against round-off (its last element is
forced to exactly 1) so that no index can fall off the end.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = [
    "normalise_log_weights",
    "systematic",
    "multinomial",
    "residual",
    "RESAMPLERS",
    "get_resampler",
]


def normalise_log_weights(log_w: np.ndarray) -> np.ndarray:
    """Normalised weights from log weights, stable against under/overflow.

    Parameters
    ----------
    log_w : (N,) float
        Log weights; ``-inf`` is allowed (weight 0). If every entry is ``-inf``
        (or NaN), the result is uniform.

    Returns
    -------
    (N,) float64
        Non-negative weights summing to 1.
    """
    log_w = np.asarray(log_w, dtype=np.float64)
    if log_w.ndim != 1 or log_w.size == 0:
        raise ValueError(f"log weights must be a non-empty 1-D array, got shape {log_w.shape}")
    finite = np.isfinite(log_w)
    if not finite.any():
        return np.full(log_w.shape, 1.0 / log_w.size)
    m = np.max(log_w[finite])
    w = np.where(finite, np.exp(np.where(finite, log_w, m) - m), 0.0)
    return w / w.sum()


def _cumulative(weights: np.ndarray) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("weights must be finite and non-negative")
    total = w.sum()
    if total <= 0:
        raise ValueError("weights sum to zero")
    c = np.cumsum(w / total)
    c[-1] = 1.0  # round-off guard: the last bin always closes at exactly 1
    return c


def systematic(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Systematic resampling: one uniform offset, ``n`` evenly spaced positions.

    Parameters
    ----------
    weights : (N,) float
        Non-negative weights (normalised here).
    rng : numpy.random.Generator
        The run's generator (one draw).
    n : int, optional
        Number of indices to draw; defaults to N.

    Returns
    -------
    (n,) int64
        Ancestor indices, ascending.
    """
    c = _cumulative(weights)
    n = c.size if n is None else int(n)
    positions = (rng.random() + np.arange(n)) / n
    return np.searchsorted(c, positions, side="right").astype(np.int64)


def multinomial(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Multinomial resampling: ``n`` independent draws (returned sorted).

    Parameters and returns as :func:`systematic`.
    """
    c = _cumulative(weights)
    n = c.size if n is None else int(n)
    positions = np.sort(rng.random(n))
    return np.searchsorted(c, positions, side="right").astype(np.int64)


def residual(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Residual resampling: ``floor(n w_i)`` copies of each, the rest multinomially.

    Parameters and returns as :func:`systematic`.
    """
    w = np.asarray(weights, dtype=np.float64)
    c = _cumulative(w)  # validates
    n = c.size if n is None else int(n)
    w = w / w.sum()
    copies = np.floor(n * w).astype(np.int64)
    idx = np.repeat(np.arange(w.size, dtype=np.int64), copies)
    rest = n - idx.size
    if rest > 0:
        res = n * w - copies
        extra = multinomial(res, rng, rest)
        idx = np.concatenate([idx, extra])
    return np.sort(idx)


RESAMPLERS: dict[str, Callable[..., np.ndarray]] = {
    "systematic": systematic,
    "multinomial": multinomial,
    "residual": residual,
}


def get_resampler(name: str) -> Callable[..., np.ndarray]:
    """The resampling function called ``name`` (systematic, multinomial or residual)."""
    try:
        return RESAMPLERS[name]
    except KeyError:
        raise ValueError(f"unknown resampler {name!r}: expected one of {sorted(RESAMPLERS)}") from None
