from __future__ import annotations

import numpy as np
import pytest

from stratapose.tracking.resampling import get_resampler, multinomial, normalise_log_weights, residual, systematic


def test_normalise_log_weights_is_softmax_and_stable():
    lw = np.array([-1000.0, -1001.0, -np.inf, -999.0])
    w = normalise_log_weights(lw)
    ref = np.exp(np.array([-1.0, -2.0, 0.0]) - np.log(np.exp(-1) + np.exp(-2) + 1.0))
    np.testing.assert_allclose(w[[0, 1, 3]], ref, rtol=1e-12)
    assert w[2] == 0.0
    np.testing.assert_allclose(normalise_log_weights(np.full(4, -np.inf)), 0.25)


def test_systematic_counts_are_floor_or_ceil_of_expected():
    rng = np.random.default_rng(1)
    for _ in range(50):
        w = rng.random(37) ** 3
        w /= w.sum()
        idx = systematic(w, rng)
        counts = np.bincount(idx, minlength=w.size)
        expected = w * w.size
        assert np.all(counts >= np.floor(expected) - 1e-9)
        assert np.all(counts <= np.ceil(expected) + 1e-9)
        assert np.all(np.diff(idx) >= 0)


def test_residual_keeps_deterministic_copies():
    rng = np.random.default_rng(2)
    w = rng.random(50)
    w /= w.sum()
    idx = residual(w, rng)
    counts = np.bincount(idx, minlength=w.size)
    assert idx.size == 50
    assert np.all(counts >= np.floor(50 * w))


@pytest.mark.parametrize("name", ["systematic", "multinomial", "residual"])
def test_resampler_frequencies_match_weights(name):
    rng = np.random.default_rng(3)
    w = np.array([0.5, 0.3, 0.15, 0.05])
    f = get_resampler(name)
    draws = np.concatenate([f(w, rng, 100) for _ in range(400)])
    freq = np.bincount(draws, minlength=4) / draws.size
    # 40 000 draws: the binomial standard error is below 0.0025
    np.testing.assert_allclose(freq, w, atol=0.01)


@pytest.mark.parametrize("name", ["systematic", "multinomial", "residual"])
def test_round_off_guard_and_determinism(name):
    f = get_resampler(name)
    # all mass on the last particle, with a cumulative sum that rounds below 1
    w = np.full(1000, 1e-300)
    w[-1] = 1.0
    idx = f(w, np.random.default_rng(0))
    assert idx.max() < w.size and np.all(idx == w.size - 1)
    w = np.random.default_rng(5).random(200)
    a = f(w, np.random.default_rng(9))
    b = f(w, np.random.default_rng(9))
    assert np.array_equal(a, b)


def test_bad_weights_are_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError):
        systematic(np.array([0.0, 0.0]), rng)
    with pytest.raises(ValueError):
        multinomial(np.array([1.0, np.nan]), rng)
    with pytest.raises(ValueError):
        get_resampler("stratified-ish")
