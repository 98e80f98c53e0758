"""Image proposals of limbs (stratapose.tracking.proposals): densities against brute force,
candidates against an independent projection, settings, and the tracker with them on."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from motion_helpers import synth_frame
from stratapose.body.layout import JOINT_INDEX, PAPER22_LAYOUT
from stratapose.errors import InputError
from stratapose.tracking.config import load_config, validate
from stratapose.tracking.proposals import (LIMB_CHAINS, ImageProposals, ProposalSettings, log_kde, log_mixture,
                                           settings_from_config)


def brute_log_mixture(y, centres, weights, sd):
    out = []
    for p in y:
        total = 0.0
        for c, w in zip(centres, weights):
            d2 = sum((p[i] - c[i]) ** 2 for i in range(3))
            total += w * math.exp(-0.5 * d2 / sd ** 2) / (2 * math.pi * sd ** 2) ** 1.5
        out.append(math.log(total))
    return np.array(out)


def test_log_mixture_matches_a_loop_of_gaussians():
    rng = np.random.default_rng(0)
    y = rng.normal(0.0, 0.1, (17, 3)) + 5.0  # far from the origin: no cancellation either
    c = rng.normal(0.0, 0.1, (9, 3)) + 5.0
    w = rng.random(9)
    w /= w.sum()
    np.testing.assert_allclose(log_mixture(y, c, w, 0.05), brute_log_mixture(y, c, w, 0.05), rtol=1e-9)


def test_log_kde_is_silverman_gaussians_on_the_sources():
    rng = np.random.default_rng(1)
    src = rng.normal(0.0, 0.05, (40, 3))
    y = rng.normal(0.0, 0.05, (11, 3))
    sigma = math.sqrt(np.mean([np.var(src[:, i]) for i in range(3)]))
    h = sigma * (4.0 / (5.0 * 40)) ** (1.0 / 7.0)
    np.testing.assert_allclose(log_kde(y, src), brute_log_mixture(y, src, [1 / 40] * 40, h), rtol=1e-9)
    # a collapsed cloud keeps the minimum bandwidth
    tight = np.zeros((10, 3))
    np.testing.assert_allclose(log_kde(np.zeros((1, 3)), tight, min_bandwidth=0.02),
                               brute_log_mixture(np.zeros((1, 3)), tight, [0.1] * 10, 0.02), rtol=1e-9)


def test_settings_defaults_off_and_bad_values_name_the_key():
    cfg = load_config()
    assert not settings_from_config(cfg["proposals"]).active
    for key, bad in (("fraction", 1.0), ("fraction", -0.1), ("jump", 2.0), ("spread", 0.0), ("samples", 3),
                     ("trigger", "sometimes")):
        with pytest.raises(InputError, match=f"proposals.{key}"):
            validate({"proposals": {key: bad}}, "t.toml")
    with pytest.raises(InputError, match="unknown key proposals.fractoin"):
        validate({"proposals": {"fractoin": 0.1}}, "t.toml")


@pytest.fixture(scope="module")
def wave(tmp_path_factory):
    """A small synth take: one person waving (the left arm raised), 4 cameras."""
    from stratapose.synth.take import synthesise

    out = tmp_path_factory.mktemp("wave") / "scene"
    synthesise(out, motion="wave", num_frames=12, cameras=4, size=(320, 240))
    return out


def _scene_frame(folder, frame):
    scene, _, sils, joints = synth_frame(folder, frame)
    return scene, sils, joints


def _segment_distance_brute(X, a, b, n=2001):
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    return np.min(np.linalg.norm(X[:, None, :] - pts[None], axis=-1), axis=1)


def test_candidates_lie_in_every_silhouette_and_reach_the_raised_hand(wave):
    scene, sils, joints = _scene_frame(wave, 6)
    s = ProposalSettings(fraction=0.2, samples=2048)
    ip = ImageProposals(s, scene.rig, PAPER22_LAYOUT)
    ip.prepare_frame(sils, [joints])
    part = PAPER22_LAYOUT.parts.index("l_arm")
    C, w, root, reach = ip.candidates(0, joints, part, np.random.default_rng(0))
    assert len(C) >= 20
    for cam, sil in zip(scene.rig, sils):  # inside by cv2's own projection
        uv, _ = cv2.projectPoints(C.reshape(-1, 1, 3), cam.rvec, cam.t, cam.K, cam.dist)
        uv = uv.reshape(-1, 2)
        iu = np.floor(uv[:, 0] + 0.5).astype(int)
        iv = np.floor(uv[:, 1] + 0.5).astype(int)
        assert np.all(sil[iv, iu] != 0)
    d = np.linalg.norm(C - joints[JOINT_INDEX["l_shoulder"]], axis=1)
    assert np.all(d <= reach + 1e-9) and np.all(d >= reach / 3 - 1e-9)
    core = joints[[JOINT_INDEX[j] for j in ("pelvis", "thorax", "head")]]
    dist_core = np.minimum(_segment_distance_brute(C, core[0], core[1]), _segment_distance_brute(C, core[1], core[2]))
    assert np.all(dist_core >= s.torso_clearance - 1e-3)
    for name, chain in LIMB_CHAINS.items():
        if name != "l_arm":
            pts = joints[[JOINT_INDEX[j] for j in chain]]
            dl = np.minimum(_segment_distance_brute(C, pts[0], pts[1]), _segment_distance_brute(C, pts[1], pts[2]))
            assert np.all(dl >= s.limb_clearance - 1e-3), name
    np.testing.assert_allclose(w, (d / reach) ** 2 / np.sum((d / reach) ** 2), rtol=1e-12)
    # the raised hand is a protrusion of the silhouettes: a candidate lies near the true wrist
    assert np.min(np.linalg.norm(C - joints[JOINT_INDEX["l_wrist"]], axis=1)) < 0.06


def test_propose_moves_a_share_of_rows_and_weights_them(wave):
    from stratapose.body.models.paper22 import Paper22
    from stratapose.scene.load import load_scene

    scene, sils, joints = _scene_frame(wave, 6)
    body = Paper22(load_scene(wave, truth=False).people[0].person)
    rng = np.random.default_rng(3)
    x0 = body.params_from_joints(joints[None])[0]
    n = 400
    x = body.constrain(np.repeat(x0[None], n, 0) + rng.normal(0.0, 0.01, (n, 22)), None)
    s = ProposalSettings(fraction=0.25, jump=0.01, jump_lost=0.2, uniform=0.0)
    ip = ImageProposals(s, scene.rig, PAPER22_LAYOUT)
    ip.prepare_frame(sils, [joints])
    lost = np.array([False, True, False, False, False])
    layer = list(PAPER22_LAYOUT.layers[1])
    out, log_w, moved = ip.propose(0, body, x, layer, lost, np.random.default_rng(4))
    assert 0.15 < moved.mean() < 0.35
    for k, part in enumerate(layer):
        cols = list(PAPER22_LAYOUT.part_params(part))
        swivel = [g.index[0] for g in PAPER22_LAYOUT.part_groups(part) if g.kind == "angle"]
        keep = ~moved[:, k]
        np.testing.assert_array_equal(out[keep][:, cols], x[keep][:, cols])  # the others untouched
        np.testing.assert_array_equal(out[:, swivel], x[:, swivel])  # swivels kept
        assert not np.array_equal(out[moved[:, k]][:, cols], x[moved[:, k]][:, cols])
    torso = list(PAPER22_LAYOUT.part_params(0))
    np.testing.assert_array_equal(out[:, torso], x[:, torso])
    # rows drawn from the images far from the prior weigh less than the dynamics' own rows,
    # and less still where the part is tracked (jump 0.01) than where it is lost (0.2)
    for k in range(4):
        assert np.median(log_w[moved[:, k], k]) < np.median(log_w[~moved[:, k], k])
    gap = [np.median(log_w[~moved[:, k], k]) - np.median(log_w[moved[:, k], k]) for k in range(4)]
    assert gap[0] + 1.0 < min(gap[1:])  # l_arm (lost) pays the least for a jump
    # same generator state, same draws
    again = ip.propose(0, body, x, layer, lost, np.random.default_rng(4))
    np.testing.assert_array_equal(again[0], out)
    np.testing.assert_array_equal(again[1], log_w)


def test_tracker_with_proposals_off_is_unchanged_and_on_runs(wave, tmp_path):
    """The default config builds no proposals; with them on the tracker runs, is
    deterministic for a seed and differs from the run without them."""
    from stratapose.scene.load import load_scene
    from stratapose.tracking.tracker import Tracker

    scene = load_scene(wave, truth=False)
    cfg = load_config()
    cfg["tracker"]["particles"] = 80
    with Tracker(scene, cfg, seed=0, backend="numpy") as t:
        assert t.proposals is None
    on = json.loads(json.dumps(cfg))
    on["proposals"]["fraction"] = 0.3
    runs = []
    for c in (cfg, on, on):
        with Tracker(scene, c, seed=5, backend="numpy") as t:
            t.setup()
            runs.append([est["alice"]["params"].copy() for _, est in t.frames(list(scene.frames)[1:5])])
    np.testing.assert_array_equal(np.array(runs[1]), np.array(runs[2]))
    assert not np.array_equal(np.array(runs[0]), np.array(runs[1]))
