"""Procedural and BVH motions of the synthetic studio, measured independently."""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.synth.motion import make_motion
from stratapose.synth.retarget import to_up

PELVIS, THORAX, HEAD = 0, 1, 2
L_SH, L_EL, L_WR, R_SH, R_EL, R_WR = 3, 4, 5, 6, 7, 8
L_HIP, L_KN, L_AN, R_HIP, R_KN, R_AN = 9, 10, 11, 12, 13, 14
FPS = 25.0
SOLE = 0.039  # the foot's sole is 0.039 statures below the ankle (Drillis & Contini)


def motion(name, people=1, frames=50, seed=0, **kw):
    return make_motion(name, people, frames, FPS, np.random.default_rng(seed), **kw)


def dist(j, a, b):
    return np.linalg.norm(j[..., a, :] - j[..., b, :], axis=-1)


def contact_runs(height, floor, tol=0.002):
    """Runs (lists of frame indices) where ``height`` is within ``tol`` of ``floor``."""
    idx = np.flatnonzero(height < floor + tol)
    return [r for r in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(r) > 1]


# ---------------------------------------------------------------- walk


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("people", [1, 2])
def test_walk_speed_circle_and_facing(seed, people):
    m = motion("walk", people, 150, seed)
    assert m.joints.shape == (150, people, 15, 3) and m.params.shape == (150, people, 22)
    for p in range(people):
        pelvis = m.joints[:, p, PELVIS]
        step = np.diff(pelvis[:, :2], axis=0)
        speed = np.linalg.norm(step, axis=1).sum() / ((len(pelvis) - 1) / FPS)
        assert 1.2 <= speed <= 1.4, speed
        radius = np.linalg.norm(pelvis[:, :2], axis=1)
        assert 1.2 <= radius.min() and radius.max() <= 1.5
        # torso faces along the path: forward = (l_hip - r_hip) x up
        fwd = np.cross(m.joints[:, p, L_HIP] - m.joints[:, p, R_HIP], [0, 0, 1.0])[:-1, :2]
        cos = np.sum(fwd * step, 1) / np.linalg.norm(fwd, axis=1) / np.linalg.norm(step, axis=1)
        assert np.median(cos) > 0.97 and cos.min() > 0.85
        # upright: head 0.5-0.8 m above the pelvis; slight vertical bob of 2-8 cm
        rise = m.joints[:, p, HEAD, 2] - pelvis[:, 2]
        assert rise.min() > 0.5 and rise.max() < 0.8
        assert 0.02 <= np.ptp(pelvis[:, 2]) <= 0.08
    if people == 2:
        gap = np.linalg.norm(m.joints[:, 0, PELVIS] - m.joints[:, 1, PELVIS], axis=-1)
        assert gap.min() > 2.0  # opposite sides of the circle
        assert m.persons[0].height != m.persons[1].height


def test_walk_cadence_feet_and_sliding():
    m = motion("walk", 2, 250, seed=3)
    for p, person in enumerate(m.persons):
        j = m.joints[:, p]
        for ankle, knee, hip in ((L_AN, L_KN, L_HIP), (R_AN, R_KN, R_HIP)):
            z = j[:, ankle, 2]
            sole = z - SOLE * person.height
            assert sole.min() > -0.01  # never below the floor by more than 1 cm
            assert sole.min() < 0.005  # and it does come down to it
            assert np.ptp(z) > 0.07  # foot lift in swing
            runs = contact_runs(z, z.min())
            # the foot on the floor stays put (< 1 cm of travel per contact)
            assert max(np.ptp(j[r, ankle, :2], axis=0).max() for r in runs) < 0.01
            # cadence from lift-offs: one per gait cycle of this foot = 2 steps
            lifts = np.array([r[-1] for r in runs[:-1]]) / FPS
            steps_per_s = 2 * (len(lifts) - 1) / (lifts[-1] - lifts[0])
            assert 1.75 <= steps_per_s <= 2.05, steps_per_s
            # knee bends: little in stance, much in swing
            thigh, shin = j[:, hip] - j[:, knee], j[:, ankle] - j[:, knee]
            flex = 180 - np.degrees(np.arccos(np.sum(thigh * shin, 1) / np.linalg.norm(thigh, axis=1)
                                              / np.linalg.norm(shin, axis=1)))
            assert flex.min() < 35 and flex.max() > 50
        # arms swing against the legs: left wrist forward when the right ankle is
        fwd = np.cross(j[:, L_HIP] - j[:, R_HIP], [0, 0, 1.0])
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        arm = np.sum((j[:, L_WR] - j[:, R_WR]) * fwd, 1)
        leg = np.sum((j[:, R_AN] - j[:, L_AN]) * fwd, 1)
        assert np.corrcoef(arm, leg)[0, 1] > 0.7
        assert np.ptp(arm) > 0.2


