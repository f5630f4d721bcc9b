"""The retro backend and the full stack on a real Genesis emulator (the Airstriker test integration)."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sonic_rgc.envs import make_env
from sonic_rgc.envs.airstriker import REWARD_PER_FRAME, TestIntegration
from sonic_rgc.envs.retro import make_retro_env
from sonic_rgc.errors import LevelError
from sonic_rgc.levels import Level, list_states


@pytest.fixture
def closing() -> Iterator[list[gym.Env]]:
    """Envs appended here are closed after the test (one emulator per process)."""
    envs: list[gym.Env] = []
    yield envs
    for env in envs:
        env.close()


def test_the_integration_has_the_saved_states(test_integration: TestIntegration) -> None:
    assert list_states(test_integration.game) == sorted(test_integration.states)
    assert len(test_integration.states) >= 3


def test_raw_env_uses_the_contest_scenario(test_integration: TestIntegration, closing: list) -> None:
    raw = make_retro_env(test_integration.levels[0])
    closing.append(raw)
    assert raw.buttons[:8] == ["B", "A", "MODE", "START", "UP", "DOWN", "LEFT", "RIGHT"]
    obs, _ = raw.reset()
    assert obs.shape == (224, 320, 3) and obs.dtype == np.uint8
    _, reward, terminated, _, info = raw.step(np.zeros(12, np.int8))
    assert reward == REWARD_PER_FRAME and not terminated  # contest.json's lua reward, not score
    assert {"lives", "score"} <= set(info)


def test_full_stack_on_the_emulator(test_integration: TestIntegration, closing: list) -> None:
    env = make_env(test_integration.levels[1], backend="retro", seed=0, time_limit_steps=30)
    closing.append(env)
    assert env.action_space == gym.spaces.Discrete(7)
    obs, info = env.reset()
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    assert info["level"] == test_integration.levels[1]
    assert all(np.array_equal(obs[0], frame) for frame in obs)
    for step in range(30):
        obs, reward, terminated, truncated, info = env.step(step % 7)
        assert reward == 4 * REWARD_PER_FRAME and not terminated
    assert truncated and info["episode"] == {"return": 120.0, "length": 30}
    assert not np.array_equal(obs[0], obs[-1])  # the screen moves


def test_losing_a_life_ends_the_episode(test_integration: TestIntegration, closing: list) -> None:
    env = make_env(test_integration.levels[-1], backend="retro", seed=0)
    closing.append(env)
    env.reset()
    total = 0.0
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(4)
        total += reward
        if terminated or truncated:
            break
    assert terminated and info["lives"] < 3
    assert info["episode"]["return"] == total


def test_level_switching_reuses_the_emulator(test_integration: TestIntegration, closing: list) -> None:
    first, _, last = test_integration.levels[:3]
    env = make_env(first, backend="retro", seed=0)
    closing.append(env)
    emulator = id(env.unwrapped.em)
    start_first, _ = env.reset()
    start_last, info = env.reset(options={"level": last})
    assert info["level"] == last and id(env.unwrapped.em) == emulator
    assert not np.array_equal(start_first, start_last)
    again, _ = env.reset(options={"level": first})
    np.testing.assert_array_equal(again, start_first)
    env.close()
    closing.clear()
    fresh = make_env(last, backend="retro", seed=0)
    closing.append(fresh)
    np.testing.assert_array_equal(fresh.reset()[0], start_last)


def test_same_seed_same_episode(test_integration: TestIntegration, closing: list) -> None:
    def play() -> list[np.ndarray]:
        env = make_env(test_integration.levels[0], backend="retro", seed=5)
        try:
            env.reset()
            return [env.step(a % 7)[0] for a in range(40)]
        finally:
            env.close()

    first, second = play(), play()
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))


def test_the_emulator_stack_passes_gymnasiums_checker(
    test_integration: TestIntegration, closing: list
) -> None:
    env = make_env(test_integration.levels[0], backend="retro", seed=0)
    closing.append(env)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        check_env(env, skip_render_check=True)


def test_unknown_state_of_the_test_game(test_integration: TestIntegration, closing: list) -> None:
    env = make_env(test_integration.levels[0], backend="retro", seed=0)
    closing.append(env)
    with pytest.raises(LevelError, match=r"no state .Level2.*closest: Level1"):
        env.reset(options={"level": Level(test_integration.game, "Level2")})
