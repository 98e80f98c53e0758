"""Particle sets as structure-of-arrays (in the manner of N. Chopin's ``particles``).

One :class:`ParticleSet` per person: the body model's parameters of every particle, the
fitness each part of each particle carried through resampling (method notes: the estimate is
weighted by it) and the dynamics model's per-particle state. Resampling is fancy indexing of
every array at once; recombination moves one part's columns, fitness and state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ParticleSet"]


@dataclass
class ParticleSet:
    """Particles of one person.

    Attributes
    ----------
    params : (N, P) float64
        Pose parameters in the body model's layout.
    fitness : (N, parts) float64
        Per part, the fitness the particle carried through resampling.
    state : dict
        The dynamics model's state: key -> (N, *shape) float64 (``StateSpec``).
    """

    params: np.ndarray
    fitness: np.ndarray
    state: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.params.shape[0]
        if self.params.ndim != 2:
            raise ValueError(f"params: expected (N, P), got {self.params.shape}")
        if self.fitness.ndim != 2 or self.fitness.shape[0] != n:
            raise ValueError(f"fitness: expected ({n}, parts), got {self.fitness.shape}")
        for k, v in self.state.items():
            if v.shape[:1] != (n,):
                raise ValueError(f"state {k!r}: expected ({n}, ...), got {v.shape}")

    @property
    def n(self) -> int:
        return self.params.shape[0]

    @classmethod
    def at(cls, params: np.ndarray, n: int, n_parts: int,
           state_shapes: Mapping[str, Sequence[int]] | None = None) -> ParticleSet:
        """``n`` copies of one pose ``params (P,)``, fitness 1, every state zero."""
        p = np.asarray(params, np.float64).reshape(-1)
        return cls(np.repeat(p[None], n, axis=0), np.ones((n, n_parts)),
                   {k: np.zeros((n,) + tuple(s)) for k, s in (state_shapes or {}).items()})

    def copy(self) -> ParticleSet:
        return ParticleSet(self.params.copy(), self.fitness.copy(), {k: v.copy() for k, v in self.state.items()})

    def checkpoint(self) -> dict[str, np.ndarray]:
        """Arrays for a checkpoint (see :meth:`from_checkpoint`)."""
        return {"params": self.params, "fitness": self.fitness, **{f"state:{k}": v for k, v in self.state.items()}}

    @classmethod
    def from_checkpoint(cls, arrays: Mapping[str, np.ndarray]) -> ParticleSet:
        state = {k[len("state:"):]: np.array(v, np.float64) for k, v in arrays.items() if k.startswith("state:")}
        return cls(np.array(arrays["params"], np.float64), np.array(arrays["fitness"], np.float64), state)