@pytest.mark.parametrize("name, people", [("walk", 1), ("walk", 2), ("wave", 2), ("bump", 2)])
def test_bone_lengths_constant_and_model(name, people):
    m = motion(name, people, 60, seed=5)
    for p, person in enumerate(m.persons):
        j = m.joints[:, p]
        L = person.lengths
        for (a, b), want in {(L_SH, L_EL): L["upper_arm"], (R_SH, R_EL): L["upper_arm"],
                             (L_EL, L_WR): L["forearm"], (R_EL, R_WR): L["forearm"],
                             (L_HIP, L_KN): L["thigh"], (R_HIP, R_KN): L["thigh"],
                             (L_KN, L_AN): L["shin"], (R_KN, R_AN): L["shin"],
                             (L_SH, R_SH): L["shoulder_width"], (L_HIP, R_HIP): L["hip_width"],
                             (PELVIS, THORAX): L["torso"], (THORAX, HEAD): L["neck_head"]}.items():
            np.testing.assert_allclose(dist(j, a, b), want, atol=1e-9)
        np.testing.assert_allclose(j[:, PELVIS], 0.5 * (j[:, L_HIP] + j[:, R_HIP]), atol=1e-9)
        # the action stays inside a ~3 m circle around the origin
        assert np.linalg.norm(j[..., :2], axis=-1).max() < 3.0


# ---------------------------------------------------------------- wave


def test_wave_hands_over_head_at_about_one_hertz():
    m = motion("wave", 1, 150, seed=7)
    j = m.joints[:, 0]
    for wrist in (L_WR, R_WR):
        over = j[:, wrist, 2] > j[:, HEAD, 2]
        assert 0.1 < over.mean() < 0.9
        h = j[:, wrist, 2] - j[:, wrist, 2].mean()
        spectrum = np.abs(np.fft.rfft(h * np.hanning(len(h))))
        freqs = np.fft.rfftfreq(len(h), 1 / FPS)
        assert 0.8 <= freqs[np.argmax(spectrum)] <= 1.25
    pelvis = j[:, PELVIS]
    assert np.linalg.norm(pelvis - pelvis[0], axis=1).max() < 0.05  # stands in place
    axis = j[:, THORAX] - j[:, PELVIS]
    lean = np.degrees(np.arccos(axis[:, 2] / np.linalg.norm(axis, axis=1)))
    assert np.ptp(lean) > 1.0  # some torso sway
    for ankle in (L_AN, R_AN):
        np.testing.assert_allclose(j[:, ankle], j[:1, ankle].repeat(len(j), 0), atol=1e-9)


def test_two_wavers_apart():
    m = motion("wave", 2, 100, seed=1)
    a, b = m.joints[:, 0], m.joints[:, 1]
    closest = np.linalg.norm(a[:, :, None] - b[:, None], axis=-1).min()
    assert closest > 0.5
    assert m.persons[0].height != m.persons[1].height


# ---------------------------------------------------------------- bump


