"""Procedural and BVH motions of the synthetic studio, measured independently."""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.synth.motions import make_motion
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


def assert_bones(m):
    """Bone lengths equal the person's at every frame; pelvis midway between the hips."""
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


@pytest.mark.parametrize("name, people", [("walk", 1), ("walk", 2), ("wave", 2), ("bump", 2)])
def test_bone_lengths_constant_and_model(name, people):
    m = motion(name, people, 60, seed=5)
    assert_bones(m)
    # the action stays inside the studio's 1.5 m circle (plus a body's reach)
    assert np.linalg.norm(m.joints[..., :2], axis=-1).max() < 1.85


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

# (frames, fps): 2 s to 12 s; the studio sees a circle of 1.5 m (studio.ACTION_RADIUS)
BUMP_TAKES = [(50, 25.0), (150, 25.0), (300, 25.0), (120, 10.0), (600, 50.0)]
CRUISE = 0.5  # seconds either side of the crossing that are surely walking


def bump(frames, fps, seed):
    return make_motion("bump", 2, frames, fps, np.random.default_rng(seed))


def speeds(m):
    """Horizontal pelvis speed (F - 1, P) between successive frames, m/s."""
    return np.linalg.norm(np.diff(m.joints[:, :, PELVIS, :2], axis=0), axis=-1) * m.fps


def crossing(m):
    d = np.linalg.norm(m.joints[:, 0, PELVIS, :2] - m.joints[:, 1, PELVIS, :2], axis=-1)
    return d, int(np.argmin(d))


def cruise_window(m, k):
    """Frame intervals within CRUISE seconds of frame k."""
    n = int(CRUISE * m.fps)
    return slice(max(k - n, 0), min(k + n, m.num_frames - 1))


@pytest.mark.parametrize("frames, fps", BUMP_TAKES)
@pytest.mark.parametrize("seed", [0, 4])
def test_bump_approach_contact_separation(frames, fps, seed):
    m = bump(frames, fps, seed)
    d, k = crossing(m)
    assert 0.35 <= d[k] <= 0.5
    assert abs(k - 0.5 * (frames - 1)) <= 0.05 * frames  # contact near the middle of the take
    assert d[0] > d[k] + 1.0 and d[-1] > d[k] + 1.0  # approach and separation, both inside the take
    # never closer before contact, never closer again after (standing sway: < 1 mm a frame)
    assert np.all(np.diff(d[:k]) < 1e-3) and np.all(np.diff(d[k + 1 :]) > -1e-3)
    w = cruise_window(m, k)
    assert np.all(np.diff(d[w.start : k - 1]) < 0) and np.all(np.diff(d[k + 2 : w.stop + 1]) > 0)  # walking
    shoulders = np.linalg.norm(m.joints[:, 0, [L_SH, R_SH]][:, :, None] - m.joints[:, 1, [L_SH, R_SH]][:, None], axis=-1)
    assert shoulders.min() < 0.25  # shoulders brush past (joint centres, ~5 cm radius each)
    wrists = np.linalg.norm(m.joints[:, 0, [L_WR, R_WR]][:, :, None] - m.joints[:, 1, [L_WR, R_WR]][:, None], axis=-1)
    assert wrists.min() > 0.15  # the inner arms are held in: hands do not pass through each other
    # they walk past each other in opposite directions
    v = np.diff(m.joints[:, :, PELVIS, :2], axis=0)[w]
    cos = np.sum(v[:, 0] * v[:, 1], -1) / np.linalg.norm(v[:, 0], axis=-1) / np.linalg.norm(v[:, 1], axis=-1)
    assert np.median(cos) < -0.95


@pytest.mark.parametrize("frames, fps", BUMP_TAKES)
@pytest.mark.parametrize("seed", [0, 4])
def test_bump_stays_in_the_studio_at_walking_speed(frames, fps, seed):
    m = bump(frames, fps, seed)
    pelvis = m.joints[:, :, PELVIS]
    assert np.linalg.norm(pelvis[..., :2], axis=-1).max() <= 1.4
    _, k = crossing(m)
    v = speeds(m)
    walking = v[cruise_window(m, k)]
    assert 1.0 <= walking.min() and walking.max() <= 1.35
    assert v.max() <= 1.35  # never faster than walking
    if (frames - 1) / fps <= 2.0:
        assert v.min() >= 1.0  # a 2 s take is walked throughout
    # no frame-to-frame jump: at most 1.5 times the walking step (3D, per frame)
    step3 = np.linalg.norm(np.diff(pelvis, axis=0), axis=-1)
    assert np.all(step3.max(0) <= 1.5 * np.median(step3[cruise_window(m, k)], 0))
    # smooth starts and stops: bounded acceleration (an instant start at 1.2 m/s is > 10 m/s^2)
    assert np.abs(np.diff(v, axis=0)).max() * fps < 5.0
    for p, person in enumerate(m.persons):
        sole = m.joints[:, p, [L_AN, R_AN], 2] - SOLE * person.height
        assert sole.min() > -1e-3  # feet never below the floor


@pytest.mark.parametrize("frames", [40, 65, 80, 100, 200, 300])
@pytest.mark.parametrize("fps", [25.0, 12.0, 60.0])
def test_bump_pelvis_within_1_4_m_for_any_take(frames, fps):
    m = bump(int(round(frames * fps / 25.0)), fps, 2)
    assert np.linalg.norm(m.joints[:, :, PELVIS, :2], axis=-1).max() <= 1.4
    assert speeds(m).max() <= 1.35
    d, k = crossing(m)
    assert d[0] > d[k] + 1.0 and d[-1] > d[k] + 1.0


