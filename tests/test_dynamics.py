"""The ``paper`` dynamics' fast-motion options: ``adaptive_noise`` and ``still_fraction``.

The judge of the noise is the formula of the module docstring computed here from the
velocities given, ``sd' = scale * max(sd * 25 / fps, k |mean velocity|)``, against the
empirical spread of many propagated particles; the judge of the still share is the binomial
law. Neither reads the plugin's own computation.
"""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.body.layout import PAPER22_LAYOUT
from stratapose.errors import InputError
from stratapose.plugins.dynamics import PaperDynamics, make_paper_dynamics

L = PAPER22_LAYOUT
LIMBS = ("l_arm", "r_arm", "l_leg", "r_leg")
TARGET = {name: 6 + 4 * k for k, name in enumerate(LIMBS)}  # first index of each hand/foot target
SWIVEL = {name: 9 + 4 * k for k, name in enumerate(LIMBS)}


def _state(n: int, velocities: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every velocity key of paper-22, zero unless given ((N, 3) per group name)."""
    out = {s.name: np.zeros((n, 3)) for s in PaperDynamics().state_spec()}
    out.update(velocities)
    return out


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("settings, key", [
    ({"adaptive_noise": -1.0}, "adaptive_noise"),
    ({"adaptive_noise": "fast"}, "adaptive_noise"),
    ({"adaptive_noise": True}, "adaptive_noise"),
    ({"adaptive_noise": float("nan")}, "adaptive_noise"),
    ({"adaptive_noise": [1.0, 1.0]}, "adaptive_noise"),
    ({"adaptive_noise": {"l_leg": -0.5}}, "adaptive_noise.l_leg"),
    ({"adaptive_noise": {"r_arm": "x"}}, "adaptive_noise.r_arm"),
    ({"adaptive_noise": {"head": 1.0}}, "adaptive_noise: unknown parts ['head']"),
    ({"still_fraction": 1.5}, "still_fraction"),
    ({"still_fraction": -0.1}, "still_fraction"),
    ({"still_fraction": "half"}, "still_fraction"),
    ({"still_fraction": float("inf")}, "still_fraction"),
    ({"still_fraction": {"l_arm": 1.01}}, "still_fraction.l_arm"),
    ({"still_fraction": {"torso": 0.1}}, "still_fraction: unknown parts ['torso']"),
])
def test_bad_values_are_input_errors_naming_the_key(settings, key):
    with pytest.raises(InputError) as e:
        make_paper_dynamics(settings)
    assert f"[dynamics.paper] {key}" in str(e.value)


def test_good_values_are_read_as_per_part_values():
    d = make_paper_dynamics({"adaptive_noise": 0.5, "still_fraction": 1})
    assert d.adaptive_noise == {p: 0.5 for p in LIMBS} and d.still_fraction == {p: 1.0 for p in LIMBS}
    default = make_paper_dynamics({})
    d = make_paper_dynamics({"adaptive_noise": {"r_arm": 2}, "still_fraction": {"l_leg": 0.25}})
    assert d.adaptive_noise["r_arm"] == 2.0 and d.still_fraction["l_leg"] == 0.25
    for key, named in (("adaptive_noise", "r_arm"), ("still_fraction", "l_leg")):  # the others keep the defaults
        got, want = getattr(d, key), getattr(default, key)
        assert {p: got[p] for p in LIMBS if p != named} == {p: want[p] for p in LIMBS if p != named}


def test_the_options_add_no_state():
    """Checkpoints keep their keys: the options read the velocities already there."""
    assert PaperDynamics(adaptive_noise=2.0, still_fraction=0.3).state_spec() == PaperDynamics().state_spec()


# ----------------------------------------------------------------------------- the noise law
def test_limb_noise_sd_follows_max_of_sd_and_gain_times_the_mean_speed():
    n, fps = 60000, 50.0
    rng = np.random.default_rng(1)
    gains = {"l_arm": 0.0, "r_arm": 1.0, "l_leg": 1.5, "r_leg": 0.8}
    sd = {"l_arm": 0.03, "r_arm": 0.02, "l_leg": 0.03, "r_leg": 0.04}
    # mean velocities: l_arm fast but gain 0; r_arm and l_leg fast; r_leg near its sd (max, not a sum)
    mean_v = {"l_arm": [0.1, 0.0, 0.0], "r_arm": [0.03, -0.04, 0.0], "l_leg": [0.0, 0.06, 0.08],
              "r_leg": [0.018, 0.0, -0.024]}
    # each particle's own velocity scatters widely about the mean (|v| differs per particle)
    vel = {f"{p}.target": np.asarray(m) + rng.standard_normal((n, 3)) * 0.05 for p, m in mean_v.items()}
    for p in LIMBS:  # make the sample mean exactly the stated one
        vel[f"{p}.target"] += np.asarray(mean_v[p]) - vel[f"{p}.target"].mean(axis=0)
    state = _state(n, {f"velocity:{k}": v for k, v in vel.items()})
    scale = np.ones((n, 4))
    scale[n // 2:, 2] = 2.0  # half of l_leg's particles widened by the tracker
    dyn = PaperDynamics(limb_sd=sd, adaptive_noise=gains, fps=fps)
    params = np.zeros((n, 22))
    out = dyn.propagate(1, params, state, np.random.default_rng(7), scale)
    for k, p in enumerate(LIMBS):
        i = TARGET[p]
        resid = out[:, i:i + 3] - params[:, i:i + 3] - vel[f"{p}.target"]
        want = max(sd[p] * 25.0 / fps, gains[p] * float(np.linalg.norm(mean_v[p])))
        for rows, s in ((slice(0, n // 2), scale[0, k]), (slice(n // 2, n), scale[-1, k])):
            got = resid[rows].std(axis=0)
            np.testing.assert_allclose(got, s * want, rtol=0.02, err_msg=p)
        # the part's mean motion sets the spread, not each particle's own speed
        own = np.linalg.norm(vel[f"{p}.target"][: n // 2], axis=1)
        fast, slow = own > np.median(own), own <= np.median(own)
        np.testing.assert_allclose(resid[: n // 2][fast].std(), resid[: n // 2][slow].std(), rtol=0.03, err_msg=p)


def test_below_the_threshold_the_output_is_the_plain_models_to_the_bit():
    """A part whose mean speed times its gain is below its sd moves exactly as with the
    option off, random numbers included (slow motion is not made noisier)."""
    n = 500
    rng = np.random.default_rng(3)
    state = _state(n, {f"velocity:{p}.target": rng.standard_normal((n, 3)) * 0.002 for p in LIMBS})
    params = rng.standard_normal((n, 22)) * 0.1
    scale = np.where(rng.random((n, 4)) < 0.2, 3.0, 1.0)
    off = PaperDynamics(adaptive_noise=0.0).propagate(1, params, state, np.random.default_rng(5), scale)
    on = PaperDynamics(adaptive_noise=1.0).propagate(1, params, state, np.random.default_rng(5), scale)
    np.testing.assert_array_equal(on, off)


def test_still_fraction_drops_the_velocity_of_that_share_of_particles():
    n, f = 40000, 0.3
    v = {p: np.array([0.05, -0.02, 0.01]) * (k + 1) for k, p in enumerate(LIMBS)}
    state = _state(n, {f"velocity:{p}.target": np.tile(v[p], (n, 1)) for p in LIMBS})
    dyn = PaperDynamics(limb_sd={p: 0.0 for p in LIMBS}, adaptive_noise=0.0, still_fraction=f, swivel_sd=0.0)
    params = np.zeros((n, 22))
    out = dyn.propagate(1, params, state, np.random.default_rng(11), np.ones((n, 4)))
    dropped = {}
    for p in LIMBS:
        step = out[:, TARGET[p]:TARGET[p] + 3]
        still = np.all(step == 0.0, axis=1)
        moved = np.all(step == v[p], axis=1)
        assert np.all(still | moved), p  # either the whole velocity or none of it
        assert abs(still.mean() - f) < 4 * np.sqrt(f * (1 - f) / n), (p, still.mean())
        dropped[p] = still
    # drawn per part: two parts drop together in about f^2 of the particles
    both = np.mean(dropped["l_arm"] & dropped["r_leg"])
    assert abs(both - f * f) < 4 * np.sqrt(f * f * (1 - f * f) / n), both
    np.testing.assert_array_equal(out[:, list(SWIVEL.values())], 0.0)


def test_still_fraction_per_part():
    """A table gives each hand and foot its own share; a part at 0 keeps its velocity."""
    n = 40000
    shares = {"l_arm": 0.1, "r_arm": 0.0, "l_leg": 0.5, "r_leg": 1.0}
    v = np.array([0.03, 0.01, -0.02])
    state = _state(n, {f"velocity:{p}.target": np.tile(v, (n, 1)) for p in LIMBS})
    dyn = PaperDynamics(limb_sd={p: 0.0 for p in LIMBS}, adaptive_noise=0.0, still_fraction=shares)
    out = dyn.propagate(1, np.zeros((n, 22)), state, np.random.default_rng(4), np.ones((n, 4)))
    for p, f in shares.items():
        still = np.all(out[:, TARGET[p]:TARGET[p] + 3] == 0.0, axis=1).mean()
        assert abs(still - f) <= 4 * np.sqrt(f * (1 - f) / n), (p, still)


def test_still_fraction_leaves_the_torso_its_velocity():
    n = 2000
    v = np.array([0.04, 0.0, 0.0])
    state = _state(n, {"velocity:torso.position": np.tile(v, (n, 1))})
    dyn = PaperDynamics(torso_translation_sd=0.0, torso_rotation_sd=0.0, still_fraction=1.0)
    out = dyn.propagate(0, np.zeros((n, 22)), state, np.random.default_rng(0), np.ones((n, 1)))
    np.testing.assert_array_equal(out[:, 0:3], np.tile(v, (n, 1)))


# ----------------------------------------------------------------------------- determinism
def test_same_seed_same_output_other_seed_differs():
    n = 300
    rng = np.random.default_rng(2)
    state = _state(n, {f"velocity:{p}.target": 0.05 + rng.standard_normal((n, 3)) * 0.02 for p in LIMBS})
    params = rng.standard_normal((n, 22)) * 0.1
    dyn = PaperDynamics(adaptive_noise=1.2, still_fraction=0.25)
    runs = [dyn.propagate(1, params, state, np.random.default_rng(s), np.ones((n, 4))) for s in (9, 9, 10)]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