@pytest.mark.parametrize("frames", [40, 50, 150])
@pytest.mark.parametrize("seed", [0, 4])
def test_bump_approach_contact_separation(frames, seed):
    m = motion("bump", 2, frames, seed)
    d = np.linalg.norm(m.joints[:, 0, PELVIS, :2] - m.joints[:, 1, PELVIS, :2], axis=-1)
    k = int(np.argmin(d))
    assert 0.3 <= d[k] <= 0.55
    assert 0.25 * frames < k < 0.75 * frames  # contact inside the take, not at an end
    assert d[0] > d[k] + 1.0 and d[-1] > d[k] + 1.0  # approach and separation
    assert np.all(np.diff(d[: k - 1]) < 0) and np.all(np.diff(d[k + 2 :]) > 0)
    shoulders = np.linalg.norm(m.joints[:, 0, [L_SH, R_SH]][:, :, None] - m.joints[:, 1, [L_SH, R_SH]][:, None], axis=-1)
    assert shoulders.min() < 0.25  # shoulders brush past (joint centres, ~5 cm radius each)
    # they walk past each other, in opposite directions, at walking speed
    v0 = np.diff(m.joints[:, 0, PELVIS, :2], axis=0) * FPS
    v1 = np.diff(m.joints[:, 1, PELVIS, :2], axis=0) * FPS
    assert np.median(np.sum(v0 * v1, 1) / np.linalg.norm(v0, axis=1) / np.linalg.norm(v1, axis=1)) < -0.95
    assert 0.7 < np.median(np.linalg.norm(v0, axis=1)) < 1.45


def test_bump_needs_two_people():
    with pytest.raises(InputError, match="two people"):
        motion("bump", 1)


# ---------------------------------------------------------------- API


def test_same_seed_same_motion_other_seed_differs():
    a, b, c = motion("walk", 2, 30, 11), motion("walk", 2, 30, 11), motion("walk", 2, 30, 12)
    np.testing.assert_array_equal(a.joints, b.joints)
    assert np.abs(a.joints - c.joints).max() > 0.01


def test_up_axis_is_a_rotation_of_z_up():
    z = motion("wave", 1, 20, 2)
    for up, vec in (("+y", [0, 1, 0]), ("-x", [-1, 0, 0])):
        m = motion("wave", 1, 20, 2, up=up)
        np.testing.assert_allclose(m.joints, to_up(z.joints, up, source="+z"), atol=1e-9)
        assert np.all((m.joints[:, 0, HEAD] - m.joints[:, 0, PELVIS]) @ vec > 0.5)


def test_bad_names_and_counts():
    with pytest.raises(InputError, match="walk, wave, bump"):
        motion("jog")
    with pytest.raises(InputError, match="people"):
        motion("walk", people=3)
    with pytest.raises(InputError, match="num_frames"):
        motion("walk", frames=0)


# ---------------------------------------------------------------- BVH


def test_bvh_motion_measured_person_on_floor(shared):
    path = shared("motion", "bandai", "dataset-1_walk_normal_001.bvh")
    m = motion(path, 1, 100, seed=0)
    assert m.params is None and m.joints.shape == (100, 1, 15, 3) and m.fps == FPS
    j, person = m.joints[:, 0], m.persons[0]
    np.testing.assert_allclose(person.lengths["forearm"], np.median(0.5 * (dist(j, L_EL, L_WR) + dist(j, R_EL, R_WR))), rtol=1e-3)
    assert 1.55 < person.height < 1.9
    sole = j[:, [L_AN, R_AN], 2] - SOLE * person.height
    assert abs(sole.min()) < 1e-9  # lowest ankle puts the sole on the floor
    # 100 frames at 25 fps span 4 s: the source's 30 fps frame 120 is our frame 100
    speed = np.linalg.norm(j[-1, PELVIS, :2] - j[0, PELVIS, :2]) / (99 / FPS)
    assert 0.9 < speed < 1.6
    centre = 0.5 * (j[:, PELVIS, :2].min(0) + j[:, PELVIS, :2].max(0))
    np.testing.assert_allclose(centre, 0, atol=1e-9)
    assert np.all(j[:, HEAD, 2] > j[:, PELVIS, 2] + 0.4)
    fitted = m.fitted_params()
    assert fitted.shape == (100, 1, 22) and np.all(np.isfinite(fitted))


def test_bvh_two_people_and_too_short(shared):
    path = shared("motion", "cmu", "131_01.bvh")
    m = motion(path, 2, 60, seed=0)
    assert m.persons[0].height > m.persons[1].height
    gap = np.linalg.norm(m.joints[:, 0, PELVIS, :2] - m.joints[:, 1, PELVIS, :2], axis=-1)
    assert gap.min() > 1.0
    with pytest.raises(InputError, match="131_01.bvh.*fewer than the 5000"):
        motion(path, 1, 5000)
