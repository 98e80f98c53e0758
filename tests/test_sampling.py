"""Tests of the hierarchical stochastic sampling driver (method notes, steps 1-7).

Every check is against an independent computation: a Python-loop re-implementation of
the notes' recombination rule and of one whole frame, direct formulas for the
compromise weights, and a toy problem whose answer is known (a fake evaluator whose log
fitness is ``-(distance to a target pose)^2 / s^2``).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from scipy.special import logsumexp

from stratapose.tracking.estimate import mean_pose
from stratapose.tracking.particles import ParticleSet
from stratapose.plugins.dynamics import PaperDynamics
from stratapose.tracking.resampling import systematic
from stratapose.body.layout import PAPER22_LAYOUT
from stratapose.tracking.sampling import compromise, recombine
from stratapose.tracking.sampling import sample_frame as _sample_frame

LIMB_COLS = [list(range(6 + 4 * k, 10 + 4 * k)) for k in range(4)]


# ----------------------------------------------------------------------------------------
# helpers: brute-force rule, fake evaluator, fake dynamics, deterministic resampler
# ----------------------------------------------------------------------------------------
def brute_recombine_matched(a_parent, b_parent) -> dict[int, int]:
    """The notes' rule in a loop: slot -> B index for the matched slots.

    Slots are visited in slot order; each takes the first not yet used resampled B
    particle (in resampled order) whose step-4 slot is the slot's step-5 ancestor.
    """
    used = [False] * len(b_parent)
    out = {}
    for slot, anc in enumerate(a_parent):
        for j, par in enumerate(b_parent):
            if not used[j] and par == anc:
                used[j] = True
                out[slot] = j
                break
    return out


def random_parents(rng, n, sorted_=True):
    """Ancestor vectors like a resampler gives (sorted), or arbitrary."""
    if sorted_:
        return systematic(rng.random(n) ** 4, rng)
    return rng.integers(0, n, n)


def deterministic_systematic(weights, rng):
    """Systematic resampling with the offset fixed at 1/2, written as a loop (ignores rng)."""
    n = len(weights)
    total = math.fsum(weights)
    out, c, j = [], weights[0] / total, 0
    for i in range(n):
        u = (i + 0.5) / n
        while u >= c and j < n - 1:
            j += 1
            c += weights[j] / total
        out.append(j)
    return np.array(out, np.int64)


LIMB_NAMES = ("l_arm", "r_arm", "l_leg", "r_leg")
TORSO_V = "velocity:torso.position"
LIMB_V = [f"velocity:{name}.target" for name in LIMB_NAMES]
STATE_PARTS = {TORSO_V: 0, **{k: i + 1 for i, k in enumerate(LIMB_V)}}
STATE_SHAPES = {k: (3,) for k in STATE_PARTS}


class ShiftDynamics:
    """Deterministic dynamics: slot i's torso moves by shift_a[i], its limbs by shift_b[i];
    velocities are the steps taken (as the paper dynamics with damping 1)."""

    name = "shift"

    def __init__(self, shift_a, shift_b):
        self.shift_a, self.shift_b = shift_a, shift_b

    def state_spec(self):
        return []

    def propagate(self, layer, params, state, rng, scale):
        out = params.copy()
        if layer == 0:
            out[:, 0:6] += self.shift_a
        else:
            out[:, 6:22] += self.shift_b
        return out

    def update_state(self, layer, before, after, state):
        if layer == 0:
            return {TORSO_V: after[:, 0:3] - before[:, 0:3]}
        return {k: after[:, c[:3]] - before[:, c[:3]] for k, c in zip(LIMB_V, LIMB_COLS)}


class NoiseFreeDynamics(ShiftDynamics):
    def __init__(self):
        super().__init__(0.0, 0.0)


class Proposal:
    """The tracker's proposal (dynamics, then their state update) without a body model;
    with ``log_w`` (person -> (N, 4)), layer B also returns those log importance weights."""

    def __init__(self, dyn, log_w=None):
        self.dyn = dyn
        self.log_w = log_w

    def propagate(self, person, layer, params, state, rng, scale):
        x = self.dyn.propagate(layer, params, state, rng, scale)
        if self.log_w is not None and layer == 1:
            return x, self.dyn.update_state(layer, params, x, state), self.log_w[person]
        return x, self.dyn.update_state(layer, params, x, state)


def sample_frame(sets, ev, dyn, resampler, rng, log_w=None, **kw):
    """The driver on paper-22's layers, with the A/B evaluator of these tests."""
    layers = PAPER22_LAYOUT.layers
    parts = [PAPER22_LAYOUT.part_params(p) for p in range(5)]
    return _sample_frame(sets, lambda params, layer: ev(params, "AB"[layer]), Proposal(dyn, log_w), layers, parts,
                         resampler, rng, state_parts=STATE_PARTS, **kw)


