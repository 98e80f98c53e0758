"""The ``coverage`` cue (plugins/coverage.py): its cost against a brute-force count over the
foreground points of a synth wave, the raised arm against the same arm hanging, abstentions,
repeatability and its settings' errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from motion_helpers import synth_frame
from stratapose.body.layout import JOINT_INDEX, PAPER22_LAYOUT
from stratapose.errors import InputError
from stratapose.plugin.context import FrameData, ParticleBatch
from stratapose.tracking.proposals import LIMB_CHAINS



@pytest.fixture(scope="module")
def wave(tmp_path_factory):
    from stratapose.synth.take import synthesise

    out = tmp_path_factory.mktemp("coverage") / "scene"
    synthesise(out, motion="wave", num_frames=8, cameras=4, size=(320, 240))
    return out


def _frame(folder, frame):
    from stratapose.body.models.paper22 import Paper22

    scene, images, sils, joints = synth_frame(folder, frame)
    return scene, images, sils, joints, Paper22(scene.people[0].person)


def _make(scene, body, settings=None):
    from stratapose.plugins.coverage import CoverageCue

    ctx = SimpleNamespace(bodies=(body,), layout=body.layout, rig=scene.rig)
    return CoverageCue(ctx, settings or {})


def _brute(X, w, J, chain, radius, ball):
    """Weighted share of the points X farther than radius from the limb's two segments (a dense
    sampling of each segment) and farther than ball from its end joint."""
    a, m, e = (J[JOINT_INDEX[j]] for j in chain)
    pts = np.concatenate([a + np.linspace(0, 1, 801)[:, None] * (m - a), m + np.linspace(0, 1, 801)[:, None] * (e - m)])
    d = np.min(np.linalg.norm(X[:, None, :] - pts[None], axis=-1), axis=1)
    far = (d > radius) & (np.linalg.norm(X - e, axis=1) > ball)
    return float(np.sum(w[far]))


def test_segment_distances_match_a_dense_sampling():
    from stratapose.plugins.coverage import segment_sq_distances

    rng = np.random.default_rng(0)
    X = rng.normal(size=(30, 3))
    a, b = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    b[4] = a[4]  # a segment of length 0: the distance to its point
    d = np.sqrt(segment_sq_distances(X, a, b))
    for n in range(5):
        pts = a[n] + np.linspace(0, 1, 20001)[:, None] * (b[n] - a[n])
        brute = np.min(np.linalg.norm(X[:, None, :] - pts[None], axis=-1), axis=1)
        np.testing.assert_allclose(d[n], brute, atol=2e-4)


def test_raised_arm_explains_the_foreground_the_hanging_arm_leaves(wave):
    scene, images, sils, joints, body = _frame(wave, 5)
    true = body.params_from_joints(joints[None])[0]
    hang = joints.copy()
    sh = joints[JOINT_INDEX["l_shoulder"]]
    hang[JOINT_INDEX["l_elbow"]] = sh + [0.0, 0.03, -0.28]
    hang[JOINT_INDEX["l_wrist"]] = sh + [0.0, 0.05, -0.55]
    hanging = body.params_from_joints(hang[None])[0]
    params = np.stack([true, hanging])[None]  # (1 person, 2 particles, P)
    layer = next(i for i, parts in enumerate(body.layout.layers) if PAPER22_LAYOUT.parts.index("l_arm") in parts)
    parts = body.layout.layers[layer]
    batch = ParticleBatch(layer, parts, params, np.zeros((1, 2, len(body.layout.segments), 12), np.float32),
                          layout=body.layout)
    cue = _make(scene, body)
    cue.prepare_frame(FrameData(frame=5, images=images, silhouettes=sils))
    sums, counts = cue.evaluate(batch)
    assert sums.dtype == np.float32 and sums.shape == (1, 2, len(parts)) == counts.shape
    k = list(parts).index(PAPER22_LAYOUT.parts.index("l_arm"))
    assert counts[0, 0, k] >= 20
    cost = sums[0, :, k] / counts[0, :, k]
    assert cost[0] < 0.35 and cost[1] > 0.8 and cost[1] - cost[0] > 0.5, cost
    # the same cost from the same points by brute force (the points from the generator the
    # cue documents, for the particles' mean pose)
    mean = body.joints(params[0])[:, :15].mean(axis=0)
    best = params[0, np.argmin(((body.joints(params[0])[:, :15] - mean) ** 2).sum((1, 2)))]
    X, w = cue.foreground(0, [mean], [best], np.random.default_rng([5, 1, 0]))[PAPER22_LAYOUT.parts.index("l_arm")]
    assert len(X) == counts[0, 0, k]
    for i, J in enumerate((joints, hang)):
        Jm = body.joints(params[0, i])[:15]
        arm = PAPER22_LAYOUT.parts.index("l_arm")
        person = body.person
        ball = 0.6 * person.radii["hand"][0] + 0.02 * person.height  # the documented hand ball
        want = _brute(X, w, Jm, LIMB_CHAINS["l_arm"], cue.radius[arm], ball)
        assert cost[i] == pytest.approx(want, abs=2e-3)
    # same input, same output (a fresh cue)
    again = _make(scene, body)
    again.prepare_frame(FrameData(frame=5, images=images, silhouettes=sils))
    s2, c2 = again.evaluate(batch)
    np.testing.assert_array_equal(s2, sums)
    np.testing.assert_array_equal(c2, counts)


def test_the_torso_layer_abstains(wave):
    scene, images, sils, joints, body = _frame(wave, 5)
    params = body.params_from_joints(joints[None])[None]
    parts = body.layout.layers[0]
    batch = ParticleBatch(0, parts, params, np.zeros((1, 1, len(body.layout.segments), 12), np.float32),
                          layout=body.layout)
    cue = _make(scene, body)
    cue.prepare_frame(FrameData(frame=5, images=images, silhouettes=sils))
    sums, counts = cue.evaluate(batch)
    assert np.all(counts == -1) and np.all(sums == 0)


def test_settings_errors_name_the_key(wave):
    scene, images, sils, joints, body = _frame(wave, 5)
    with pytest.raises(InputError, match=r"\[cue.coverage\]: unknown keys \['radius'\]"):
        _make(scene, body, {"radius": 0.1})
    with pytest.raises(InputError, match=r"\[cue.coverage\] arm_radius: expected a number >= 0"):
        _make(scene, body, {"arm_radius": -1})
    with pytest.raises(InputError, match=r"\[cue.coverage\] samples: expected a whole number"):
        _make(scene, body, {"samples": 2.5})


def test_tracking_with_the_cue_runs_and_repeats(wave, tmp_path):
    from stratapose.cli import main

    cfg = tmp_path / "t.toml"
    cfg.write_text('[tracker]\ncues = ["overlap", "edge-dt", "colour", "coverage"]\nparticles = 60\n')
    outs = []
    for k in range(2):
        out = tmp_path / f"o{k}"
        assert main(["track", str(wave), "-o", str(out), "--config", str(cfg), "--seed", "3", "--frames", "0:3",
                     "--no-progress"]) == 0
        outs.append((out / "poses.jsonl").read_bytes())
    assert outs[0] == outs[1] and len(outs[0].splitlines()) == 4


def test_the_cue_enters_the_fitness_as_any_cue(wave):
    """The tracker's layer fitness with ``coverage`` (weight 0.7) against a tracker without it
    on the same particles: C is the other cues' plus 0.7 x the coverage cost where it speaks,
    and theirs scaled by (sum of all weights) / (sum of theirs) where it abstains (the torso)."""
    from stratapose.plugin.context import ParticleBatch
    from stratapose.scene.load import load_scene
    from stratapose.tracking.config import load_config
    from stratapose.tracking.tracker import Tracker

    scene = load_scene(wave, truth=False)
    frames = list(scene.frames)[:2]
    out = {}
    for name, cues in (("with", ["overlap", "edge-dt", "colour", "coverage"]), ("without", ["overlap", "edge-dt", "colour"])):
        cfg = load_config()
        cfg["tracker"]["particles"] = 80
        cfg["tracker"]["cues"] = cues
        if name == "with":
            cfg["weights"]["coverage"] = 0.7
        t = Tracker(scene, cfg, seed=1, backend="numpy")
        t.__enter__()
        t.setup()
        for _ in t.frames(frames[1:]):
            pass
        out[name] = t
    a, b = out["with"], out["without"]
    lam = sum(b.weights.values())
    params = [s.params for s in a.sets]
    spoke = False
    for layer in range(len(a.layout.layers)):
        fa, fb = a._evaluate(params, layer), b._evaluate(params, layer)
        parts = list(a.layout.layers[layer])
        cue = a.cues[[r.name for r in a.cue_records].index("coverage")]
        batch = ParticleBatch(layer, parts, np.stack(params), np.zeros((1, params[0].shape[0], 13, 12), np.float32),
                              layout=a.layout)
        sums, counts = cue.evaluate(batch)
        speaks = np.moveaxis(counts > 0, 1, 2)  # (people, L, N)
        cost = np.moveaxis(np.where(counts > 0, sums / np.maximum(counts, 1), 0.0), 1, 2)
        beta = a.beta[parts][None, :, None]
        C = np.sqrt(-fb.log_f) / beta
        want = -np.square(beta * np.where(speaks, C + 0.7 * cost, C * (lam + 0.7) / lam))
        np.testing.assert_allclose(fa.log_f, want, rtol=1e-6, atol=1e-9)
        spoke |= bool(speaks.any())
    assert spoke
    for t in out.values():
        t.__exit__(None, None, None)


def test_a_leg_takes_no_foreground_across_the_midline(wave):
    """The right leg's estimate swung 0.45 m forward leaves the true right leg's foreground
    unexplained, nearer the left leg: with the side rule off the left leg's points include
    some of it (the pull that swapped a walk's legs); with it (``leg_side`` 0.05 m) none of
    the left leg's points lie more than 5 cm right of the midline (measured here from the
    estimate's hips), and the right leg keeps its foreground."""
    scene, images, sils, joints, body = _frame(wave, 5)
    est = joints.copy()
    hip, knee, ankle = (JOINT_INDEX[j] for j in ("r_hip", "r_knee", "r_ankle"))
    lh = joints[JOINT_INDEX["l_hip"]]
    axis = (lh - joints[hip]) / np.linalg.norm(lh - joints[hip])  # towards the left hip
    forward = np.cross([0.0, 0.0, 1.0], axis)
    forward /= np.linalg.norm(forward)
    thigh, shin = np.linalg.norm(joints[knee] - joints[hip]), np.linalg.norm(joints[ankle] - joints[knee])
    down = np.array([0.0, 0.0, -1.0])
    d = np.cos(np.radians(70)) * down + np.sin(np.radians(70)) * forward  # the thigh 70 degrees forward
    est[knee] = joints[hip] + thigh * d
    est[ankle] = est[knee] + shin * down
    pose = body.params_from_joints(est[None])[0]
    J = body.joints(pose[None])[0, :15]
    mid = 0.5 * (J[JOINT_INDEX["l_hip"]] + J[hip])
    ax = J[JOINT_INDEX["l_hip"]] - J[hip]
    ax /= np.linalg.norm(ax)
    l_leg, r_leg = PAPER22_LAYOUT.parts.index("l_leg"), PAPER22_LAYOUT.parts.index("r_leg")
    got = {}
    for side in (10.0, 0.05):
        cue = _make(scene, body, {"leg_side": side, "max_points": 10000})
        cue.prepare_frame(FrameData(frame=5, images=images, silhouettes=sils))
        got[side] = cue.foreground(0, [J], [pose], np.random.default_rng(0))
    across = lambda X: (X - mid) @ ax < -0.05  # noqa: E731 - more than 5 cm right of the midline
    assert across(got[10.0][l_leg][0]).sum() >= 10
    assert across(got[0.05][l_leg][0]).sum() == 0
    X = got[0.05][r_leg][0]
    near_truth = np.linalg.norm(X - joints[ankle], axis=1) < 0.25
    assert len(X) >= 20 and near_truth.sum() >= 10
    # without the rule the nearer leg (the left) takes that foreground: the right leg is left without it
    off = np.linalg.norm(got[10.0][r_leg][0] - joints[ankle], axis=1) < 0.25
    assert off.sum() < near_truth.sum() / 2


def test_min_views_keeps_the_points_unexplained_in_that_many_cameras(wave):
    """With the same random numbers, ``min_views = 2`` keeps exactly the points of
    ``min_views = 1`` that at least two cameras see outside the rest of the body's outlines
    (counted here from the outlines, camera by camera), for every limb of a pose with the
    left arm wrongly hanging (a hull's phantom volume beside a hand is unexplained in one
    camera only, a limb where the model is not in several)."""
    scene, images, sils, joints, body = _frame(wave, 5)
    hang = joints.copy()
    sh = joints[JOINT_INDEX["l_shoulder"]]
    hang[JOINT_INDEX["l_elbow"]] = sh + [0.0, 0.03, -0.28]
    hang[JOINT_INDEX["l_wrist"]] = sh + [0.0, 0.05, -0.55]
    pose = body.params_from_joints(hang[None])[0]
    J = body.joints(pose[None])[0, :15]
    got = {}
    for k in (1, 2):
        cue = _make(scene, body, {"min_views": k, "max_points": 10000, "samples": 8192, "leg_side": 10.0})
        cue.prepare_frame(FrameData(frame=5, images=images, silhouettes=sils))
        got[k] = cue.foreground(0, [J], [pose], np.random.default_rng(7))
    masks = cue.part_masks([pose])[0]
    counts = np.zeros(6, int)
    for limb in LIMB_CHAINS:
        part = PAPER22_LAYOUT.parts.index(limb)
        X1 = got[1][part][0]
        views = np.zeros(len(X1), int)
        for c, cam in enumerate(scene.rig):
            uv = cam.project(X1)
            pu, pv = uv[:, 0] + 0.5, uv[:, 1] + 0.5
            w, h = cam.size
            seen = (cam.depth(X1) > 0) & (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
            iv, iu = np.clip(pv, 0, h - 1).astype(int), np.clip(pu, 0, w - 1).astype(int)
            rest = np.zeros(len(X1), bool)
            for other in range(len(PAPER22_LAYOUT.parts)):
                if other != part:
                    rest |= masks[other][c](iv, iu)
            views += seen & ~rest
        assert len(X1) == 0 or views.min() >= 1, limb
        counts += np.bincount(views, minlength=6)[:6]
        np.testing.assert_array_equal(got[2][part][0], X1[views >= 2], err_msg=limb)
    assert counts[1] >= 1 and counts[2:].sum() >= 20, counts  # both kinds occur (few one-camera points: a clean render)
