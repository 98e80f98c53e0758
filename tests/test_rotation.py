"""Rotations against OpenCV, a brute-force matrix exponential and closed forms."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.geometry import rotation as rot


def _random_rotvecs(rng: np.random.Generator, n: int, max_angle: float = np.pi) -> np.ndarray:
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * rng.uniform(0.0, max_angle, n)[:, None]


def _expm_series(A: np.ndarray, terms: int = 60) -> np.ndarray:
    """Brute-force matrix exponential by scaling and squaring of the Taylor series."""
    k = 8
    B = A / 2**k
    out = np.eye(3)
    term = np.eye(3)
    for i in range(1, terms):
        term = term @ B / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def test_rotvec_to_matrix_matches_cv2_rodrigues():
    rng = np.random.default_rng(1)
    r = _random_rotvecs(rng, 300)
    R = rot.rotvec_to_matrix(r)
    for i in range(len(r)):
        expected, _ = cv2.Rodrigues(r[i])
        np.testing.assert_allclose(R[i], expected, atol=1e-12)


def test_matrix_to_rotvec_matches_cv2_rodrigues():
    rng = np.random.default_rng(2)
    r = _random_rotvecs(rng, 300, max_angle=np.pi - 1e-3)
    R = np.array([cv2.Rodrigues(v)[0] for v in r])
    got = rot.matrix_to_rotvec(R)
    for i in range(len(r)):
        expected, _ = cv2.Rodrigues(R[i])
        np.testing.assert_allclose(got[i], expected.ravel(), atol=1e-9)


def test_rotvec_to_matrix_matches_series_exponential():
    rng = np.random.default_rng(3)
    r = _random_rotvecs(rng, 50, max_angle=3.0)
    R = rot.rotvec_to_matrix(r)
    for i in range(len(r)):
        np.testing.assert_allclose(R[i], _expm_series(rot.hat(r[i])), atol=1e-12)


def test_scipy_expm_if_available():
    linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(4)
    r = _random_rotvecs(rng, 30)
    R = rot.rotvec_to_matrix(r)
    for i in range(len(r)):
        np.testing.assert_allclose(R[i], linalg.expm(rot.hat(r[i])), atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-14, 1e-9, 1e-6, 1e-3, np.pi - 1e-3, np.pi - 1e-7, np.pi - 1e-10])
def test_round_trip_near_zero_and_pi(angle):
    axis = np.array([0.36, -0.48, 0.8])
    r = axis * angle
    R = rot.rotvec_to_matrix(r)
    # closed form of a rotation about a unit axis
    K = rot.hat(axis)
    expected = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    np.testing.assert_allclose(R, expected, atol=1e-15)
    back = rot.matrix_to_rotvec(R)
    if angle < 1.0:
        assert np.abs(back - r).max() <= 1e-14 * angle  # relative accuracy down to 0
    else:
        assert np.abs(back - r).max() <= 1e-12


def test_exactly_pi_gives_axis_up_to_sign():
    for axis in np.eye(3).tolist() + [[0.6, 0.0, 0.8], [1 / np.sqrt(3)] * 3]:
        a = np.asarray(axis)
        R = rot.rotvec_to_matrix(a * np.pi)
        back = rot.matrix_to_rotvec(R)
        assert min(np.abs(back - a * np.pi).max(), np.abs(back + a * np.pi).max()) < 1e-12
        np.testing.assert_allclose(rot.rotvec_to_matrix(back), R, atol=1e-14)


def test_quaternion_conversions_closed_form():
    rng = np.random.default_rng(5)
    r = _random_rotvecs(rng, 200)
    angle = np.linalg.norm(r, axis=1)
    axis = r / angle[:, None]
    q_expected = np.concatenate([np.cos(angle / 2)[:, None], axis * np.sin(angle / 2)[:, None]], axis=1)
    np.testing.assert_allclose(rot.rotvec_to_quat(r), q_expected, atol=1e-14)
    q = rot.matrix_to_quat(rot.rotvec_to_matrix(r))
    np.testing.assert_allclose(q, q_expected, atol=1e-12)  # angles <= pi: w >= 0 already
    np.testing.assert_allclose(rot.quat_to_matrix(q), rot.rotvec_to_matrix(r), atol=1e-13)
    np.testing.assert_allclose(rot.quat_to_rotvec(q), r, atol=1e-12)


def test_quaternion_multiply_composes_rotations():
    rng = np.random.default_rng(6)
    a = _random_rotvecs(rng, 50)
    b = _random_rotvecs(rng, 50)
    qa, qb = rot.rotvec_to_quat(a), rot.rotvec_to_quat(b)
    Rab = rot.quat_to_matrix(rot.quat_multiply(qa, qb))
    np.testing.assert_allclose(Rab, rot.rotvec_to_matrix(a) @ rot.rotvec_to_matrix(b), atol=1e-13)
    ident = rot.quat_multiply(qa, rot.quat_conjugate(qa))
    np.testing.assert_allclose(ident, np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-14)


def test_sign_alignment_and_mean():
    rng = np.random.default_rng(7)
    base = rot.rotvec_to_quat(np.array([0.2, -0.4, 0.1]))
    small = _random_rotvecs(rng, 40, max_angle=0.05)
    q = rot.quat_multiply(base, rot.rotvec_to_quat(small))
    flips = rng.integers(0, 2, 40) * 2 - 1
    qf = q * flips[:, None]
    aligned = rot.quat_align_signs(qf, base)
    assert np.all(aligned @ base >= 0)
    np.testing.assert_allclose(aligned, q * np.sign(q @ base)[:, None])
    mean = rot.quat_mean(qf)
    # the mean of rotations spread by <= 0.05 rad is within that of the centre
    d = rot.quat_to_rotvec(rot.quat_multiply(rot.quat_conjugate(base), mean))
    assert np.linalg.norm(d) < 0.05
    # a single dominant weight returns that quaternion
    w = np.zeros(40)
    w[3] = 1.0
    np.testing.assert_allclose(rot.quat_mean(qf, w), rot.quat_normalize(qf[3]), atol=1e-15)


def test_vectorised_over_leading_axes():
    rng = np.random.default_rng(8)
    r = _random_rotvecs(rng, 24).reshape(2, 3, 4, 3)
    R = rot.rotvec_to_matrix(r)
    assert R.shape == (2, 3, 4, 3, 3)
    np.testing.assert_allclose(R[1, 2, 3], cv2.Rodrigues(r[1, 2, 3])[0], atol=1e-12)
    assert rot.matrix_to_rotvec(R).shape == (2, 3, 4, 3)
    assert rot.matrix_to_quat(R).shape == (2, 3, 4, 4)


def test_kabsch_recovers_known_rotation_with_noise():
    rng = np.random.default_rng(9)
    R_true = rot.rotvec_to_matrix(np.array([0.7, -1.2, 2.0]))
    t_true = np.array([0.5, -2.0, 1.0])
    src = rng.normal(size=(200, 3))
    dst = src @ R_true.T + t_true + rng.normal(scale=0.01, size=(200, 3))
    R, t = rot.kabsch(src, dst)
    angle_err = np.linalg.norm(rot.matrix_to_rotvec(R.T @ R_true))
    assert angle_err < 0.005
    assert np.linalg.norm(t - t_true) < 0.005
    assert np.isclose(np.linalg.det(R), 1.0)
    # exact data: exact answer, also for coplanar points, and with weights
    flat = np.c_[rng.normal(size=(6, 2)), np.zeros(6)]
    R2, t2 = rot.kabsch(flat, flat @ R_true.T + t_true)
    np.testing.assert_allclose(R2, R_true, atol=1e-12)
    np.testing.assert_allclose(t2, t_true, atol=1e-12)
    # weights: an outlier with weight 0 does not matter
    dst_bad = src[:10] @ R_true.T + t_true
    dst_bad[0] += 5.0
    w = np.ones(10)
    w[0] = 0.0
    R3, t3 = rot.kabsch(src[:10], dst_bad, w)
    np.testing.assert_allclose(R3, R_true, atol=1e-12)
    np.testing.assert_allclose(t3, t_true, atol=1e-12)


def test_kabsch_batched_matches_single():
    rng = np.random.default_rng(10)
    Rs = rot.rotvec_to_matrix(_random_rotvecs(rng, 5))
    src = rng.normal(size=(5, 8, 3))
    dst = np.einsum("nij,nkj->nki", Rs, src) + rng.normal(size=(5, 1, 3))
    R, t = rot.kabsch(src, dst)
    np.testing.assert_allclose(R, Rs, atol=1e-12)
