"""The reported lost flag (:mod:`stratapose.tracking.lost`): the relative rule against a plain
loop and hand-worked cases, the spread against a brute-force sum, config keys; on a tracked
scene, the tracked numbers do not depend on the flag's rule, the flags replay from the run's
own confidences and spreads, and a resumed run flags as an uninterrupted one; a slow test of
precision and recall against truth-judged loss on a held-out synth take."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.tracking.config import DEFAULTS, load_config, validate
from stratapose.tracking.lost import LostFlag, part_spread_mm, relative_flags, spread_points


def _cfg(**over) -> dict:
    return {**DEFAULTS["tracker"], **over}


def _run(rule: LostFlag, conf: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """(F, K) flags of one person, frame by frame through ``rule``."""
    return np.stack([rule.update(c[None], s[None])[0] for c, s in zip(conf, spread)])


def _sequence(rng: np.random.Generator, F: int = 120, K: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Confidences and spreads with per-part levels, frame noise, lost spells (confidence a
    tenth, spread three times) and a few abstentions (confidence 0)."""
    level = rng.uniform(0.02, 0.5, K)
    c = level * np.exp(rng.normal(0, 0.4, (F, K)))
    s = rng.uniform(20, 60, K) * np.exp(rng.normal(0, 0.3, (F, K)))
    for k in range(K):
        a = rng.integers(8, F - 20)
        n = rng.integers(5, 20)
        c[a:a + n, k] *= 0.1
        s[a:a + n, k] *= 3.0
    c[rng.random((F, K)) < 0.02] = 0.0
    return np.clip(c, 0.0, 1.0), s


@pytest.mark.parametrize("seed", range(6))
def test_rule_matches_the_plain_loop(seed):
    rng = np.random.default_rng(seed)
    conf, spread = _sequence(rng)
    # ranges in which every spell is flagged: a full fall scores at least 2.3 / 2 + 1.1 / 1
    t = _cfg(flag_warmup=int(rng.integers(1, 7)), flag_smoothing=float(rng.uniform(0.3, 1.0)),
             flag_confidence_drop=float(rng.uniform(0.5, 2)), flag_spread_rise=float(rng.uniform(0.2, 1)),
             flag_leave=float(rng.uniform(0, 1)), flag_adapt=float(rng.uniform(0, 0.3)))
    want = relative_flags(conf, spread, t)
    np.testing.assert_array_equal(_run(LostFlag(t, (1, 5)), conf, spread), want)
    assert want[conf > 0].any() and not want.all()


def test_rule_by_hand():
    # no smoothing, confidence only: the level is log 0.1 (frames 1-2; frame 0 is the init frame)
    t = _cfg(flag_warmup=2, flag_smoothing=1.0, flag_confidence_drop=1.0, flag_spread_rise=1e9, flag_leave=0.5,
             flag_adapt=0.0)
    c = np.array([[0.5], [0.1], [0.1], [0.1], [0.02], [0.05], [0.08], [0.1]])
    s = np.full_like(c, 30.0)
    # log(0.1/0.02) = 1.61 > 1 enters; log(0.1/0.05) = 0.69 > 0.5 stays; log(0.1/0.08) = 0.22 leaves
    want = [False, False, False, False, True, True, False, False]
    np.testing.assert_array_equal(relative_flags(c, s, t)[:, 0], want)
    np.testing.assert_array_equal(_run(LostFlag(t, (1, 1)), c, s)[:, 0], want)
    # without hysteresis (leave at 1) the 0.05 frame is not flagged
    no_h = _run(LostFlag({**t, "flag_leave": 1.0}, (1, 1)), c, s)[:, 0]
    np.testing.assert_array_equal(no_h, [False, False, False, False, True, False, False, False])
    # spread only: level log 31; log(71/31) = 0.83 > 0.5 (z = 1.66) enters, back to 30 leaves
    t2 = {**t, "flag_confidence_drop": 1e9, "flag_spread_rise": 0.5}
    s2 = np.array([[10.0], [30.0], [30.0], [30.0], [70.0], [30.0]])
    c2 = np.full_like(s2, 0.2)
    np.testing.assert_array_equal(_run(LostFlag(t2, (1, 1)), c2, s2)[:, 0], [False] * 4 + [True, False])
    # smoothing 0.5: after the 0.02 frame the smoothed log is log(0.1) - 0.80 (z = 0.80, not lost);
    # a second one gives log(0.1) - 1.21 (z = 1.21, lost)
    t3 = {**t, "flag_smoothing": 0.5}
    c3 = np.array([[0.5], [0.1], [0.1], [0.02], [0.02]])
    np.testing.assert_array_equal(_run(LostFlag(t3, (1, 1)), c3, np.full_like(c3, 30.0))[:, 0],
                                  [False, False, False, False, True])


