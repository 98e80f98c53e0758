"""The per-frame estimate of one person (method notes, end of "one frame").

The recombined set is averaged with the fitness each particle carried through
resampling: f_a for the torso, f_b for each limb. Torso rotations are averaged
as quaternions sign-aligned to the heaviest, summed and normalised; swivels by
circular mean; joints come from forward kinematics of the mean.
"""

from __future__ import annotations

import numpy as np

from stratapose.tracking.particles import N_LIMBS, ParticleSet
from stratapose.geometry.rotation import quat_mean, quat_to_rotvec, rotvec_to_quat


def _weights(f: np.ndarray) -> np.ndarray:
    w = np.asarray(f, np.float64)
    s = w.sum()
    return np.full(w.shape, 1.0 / w.size) if not np.isfinite(s) or s <= 0 else w / s


def mean_pose(ps: ParticleSet) -> np.ndarray:
    """Weighted mean parameters (22,) of a particle set."""
    out = np.empty(22)
    wa = _weights(ps.f_torso)
    out[0:3] = wa @ ps.params[:, 0:3]
    out[3:6] = quat_to_rotvec(quat_mean(rotvec_to_quat(ps.params[:, 3:6]), wa))
    for k in range(N_LIMBS):
        wb = _weights(ps.f_limbs[:, k])
        b = 6 + 4 * k
        out[b:b + 3] = wb @ ps.params[:, b:b + 3]
        sw = ps.params[:, b + 3]
        out[b + 3] = np.arctan2(wb @ np.sin(sw), wb @ np.cos(sw))
    return out