class TargetEvaluator:
    """log f = -(distance of the layer's parameters to the person's target)^2 / s^2.

    Layer A uses the torso's 6 numbers; layer B each limb's 4 numbers, per limb.
    """

    def __init__(self, targets, s=0.05, limb_weights=None):
        self.targets = [np.asarray(t, float) for t in targets]
        self.s = s
        self.calls = []

    def __call__(self, params_list, layer):
        self.calls.append(layer)
        out = []
        for x, t in zip(params_list, self.targets):
            if layer == "A":
                d2 = np.sum((x[:, 0:6] - t[0:6]) ** 2, axis=1)[None]
            else:
                d2 = np.stack([np.sum((x[:, c] - t[c]) ** 2, axis=1) for c in LIMB_COLS])
            out.append(-d2 / self.s ** 2)
        return np.stack(out)


def log_fit_a(target, row, s):
    return -sum((row[i] - target[i]) ** 2 for i in range(6)) / s ** 2


def log_fit_b(target, row, k, s):
    return -sum((row[i] - target[i]) ** 2 for i in LIMB_COLS[k]) / s ** 2


def random_set(rng, n, spread=0.1):
    base = np.zeros(22)
    base[0:3] = [1.0, -0.5, 1.0]
    base[3:6] = [0.1, 0.2, 0.3]
    return ParticleSet(base + spread * rng.standard_normal((n, 22)), np.ones((n, 5)),
                       {k: np.zeros((n, 3)) for k in STATE_PARTS})


# ----------------------------------------------------------------------------------------
# step 7: recombination
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("sorted_", [True, False])
def test_recombine_matches_brute_force_rule(sorted_):
    rng = np.random.default_rng(11)
    for trial in range(60):
        n = int(rng.integers(7, 51))
        a5 = random_parents(rng, n, sorted_)
        b6 = random_parents(rng, n, sorted_)
        order = recombine(a5, b6, np.random.default_rng(trial))
        # every resampled B particle is used exactly once
        assert sorted(order.tolist()) == list(range(n))
        matched = brute_recombine_matched(a5.tolist(), b6.tolist())
        for slot, j in matched.items():
            assert order[slot] == j, (n, slot)
        # the matched count is the sum over parents of min(#slots, #B particles)
        ca, cb = Counter(a5.tolist()), Counter(b6.tolist())
        assert len(matched) == sum(min(ca[j], cb[j]) for j in ca)
        # the unmatched slots got exactly the unmatched B particles (a permutation of them)
        free = [s for s in range(n) if s not in matched]
        rest = sorted(set(range(n)) - set(matched.values()))
        assert sorted(order[free].tolist()) == rest
        # an unmatched slot never receives a B particle of its own ancestor (the rule
        # would have matched it)
        for s in free:
            assert b6[order[s]] != a5[s]


def test_recombine_identity_when_everything_survives():
    n = 20
    a = np.arange(n)
    np.testing.assert_array_equal(recombine(a, a, np.random.default_rng(0)), a)
    # same multiset in both: all matched, whatever the seed
    p = np.sort(np.random.default_rng(1).integers(0, n, n))
    for seed in range(3):
        order = recombine(p, p, np.random.default_rng(seed))
        np.testing.assert_array_equal(p[order], p)
        np.testing.assert_array_equal(order, np.arange(n))


def test_recombine_is_deterministic_for_a_seed_and_draws_the_rest():
    rng = np.random.default_rng(5)
    n = 40
    a5 = np.sort(rng.integers(0, 8, n))  # few ancestors: many unmatched
    b6 = np.sort(rng.integers(20, 40, n))  # disjoint parents: nothing matches
    o1 = recombine(a5, b6, np.random.default_rng(123))
    o2 = recombine(a5, b6, np.random.default_rng(123))
    np.testing.assert_array_equal(o1, o2)
    others = {tuple(recombine(a5, b6, np.random.default_rng(s)).tolist()) for s in range(5)}
    assert len(others) > 1, "the unmatched B particles should be placed by a random permutation"


