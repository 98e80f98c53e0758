"""The adaptive particle budget (stratapose.tracking.budget): which parts get a pass, how many
passes a frame spends, the pass's Metropolis rule against a direct computation, its effect
on a toy problem with a known answer, and on a synth take (deterministic, resumable).
"""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.plugins.dynamics import PaperDynamics
from stratapose.body.layout import PAPER22_LAYOUT
from stratapose.tracking.budget import Budget, BudgetSettings, settings_from_config
from stratapose.tracking.config import load_config, validate
from stratapose.tracking.resampling import systematic

from take_helpers import wave_with_hanging_arm
from test_sampling import LIMB_COLS, STATE_PARTS, Proposal, TargetEvaluator, random_set


class NoisyProposal(Proposal):
    """The tests' proposal with the paper dynamics' noise-only move as the budget's perturb;
    records every perturb call's input and output."""

    def __init__(self, dyn):
        super().__init__(dyn)
        self.perturbed = []

    def perturb(self, person, layer, params, rng, scale):
        x = self.dyn.perturb(layer, params, rng, scale)
        self.perturbed.append((person, layer, params.copy(), x.copy(), np.array(scale)))
        return x


def budget(passes, people=1, floor=0.1, **kw):
    return Budget(BudgetSettings(passes=passes, floor=floor, **kw), (people, 5))


# ----------------------------------------------------------------------------------------
# the need rule and the per-frame count
# ----------------------------------------------------------------------------------------
def test_wanted_follows_the_floor_and_the_level():
    b = budget(2, people=2, drop=1.0, smoothing=0.5)
    b.begin_frame([0, 1])
    conf = np.array([[0.5, 0.05, 0.9, 0.0], [0.5, 0.5, 0.5, 0.5]])
    # no level yet: only the absolute rule; confidence 0 (abstained) never needs a pass
    np.testing.assert_array_equal(b.wanted([1, 2, 3, 4], conf), [[False, True, False, False], [False] * 4])
    b.update(np.array([[0.9, 0.8, 0.8, 0.8, 0.8], [0.9, 0.8, 0.8, 0.8, 0.8]]), np.array([True, True]))
    b.update(np.array([[0.9, 0.4, 0.8, 0.8, 0.8], [0.9, 0.8, 0.8, 0.8, 0.8]]), np.array([True, False]))
    # levels: person 0 limb 1: (log .8 + log .4) / 2; person 1 kept log .8 (not present)
    np.testing.assert_allclose(b.level[0, 1], 0.5 * (np.log(0.8) + np.log(0.4)))
    np.testing.assert_allclose(b.level[1], np.log([0.9, 0.8, 0.8, 0.8, 0.8]))
    lev = b.level[0, 1]
    c = np.exp(lev - 1.0)  # the drop below its level (1.0): just below needs a pass, just above not
    c2 = 0.8 * np.exp(-1.0)  # part 2's
    conf = np.array([[c * 0.999, c2 * 1.001, 0.8, 0.8], [0.8 * np.exp(-1.01), 0.8, 0.8, 0.8]])
    np.testing.assert_array_equal(b.wanted([1, 2, 3, 4], conf), [[True, False, False, False],
                                                                 [True, False, False, False]])
    conf2 = np.array([[c * 1.001, c2 * 0.999, 0.8, 0.8], [0.8, 0.8, 0.8, 0.8]])
    np.testing.assert_array_equal(b.wanted([1, 2, 3, 4], conf2), [[False, True, False, False], [False] * 4])
    # the driver's persons are scene persons [1] only (the other absent)
    b.begin_frame([1])
    np.testing.assert_array_equal(b.wanted([1, 2, 3, 4], conf[1:]), [[True, False, False, False]])
    b.spend(np.array([[True, False, False, False]]))
    b.spend(np.array([[True, False, False, False]]))
    assert not b.wanted([1, 2, 3, 4], conf[1:]).any(), "no pass left"
    assert b.stats == {"passes": 2, "part_passes": 2, "frames": 1}