def test_an_abstained_part_is_flagged_and_leaves_the_levels():
    t = _cfg(flag_warmup=2, flag_smoothing=1.0, flag_confidence_drop=1.0, flag_spread_rise=1e9, flag_adapt=0.5)
    c = np.array([[0.5], [0.1], [0.0], [0.1], [0.1], [0.1]])
    s = np.full_like(c, 30.0)
    got = _run(LostFlag(t, (1, 1)), c, s)[:, 0]
    # the abstention is flagged (even in the warm-up) and does not count as a warm-up frame
    np.testing.assert_array_equal(got, [False, False, True, False, False, False])
    np.testing.assert_array_equal(relative_flags(c, s, t)[:, 0], got)


def test_a_steady_low_arm_is_not_flagged_but_its_drop_is():
    """An arm steady near 0.03 (below the absolute 0.1: the absolute rule flags every frame) is
    not flagged by the default rule; a fall to a twentieth with its cloud spreading is."""
    rng = np.random.default_rng(7)
    F = 60
    conf = np.column_stack([0.03 * np.exp(rng.normal(0, 0.2, F)), 0.4 * np.exp(rng.normal(0, 0.2, F))])
    spread = np.column_stack([40 * np.exp(rng.normal(0, 0.1, F)), 30 * np.exp(rng.normal(0, 0.1, F))])
    conf[40:50, 0] /= 20
    spread[40:50, 0] *= 3
    flags = _run(LostFlag(_cfg(), (1, 2)), conf, spread)
    assert not flags[:40].any() and not flags[:, 1].any()
    assert flags[42:50, 0].all()  # smoothing: the first frame or two of the fall may pass
    assert not flags[55:, 0].any()
    absolute = np.stack([LostFlag(_cfg(flag_rule="absolute"), (1, 2)).update(c[None])[0] for c in conf])
    np.testing.assert_array_equal(absolute, conf < 0.1)


def test_state_round_trip():
    conf, spread = _sequence(np.random.default_rng(3))
    a, b = LostFlag(_cfg(), (1, 5)), LostFlag(_cfg(), (1, 5))
    for c, s in zip(conf[:30], spread[:30]):
        a.update(c[None], s[None])
    assert b.restore(a.state())
    for c, s in zip(conf[30:], spread[30:]):
        np.testing.assert_array_equal(a.update(c[None], s[None]), b.update(c[None], s[None]))
    assert not LostFlag(_cfg(), (1, 5)).restore({"lost": np.zeros((1, 5), bool)})


def test_spread_against_a_brute_force_sum():
    rng = np.random.default_rng(0)
    pts = rng.normal(0, 0.05, (30, 3, 3))
    w = rng.random(30)
    wn = w / w.sum()
    mean = [[sum(wn[n] * pts[n, m, d] for n in range(30)) for d in range(3)] for m in range(3)]
    total = sum(wn[n] * sum((pts[n, m, d] - mean[m][d]) ** 2 for m in range(3) for d in range(3)) for n in range(30))
    assert part_spread_mm(pts, w) == pytest.approx(math.sqrt(total / 3) * 1000, rel=1e-12)
    assert part_spread_mm(np.repeat(pts[:1], 5, axis=0), np.ones(5)) == pytest.approx(0.0, abs=1e-9)
    assert part_spread_mm(pts, np.zeros(30)) == pytest.approx(part_spread_mm(pts, np.ones(30)))


def test_spread_points_of_the_built_in_models():
    from stratapose.body.layout import JOINTS, PAPER22_LAYOUT
    from stratapose.body.models.neck25 import neck25_layout

    for layout in (PAPER22_LAYOUT, neck25_layout()):
        plan = dict(zip(layout.parts, spread_points(layout)))
        assert plan["l_arm"] == ("joints", [JOINTS.index("l_elbow"), JOINTS.index("l_wrist")])
        assert plan["r_leg"] == ("joints", [JOINTS.index("r_knee"), JOINTS.index("r_ankle")])
        if "head" in plan:  # neck-25: a part of its own, measured by its segments
            kind, idx = plan["head"]
            assert kind == "segments" and idx and all(layout.segment_part[s] == layout.parts.index("head") for s in idx)