# ----------------------------------------------------------------------------------------
# step 5: compromise
# ----------------------------------------------------------------------------------------
def test_compromise_modes_against_direct_formulas():
    rng = np.random.default_rng(2)
    log_fb = -rng.random((4, 33)) * 5
    f = np.exp(log_fb)
    direct = {
        "max": np.log(np.array([max(f[:, i]) for i in range(33)])),
        "product": np.log(np.array([math.prod(f[:, i]) for i in range(33)])),
        "mean": np.log(np.array([math.fsum(f[:, i]) / 4 for i in range(33)])),
    }
    for mode, want in direct.items():
        np.testing.assert_allclose(compromise(log_fb, mode), want, rtol=1e-12, atol=1e-12)
    assert np.all(compromise(log_fb) == compromise(log_fb, "max"))


def test_compromise_mean_survives_underflow():
    log_fb = np.array([[-2000.0, -5.0], [-2001.0, -6.0], [-2002.0, -7.0], [-2003.0, -8.0]])
    got = compromise(log_fb, "mean")
    np.testing.assert_allclose(got, logsumexp(log_fb, axis=0) - math.log(4), rtol=1e-12)
    assert np.all(np.isfinite(got))


def test_compromise_unknown_mode_is_an_error():
    with pytest.raises(ValueError, match="max, product or mean"):
        compromise(np.zeros((4, 3)), "median")


# ----------------------------------------------------------------------------------------
# one frame against a brute-force loop over the notes' seven steps
# ----------------------------------------------------------------------------------------
def brute_frame(params_in, shift_a, shift_b, target, s, mode, res, log_w=None):
    """Steps 1-6 of the notes in loops; returns what step 7 needs. ``log_w`` (N, 4): log
    importance weights of the B particles, added to their log fitness in steps 5 and 6 (the
    fitness returned is the cues' own)."""
    n = params_in.shape[0]
    prop_a = [params_in[i].copy() for i in range(n)]
    for i in range(n):
        prop_a[i][0:6] += shift_a[i]  # 1. propagate A
    la = [log_fit_a(target, prop_a[i], s) for i in range(n)]  # 2. weight A
    m = max(la)
    idx2 = deterministic_systematic([math.exp(v - m) for v in la], None)  # 2. resample A
    prop_b = []
    for i in range(n):  # 3. slot i keeps its own B, rides on the torso now in slot i
        row = params_in[i].copy()
        row[0:6] = prop_a[idx2[i]][0:6]
        row[6:22] += shift_b[i]
        prop_b.append(row)
    lb = [[log_fit_b(target, prop_b[i], k, s) for i in range(n)] for k in range(4)]  # 4.
    lw = [[lb[k][i] + (0.0 if log_w is None else float(log_w[i][k])) for i in range(n)] for k in range(4)]
    if mode == "max":
        w5 = [max(lw[k][i] for k in range(4)) for i in range(n)]
    elif mode == "product":
        w5 = [sum(lw[k][i] for k in range(4)) for i in range(n)]
    else:
        w5 = [math.log(sum(math.exp(lw[k][i]) for k in range(4)) / 4) for i in range(n)]
    m = max(w5)
    a5 = deterministic_systematic([math.exp(v - m) for v in w5], None)  # 5.
    b6 = []
    for k in range(4):  # 6.
        m = max(lw[k])
        b6.append(deterministic_systematic([math.exp(v - m) for v in lw[k]], None))
    return prop_a, idx2, prop_b, lb, a5, b6


@pytest.mark.parametrize("mode,weighted", [("max", False), ("product", False), ("mean", False), ("max", True),
                                           ("mean", True)])
