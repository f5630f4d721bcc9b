"""episode_score: a training episode's mean learn-step error, as PLR ranks levels by it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rainbow import RainbowAgent, RainbowConfig, replay_for
from sonic_rgc.train.scoring import episode_score
from sonic_rgc.train.staging import StagedEpisode

CONFIG = RainbowConfig(
    encoder="small",
    hidden_size=32,
    num_atoms=21,
    v_min=-5.0,
    v_max=5.0,
    noisy=False,
    replay_capacity=500,
    learning_starts_transitions=0,
    batch_size=8,
    reward_scale=0.5,
)


def episode(seed: int, length: int, truncated: bool = False) -> StagedEpisode:
    rng = np.random.default_rng(seed)
    staged = StagedEpisode(rng.integers(0, 256, (4, 84, 84), dtype=np.uint8))
    for t in range(length):
        last = t == length - 1
        obs = rng.integers(0, 256, (4, 84, 84), dtype=np.uint8)
        staged.add(t % 7, float(rng.normal(3.0)), obs, last and not truncated, last and truncated)
    return staged


@pytest.mark.parametrize("kind", ["kl", "td_abs"])
def test_the_score_is_the_mean_error_of_the_episode_as_the_replay_holds_it(kind: str) -> None:
    torch.manual_seed(0)
    agent = RainbowAgent(CONFIG, num_actions=7, device="cpu", seed=1)
    replay = replay_for(agent)  # a replay as the loop builds it: the same n-step windows and scaling
    played = episode(2, 9)
    played.write_to(replay)
    batch = replay.transitions(replay.sampleable_indices())
    assert len(batch.actions) == 9
    expected = float(agent.transition_errors(batch, kind).mean())
    assert episode_score(agent, played, kind) == pytest.approx(expected, rel=1e-6)
    assert episode_score(agent, episode(3, 9), kind) != pytest.approx(expected)


def test_kl_errors_are_the_priorities_an_update_reports() -> None:
    agent = RainbowAgent(CONFIG, num_actions=7, device="cpu", seed=1)
    replay = replay_for(agent)
    episode(4, 30).write_to(replay)
    batch = replay.sample(8)
    errors = agent.transition_errors(batch, "kl")
    np.testing.assert_allclose(agent.learn(batch).priorities, errors, rtol=1e-4, atol=1e-6)


def test_a_truncated_episode_is_scored_like_any_other() -> None:
    agent = RainbowAgent(CONFIG, num_actions=7, device="cpu", seed=1)
    assert np.isfinite(episode_score(agent, episode(5, 2, truncated=True), "kl"))