def test_defaults_and_presets():
    assert load_config()["tracker"]["flag_rule"] == "relative"
    assert load_config(preset="paper")["tracker"]["flag_rule"] == "absolute"


@pytest.mark.parametrize("text, needle", [
    ("flag_rule = 'fuzzy'", "tracker.flag_rule"),
    ("flag_rule = 3", "tracker.flag_rule"),
    ("flag_warmup = 0", "tracker.flag_warmup"),
    ("flag_warmup = 2.5", "tracker.flag_warmup"),
    ("flag_smoothing = 0.0", "tracker.flag_smoothing"),
    ("flag_smoothing = 1.5", "tracker.flag_smoothing"),
    ("flag_confidence_drop = 0.0", "tracker.flag_confidence_drop"),
    ("flag_spread_rise = -1.0", "tracker.flag_spread_rise"),
    ("flag_leave = 1.5", "tracker.flag_leave"),
    ("flag_adapt = -0.1", "tracker.flag_adapt"),
    ("flag_ratio = 0.5", "unknown key tracker.flag_ratio"),
])
def test_bad_flag_keys(tmp_path, text, needle):
    p = tmp_path / "tracker.toml"
    p.write_text(f"[tracker]\n{text}\n")
    with pytest.raises(InputError, match=needle.replace(".", r"\.")) as e:
        load_config(p)
    assert str(p) in str(e.value)


# -- on a tracked scene ---------------------------------------------------------------

N_FRAMES = 14
PARTICLES = 60
#: A touchy rule, so that flags come and go on a short take.
TOUCHY = {"flag_warmup": 2, "flag_confidence_drop": 0.3, "flag_spread_rise": 0.15, "flag_leave": 0.5}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from stratapose.cli import main

    s = tmp_path_factory.mktemp("flag") / "s"
    assert main(["synth", str(s), "--num-frames", str(N_FRAMES), "--cameras", "3", "--size", "160x120",
                 "--height-only", "--no-progress"]) == 0
    return s


def _config(**tracker) -> dict:
    return validate({"tracker": {"particles": PARTICLES, **tracker}})


def _track(scene, config, *, resume=None, stop: int | None = None, spreads: bool = False):
    """Per frame (frame, {pid: PersonPose}) and, with ``spreads``, the (people, parts) spreads
    summed by brute force from the particle sets (joints of every particle, weighted by its
    carried fitness); the tracker after the last frame."""
    import stratapose
    from stratapose.evaluation.metrics import PART_JOINTS
    from stratapose.body.layout import JOINTS

    out, sp = [], []
    tracker = stratapose.Tracker(scene, config, seed=1, resume=resume)
    with tracker:
        for res in tracker.track():
            out.append((res.frame, res.people))
            if spreads:
                rows = []
                for s, body in zip(tracker._tracker.sets, tracker.bodies):
                    J = np.stack([body.joints(x) for x in s.params])  # one particle at a time
                    row = []
                    for k, part in enumerate(tracker.layout.parts):
                        w = s.fitness[:, k] / s.fitness[:, k].sum()
                        idx = [JOINTS.index(j) for j in PART_JOINTS[part]]
                        mean = sum(w[n] * J[n, idx] for n in range(len(w)))
                        sq = sum(w[n] * np.sum((J[n, idx] - mean) ** 2) / len(idx) for n in range(len(w)))
                        row.append(math.sqrt(sq) * 1000)
                    rows.append(row)
                sp.append(rows)
            if stop is not None and res.frame == stop:
                return out, np.array(sp), tracker.checkpoint()
    return out, np.array(sp), None


@pytest.fixture(scope="module")
def runs(scene):
    touchy, spread, _ = _track(scene, _config(**TOUCHY), spreads=True)
    absolute, _, _ = _track(scene, _config(flag_rule="absolute"))
    return touchy, spread, absolute