@pytest.mark.parametrize("passes", [0, 1, 3])
def test_a_frame_spends_at_most_its_passes_one_evaluation_each(passes):
    """A target far from every particle: the part stays in need, so the frame spends every
    pass, each one batched evaluation of the layer; none with passes = 0."""
    rng = np.random.default_rng(2)
    sets = [random_set(rng, 50, 0.05), random_set(rng, 50, 0.05)]
    target = sets[0].params.mean(axis=0)
    far = target.copy()
    far[LIMB_COLS[1]] += 1.0  # r_arm a metre away: its fitness underflows below the floor
    ev = TargetEvaluator([far, target], 0.1)
    b = budget(passes, people=2)
    b.begin_frame([0, 1])
    prop = NoisyProposal(PaperDynamics())
    _run(sets, ev, prop, b, 0)
    assert ev.calls == ["A", "B"] + ["B"] * passes
    assert b.stats["passes"] == passes
    assert len(prop.perturbed) == passes, "only person 0 has a part in need"
    for person, layer, _, _, scale in prop.perturbed:
        assert person == 0 and layer == 1
        np.testing.assert_array_equal(scale[0], [0.0, b.scale, 0.0, 0.0])


def _run(sets, ev, prop, b, seed, weight_exponent=1.0):
    """The driver on paper-22's layers with the proposal ``prop`` and budget ``b``."""
    from stratapose.tracking.sampling import sample_frame as driver

    layers = PAPER22_LAYOUT.layers
    parts = [PAPER22_LAYOUT.part_params(p) for p in range(5)]
    return driver([s.copy() for s in sets], lambda params, layer: ev(params, "AB"[layer]), prop, layers, parts,
                  systematic, np.random.default_rng(seed), state_parts=STATE_PARTS, budget=b,
                  weight_exponent=weight_exponent)


# ----------------------------------------------------------------------------------------
# the pass itself
# ----------------------------------------------------------------------------------------
class RecordingEvaluator(TargetEvaluator):
    def __init__(self, targets, s):
        super().__init__(targets, s)
        self.inputs = []

    def __call__(self, params_list, layer):
        self.inputs.append([p.copy() for p in params_list])
        return super().__call__(params_list, layer)


def test_the_pass_is_a_metropolis_step_on_the_weighted_fitness():
    """One pass: every particle of the part in need ends either where it was or at its
    proposal; every improvement is taken; a worse move is taken with probability
    exp(g (log f' - log f)) (checked against the binomial spread); the other parts, the
    torso, the state and the frame's confidence stay as the regular pass left them."""
    rng = np.random.default_rng(11)
    n, s, g = 4000, 0.1, 2.0
    sets = [random_set(rng, n, 0.05)]
    t = sets[0].params.mean(axis=0)
    t[LIMB_COLS[2]] += 0.2  # l_leg 40 cm off: its best particle far below 0.9
    ev = RecordingEvaluator([t], s)
    prop = NoisyProposal(PaperDynamics())
    b = budget(1, floor=0.9)  # every limb with confidence below 0.9 needs the pass
    b.begin_frame([0])
    # the regular frame without the pass, same seed: the state before the pass
    b0 = budget(0)
    b0.begin_frame([0])
    before = _run(sets, ev, prop, b0, 3, g)
    ev.inputs.clear()
    after = _run(sets, ev, prop, b, 3, g)
    assert len(ev.inputs) == 3 and len(prop.perturbed) == 1
    need = [k for k in range(4) if before.confidence[0, 1 + k] < 0.9]
    assert 2 in need
    _, _, x_old, x_new, _ = prop.perturbed[0]
    np.testing.assert_array_equal(x_old, before.sets[0].params)
    got = after.sets[0].params
    worse = taken_worse = 0
    expected = var = 0.0
    for k in range(4):
        cols = LIMB_COLS[k]
        if k not in need:
            np.testing.assert_array_equal(got[:, cols], x_old[:, cols])
            np.testing.assert_array_equal(x_new[:, cols], x_old[:, cols])
            continue
        lf_old = -np.sum((x_old[:, cols] - t[cols]) ** 2, axis=1) / s ** 2
        lf_new = -np.sum((x_new[:, cols] - t[cols]) ** 2, axis=1) / s ** 2
        at_new = np.all(got[:, cols] == x_new[:, cols], axis=1)
        at_old = np.all(got[:, cols] == x_old[:, cols], axis=1)
        assert np.all(at_new | at_old)
        better = lf_new > lf_old
        assert np.all(at_new[better])
        w = ~better
        worse += int(w.sum())
        taken_worse += int(at_new[w].sum())
        p = np.exp(g * (lf_new[w] - lf_old[w]))
        expected += float(p.sum())
        var += float(np.sum(p * (1 - p)))
        # the fitness carried is the new one where the move was taken
        np.testing.assert_allclose(np.log(after.sets[0].fitness[:, 1 + k]), g * np.where(at_new, lf_new, lf_old),
                                   rtol=1e-9, atol=1e-9)
    # the frame's confidence is the weighting step's, as without the pass
    np.testing.assert_array_equal(after.confidence, before.confidence)
    assert worse > 1000
    assert abs(taken_worse - expected) < 5 * np.sqrt(max(var, 1.0)) + 5, (taken_worse, expected)
    np.testing.assert_array_equal(got[:, 0:6], x_old[:, 0:6])
    for key in before.sets[0].state:
        np.testing.assert_array_equal(after.sets[0].state[key], before.sets[0].state[key])


