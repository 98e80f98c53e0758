"""The per-frame estimate of one person (method notes, end of "one frame").

The recombined set is averaged group by group of the body model's parameters, each with the
fitness its part carried through resampling: positions and translations by the weighted
mean, rotations as quaternions sign-aligned to the heaviest, summed and normalised, angles
(swivels) by the circular mean. Joints come from the body model's kinematics of the mean.
"""

from __future__ import annotations

import numpy as np

from stratapose.body.layout import BodyLayout
from stratapose.geometry.rotation import quat_mean, quat_to_rotvec, rotvec_to_quat
from stratapose.tracking.particles import ParticleSet

__all__ = ["mean_pose"]


def _weights(f: np.ndarray) -> np.ndarray:
    w = np.asarray(f, np.float64)
    s = w.sum()
    return np.full(w.shape, 1.0 / w.size) if not np.isfinite(s) or s <= 0 else w / s


def _columns(index: tuple[int, ...]) -> slice | list[int]:
    """A slice where the indices are contiguous (the same arithmetic as a slice of params)."""
    if list(index) == list(range(index[0], index[0] + len(index))):
        return slice(index[0], index[0] + len(index))
    return list(index)


def mean_pose(layout: BodyLayout, ps: ParticleSet) -> np.ndarray:
    """Weighted mean parameters (P,) of a particle set, group by group of ``layout``."""
    out = np.empty(layout.n_params)
    weights: dict[int, np.ndarray] = {}
    for g in layout.groups:
        if g.part not in weights:
            weights[g.part] = _weights(ps.fitness[:, g.part])
        w = weights[g.part]
        cols = _columns(g.index)
        if g.kind in ("translation", "position"):
            out[cols] = w @ ps.params[:, cols]
        elif g.kind == "rotation":
            out[cols] = quat_to_rotvec(quat_mean(rotvec_to_quat(ps.params[:, cols]), w))
        else:  # angle
            a = ps.params[:, g.index[0]]
            out[g.index[0]] = np.arctan2(w @ np.sin(a), w @ np.cos(a))
    return out
