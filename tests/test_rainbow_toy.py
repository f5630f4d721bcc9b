"""Catch, the pixel test task, and Rainbow learning it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rainbow.toy import COLUMNS, OPTIMAL_RETURN, CatchEnv, evaluate, train_toy


def optimal_policy(obs: np.ndarray) -> np.ndarray:
    """Move the paddle (bottom cells) towards the ball (top-most lit cell) column."""
    frame = obs[:, -1]
    ball_x = np.array([np.nonzero(f[:-12].max(axis=0))[0].mean() for f in frame])
    paddle_x = np.array([np.nonzero(f[-12:].max(axis=0))[0].mean() for f in frame])
    return (np.sign(ball_x - paddle_x) + 1).astype(np.int64)


def test_frames_are_84x84_uint8_stacks_built_from_the_reset_frame():
    env = CatchEnv()
    obs, _ = env.reset(seed=3)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    assert all(np.array_equal(obs[0], f) for f in obs)
    next_obs, reward, terminated, truncated, _ = env.step(1)
    np.testing.assert_array_equal(next_obs[:3], obs[1:])
    assert (reward, terminated, truncated) == (0.0, False, False)


def test_optimal_return_is_reached_and_random_play_is_worse():
    assert evaluate(optimal_policy, episodes=50, seed=0) == OPTIMAL_RETURN
    rng = np.random.default_rng(0)
    assert evaluate(lambda o: rng.integers(3, size=len(o)), episodes=200, seed=0) < -0.3
    assert COLUMNS <= 7


@pytest.mark.slow
def test_rainbow_learns_catch_within_about_a_minute():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        result = train_toy(agent_steps=3_000, seed=0)
    finally:
        torch.set_num_threads(threads)
    assert result.greedy_return >= 0.8, result
    assert result.random_return < 0.0
