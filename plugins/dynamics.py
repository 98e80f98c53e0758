"""The paper's dynamics (``paper``), a built-in plugin.

Method notes, Dynamics:

- torso translation: a 3D Gaussian; torso rotation: ``R' = R exp([w]x)`` with
  ``w ~ N(0, diag(sigma^2))`` in torso axes, about the torso's geometric centre
  (the parameters' position *is* that centre, so it stays fixed);
- limbs, as numbers in the torso frame: ``x_b' = x_b + v_b + noise`` (3D
  Gaussian); the swivel angle plus a 1D Gaussian; elbows and knees follow by IK.

Every standard deviation is a setting per part (metres or radians per frame at
the scene's frame rate; they are given for 25 fps and scaled by ``25 / fps``).
``scale`` arguments widen a part's noise (the tracker widens a lost part's).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stratapose.errors import InputError
from stratapose.plugin.hookspecs import hookimpl
from stratapose.body.layout import LIMB_PARTS
from stratapose.plugin.records import DynamicsRecord
from stratapose.geometry.rotation import matrix_to_rotvec, rotvec_to_matrix

LIMB_DEFAULT_SD = {"l_arm": 0.03, "r_arm": 0.03, "l_leg": 0.03, "r_leg": 0.03}


@dataclass
class PaperDynamics:
    """Gaussian torso dynamics and constant-velocity limb dynamics in the torso frame.

    Parameters (settings, per frame at 25 fps)
    ------------------------------------------
    torso_translation_sd : float
        Per axis, metres (0.015).
    torso_rotation_sd : float
        Per torso axis, radians (0.06).
    limb_sd : dict
        Per limb part, metres per axis of the hand/foot position (0.03).
    swivel_sd : float
        Radians (0.15).
    velocity_damping : float
        The limb velocity kept from frame to frame, in [0, 1] (0.7); 0 turns the
        constant-velocity term off.
    torso_velocity_damping : float
        The same for the torso centre (0.8; stratapose's addition: the paper's torso
        translation is a pure Gaussian, which ``--preset paper`` restores with 0).
    fps : float
        The scene's frame rate (set by the tracker).
    """

    torso_translation_sd: float = 0.015
    torso_rotation_sd: float = 0.06
    limb_sd: dict[str, float] = field(default_factory=lambda: dict(LIMB_DEFAULT_SD))
    swivel_sd: float = 0.15
    velocity_damping: float = 0.7
    torso_velocity_damping: float = 0.8
    fps: float = 25.0

    def __post_init__(self) -> None:
        for key in ("torso_translation_sd", "torso_rotation_sd", "swivel_sd"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise InputError(f"dynamics.paper.{key}: expected a number >= 0, got {v!r}")
        unknown = set(self.limb_sd) - set(LIMB_PARTS)
        if unknown:
            raise InputError(f"dynamics.paper.limb_sd: unknown parts {sorted(unknown)}; expected {list(LIMB_PARTS)}")
        self.limb_sd = {**LIMB_DEFAULT_SD, **self.limb_sd}
        for key in ("velocity_damping", "torso_velocity_damping"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                raise InputError(f"dynamics.paper.{key}: expected a value in [0, 1], got {v!r}")
        if not self.fps > 0:
            raise InputError(f"dynamics.paper: fps must be > 0, got {self.fps}")

    @property
    def _time_scale(self) -> float:
        return 25.0 / float(self.fps)

    def propagate_torso(self, params: np.ndarray, rng: np.random.Generator, scale: float = 1.0,
                        torso_velocity: np.ndarray | None = None) -> np.ndarray:
        """Step 1 (h_a): new (N, 22) parameters with the torso moved; limbs untouched.

        Parameters
        ----------
        params : (N, 22)
        rng : numpy.random.Generator
        scale : float or (N,)
            Multiplies every torso standard deviation (per particle when an array).
        torso_velocity : (N, 3) or None
            Added to the torso centre before the noise.
        """
        n = params.shape[0]
        s = (np.broadcast_to(np.asarray(scale, float), (n,)) * self._time_scale)[:, None]
        out = params.copy()
        if torso_velocity is not None:
            out[:, 0:3] += torso_velocity
        out[:, 0:3] += rng.standard_normal((n, 3)) * (self.torso_translation_sd * s)
        w = rng.standard_normal((n, 3)) * (self.torso_rotation_sd * s)
        R = rotvec_to_matrix(params[:, 3:6]) @ rotvec_to_matrix(w)  # noise in torso axes
        out[:, 3:6] = matrix_to_rotvec(R)
        return out

    def propagate_limbs(self, params: np.ndarray, velocity: np.ndarray, rng: np.random.Generator,
                        scale: np.ndarray | None = None) -> np.ndarray:
        """Step 3 (h_b): new (N, 22) parameters with every limb moved in the torso frame.

        Parameters
        ----------
        params : (N, 22)
            Torso already propagated and resampled (step 2); limbs as before.
        velocity : (N, 4, 3)
            Per limb end-effector velocity, torso frame.
        scale : (4,), (N, 4) or None
            Multiplies each limb's standard deviations (per particle when (N, 4)).
        """
        n = params.shape[0]
        out = params.copy()
        ts = self._time_scale
        sc = np.broadcast_to(np.ones(4) if scale is None else np.asarray(scale, float), (n, 4))
        for k, part in enumerate(LIMB_PARTS):
            sl = slice(6 + 4 * k, 9 + 4 * k)
            out[:, sl] += velocity[:, k] + rng.standard_normal((n, 3)) * (self.limb_sd[part] * ts * sc[:, k:k + 1])
            out[:, 9 + 4 * k] += rng.standard_normal(n) * (self.swivel_sd * ts * sc[:, k])
        return out

    def update_torso_velocity(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """Torso centre velocities (N, 3) from the centres before and after step 1."""
        return self.torso_velocity_damping * (after[:, 0:3] - before[:, 0:3])

    def update_velocity(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """Limb velocities (N, 4, 3) from the end effectors before and after a frame (torso frame)."""
        idx = np.array([[6 + 4 * k + j for j in range(3)] for k in range(4)])
        return self.velocity_damping * (after[:, idx] - before[:, idx])


def make_paper_dynamics(settings: dict[str, Any] | None = None, fps: float = 25.0) -> PaperDynamics:
    """Factory of the ``paper`` dynamics from its ``[dynamics.paper]`` settings."""
    settings = dict(settings or {})
    known = {"torso_translation_sd", "torso_rotation_sd", "limb_sd", "swivel_sd", "velocity_damping",
             "torso_velocity_damping"}
    unknown = set(settings) - known
    if unknown:
        raise InputError(f"[dynamics.paper]: unknown keys {sorted(unknown)}; expected some of {sorted(known)}")
    return PaperDynamics(**settings, fps=fps)


@hookimpl
def stratapose_register_dynamics():
    return [DynamicsRecord(
        name="paper", factory=make_paper_dynamics,
        description="Gaussian torso (exp-map rotation about the centre), constant-velocity limbs in the torso frame",
    )]
