"""EPOpt-eps: uniform batches, warm-up keeps everything, then only the worst ceil(eps N) by return."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sonic_rgc.curricula.base import RoundOutcome, TaskSpace
from sonic_rgc.curricula.epopt import ADVERSARIAL, WARMUP, EPOpt, EPOptOptions, kept_episodes
from sonic_rgc.errors import ConfigError

SPACE = TaskSpace({"level": [f"L{i}" for i in range(5)]})


def _epopt(seed: int = 0, **options) -> EPOpt:
    return EPOpt(SPACE, seed=seed, options=EPOptOptions(**options))


def test_defaults_are_the_papers():
    options = EPOptOptions()
    assert (options.epsilon, options.batch_episodes, options.warmup_fraction) == (0.2, 20, 0.5)


@pytest.mark.parametrize(
    ("epsilon", "n", "kept"), [(0.2, 20, 4), (0.1, 30, 3), (0.01, 20, 1), (1.0, 20, 20), (0.25, 10, 3)]
)
def test_kept_episodes_is_ceil_and_at_least_one(epsilon, n, kept):
    assert kept_episodes(epsilon, n) == kept


def test_warmup_switch_is_decided_at_round_creation():
    curriculum = _epopt(warmup_fraction=0.5)
    warm, late = curriculum.next_round(0.4999), curriculum.next_round(0.5)
    assert (warm.kind, late.kind) == (WARMUP, ADVERSARIAL)
    returns = list(np.arange(20.0))
    assert curriculum.select(warm, returns) == [True] * 20
    assert sum(curriculum.select(late, returns)) == 4
    assert _epopt(warmup_fraction=0.0).next_round(0.0).kind == ADVERSARIAL
    # Only adversarial batches are staged for filtering; warm-up batches write through.
    assert (curriculum.filters(warm), curriculum.filters(late)) == (False, True)


def test_adversarial_select_keeps_the_lowest_returns():
    curriculum = _epopt(warmup_fraction=0.0)
    round_ = curriculum.next_round(0.0)
    returns = np.random.default_rng(1).permutation(20).astype(float) * 10.0
    keep = curriculum.select(round_, returns.tolist())
    assert sorted(returns[np.array(keep)]) == [0.0, 10.0, 20.0, 30.0]


def test_ties_are_broken_by_a_seeded_rng_per_round():
    curriculum = _epopt(warmup_fraction=0.0)
    returns = [5.0] * 18 + [9.0, 9.0]
    rounds = [curriculum.next_round(0.0) for _ in range(6)]
    selections = [curriculum.select(r, returns) for r in rounds]
    for keep in selections:
        assert sum(keep) == 4 and not keep[18] and not keep[19]
    assert len({tuple(k) for k in selections}) > 1  # ties do not always fall the same way
    assert curriculum.select(rounds[2], returns) == selections[2]  # same round, same episodes
    assert _epopt(warmup_fraction=0.0).select(rounds[2], returns) == selections[2]


def test_batches_are_uniform_draws():
    curriculum = _epopt()
    counts = np.zeros(5)
    for _ in range(200):
        for task in curriculum.next_round(0.0).train_tasks:
            counts[SPACE.index(task)] += 1
    assert counts.sum() == 4000 and counts.min() > 700 and counts.max() < 900
    np.testing.assert_allclose(curriculum.probabilities()["level"], [0.2] * 5)
    assert curriculum.sequential is False


def test_restore_mid_run_makes_the_same_choices():
    curriculum = _epopt(seed=3)
    for progress in (0.1, 0.3, 0.6):
        round_ = curriculum.next_round(progress)
        curriculum.observe(RoundOutcome(round_.round_id, tuple(range(20)), train_steps=200))
    restored = _epopt(seed=0)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    for progress in (0.4, 0.7):
        a, b = curriculum.next_round(progress), restored.next_round(progress)
        assert a == b
        returns = [float(i % 3) for i in range(20)]
        assert curriculum.select(a, returns) == restored.select(b, returns)


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": 1.2}, "epsilon"),
        ({"batch_episodes": 0}, "batch_episodes"),
        ({"warmup_fraction": -0.1}, "warmup_fraction"),
        ({"warmup_fraction": 1.5}, "warmup_fraction"),
    ],
)
def test_bad_options_name_the_option(options, name):
    with pytest.raises(ConfigError, match=name):
        EPOptOptions(**options)