@pytest.mark.parametrize("frames, fps", [(150, 25.0), (300, 25.0), (600, 50.0)])
def test_bump_long_take_stands_then_ramps(frames, fps):
    """Long takes start and end standing (idle sway, feet planted, arms hanging),
    with one start and one stop, each ramping over about half a second."""
    m = bump(frames, fps, 1)
    _, k = crossing(m)
    v = speeds(m)
    idle = int(1.0 * fps)
    for p, person in enumerate(m.persons):
        j = m.joints[:, p]
        cruise = np.median(v[cruise_window(m, k), p])
        for ends in (slice(0, idle), slice(frames - idle, frames)):
            assert v[ends.start : ends.stop - 1, p].max() < 0.1
            sway = np.ptp(j[ends, PELVIS, :2], axis=0).max()
            assert 0.003 < sway < 0.04  # standing, not frozen
            assert np.ptp(j[ends][:, [L_AN, R_AN]], axis=0).max() < 1e-6  # feet planted
            arms = j[ends][:, [L_WR, R_WR]] - j[ends, PELVIS][:, None]
            assert np.ptp(arms, axis=0).max() < 0.05 and arms[..., 2].max() < 0.0  # hanging, no swing
            feet = np.linalg.norm(j[ends, L_AN, :2] - j[ends, R_AN, :2], axis=-1)
            assert np.all(feet > person.lengths["hip_width"])  # side by side, apart
        # exactly one start and one stop; 10-90 % of the speed in 0.2-0.8 s
        moving = v[:, p] > 0.5 * cruise
        assert np.count_nonzero(np.diff(moving.astype(int))) == 2
        for rise in (v[: k, p], v[k:, p][::-1]):
            t10, t90 = np.argmax(rise > 0.1 * cruise), np.argmax(rise > 0.9 * cruise)
            assert 0.2 <= (t90 - t10) / fps <= 0.8
        # arms swing while walking (wrist against pelvis, 20-60 cm fore and aft)
        arms = j[cruise_window(m, k)][:, [L_WR, R_WR]] - j[cruise_window(m, k), PELVIS][:, None]
        assert np.ptp(arms[..., :2], axis=0).max() > 0.15


@pytest.mark.parametrize("frames, fps", BUMP_TAKES[:3])
def test_bump_stance_feet_do_not_slide(frames, fps):
    m = bump(frames, fps, 3)
    for p in range(2):
        for ankle in (L_AN, R_AN):
            z = m.joints[:, p, ankle, 2]
            runs = contact_runs(z, z.min())
            assert len(runs) >= 2
            assert max(np.ptp(m.joints[r, p, ankle, :2], axis=0).max() for r in runs) < 0.01


@pytest.mark.parametrize("frames, fps", BUMP_TAKES)
def test_bump_bone_lengths_constant(frames, fps):
    assert_bones(bump(frames, fps, 6))


def test_bump_bodies_inside_every_camera():
    """Every surface point of both bodies projects inside every image of the studio
    ring (as `stratapose synth` builds it: ring first, then motion, one Generator),
    every other frame of a 12 s take."""
    from stratapose.body.kinematics import segment_transforms_from_joints
    from stratapose.body.shapes import surface_grid
    from stratapose.body.surface import pose_points
    from stratapose.synth.studio import camera_ring

    rng = np.random.default_rng(0)
    rig = camera_ring(5, size=(640, 480), rng=rng)
    m = make_motion("bump", 2, 300, 25.0, rng)
    for p, person in enumerate(m.persons):
        R, t = segment_transforms_from_joints(m.joints[::2, p], person)
        for surf in surface_grid(person):
            X = pose_points(surf.points, surf.segment, R, t).reshape(-1, 3)
            assert np.all(rig.depth(X) > 0.5)
            uv = rig.project(X) + 0.5
            for c, cam in enumerate(rig):
                w, h = cam.size
                assert uv[c, :, 0].min() >= 2 and uv[c, :, 0].max() < w - 2, cam.name
                assert uv[c, :, 1].min() >= 2 and uv[c, :, 1].max() < h - 2, cam.name


@pytest.mark.slow
def test_bump_150_frames_masks_in_every_view(tmp_path):
    """The issue's scene: both people labelled in every view of every frame, off the border."""
    import cv2 as cv

    from stratapose.cli import main

    out = tmp_path / "bump150"
    assert main(["synth", str(out), "--people", "2", "--motion", "bump", "--num-frames", "150",
                 "--force", "--no-progress"]) == 0
    for cam in sorted(p.name for p in (out / "masks").iterdir()):
        for f in range(150):
            mask = cv.imread(str(out / "masks" / cam / f"{f:06d}.png"), cv.IMREAD_UNCHANGED)
            assert {1, 2} <= set(np.unique(mask)), (cam, f)
            assert not np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]]).any(), (cam, f)


def test_bump_needs_two_people():
    with pytest.raises(InputError, match="two people"):
        motion("bump", 1)


def test_bump_same_seed_same_motion():
    a, b, c = bump(150, 25.0, 9), bump(150, 25.0, 9), bump(150, 25.0, 10)
    np.testing.assert_array_equal(a.joints, b.joints)
    assert np.abs(a.joints - c.joints).max() > 0.01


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
        motion("walk", people=5)  # 1 to 4 (MAX_PEOPLE)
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