def test_sample_frame_matches_brute_force_steps(mode, weighted):
    """Steps 1-7 against loops; ``weighted``: the proposal also gives log importance weights
    of the limb particles (image proposals), which steer steps 5 and 6 but not the fitness
    carried or the confidence."""
    rng = np.random.default_rng(7)
    n, s = 29, 0.08
    sets = [random_set(rng, n, 0.06), random_set(rng, n, 0.06)]
    sets[1].params += 1.0
    targets = [s_.params.mean(axis=0) + rng.standard_normal(22) * 0.03 for s_ in sets]
    shift_a = rng.standard_normal((n, 6)) * 0.02
    shift_b = rng.standard_normal((n, 16)) * 0.02
    dyn = ShiftDynamics(shift_a, shift_b)
    ev = TargetEvaluator(targets, s)
    log_w = [rng.normal(0.0, 2.0, (n, 4)) for _ in sets] if weighted else None
    out = sample_frame(sets, ev, dyn, deterministic_systematic, np.random.default_rng(0), compromise_mode=mode,
                       log_w=log_w)
    assert ev.calls == ["A", "B"], "one batched evaluation per layer for all persons"
    for p in range(2):
        x_in = sets[p].params
        prop_a, idx2, prop_b, lb, a5, b6 = brute_frame(x_in, shift_a, shift_b, targets[p], s, mode, None,
                                                        None if log_w is None else log_w[p])
        if weighted:  # the weights changed the draws (else this case tests nothing new)
            unweighted = brute_frame(x_in, shift_a, shift_b, targets[p], s, mode, None)
            assert list(unweighted[4]) != list(a5) or any(list(u) != list(b) for u, b in zip(unweighted[5], b6))
        got = out.sets[p]
        # torso of slot j: step-3 torso of its step-5 ancestor
        for j in range(n):
            np.testing.assert_array_equal(got.params[j, 0:6], prop_b[a5[j]][0:6])
            np.testing.assert_allclose(got.fitness[j, 0], math.exp(log_fit_a(targets[p], got.params[j], s)),
                                       rtol=1e-9)
            np.testing.assert_allclose(got.state[TORSO_V][j], shift_a[idx2[a5[j]]][0:3], atol=1e-15)
        for k in range(4):
            cols = LIMB_COLS[k]
            matched = brute_recombine_matched(list(a5), list(b6[k]))
            for slot, jb in matched.items():
                np.testing.assert_array_equal(got.params[slot, cols], prop_b[b6[k][jb]][cols])
            free = [j for j in range(n) if j not in matched]
            rest = [jb for jb in range(n) if jb not in matched.values()]
            want = sorted(tuple(prop_b[b6[k][jb]][cols]) for jb in rest)
            assert sorted(tuple(got.params[j, cols]) for j in free) == want
            for j in range(n):
                np.testing.assert_allclose(got.fitness[j, 1 + k], math.exp(log_fit_b(targets[p], got.params[j], k, s)),
                                           rtol=1e-9)
                # the limb velocity is that particle's own end-effector step (its shift)
                src = [i for i in range(n) if np.array_equal(prop_b[i][cols], got.params[j, cols])][0]
                np.testing.assert_allclose(got.state[LIMB_V[k]][j], shift_b[src][4 * k:4 * k + 3], atol=1e-15)
        # confidence: the best fitness of each part at its weighting step
        conf = [math.exp(max(log_fit_a(targets[p], r, s) for r in prop_a))]
        conf += [math.exp(max(lb[k])) for k in range(4)]
        np.testing.assert_allclose(out.confidence[p], conf, rtol=1e-9)


def test_torso_fitness_changes_only_the_torso():
    """With noise-free dynamics, B never inherits step 2's ancestry: changing f_a moves
    only the torso columns; every limb column, velocity and limb fitness stays put."""
    rng = np.random.default_rng(3)
    n = 37
    base = random_set(rng, n, 0.1)
    t = base.params.mean(axis=0) + rng.standard_normal(22) * 0.03
    t2 = t.copy()
    t2[0:6] += 0.08
    outs = []
    for target in (t, t2):
        ev = TargetEvaluator([target], 0.1)
        outs.append(sample_frame([base.copy()], ev, NoiseFreeDynamics(), systematic, np.random.default_rng(9)).sets[0])
    a, b = outs
    assert not np.array_equal(a.params[:, 0:6], b.params[:, 0:6]), "the torso fitness should matter"
    np.testing.assert_array_equal(a.params[:, 6:], b.params[:, 6:])
    for k in LIMB_V:
        np.testing.assert_array_equal(a.state[k], b.state[k])
    np.testing.assert_array_equal(a.fitness[:, 1:], b.fitness[:, 1:])


def test_one_limbs_fitness_leaves_the_other_limbs_resampling_alone():
    rng = np.random.default_rng(4)
    n = 41
    base = random_set(rng, n, 0.1)
    t = base.params.mean(axis=0) + rng.standard_normal(22) * 0.03
    t2 = t.copy()
    t2[LIMB_COLS[2]] += 0.1  # only r_leg's target moves
    outs = []
    for target in (t, t2):
        outs.append(sample_frame([base.copy()], TargetEvaluator([target], 0.1), NoiseFreeDynamics(),
                                 deterministic_systematic, np.random.default_rng(1)).sets[0])
    a, b = outs
    for k in (0, 1, 3):
        cols = LIMB_COLS[k]
        assert sorted(map(tuple, a.params[:, cols])) == sorted(map(tuple, b.params[:, cols]))
    assert sorted(map(tuple, a.params[:, LIMB_COLS[2]])) != sorted(map(tuple, b.params[:, LIMB_COLS[2]]))


