"""Tests of the per-frame estimate (``mean_pose``), against independent computations:
scipy's rotation mean (Markley's eigenvector method, sign-free), OpenCV's Rodrigues, a
direct weighted sum in a loop and the circular mean found by maximising its definition.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from stratapose.body.layout import PAPER22_LAYOUT
from stratapose.tracking.estimate import mean_pose as _mean_pose
from stratapose.tracking.particles import ParticleSet

SWIVELS = [9, 13, 17, 21]


def rodrigues(r) -> np.ndarray:
    R, _ = cv2.Rodrigues(np.asarray(r, np.float64).reshape(3, 1))
    return R


def rot_angle_between(R1, R2) -> float:
    """Angle of R1^T R2, from ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2) (precise near 0)."""
    return 2 * math.asin(min(1.0, np.linalg.norm(R1 - R2) / (2 * math.sqrt(2))))


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def make_set(params, f_torso=None, f_limbs=None) -> ParticleSet:
    params = np.asarray(params, float)
    n = params.shape[0]
    fitness = np.ones((n, 5))
    if f_torso is not None:
        fitness[:, 0] = f_torso
    if f_limbs is not None:
        fitness[:, 1:] = f_limbs
    return ParticleSet(params, fitness)


def mean_pose(ps):
    return _mean_pose(PAPER22_LAYOUT, ps)


def a_pose(rng) -> np.ndarray:
    x = rng.standard_normal(22) * 0.2
    x[0:3] = [1.0, -0.4, 1.1]
    return x


def circular_mean_by_definition(angles, w) -> float:
    """The angle maximising sum w cos(theta - theta_i), found numerically."""
    def neg(t):
        return -sum(wi * math.cos(t - a) for a, wi in zip(angles, w))
    grid = np.linspace(-math.pi, math.pi, 721)
    t0 = grid[np.argmin([neg(t) for t in grid])]
    res = minimize_scalar(neg, bounds=(t0 - 0.01, t0 + 0.01), method="bounded", options={"xatol": 1e-12})
    return res.x


# ----------------------------------------------------------------------------------------
def test_equal_particles_give_that_pose():
    rng = np.random.default_rng(0)
    for rot, sw in [([0.1, 0.2, 0.3], 0.4), ([0.0, 0.0, 3.1], math.pi - 1e-3), ([1.5, -1.0, 0.5], -3.1)]:
        x = a_pose(rng)
        x[3:6] = rot
        x[SWIVELS] = sw
        n = 17
        ps = make_set(np.repeat(x[None], n, axis=0), rng.random(n) + 0.01, rng.random((n, 4)) + 0.01)
        est = mean_pose(ps)
        np.testing.assert_allclose(est[0:3], x[0:3], atol=1e-12)
        for k in range(4):
            np.testing.assert_allclose(est[6 + 4 * k:9 + 4 * k], x[6 + 4 * k:9 + 4 * k], atol=1e-12)
        assert rot_angle_between(rodrigues(est[3:6]), rodrigues(x[3:6])) < 1e-7
        for i in SWIVELS:
            assert abs(wrap(est[i] - x[i])) < 1e-12


def test_positions_are_weighted_by_their_own_parts_fitness():
    rng = np.random.default_rng(1)
    n = 25
    params = np.stack([a_pose(rng) for _ in range(n)])
    f_torso = rng.random(n)
    f_limbs = rng.random((n, 4))
    est = mean_pose(make_set(params, f_torso, f_limbs))
    for j in range(3):  # torso centre: weighted by f_a
        want = sum(f_torso[i] * params[i, j] for i in range(n)) / sum(f_torso)
        assert est[j] == pytest.approx(want, abs=1e-12)
    for k in range(4):  # end effectors: weighted by that limb's f_b
        for j in range(3):
            c = 6 + 4 * k + j
            want = sum(f_limbs[i, k] * params[i, c] for i in range(n)) / sum(f_limbs[:, k])
            assert est[c] == pytest.approx(want, abs=1e-12)


def test_one_dominant_particle_per_part():
    """Each part follows the particle that carries its fitness, independently of the others."""
    rng = np.random.default_rng(2)
    n = 6
    params = np.stack([a_pose(rng) for _ in range(n)])
    f_torso = np.full(n, 1e-300)
    f_torso[4] = 1.0
    f_limbs = np.full((n, 4), 1e-300)
    for k, i in enumerate([0, 1, 2, 5]):
        f_limbs[i, k] = 1.0
    est = mean_pose(make_set(params, f_torso, f_limbs))
    np.testing.assert_allclose(est[0:3], params[4, 0:3], atol=1e-12)
    assert rot_angle_between(rodrigues(est[3:6]), rodrigues(params[4, 3:6])) < 1e-7
    for k, i in enumerate([0, 1, 2, 5]):
        cols = slice(6 + 4 * k, 9 + 4 * k)
        np.testing.assert_allclose(est[cols], params[i, cols], atol=1e-12)
        assert abs(wrap(est[9 + 4 * k] - params[i, 9 + 4 * k])) < 1e-9


def test_swivels_near_pi_do_not_average_to_zero():
    x = np.zeros((2, 22))
    x[:, 0:3] = [1.0, 0.0, 1.0]
    x[0, SWIVELS] = math.pi - 0.1
    x[1, SWIVELS] = -math.pi + 0.1
    est = mean_pose(make_set(x))
    for i in SWIVELS:
        assert abs(wrap(est[i] - math.pi)) < 1e-9, est[i]


def test_swivel_circular_mean_matches_its_definition():
    rng = np.random.default_rng(3)
    n = 30
    x = np.stack([a_pose(rng) for _ in range(n)])
    centres = [math.pi - 0.05, -2.0, 0.3, -math.pi + 0.02]
    for k, c in enumerate(centres):
        x[:, 9 + 4 * k] = [wrap(c + d) for d in rng.standard_normal(n) * 0.4]
    f_limbs = rng.random((n, 4))
    est = mean_pose(make_set(x, None, f_limbs))
    for k in range(4):
        want = circular_mean_by_definition(x[:, 9 + 4 * k], f_limbs[:, k])
        assert abs(wrap(est[9 + 4 * k] - want)) < 1e-6


def test_two_rotations_about_one_axis_average_to_the_midpoint():
    axis = np.array([0.3, -0.5, 0.8])
    axis /= np.linalg.norm(axis)
    for a1, a2 in [(0.2, 0.9), (3.0, 3.3), (-1.0, 2.0)]:  # differences below pi
        x = np.zeros((2, 22))
        x[0, 3:6] = axis * a1
        x[1, 3:6] = axis * a2  # an angle above pi: the same rotation as -(2 pi - a2) about axis
        est = mean_pose(make_set(x))
        want = rodrigues(axis * (a1 + a2) / 2)
        assert rot_angle_between(rodrigues(est[3:6]), want) < 1e-9


@pytest.mark.parametrize("centre_angle", [0.5, 3.05, math.pi])
def test_rotation_mean_ignores_quaternion_signs(centre_angle):
    """A cluster of rotations near angle pi, each written either as r or as the equivalent
    -(2 pi - |r|) r/|r| (or with |r| > pi): the mean is the same rotation, and agrees with
    scipy's sign-free (Markley) weighted mean."""
    rng = np.random.default_rng(4)
    n = 40
    axis = np.array([0.1, 0.9, -0.4])
    axis /= np.linalg.norm(axis)
    base = Rotation.from_rotvec(axis * centre_angle)
    rots = base * Rotation.from_rotvec(rng.standard_normal((n, 3)) * 0.08)
    rv = rots.as_rotvec()  # |r| <= pi
    ang = np.linalg.norm(rv, axis=1, keepdims=True)
    other = -rv / ang * (2 * math.pi - ang)  # the same rotations, the other quaternion sign
    w = rng.random(n) + 0.05
    flip = rng.random(n) < 0.5
    means = []
    for choice in (np.zeros(n, bool), flip, np.ones(n, bool)):
        x = np.zeros((n, 22))
        x[:, 3:6] = np.where(choice[:, None], other, rv)
        for i in range(n):  # the representations are the same rotation
            assert rot_angle_between(rodrigues(x[i, 3:6]), rots[i].as_matrix()) < 1e-9
        means.append(rodrigues(mean_pose(make_set(x, w))[3:6]))
    for m in means[1:]:
        assert rot_angle_between(m, means[0]) < 1e-9
    markley = rots.mean(weights=w).as_matrix()
    # the normalised sign-aligned sum and the eigenvector mean differ only at third order
    # in the spread (0.08 rad): far below the ~2 rad a sign error would cost
    assert rot_angle_between(means[0], markley) < 1e-3


def test_zero_fitness_everywhere_falls_back_to_plain_means():
    rng = np.random.default_rng(5)
    n = 8
    x = np.stack([a_pose(rng) for _ in range(n)])
    est = mean_pose(make_set(x, np.zeros(n), np.zeros((n, 4))))
    assert np.all(np.isfinite(est))
    np.testing.assert_allclose(est[0:3], x[:, 0:3].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(est[6:9], x[:, 6:9].mean(axis=0), atol=1e-12)