def test_passes_bring_a_part_that_fell_nearer_its_target():
    """A toy with a known answer: the right arm's target moved 6 cm along each of its four
    parameters since the last frame. The frame's estimate (the weighted mean, with the
    tracker's weight exponent) of the arm is nearer the target with passes than without,
    over 8 seeds (the parts not in need are left alone: the Metropolis test above)."""
    from stratapose.tracking.estimate import mean_pose

    rng = np.random.default_rng(5)
    sets = [random_set(rng, 200, 0.02)]
    t = sets[0].params.mean(axis=0)
    t[LIMB_COLS[1]] += 0.06
    err = {0: [], 3: []}
    spent = 0
    for passes in (0, 3):
        for seed in range(8):
            b = budget(passes, floor=0.5, scale=1.0)
            b.begin_frame([0])
            out = _run(sets, TargetEvaluator([t], 0.05), NoisyProposal(PaperDynamics()), b, seed, 3.0625)
            mean = mean_pose(PAPER22_LAYOUT, out.sets[0])
            err[passes].append(np.linalg.norm(mean[LIMB_COLS[1][:3]] - t[LIMB_COLS[1][:3]]))
            spent += b.stats["passes"]
    assert spent >= 7, "the arm fell below the floor for most seeds"
    # measured: 53 mm without, 32 mm with (median)
    assert np.median(err[3]) < 0.75 * np.median(err[0]), (np.round(err[0], 3), np.round(err[3], 3))


# ----------------------------------------------------------------------------------------
# the dynamics' move, the config
# ----------------------------------------------------------------------------------------
def test_perturb_is_the_noise_alone():
    """Velocities in the state never enter perturb; its spread is the part's sd (0.03 m by default) times scale
    (metres per frame at 25 fps), only in the parts given a scale."""
    dyn = PaperDynamics()
    n = 20000
    x = np.zeros((n, 22))
    x[:, 3:6] = 0.1
    out = dyn.perturb(1, x, np.random.default_rng(0), np.tile([0.0, 2.0, 0.0, 0.0], (n, 1)))
    np.testing.assert_array_equal(out[:, 0:6], x[:, 0:6])
    for k in (0, 2, 3):
        np.testing.assert_array_equal(out[:, LIMB_COLS[k]], 0.0)
    d = out[:, LIMB_COLS[1][:3]]
    assert abs(d.mean()) < 0.002
    np.testing.assert_allclose(d.std(axis=0), 0.06, rtol=0.03)


