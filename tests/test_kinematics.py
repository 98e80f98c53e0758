"""Forward/inverse kinematics, IK clamping, swivel conventions, segment frames."""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.body import ik
from stratapose.body import kinematics as K
from stratapose.body.layout import JOINT_INDEX, JOINTS, LIMBS, SEGMENTS
from stratapose.body.person import Person
from stratapose.geometry.rotation import rotvec_to_matrix

PERSON = Person.from_height("test", 1.75)


def _bone(j, a, b):
    return np.linalg.norm(j[..., JOINT_INDEX[a], :] - j[..., JOINT_INDEX[b], :], axis=-1)


def random_params(rng: np.random.Generator, n: int, person: Person = PERSON, min_bend_deg: float = 5.0) -> np.ndarray:
    """Poses inside the IK range with at least ``min_bend_deg`` of elbow/knee bend."""
    p = np.zeros((n, 22))
    p[:, 0:3] = rng.normal(size=(n, 3))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    p[:, 3:6] = axis * rng.uniform(0, np.pi - 0.01, n)[:, None]
    fixed = person.torso_joints()
    for limb in LIMBS:
        l1, l2 = person.limb_lengths(limb.index)
        lo = abs(l1 - l2) + 1e-3
        hi = min(l1 + l2 - 1e-3, np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(np.radians(min_bend_deg))))
        d = rng.uniform(lo + 1e-6, hi - 1e-6, n)
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        p[:, limb.target] = fixed[JOINTS[limb.root]] + d[:, None] * v
        p[:, limb.swivel] = rng.uniform(-np.pi, np.pi, n)
    return p


def test_forward_bone_lengths_equal_person():
    rng = np.random.default_rng(0)
    params = random_params(rng, 500)
    # include unreachable and degenerate targets
    params[:50, 6:9] = rng.normal(scale=3.0, size=(50, 3))
    params[50:60, 14:17] = PERSON.torso_joints()["l_hip"]
    j = K.forward(params, PERSON)
    assert j.shape == (500, 15, 3) and np.all(np.isfinite(j))
    L = PERSON.lengths
    for side in "lr":
        np.testing.assert_allclose(_bone(j, f"{side}_shoulder", f"{side}_elbow"), L["upper_arm"], atol=1e-12)
        np.testing.assert_allclose(_bone(j, f"{side}_elbow", f"{side}_wrist"), L["forearm"], atol=1e-12)
        np.testing.assert_allclose(_bone(j, f"{side}_hip", f"{side}_knee"), L["thigh"], atol=1e-12)
        np.testing.assert_allclose(_bone(j, f"{side}_knee", f"{side}_ankle"), L["shin"], atol=1e-12)
    np.testing.assert_allclose(_bone(j, "l_shoulder", "r_shoulder"), L["shoulder_width"], atol=1e-12)
    np.testing.assert_allclose(_bone(j, "l_hip", "r_hip"), L["hip_width"], atol=1e-12)
    np.testing.assert_allclose(_bone(j, "pelvis", "thorax"), L["torso"], atol=1e-12)
    np.testing.assert_allclose(_bone(j, "thorax", "head"), L["neck_head"], atol=1e-12)
    # torso centre is the midpoint of pelvis and thorax; torso +y = pelvis -> thorax
    mid = 0.5 * (j[:, JOINT_INDEX["pelvis"]] + j[:, JOINT_INDEX["thorax"]])
    np.testing.assert_allclose(mid, params[:, 0:3], atol=1e-12)
    R = rotvec_to_matrix(params[:, 3:6])
    up = j[:, JOINT_INDEX["thorax"]] - j[:, JOINT_INDEX["pelvis"]]
    np.testing.assert_allclose(up / L["torso"], R[:, :, 1], atol=1e-12)
    left = j[:, JOINT_INDEX["l_hip"]] - j[:, JOINT_INDEX["r_hip"]]
    np.testing.assert_allclose(left / L["hip_width"], R[:, :, 0], atol=1e-12)