def test_tracked_numbers_do_not_depend_on_the_flag(runs):
    touchy, _, absolute = runs
    assert [f for f, _ in touchy] == [f for f, _ in absolute]
    for (_, a), (_, b) in zip(touchy, absolute):
        for pid in a:
            np.testing.assert_array_equal(a[pid].params, b[pid].params)
            np.testing.assert_array_equal(a[pid].joints, b[pid].joints)
            assert a[pid].confidence == b[pid].confidence


def test_flags_replay_from_the_runs_confidences_and_spreads(runs):
    touchy, spread, absolute = runs
    parts = ("torso", "l_arm", "r_arm", "l_leg", "r_leg")
    conf = np.array([[res["alice"].confidence[p] for p in parts] for _, res in touchy])
    got = np.array([[p in res["alice"].lost for p in parts] for _, res in touchy])
    want = relative_flags(conf, spread[:, 0], _config(**TOUCHY)["tracker"])
    np.testing.assert_array_equal(got, want)
    assert want.any() and not want.all(), "the touchy rule should flag some part-frames, not all"
    got_abs = np.array([[p in res["alice"].lost for p in parts] for _, res in absolute])
    np.testing.assert_array_equal(got_abs, conf < DEFAULTS["tracker"]["lost_fitness"])


@pytest.fixture(scope="module")
def checkpoint(scene, runs):
    """The touchy run stopped half way: its checkpoint."""
    touchy, _, _ = runs
    return _track(scene, _config(**TOUCHY), stop=touchy[N_FRAMES // 2][0])[2]


def test_resumed_tracker_flags_as_an_uninterrupted_one(scene, runs, checkpoint, tmp_path):
    from stratapose import Checkpoint

    touchy, _, _ = runs
    stop = checkpoint.frame
    checkpoint.save(tmp_path)
    rest, _, _ = _track(scene, _config(**TOUCHY), resume=Checkpoint.load(tmp_path))
    assert [f for f, _ in rest] == [f for f, _ in touchy if f > stop]
    by_frame = dict(touchy)
    for f, res in rest:
        assert res["alice"].lost == by_frame[f]["alice"].lost
        np.testing.assert_array_equal(res["alice"].params, by_frame[f]["alice"].params)
    assert any(by_frame[f]["alice"].lost for f, _ in rest) or any(res["alice"].lost for _, res in touchy[:stop])


def test_a_checkpoint_without_flag_state_is_refused(scene, checkpoint):
    import stratapose
    from stratapose import Checkpoint

    cp = checkpoint
    old = Checkpoint(cp.frame, {k: v for k, v in cp.state.items() if not k.startswith("flag_")}, cp.rng_state)
    with pytest.raises(InputError, match="lost flag"):
        stratapose.Tracker(scene, _config(**TOUCHY), seed=1, resume=old)


# -- against the truth (slow) -----------------------------------------------------------

@pytest.mark.slow
def test_flag_precision_recall_on_a_held_out_take(tmp_path, shared):
    """The Bandai kick (a take held out of the tuning of the defaults), 80 frames at 30 fps,
    height-only person file, default tracker: the default flag against truth-judged loss.
    The issue's target (0.8 and 0.8) is not reached, so this is a regression floor: when the
    defaults were chosen this run measured precision 0.58 and recall 0.99 (the absolute
    rule: precision 0.31); the floors are a little lower for another machine's arithmetic."""
    from stratapose.bench.lost import flag_counts, scores
    from stratapose.cli import main

    bvh = shared("motion", "bandai", "dataset-1_kick_normal_001.bvh")
    scene = tmp_path / "scene"
    assert main(["synth", str(scene), "--motion", str(bvh), "--fps", "30", "--num-frames", "80", "--height-only",
                 "--no-progress"]) == 0
    assert main(["track", str(scene), "-o", str(tmp_path / "out"), "--no-progress"]) == 0
    s = scores(flag_counts(tmp_path / "out", scene))
    assert s["truth_lost"] >= 30, s
    assert s["precision"] >= 0.5 and s["recall"] >= 0.9, s
    cfg = tmp_path / "abs.toml"
    cfg.write_text('[tracker]\nflag_rule = "absolute"\n')
    assert main(["track", str(scene), "-o", str(tmp_path / "abs"), "--config", str(cfg), "--no-progress"]) == 0
    a = scores(flag_counts(tmp_path / "abs", scene))
    assert a["mean_mm"] == s["mean_mm"] and a["precision"] < s["precision"] - 0.15, (a, s)
