"""Blind frames (the frame skip emulating frames without fetching their screens) change nothing.

The reference is the same stack with ``StochasticFrameSkip(blind_frames=False)``, which steps every
frame through ``RetroEnv.step`` as the stack always did. Both play long seeded action sequences on
the Airstriker test integration (episodes end when a life is lost, mostly in the middle of an agent
step; resets switch levels), and every observation, reward, ``info`` and done flag must be equal.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from sonic_rgc.envs import make_env
from sonic_rgc.envs.airstriker import REWARD_PER_FRAME, TestIntegration
from sonic_rgc.envs.retro import RetroLevelEnv
from sonic_rgc.envs.wrappers import StochasticFrameSkip


def _find(env: gym.Env, kind: type) -> Any:
    while not isinstance(env, kind):
        env = env.env
    return env


def _count_screen_fetches(env: gym.Env) -> list[int]:
    """Count calls of the raw RetroEnv's ``_update_obs`` (its screen fetch) on this instance."""
    raw = _find(env, RetroLevelEnv).unwrapped
    calls = [0]
    fetch = raw._update_obs

    def counting() -> np.ndarray:
        calls[0] += 1
        return fetch()

    raw._update_obs = counting
    return calls


def _play(
    integration: TestIntegration,
    *,
    blind: bool,
    seed: int,
    sticky: float,
    steps: int,
    record: str | None = None,
) -> tuple[list[tuple], int]:
    """Play ``steps`` agent steps of seeded random actions; returns the trajectory and screen fetches."""
    env = make_env(integration.levels[0], backend="retro", seed=seed, sticky_prob=sticky)
    try:
        _find(env, StochasticFrameSkip).blind_frames = blind
        if record is not None:
            Path(record).mkdir()
            _find(env, RetroLevelEnv).unwrapped.auto_record(record)
        fetches = _count_screen_fetches(env)
        rng = np.random.default_rng(seed)
        obs, info = env.reset()
        trajectory: list[tuple] = [("reset", hashlib.blake2b(obs.tobytes()).hexdigest(), info)]
        episodes = 0
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(int(rng.integers(7)))
            digest = hashlib.blake2b(obs.tobytes()).hexdigest()
            trajectory.append((digest, reward, terminated, truncated, info))
            if terminated or truncated:
                episodes += 1
                level = integration.levels[episodes % len(integration.levels)]
                obs, info = env.reset(options={"level": level})
                trajectory.append(("reset", hashlib.blake2b(obs.tobytes()).hexdigest(), info))
        return trajectory, fetches[0]
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "sticky"), [(0, 0.25), (1, 0.25), (2, 0.5)])
def test_blind_frames_are_bit_identical_to_stepping_every_frame(
    test_integration: TestIntegration, seed: int, sticky: float
) -> None:
    steps = 2_000
    reference, reference_fetches = _play(test_integration, blind=False, seed=seed, sticky=sticky, steps=steps)
    blind, blind_fetches = _play(test_integration, blind=True, seed=seed, sticky=sticky, steps=steps)
    assert len(blind) == len(reference)
    for expected, got in zip(reference, blind, strict=True):
        assert got == expected
    ends = [step[4]["episode"] for step in reference if step[0] != "reset" and (step[2] or step[3])]
    assert len(ends) >= 10
    # the contest reward is one per frame: a return that is no multiple of 4 ended mid agent step
    assert any(end["return"] % (4 * REWARD_PER_FRAME) for end in ends)
    resets = len(ends) + 1
    assert blind_fetches == steps + resets  # one screen per agent step (and reset)
    assert reference_fetches > 3.5 * steps  # one per emulated frame


def test_recording_a_movie_falls_back_to_full_frames(
    test_integration: TestIntegration, tmp_path: Path
) -> None:
    reference, _ = _play(
        test_integration, blind=False, seed=3, sticky=0.25, steps=150, record=str(tmp_path / "a")
    )
    recorded, fetches = _play(
        test_integration, blind=True, seed=3, sticky=0.25, steps=150, record=str(tmp_path / "b")
    )
    assert recorded == reference
    assert fetches > 3.5 * 150  # every frame stepped through RetroEnv.step, so the movie has them all
    assert any((tmp_path / "b").iterdir())


def test_blind_frames_need_a_reset_first(test_integration: TestIntegration) -> None:
    env = make_env(test_integration.levels[0], backend="retro", seed=0)
    try:
        with pytest.raises(RuntimeError, match="reset"):
            env.step(0)
    finally:
        env.close()