def test_round_trip_params_and_joints():
    rng = np.random.default_rng(1)
    params = random_params(rng, 2000)
    j = K.forward(params, PERSON)
    back = K.inverse(j, PERSON)
    diff = back - params
    sw = [limb.swivel for limb in LIMBS]
    diff[:, sw] = (diff[:, sw] + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(diff).max() < 1e-9
    np.testing.assert_allclose(K.forward(back, PERSON), j, atol=1e-9)


def test_inverse_of_other_skeleton_gets_torso_rotation():
    rng = np.random.default_rng(2)
    params = random_params(rng, 200)
    j = K.forward(params, PERSON.scaled(1.15))  # a bigger skeleton, same pose
    back = K.inverse(j, PERSON)
    np.testing.assert_allclose(rotvec_to_matrix(back[:, 3:6]), rotvec_to_matrix(params[:, 3:6]), atol=1e-12)
    np.testing.assert_allclose(back[:, 0:3], params[:, 0:3], atol=1e-12)
    # noisy joints: the least-squares torso stays close
    noisy = K.forward(params, PERSON) + rng.normal(scale=0.005, size=(200, 15, 3))
    Rn = rotvec_to_matrix(K.inverse(noisy, PERSON)[:, 3:6])
    R0 = rotvec_to_matrix(params[:, 3:6])
    cos = (np.trace(np.swapaxes(Rn, 1, 2) @ R0, axis1=1, axis2=2) - 1) / 2
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 5.0


def test_ik_clamps_unreachable_targets():
    l1, l2 = 0.3, 0.25
    root = np.zeros(3)
    targets = np.array([[2.0, 0, 0], [0, 0.549, 0], [0, 0, 0.0], [1e-5, 0, 0], [0.0, 0.0, -0.04]])
    mid, end = ik.two_bone_ik(root, targets, l1, l2, np.zeros(5), K.ARM_REFERENCE, K.FALLBACK_REFERENCE)
    assert np.all(np.isfinite(mid)) and np.all(np.isfinite(end))
    d = np.linalg.norm(end, axis=1)
    np.testing.assert_allclose(d, [0.549, 0.549, 0.051, 0.051, 0.051], atol=1e-12)
    # direction is kept, a target at the root goes along the fallback
    np.testing.assert_allclose(end[0] / d[0], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(end[2] / d[2], K.FALLBACK_REFERENCE, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(mid, axis=1), l1, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(end - mid, axis=1), l2, atol=1e-12)
    # equal bone lengths: the lower bound is 1 mm
    _, end = ik.two_bone_ik(root, np.zeros(3), 0.3, 0.3, 0.0, K.LEG_REFERENCE, K.FALLBACK_REFERENCE)
    assert np.isclose(np.linalg.norm(end), 1e-3)


def _perp(v, axis):
    return v - np.sum(v * axis, -1, keepdims=True) * axis


def test_swivel_zero_elbow_back_knee_forward():
    rng = np.random.default_rng(3)
    params = random_params(rng, 300)
    for limb in LIMBS:
        params[:, limb.swivel] = 0.0
    local = K.forward_local(params, PERSON)
    for limb in LIMBS:
        root, mid, end = local[:, limb.root], local[:, limb.mid], local[:, limb.end]
        axis = (end - root) / np.linalg.norm(end - root, axis=1, keepdims=True)
        ref = np.array([0, 0, 1.0]) if limb.is_leg else np.array([0, 0, -1.0])
        ok = np.abs(axis @ ref) < np.cos(np.radians(1.0))
        off = _perp(mid - root, axis)
        refp = _perp(np.broadcast_to(ref, axis.shape), axis)
        # in the plane of axis and ref (triple product 0) and on the ref side
        triple = np.einsum("ij,ij->i", np.cross(axis, refp), off)
        assert np.abs(triple[ok]).max() < 1e-12
        assert np.all(np.einsum("ij,ij->i", off, refp)[ok] > 0)
    # a hanging arm: the elbow is behind (torso -z), a hanging leg: the knee in front (+z)
    p = np.zeros(22)
    p[6:9] = PERSON.torso_joints()["l_shoulder"] + [0, -0.5, 0.05]
    p[14:17] = PERSON.torso_joints()["l_hip"] + [0, -0.8, -0.05]
    local = K.forward_local(p, PERSON)
    assert local[JOINT_INDEX["l_elbow"], 2] < -0.02
    assert local[JOINT_INDEX["l_knee"], 2] > 0.02


def test_positive_swivel_is_right_handed():
    rng = np.random.default_rng(4)
    params = random_params(rng, 300)
    a = K.forward_local(params, PERSON)
    params2 = params.copy()
    for limb in LIMBS:
        params2[:, limb.swivel] += 0.3
    b = K.forward_local(params2, PERSON)
    for limb in LIMBS:
        root, end = a[:, limb.root], a[:, limb.end]
        axis = (end - root) / np.linalg.norm(end - root, axis=1, keepdims=True)
        u0 = _perp(a[:, limb.mid] - root, axis)
        u1 = _perp(b[:, limb.mid] - root, axis)
        turn = np.einsum("ij,ij->i", np.cross(u0, u1), axis)
        n = np.linalg.norm(u0, axis=1) * np.linalg.norm(u1, axis=1)
        np.testing.assert_allclose(turn / n, np.sin(0.3), atol=1e-9)


@pytest.mark.parametrize("tilt_deg, fallback", [(0.0, True), (0.5, True), (180.0, True), (179.6, True), (2.0, False)])
def test_swivel_fallback_near_reference(tilt_deg, fallback):
    # arm axis near torso -z (its reference); rotate about x by the tilt
    t = np.radians(tilt_deg)
    axis = np.array([0.0, -np.sin(t), -np.cos(t)])
    mid, _ = ik.two_bone_ik(np.zeros(3), 0.4 * axis, 0.3, 0.25, 0.0, K.ARM_REFERENCE, K.FALLBACK_REFERENCE)
    off = _perp(mid, axis)
    off /= np.linalg.norm(off)
    if fallback:
        expected = _perp(np.array([0.0, -1.0, 0.0]), axis)
    else:
        expected = _perp(np.array([0.0, 0.0, -1.0]), axis)
    expected /= np.linalg.norm(expected)
    np.testing.assert_allclose(off, expected, atol=1e-12)
    s = ik.swivel_angle(np.zeros(3), 0.4 * axis, mid, K.ARM_REFERENCE, K.FALLBACK_REFERENCE)
    assert abs(s) < 1e-12


def test_segment_transforms_agree_and_follow_design():
    rng = np.random.default_rng(5)
    params = random_params(rng, 200)
    R, t = K.segment_transforms(params, PERSON)
    j = K.forward(params, PERSON)
    R2, t2 = K.segment_transforms_from_joints(j, PERSON)
    assert R.shape == (200, 13, 3, 3) and t.shape == (200, 13, 3)
    np.testing.assert_allclose(R2, R, atol=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-12)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R[:, 0], rotvec_to_matrix(params[:, 3:6]), atol=1e-12)
    np.testing.assert_allclose(t[:, 0], params[:, 0:3], atol=1e-12)
    S = {n: i for i, n in enumerate(SEGMENTS)}
    J = JOINT_INDEX
    for side in "lr":
        for seg, a, b, c in (("upper_arm", "shoulder", "elbow", "wrist"), ("thigh", "hip", "knee", "ankle")):
            up = S[f"{side}_{seg}"]
            pa, pb, pc = j[:, J[f"{side}_{a}"]], j[:, J[f"{side}_{b}"]], j[:, J[f"{side}_{c}"]]
            np.testing.assert_allclose(t[:, up], pa, atol=1e-12)
            np.testing.assert_allclose(t[:, up + 1], pb, atol=1e-12)
            np.testing.assert_allclose(t[:, up + 2], pc, atol=1e-12)
            zb = (pb - pa) / np.linalg.norm(pb - pa, axis=1, keepdims=True)
            np.testing.assert_allclose(R[:, up, :, 2], zb, atol=1e-12)
            n = np.cross(pb - pa, pc - pb)
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            np.testing.assert_allclose(R[:, up, :, 1], n, atol=1e-9)  # hinge = plane normal
            np.testing.assert_allclose(R[:, up + 1, :, 1], n, atol=1e-9)
        hand, forearm = S[f"{side}_hand"], S[f"{side}_forearm"]
        np.testing.assert_allclose(R[:, hand], R[:, forearm], atol=1e-15)
        foot = S[f"{side}_foot"]
        # the foot keeps the torso's axes (level with the torso, not pitched with the shin)
        np.testing.assert_allclose(R[:, foot], rotvec_to_matrix(params[:, 3:6]), atol=1e-12)


def test_straight_measured_limb_uses_swivel_reference():
    p = np.zeros(22)
    p[3:6] = [0.3, 0.2, -0.1]
    j = K.forward(p, PERSON)
    # make the left arm exactly straight, hanging along torso -y
    R0 = rotvec_to_matrix(p[3:6])
    sh = j[JOINT_INDEX["l_shoulder"]]
    j[JOINT_INDEX["l_elbow"]] = sh - R0[:, 1] * PERSON.lengths["upper_arm"]
    j[JOINT_INDEX["l_wrist"]] = sh - R0[:, 1] * (PERSON.lengths["upper_arm"] + PERSON.lengths["forearm"])
    R, t = K.segment_transforms_from_joints(j, PERSON)
    ua = 1  # l_upper_arm
    assert np.all(np.isfinite(R))
    # swivel 0: elbow direction = -z torso; hinge y = u x axis = (-z) x (-y) = -x torso
    np.testing.assert_allclose(R[ua, :, 1], -R0[:, 0], atol=1e-12)


def test_packed_transforms_layout():
    rng = np.random.default_rng(6)
    R, t = K.segment_transforms(random_params(rng, 7), PERSON)
    packed = K.packed_transforms(R, t)
    assert packed.shape == (7, 13, 12) and packed.dtype == np.float32 and packed.flags.c_contiguous
    np.testing.assert_array_equal(packed[3, 5, :9], R[3, 5].astype(np.float32).ravel())
    np.testing.assert_array_equal(packed[3, 5, 3], np.float32(R[3, 5, 1, 0]))
    np.testing.assert_array_equal(packed[3, 5, 9:], t[3, 5].astype(np.float32))
    Ri, ti = K.invert_transforms(R, t)
    p = rng.normal(size=3)
    world = R[2, 4] @ p + t[2, 4]
    np.testing.assert_allclose(Ri[2, 4] @ world + ti[2, 4], p, atol=1e-12)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="22"):
        K.forward(np.zeros(21), PERSON)
    with pytest.raises(ValueError, match="15"):
        K.inverse(np.zeros((14, 3)), PERSON)