def test_budget_config_is_checked():
    assert load_config()["budget"] == {"passes": 0, "scale": 3.0, "floor": 0.0, "drop": 0.7,
                                          "smoothing": 0.2}
    for table, key in (({"passes": -1}, "budget.passes"), ({"passes": 1.5}, "budget.passes"),
                       ({"scale": 0}, "budget.scale"), ({"floor": 1.5}, "budget.floor"),
                       ({"drop": 0}, "budget.drop"),
                       ({"smoothing": 1.5}, "budget.smoothing"), ({"pases": 2}, "budget.pases")):
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            validate({"budget": table}, "t.toml")
    with pytest.raises(InputError, match="budget.passes"):
        settings_from_config({"passes": True})


# ----------------------------------------------------------------------------------------
# on a synth take
# ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def wave_scene(tmp_path_factory):
    """A synth wave whose init.json has the raised left arm hanging (it falls at once)."""
    return wave_with_hanging_arm(tmp_path_factory.mktemp("budget") / "scene", num_frames=8, cameras=3, size=(240, 180))


def _track(folder, passes, seed=0, stop=None, resume_from=None):
    from stratapose.scene.load import load_scene
    from stratapose.tracking.tracker import Tracker

    scene = load_scene(folder, truth=False)
    cfg = load_config()
    cfg["tracker"]["particles"] = 60
    cfg["budget"]["passes"] = passes
    frames = list(scene.frames)[1:]
    out, saved = [], None
    with Tracker(scene, cfg, seed=seed, backend="numpy") as t:
        t.setup()
        if resume_from is not None:
            state, rng_state, done = resume_from
            t.restore(state, rng_state)
            frames = frames[done:]
        for i, (f, est) in enumerate(t.frames(frames)):
            out.append(np.asarray(est["alice"]["joints"]).copy())
            if stop is not None and i + 1 == stop:
                saved = (t.state(), dict(t.rng.bit_generator.state), stop)
        stats = dict(t.budget.stats) if t.budget is not None else None
    return np.array(out), stats, saved


def test_on_a_take_the_budget_is_spent_within_its_cap_same_seed_same_output_and_resumable(wave_scene):
    a, stats, saved = _track(wave_scene, 2, stop=3)
    n = len(a)
    assert 0 < stats["passes"] <= 2 * n and stats["frames"] <= n
    assert stats["part_passes"] >= stats["passes"]
    b, _, _ = _track(wave_scene, 2)
    np.testing.assert_array_equal(a, b)
    c, _, _ = _track(wave_scene, 0)
    assert not np.array_equal(a, c)
    d, _, _ = _track(wave_scene, 2, resume_from=saved)
    np.testing.assert_array_equal(d, a[3:])


def test_bench_track_reports_the_budgets_passes(tmp_path):
    """`bench track` with the budget on: the median run's passes in the record and the text
    (at most ``passes`` a frame); without it, no budget line."""
    from stratapose.bench.track import TrackCase, format_records, run_track_bench

    cfg = tmp_path / "b.toml"
    cfg.write_text("[budget]\npasses = 2\nfloor = 1.0\n")  # every part below the floor: passes every frame
    case = TrackCase("tiny", 1, 2, 30, size=(160, 120))
    rec = run_track_bench([case], frames=3, repeats=1, backend="numpy", reference_frames=0, config=str(cfg),
                          log=lambda s: None)[0]
    assert rec["budget"]["passes"] == 2 * rec["frames"] and rec["budget"]["frames"] == rec["frames"]
    assert f"adaptive budget (median run): {2 * rec['frames']} extra passes on {rec['frames']} of" in \
        format_records([rec])
    plain = run_track_bench([case], frames=2, repeats=1, backend="numpy", reference_frames=0, log=lambda s: None)[0]
    assert plain["budget"] is None and "adaptive budget" not in format_records([plain])
