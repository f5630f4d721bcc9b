"""Joint sampling: uniform over the task space (chi-square, fixed seed), prefetchable, exact restore."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from scipy import stats

from sonic_rgc.curricula.base import RoundOutcome, TaskSpace
from sonic_rgc.curricula.joint import JointOptions, JointSampling
from sonic_rgc.errors import ConfigError

SPACE = TaskSpace({"mass": [0.1, 0.2, 0.3], "length": ["short", "mid", "long", "extra"]})


def test_joint_draws_every_task_uniformly():
    curriculum = JointSampling(SPACE, seed=0, options=JointOptions(episodes_per_round=4))
    counts = np.zeros(SPACE.sizes)
    for _ in range(3000):
        round_ = curriculum.next_round(0.5)
        assert len(round_.train_tasks) == 4 and not round_.pre_eval_tasks and not round_.post_eval_tasks
        for task in round_.train_tasks:
            counts[SPACE.index(task)] += 1
    assert stats.chisquare(counts.ravel()).pvalue > 0.01
    for axis in (0, 1):
        assert stats.chisquare(counts.sum(axis=1 - axis)).pvalue > 0.01


def test_chi_square_would_catch_a_skewed_sampler():
    rng = np.random.default_rng(0)
    counts = np.bincount(rng.choice(12, size=12_000, p=np.r_[0.12, np.full(11, 0.08)]), minlength=12)
    assert stats.chisquare(counts).pvalue < 0.01


def test_joint_is_not_sequential_and_reports_uniform_probabilities():
    curriculum = JointSampling(SPACE, seed=0)
    assert curriculum.sequential is False
    first, second = curriculum.next_round(0.0), curriculum.next_round(0.0)
    assert (first.round_id, second.round_id) == (0, 1)
    curriculum.observe(RoundOutcome(1, (3.0,), train_steps=10))
    probs = curriculum.probabilities()
    np.testing.assert_allclose(probs["mass"], [1 / 3] * 3)
    np.testing.assert_allclose(probs["length"], [1 / 4] * 4)


def test_same_seed_same_rounds_other_seed_other_rounds():
    def tasks(seed):
        curriculum = JointSampling(SPACE, seed=seed)
        return [curriculum.next_round(0.0).train_tasks for _ in range(20)]

    assert tasks(3) == tasks(3)
    assert tasks(3) != tasks(4)


def test_restore_mid_run_makes_the_same_choices_and_survives_json():
    curriculum = JointSampling(SPACE, seed=7)
    for _ in range(11):
        round_ = curriculum.next_round(0.1)
        curriculum.observe(RoundOutcome(round_.round_id, (1.0,), train_steps=5))
    restored = JointSampling(SPACE, seed=99)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    assert restored.train_steps == curriculum.train_steps
    for _ in range(10):
        assert restored.next_round(0.2) == curriculum.next_round(0.2)


def test_state_loads_with_torch_weights_only():
    torch = pytest.importorskip("torch")
    curriculum = JointSampling(SPACE, seed=7)
    curriculum.next_round(0.0)
    buffer = io.BytesIO()
    torch.save({"curriculum": curriculum.state_dict()}, buffer)
    buffer.seek(0)
    restored = JointSampling(SPACE, seed=0)
    restored.load_state_dict(torch.load(buffer, weights_only=True)["curriculum"])
    assert restored.next_round(0.0) == curriculum.next_round(0.0)


def test_bad_episodes_per_round():
    with pytest.raises(ConfigError, match="episodes_per_round"):
        JointOptions(episodes_per_round=0)
