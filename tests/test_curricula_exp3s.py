"""Equations (1) to (4) of the paper against hand-computed values, numerics, and state round trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sonic_rgc.curricula.exp3s import MultiExp3S, PayoffScaler
from sonic_rgc.errors import CheckpointError, ConfigError


def _with_weights(bandit: MultiExp3S, weights: list[list[float]]) -> MultiExp3S:
    state = bandit.state_dict()
    state["log_weights"] = weights
    bandit.load_state_dict(state)
    return bandit


def _reference_step(weights, choice, payoff, epsilon, beta, eta, t, probs=None):
    """Equations (1), (3), (2) transcribed literally (plain exponentials, no log space)."""
    if probs is None:
        probs = []
        for w in weights:
            e = [math.exp(v) for v in w]
            probs.append([(1 - epsilon) * v / sum(e) + epsilon / len(w) for v in e])
    alpha = 1.0 / t
    new = []
    for m, w in enumerate(weights):
        others = math.prod(probs[k][choice[k]] for k in range(len(weights)) if k != m)
        rhat = [(payoff * (i == choice[m]) + beta) / (probs[m][i] * others) for i in range(len(w))]
        eta_k = [math.exp(w[k] + eta * rhat[k]) for k in range(len(w))]
        n = len(w)
        if n == 1:
            new.append([math.log(eta_k[0])])
            continue
        new.append(
            [
                math.log((1 - alpha) * eta_k[i] + alpha / (n - 1) * sum(eta_k[j] for j in range(n) if j != i))
                for i in range(n)
            ]
        )
    return new


def _shifted(weights):
    return [np.asarray(w) - max(w) for w in weights]


def test_equation_1_two_and_three_arms():
    bandit = _with_weights(MultiExp3S([2, 3], epsilon=0.1), [[0.0, math.log(2.0)], [0.0, 0.0, math.log(5.0)]])
    p2, p3 = bandit.probabilities()
    # softmax [1/3, 2/3] and [1/7, 1/7, 5/7]; (1 - 0.1) * softmax + 0.1 / N
    np.testing.assert_allclose(p2, [0.9 / 3 + 0.05, 0.9 * 2 / 3 + 0.05], rtol=1e-12)
    np.testing.assert_allclose(p3, [0.9 / 7 + 0.1 / 3, 0.9 / 7 + 0.1 / 3, 0.9 * 5 / 7 + 0.1 / 3], rtol=1e-12)


def test_epsilon_one_is_uniform_and_initial_policy_is_uniform():
    bandit = _with_weights(MultiExp3S([3], epsilon=1.0), [[0.0, 7.0, -3.0]])
    np.testing.assert_allclose(bandit.probabilities()[0], [1 / 3] * 3, rtol=1e-12)
    np.testing.assert_allclose(MultiExp3S([4]).probabilities()[0], [0.25] * 4, rtol=1e-12)


def test_first_update_is_a_pure_mix_of_the_others_three_arms():
    bandit = MultiExp3S([3], epsilon=0.1, beta=0.0, eta=0.5)
    bandit.update((1,), 0.6)
    # pi = 1/3 each; rhat = [0, 0.6 * 3, 0]; x = [0, 0.9, 0]; alpha_1 = 1 so w_i = log(mean_{j != i} e^x_j)
    w0 = math.log((math.exp(0.9) + 1.0) / 2.0)
    literal = [w0, math.log(1.0), w0]
    np.testing.assert_allclose(bandit.weights()[0], np.asarray(literal) - w0, atol=1e-12)
    soft = np.exp(literal) / np.exp(literal).sum()
    np.testing.assert_allclose(bandit.probabilities()[0], 0.9 * soft + 0.1 / 3, rtol=1e-12)
    assert bandit.updates == 1


def test_first_update_two_bandits_swaps_two_arm_weights():
    bandit = MultiExp3S([2, 3], epsilon=0.2, beta=0.1, eta=1.0)
    bandit.update((0, 2), 0.5)
    # Bandit 0: denominators pi_0(i) * pi_1(2) = 1/6; rhat = [(0.5 + 0.1) * 6, 0.1 * 6] = [3.6, 0.6].
    # With two arms and alpha = 1 each weight becomes the other's: w = [0.6, 3.6].
    # Bandit 1: denominators pi_1(i) * pi_0(0) = 1/6; rhat = [0.6, 0.6, 3.6];
    # w = [log((e^0.6 + e^3.6) / 2)] * 2 + [0.6].
    w1 = math.log((math.exp(0.6) + math.exp(3.6)) / 2.0)
    np.testing.assert_allclose(bandit.weights()[0], [0.6 - 3.6, 0.0], atol=1e-12)
    np.testing.assert_allclose(bandit.weights()[1], [0.0, 0.0, 0.6 - w1], atol=1e-12)
    p0 = 0.8 * np.array([1.0, math.exp(3.0)]) / (1.0 + math.exp(3.0)) + 0.1
    np.testing.assert_allclose(bandit.probabilities()[0], p0, rtol=1e-12)


def test_equation_2_with_alpha_one_half_at_the_second_update():
    bandit = MultiExp3S([2, 3], epsilon=0.2, beta=0.1, eta=1.0)
    bandit.update((0, 2), 0.5)
    weights = [list(w) for w in bandit.weights()]
    bandit.update((1, 0), -0.75)
    expected = _reference_step(weights, (1, 0), -0.75, 0.2, 0.1, 1.0, t=2)
    for got, want in zip(bandit.weights(), _shifted(expected), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-10)


def test_many_updates_match_the_literal_equations():
    rng = np.random.default_rng(3)
    bandit = MultiExp3S([2, 3], epsilon=0.3, beta=0.05, eta=0.2, seed=4)
    weights = [[0.0, 0.0], [0.0, 0.0, 0.0]]
    for t in range(1, 40):
        choice = bandit.sample()
        payoff = float(rng.uniform(-1, 1))
        weights = [list(w) for w in _shifted(_reference_step(weights, choice, payoff, 0.3, 0.05, 0.2, t))]
        bandit.update(choice, payoff)
        for got, want in zip(bandit.weights(), weights, strict=True):
            np.testing.assert_allclose(got, want, atol=1e-9)


def test_single_arm_bandit_has_nothing_to_mix():
    bandit = MultiExp3S([1, 2], epsilon=0.1, eta=1.0)
    for payoff in (1.0, -1.0, 0.3):
        bandit.update(bandit.sample(), payoff)
    assert bandit.probabilities()[0].tolist() == [1.0]
    assert bandit.weights()[0].tolist() == [0.0]


def test_update_uses_the_probabilities_recorded_at_sample_time():
    bandit = MultiExp3S([3], epsilon=0.1, eta=1.0, seed=0)
    first, second = bandit.sample(), bandit.sample()
    initial = [list(p) for p in bandit.probabilities()]
    bandit.update(first, 1.0)
    weights = [list(w) for w in bandit.weights()]
    bandit.update(second, -0.5)
    expected = _reference_step(weights, second, -0.5, 0.1, 0.0, 1.0, t=2, probs=initial)
    np.testing.assert_allclose(bandit.weights()[0], _shifted(expected)[0], atol=1e-10)


def test_update_of_an_unsampled_choice_uses_the_current_probabilities():
    bandit = MultiExp3S([3], epsilon=0.1, eta=1.0)
    bandit.update((2,), 1.0)
    weights = [list(w) for w in bandit.weights()]
    bandit.update((0,), 0.5)
    expected = _reference_step(weights, (0,), 0.5, 0.1, 0.0, 1.0, t=2)
    np.testing.assert_allclose(bandit.weights()[0], _shifted(expected)[0], atol=1e-10)


def test_update_rejects_unscaled_payoffs_and_bad_choices():
    bandit = MultiExp3S([2, 3])
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        bandit.update((0, 0), 1.5)
    with pytest.raises(ValueError, match="does not fit"):
        bandit.update((0, 3), 0.0)
    with pytest.raises(ValueError, match="does not fit"):
        bandit.update((0,), 0.0)


@pytest.mark.parametrize(
    ("kwargs", "option"),
    [
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": 1.5}, "epsilon"),
        ({"eta": 0.0}, "eta"),
        ({"beta": -0.1}, "beta"),
        ({"beta": float("inf")}, "beta"),
        ({"seed": -1}, "seed"),
        ({"epsilon": 1e-306}, "epsilon"),
    ],
)
def test_bad_bandit_settings_name_the_option(kwargs, option):
    with pytest.raises(ConfigError, match=option):
        MultiExp3S([3], **kwargs)


def test_bad_sizes():
    with pytest.raises(ConfigError, match="sizes"):
        MultiExp3S([])
    with pytest.raises(ConfigError, match="sizes"):
        MultiExp3S([3, 0])


def _assert_sane(bandit: MultiExp3S) -> None:
    for w, p, n in zip(bandit.weights(), bandit.probabilities(), bandit.sizes, strict=True):
        assert np.isfinite(w).all()
        assert np.isfinite(p).all()
        assert abs(p.sum() - 1.0) < 1e-9
        assert (p >= bandit.epsilon / n * (1 - 1e-9)).all()


def _hammer(bandit: MultiExp3S, updates: int, seed: int) -> None:
    """Updates on uniformly random choices (rarely sampled arms get the largest importance weights)."""
    rng = np.random.default_rng(seed)
    choices = np.stack([rng.integers(n, size=updates) for n in bandit.sizes], axis=1).tolist()
    payoffs = rng.choice([-1.0, 1.0, 0.0, 0.5], size=updates).tolist()
    for choice, payoff in zip(choices, payoffs, strict=True):
        bandit.update(tuple(choice), payoff)


def test_no_overflow_over_thousands_of_updates_on_one_two_and_a_thousand_arms():
    bandit = MultiExp3S([1, 2, 1000], epsilon=1e-6, eta=1.0, seed=1)
    _hammer(bandit, 5_000, seed=0)
    _assert_sane(bandit)


@pytest.mark.slow
def test_no_overflow_over_a_hundred_thousand_updates():
    bandit = MultiExp3S([1000], epsilon=1e-6, eta=1.0, seed=1)
    _hammer(bandit, 100_000, seed=1)
    _assert_sane(bandit)
    assert bandit.updates == 100_000


@pytest.mark.parametrize("epsilon", [1e-9, 0.05, 1.0])
@pytest.mark.parametrize("pattern", ["always_plus", "always_minus", "alternating"])
def test_no_overflow_for_extreme_payoff_patterns(epsilon, pattern):
    bandit = MultiExp3S([2, 1000], epsilon=epsilon, beta=0.5, eta=5.0, seed=2)
    for t in range(500):
        choice = bandit.sample()
        payoff = {"always_plus": 1.0, "always_minus": -1.0, "alternating": (-1.0) ** t}[pattern]
        bandit.update(choice, payoff)
    _assert_sane(bandit)


def test_sampling_follows_the_probabilities():
    bandit = _with_weights(MultiExp3S([3], epsilon=0.1, seed=5), [[0.0, 1.0, 2.0]])
    counts = np.bincount([bandit.sample()[0] for _ in range(20_000)], minlength=3)
    np.testing.assert_allclose(counts / counts.sum(), bandit.probabilities()[0], atol=0.015)


def test_bandit_state_round_trip_through_json_continues_identically():
    rng = np.random.default_rng(7)
    bandit = MultiExp3S([3, 4], epsilon=0.1, eta=0.3, seed=9)
    for _ in range(25):
        bandit.update(bandit.sample(), float(rng.uniform(-1, 1)))
    pending = bandit.sample()
    restored = MultiExp3S([3, 4], epsilon=0.1, eta=0.3, seed=123)
    restored.load_state_dict(json.loads(json.dumps(bandit.state_dict())))
    payoffs = rng.uniform(-1, 1, size=20)
    bandit.update(pending, 0.4)
    restored.update(pending, 0.4)
    for payoff in payoffs:
        a, b = bandit.sample(), restored.sample()
        assert a == b
        bandit.update(a, float(payoff))
        restored.update(b, float(payoff))
    for x, y in zip(bandit.weights(), restored.weights(), strict=True):
        np.testing.assert_array_equal(x, y)


def test_bandit_refuses_a_state_of_other_settings():
    with pytest.raises(CheckpointError, match="sizes"):
        MultiExp3S([3]).load_state_dict(MultiExp3S([4]).state_dict())


def test_scaler_equation_4_hand_values():
    scaler = PayoffScaler()
    assert scaler.scale(0.0) == 0.0  # a single payoff: both percentiles equal it
    assert scaler.scale(10.0) == 1.0  # [0, 10]: mu20 = 2, mu80 = 8
    # [0, 4, 10]: mu20 = 0 + 0.4 * 4 = 1.6, mu80 = 4 + 0.6 * 6 = 7.6; 2 (4 - 1.6) / 6 - 1 = -0.2
    assert scaler.scale(4.0) == pytest.approx(-0.2, abs=1e-12)
    # [-5, 0, 4, 10]: mu20 = -5 + 0.6 * 5 = -2, so -5 is below it
    assert scaler.scale(-5.0) == -1.0
    assert scaler.history() == [0.0, 10.0, 4.0, -5.0]


def test_scaler_degenerate_percentiles():
    scaler = PayoffScaler()
    for _ in range(9):
        assert scaler.scale(3.0) == 0.0
    # nine 3s and a 2: mu20 = mu80 = 3
    assert scaler.scale(2.0) == -1.0
    scaler = PayoffScaler()
    for _ in range(9):
        scaler.scale(3.0)
    assert scaler.scale(4.0) == 1.0


def test_scaler_output_is_in_range_and_includes_the_current_payoff():
    rng = np.random.default_rng(1)
    scaler = PayoffScaler()
    raws = rng.normal(size=300)
    for i, raw in enumerate(raws):
        got = scaler.scale(float(raw))
        low, high = np.percentile(raws[: i + 1], [20, 80])
        want = (
            -1.0
            if raw < low
            else 1.0
            if raw > high
            else (0.0 if high == low else 2 * (raw - low) / (high - low) - 1)
        )
        assert got == pytest.approx(want, abs=1e-12)
        assert -1.0 <= got <= 1.0


def test_scaler_reservoir_is_bounded_and_still_includes_the_current_payoff():
    scaler = PayoffScaler(reservoir_size=5, seed=3)
    seen = [float(v) for v in range(100)]
    for raw in seen:
        scaler.scale(raw)
    history = scaler.history()
    assert len(history) == 5 and set(history) <= set(seen)
    assert scaler.seen == 100
    assert scaler.scale(1e9) == 1.0
    assert scaler.scale(-1e9) == -1.0
    again = PayoffScaler(reservoir_size=5, seed=3)
    for raw in seen:
        again.scale(raw)
    assert again.history() == history


def test_scaler_reservoir_is_a_uniform_sample():
    counts = np.zeros(30)
    for seed in range(200):
        scaler = PayoffScaler(reservoir_size=6, seed=seed)
        for raw in range(30):
            scaler.scale(float(raw))
        counts[[int(v) for v in scaler.history()]] += 1
    # each payoff survives with probability 6 / 30: expected 40 of 200 (sd about 5.7)
    assert counts.min() > 20 and counts.max() < 60


def test_scaler_state_round_trip_through_json():
    scaler = PayoffScaler(reservoir_size=8, seed=2)
    rng = np.random.default_rng(4)
    for raw in rng.normal(size=30):
        scaler.scale(float(raw))
    restored = PayoffScaler(reservoir_size=8, seed=0)
    restored.load_state_dict(json.loads(json.dumps(scaler.state_dict())))
    for raw in rng.normal(size=30):
        assert scaler.scale(float(raw)) == restored.scale(float(raw))
    with pytest.raises(CheckpointError, match="reservoir_size"):
        PayoffScaler().load_state_dict(scaler.state_dict())


def test_scaler_rejects_bad_input():
    with pytest.raises(ConfigError, match="reservoir_size"):
        PayoffScaler(reservoir_size=0)
    with pytest.raises(ValueError, match="finite"):
        PayoffScaler().scale(float("nan"))
