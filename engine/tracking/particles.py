"""Particle sets as structure-of-arrays (in the manner of N. Chopin's ``particles``).

One :class:`ParticleSet` per person: the 22 parameters of every particle, the
limbs' end-effector velocities (torso frame, per frame) and the fitness each
particle carried through resampling (method notes: the estimate is weighted by
it). Resampling is fancy indexing of every array at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stratapose.body.layout import NUM_PARAMS

N_LIMBS = 4
STATE_KEYS = ("params", "velocity", "f_torso", "f_limbs", "torso_velocity")


@dataclass
class ParticleSet:
    """Particles of one person.

    Attributes
    ----------
    params : (N, 22) float64
        Pose parameters (conventions' layout).
    velocity : (N, 4, 3) float64
        Per limb, the end effector's velocity in the torso frame (metres per frame).
    torso_velocity : (N, 3) float64
        The torso centre's velocity (world, metres per frame); zero unless the dynamics
        model uses one.
    f_torso : (N,) float64
        The torso fitness each particle carries (step 2 / 5 of the method notes).
    f_limbs : (N, 4) float64
        Each limb's fitness the particle carries (step 6).
    """

    params: np.ndarray
    velocity: np.ndarray
    f_torso: np.ndarray
    f_limbs: np.ndarray
    torso_velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.params.shape[0]
        if self.params.shape != (n, NUM_PARAMS):
            raise ValueError(f"params: expected (N, {NUM_PARAMS}), got {self.params.shape}")
        if self.velocity.shape != (n, N_LIMBS, 3):
            raise ValueError(f"velocity: expected ({n}, 4, 3), got {self.velocity.shape}")
        if self.torso_velocity is None:
            self.torso_velocity = np.zeros((n, 3))
        if self.torso_velocity.shape != (n, 3):
            raise ValueError(f"torso_velocity: expected ({n}, 3), got {self.torso_velocity.shape}")
        if self.f_torso.shape != (n,) or self.f_limbs.shape != (n, N_LIMBS):
            raise ValueError("fitness arrays do not match the particle count")

    @property
    def n(self) -> int:
        return self.params.shape[0]

    @classmethod
    def at(cls, params: np.ndarray, n: int) -> ParticleSet:
        """``n`` copies of one pose ``params (22,)``, zero velocity, fitness 1."""
        p = np.asarray(params, np.float64).reshape(NUM_PARAMS)
        return cls(
            np.repeat(p[None], n, axis=0),
            np.zeros((n, N_LIMBS, 3)),
            np.ones(n),
            np.ones((n, N_LIMBS)),
        )

    def copy(self) -> ParticleSet:
        return ParticleSet(self.params.copy(), self.velocity.copy(), self.f_torso.copy(), self.f_limbs.copy(),
                           self.torso_velocity.copy())

    def state(self) -> dict[str, np.ndarray]:
        """Arrays for a checkpoint (see :meth:`from_state`)."""
        return {"params": self.params, "velocity": self.velocity, "f_torso": self.f_torso, "f_limbs": self.f_limbs,
                "torso_velocity": self.torso_velocity}

    @classmethod
    def from_state(cls, state: dict[str, np.ndarray]) -> ParticleSet:
        return cls(*(np.array(state[k], np.float64) for k in STATE_KEYS))