def test_sample_frame_same_seed_same_output_different_seed_differs():
    rng = np.random.default_rng(8)
    sets = [random_set(rng, 30, 0.05), random_set(rng, 30, 0.05)]
    ev = TargetEvaluator([np.zeros(22), np.zeros(22)], 0.1)
    dyn = PaperDynamics()
    runs = [sample_frame([s.copy() for s in sets], ev, dyn, systematic, np.random.default_rng(seed))
            for seed in (5, 5, 6)]
    for p in range(2):
        np.testing.assert_array_equal(runs[0].sets[p].params, runs[1].sets[p].params)
        for k in STATE_PARTS:
            np.testing.assert_array_equal(runs[0].sets[p].state[k], runs[1].sets[p].state[k])
        assert not np.array_equal(runs[0].sets[p].params, runs[2].sets[p].params)


# ----------------------------------------------------------------------------------------
# a toy problem with a known answer
# ----------------------------------------------------------------------------------------
def moving_target(t0, frame, step):
    t = t0.copy()
    t[0:3] += step * frame
    return t


def track_toy(n_frames, sets, targets0, step, s, seed, hold=False):
    dyn = PaperDynamics()
    rng = np.random.default_rng(seed)
    errs = []
    for f in range(1, n_frames + 1):
        targets = [moving_target(t, f, st) for t, st in zip(targets0, step)]
        if not hold:
            sets = sample_frame(sets, TargetEvaluator(targets, s), dyn, systematic, rng).sets
        est = [mean_pose(PAPER22_LAYOUT, ps) for ps in sets]
        errs.append([(np.linalg.norm(e[0:3] - t[0:3]), max(np.linalg.norm(e[c[:3]] - t[c[:3]]) for c in LIMB_COLS),
                      np.linalg.norm(e[3:6] - t[3:6])) for e, t in zip(est, targets)])
    return np.array(errs)  # (frames, people, 3): torso position, worst limb, torso rotation


def test_toy_tracking_follows_a_moving_target():
    """Two people, targets moving 2 cm per frame in opposite directions, start 4 cm off."""
    rng = np.random.default_rng(12)
    t0 = [np.r_[1.0, 0.0, 1.0, 0.1, 0.2, 0.3, rng.standard_normal(16) * 0.2],
          np.r_[-1.0, 0.5, 1.0, -0.2, 0.1, 1.5, rng.standard_normal(16) * 0.2]]
    step = [np.array([0.02, 0.0, 0.0]), np.array([0.0, -0.02, 0.0])]
    start = []
    for t in t0:
        x = t.copy()
        x[0:3] += 0.04 / math.sqrt(3)
        x[6:] += 0.02
        start.append(ParticleSet.at(x, 200, 5, STATE_SHAPES))
    errs = track_toy(12, [s.copy() for s in start], t0, step, s=0.05, seed=0)
    late = errs[4:]  # after a few frames; the sampler's own scatter here is about 1.5 cm
    assert late[..., 0].mean() < 0.025 and late[..., 0].max() < 0.045, f"torso position errors {late[..., 0]}"
    assert late[..., 1].mean() < 0.025 and late[..., 1].max() < 0.045, f"worst limb errors {late[..., 1]}"
    assert late[..., 2].mean() < 0.03 and late[..., 2].max() < 0.06, f"torso rotation errors {late[..., 2]}"
    # holding the start pose fails the same threshold (the targets move 16-24 cm meanwhile)
    held = track_toy(12, [s.copy() for s in start], t0, step, s=0.05, seed=0, hold=True)
    assert held[4:, :, 0].mean() > 0.1


def test_weight_exponent_sharpens_sampling_but_not_the_confidence():
    """Fitness f with weight exponent g samples exactly like fitness f**g (TargetEvaluator's
    scale s / sqrt(g)); the confidence stays f's best value."""
    rng = np.random.default_rng(3)
    sets = [random_set(rng, 40, 0.1)]
    target = [np.zeros(22)]
    g = 4.0
    plain = sample_frame([s.copy() for s in sets], TargetEvaluator(target, 0.2), NoiseFreeDynamics(), systematic,
                         np.random.default_rng(1), weight_exponent=g)
    sharp = sample_frame([s.copy() for s in sets], TargetEvaluator(target, 0.1), NoiseFreeDynamics(), systematic,
                         np.random.default_rng(1))
    np.testing.assert_array_equal(plain.sets[0].params, sharp.sets[0].params)
    np.testing.assert_allclose(plain.sets[0].fitness, sharp.sets[0].fitness, rtol=1e-12)
    # confidence: f = exp(-d2 / s^2) at s = 0.2 is the 4th root of the sharp one
    np.testing.assert_allclose(plain.confidence, sharp.confidence ** (1.0 / g), rtol=1e-12)
    assert (plain.confidence > sharp.confidence).all()
