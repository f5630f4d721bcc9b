"""Contest wrapper semantics on a scripted fake env (exact rewards, sticky frames, buttons, limits)."""

from __future__ import annotations

import warnings

import cv2
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sonic_rgc.envs import EnvOptions, wrap_contest
from sonic_rgc.envs.airstriker import GENESIS_BUTTONS
from sonic_rgc.envs.wrappers import (
    SONIC_ACTIONS,
    AllowBacktracking,
    FrameStack,
    LevelMonitor,
    RewardScaler,
    SonicDiscretizer,
    StochasticFrameSkip,
    WarpFrame,
)
from sonic_rgc.errors import ConfigError, LevelError
from sonic_rgc.levels import Level
from tests.scripted_envs import ScriptedSonicEnv

LEVEL = Level("ScriptedGame-Genesis", "Level1")


def _pressed(array: np.ndarray, buttons: list[str]) -> set[str]:
    return {buttons[i] for i in np.flatnonzero(array)}


def test_discretizer_maps_the_seven_contest_combinations() -> None:
    env = SonicDiscretizer(ScriptedSonicEnv())
    assert env.action_space == gym.spaces.Discrete(7)
    expected = [{"LEFT"}, {"RIGHT"}, {"LEFT", "DOWN"}, {"RIGHT", "DOWN"}, {"DOWN"}, {"DOWN", "B"}, {"B"}]
    arrays = [env.action(a) for a in range(7)]
    assert [_pressed(a, list(GENESIS_BUTTONS)) for a in arrays] == expected
    assert arrays[5].tolist() == [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]  # B and DOWN in Genesis order
    assert all(a.shape == (12,) for a in arrays)


def test_discretizer_follows_the_env_button_order() -> None:
    raw = ScriptedSonicEnv()
    raw.buttons = list(reversed(GENESIS_BUTTONS))
    env = SonicDiscretizer(raw)
    assert [_pressed(env.action(a), raw.buttons) for a in range(7)] == [set(c) for c in SONIC_ACTIONS]


def test_discretizer_needs_the_sonic_buttons() -> None:
    raw = ScriptedSonicEnv()
    raw.buttons = ["A", "B", "UP", "LEFT", "RIGHT", "C", "X", "Y", "Z", "MODE", "START", "SELECT"]
    with pytest.raises(LevelError, match="no DOWN button"):
        SonicDiscretizer(raw)


def test_frame_skip_sums_rewards_and_returns_the_last_frame() -> None:
    raw = ScriptedSonicEnv(rewards=[1, 2, 3, 4, 5, 6, 7, 8, 9])
    env = StochasticFrameSkip(SonicDiscretizer(raw), n=4, stickprob=0.0, seed=0)
    env.reset()
    obs, reward, terminated, truncated, _ = env.step(1)
    assert (reward, terminated, truncated, raw.frame) == (10.0, False, False, 4)
    assert obs[0, 0, 0] == 4
    _, reward, *_ = env.step(1)
    assert reward == 5 + 6 + 7 + 8


def test_frame_skip_stops_early_when_the_episode_ends() -> None:
    raw = ScriptedSonicEnv(rewards=[1.0], terminate_at_frame=6)
    env = StochasticFrameSkip(SonicDiscretizer(raw), n=4, stickprob=0.0, seed=0)
    env.reset()
    env.step(0)
    _, reward, terminated, _, _ = env.step(0)
    assert (reward, terminated, raw.frame) == (2.0, True, 6)


def _frame_actions(stickprob: float, first: int, second: int, seed: int = 0) -> list[set[str]]:
    raw = ScriptedSonicEnv()
    env = StochasticFrameSkip(SonicDiscretizer(raw), n=4, stickprob=stickprob, seed=seed)
    env.reset()
    env.step(first)
    env.step(second)
    return [_pressed(a, raw.buttons) for a in raw.actions]


def test_sticky_action_holds_only_the_first_frame() -> None:
    left, right = {"LEFT"}, {"RIGHT"}
    assert _frame_actions(1.0, 0, 1) == [left] * 4 + [left] + [right] * 3
    assert _frame_actions(0.0, 0, 1) == [left] * 4 + [right] * 4


def test_first_action_after_reset_applies_at_once() -> None:
    raw = ScriptedSonicEnv()
    env = StochasticFrameSkip(SonicDiscretizer(raw), n=4, stickprob=1.0, seed=0)
    env.reset()
    env.step(0)
    env.reset()
    env.step(1)
    assert [_pressed(a, raw.buttons) for a in raw.actions[4:]] == [{"RIGHT"}] * 4


def _sticky_pattern(env: StochasticFrameSkip, raw: ScriptedSonicEnv, steps: int) -> list[bool]:
    """For each agent step after the first, whether its first frame held the previous action."""
    start = len(raw.actions)
    for step in range(steps):
        env.step(step % 2)
    frames = [_pressed(a, raw.buttons) for a in raw.actions[start:]]
    return [frames[4 * s] != frames[4 * s + 1] for s in range(1, steps)]


def test_sticky_rate_and_seeding() -> None:
    raw_a, raw_b = ScriptedSonicEnv(), ScriptedSonicEnv()
    env_a = StochasticFrameSkip(SonicDiscretizer(raw_a), stickprob=0.25, seed=7)
    env_b = StochasticFrameSkip(SonicDiscretizer(raw_b), stickprob=0.25, seed=7)
    env_a.reset()
    env_b.reset()
    pattern = _sticky_pattern(env_a, raw_a, 2001)
    assert pattern == _sticky_pattern(env_b, raw_b, 2001)
    assert 0.21 < np.mean(pattern) < 0.29
    env_a.reset(seed=3)
    first = _sticky_pattern(env_a, raw_a, 200)
    env_a.reset(seed=3)
    assert _sticky_pattern(env_a, raw_a, 200) == first
    env_a.reset(seed=4)
    assert _sticky_pattern(env_a, raw_a, 200) != first


def test_allow_backtracking_rewards_only_new_progress() -> None:
    raw = ScriptedSonicEnv(rewards=[5, -3, 2, 4, -10, 12])
    env = AllowBacktracking(StochasticFrameSkip(SonicDiscretizer(raw), n=1, stickprob=0.0))
    env.reset()
    assert [env.step(1)[1] for _ in range(6)] == [5, 0, 0, 3, 0, 2]
    env.reset()
    assert env.step(1)[1] == 5


def test_reward_scaler() -> None:
    env = RewardScaler(StochasticFrameSkip(SonicDiscretizer(ScriptedSonicEnv(rewards=[3.0])), n=4), 0.01)
    env.reset()
    assert env.step(0)[1] == pytest.approx(0.12)


def test_warp_frame_is_84x84_gray_inter_area() -> None:
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (224, 320, 3), dtype=np.uint8)
    warped = WarpFrame(ScriptedSonicEnv()).observation(frame)
    expected = cv2.resize(cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), (84, 84), interpolation=cv2.INTER_AREA)
    assert warped.dtype == np.uint8 and warped.shape == (84, 84)
    np.testing.assert_array_equal(warped, expected)
    red = np.zeros((224, 320, 3), np.uint8)
    red[..., 0] = 255
    assert WarpFrame(ScriptedSonicEnv()).observation(red)[0, 0] == 76  # 0.299 * 255, RGB not BGR


def test_frame_stack_starts_with_copies_and_shifts() -> None:
    raw = ScriptedSonicEnv()
    env = FrameStack(WarpFrame(StochasticFrameSkip(SonicDiscretizer(raw), n=4, stickprob=0.0)), 4)
    assert env.observation_space.shape == (4, 84, 84)
    raw.frame = 0
    obs, _ = env.reset()
    assert obs.dtype == np.uint8 and obs.shape == (4, 84, 84)
    assert [int(f[0, 0]) for f in obs] == [0, 0, 0, 0]
    obs, *_ = env.step(0)
    assert [int(f[0, 0]) for f in obs] == [0, 0, 0, 4]
    env.step(0)
    obs, *_ = env.step(0)
    assert [int(f[0, 0]) for f in obs] == [0, 4, 8, 12]
    obs[:] = 99
    assert int(env.step(0)[0][0, 0, 0]) == 4  # returned stacks are copies


def test_time_limit_truncates_at_4500_agent_steps_with_the_episode_info() -> None:
    env = wrap_contest(ScriptedSonicEnv(rewards=[1.0]), LEVEL, seed=0)
    env.reset()
    for _ in range(4499):
        _, _, terminated, truncated, info = env.step(1)
        assert not (terminated or truncated) and "episode" not in info
    _, reward, terminated, truncated, info = env.step(1)
    assert (terminated, truncated, reward) == (False, True, 4.0)
    assert info["episode"] == {"return": 18000.0, "length": 4500}


def test_level_monitor_reports_the_unscaled_return_and_keeps_raw_info() -> None:
    raw = ScriptedSonicEnv(rewards=[5, -3], terminate_at_frame=8)
    env = wrap_contest(raw, LEVEL, seed=0, options=EnvOptions(reward_scale=0.01, frames_per_step=1))
    _, info = env.reset()
    assert info["level"] == LEVEL
    rewards, infos = [], []
    for _ in range(8):
        _, reward, terminated, _, info = env.step(1)
        rewards.append(reward)
        infos.append(info)
    assert terminated
    assert rewards == pytest.approx([0.05, 0, 0.02, 0, 0.02, 0, 0.02, 0])  # backtracking, then scaled
    assert infos[-1]["episode"] == {"return": 8.0, "length": 8}
    assert [i["contest_return"] for i in infos] == [5, 2, 7, 4, 9, 6, 11, 8]  # unscaled, so far
    assert infos[2]["x"] == 3 and infos[2]["lives"] == 3 and infos[2]["level"] == LEVEL


def test_reset_with_a_level_switches_with_load_state() -> None:
    raw = ScriptedSonicEnv(state="Level1")
    env = wrap_contest(raw, LEVEL, seed=0)
    other = Level("ScriptedGame-Genesis-v0", "Level2")
    _, info = env.reset(options={"level": other})
    assert raw.state == "Level2" and info["level"] == other
    assert env.step(0)[4]["level"] == other
    with pytest.raises(LevelError, match="another game needs a new emulator"):
        env.reset(options={"level": Level("OtherGame-Genesis", "Level1")})


def test_level_monitor_seeds_the_first_reset() -> None:
    raw = ScriptedSonicEnv()
    env = LevelMonitor(raw, LEVEL, seed=123)
    env.reset()
    first = raw.np_random.integers(1 << 30)
    raw2 = ScriptedSonicEnv()
    LevelMonitor(raw2, LEVEL, seed=123).reset()
    assert raw2.np_random.integers(1 << 30) == first


def test_the_wrapped_env_passes_gymnasiums_checker() -> None:
    env = wrap_contest(ScriptedSonicEnv(rewards=[1.0, -0.5]), LEVEL, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        check_env(env, skip_render_check=True)
    assert env.observation_space == gym.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    assert env.action_space == gym.spaces.Discrete(7)


def test_stall_limit_truncates_only_after_that_many_steps_without_progress() -> None:
    # Frames pay +1 for 40 frames (10 agent steps), then 0 and -1 (moving back) for 160 frames.
    rewards = [1.0] * 40 + [0.0] * 80 + [-1.0] * 80
    env = wrap_contest(
        ScriptedSonicEnv(rewards=rewards), LEVEL, seed=0, options=EnvOptions(stall_limit_steps=30)
    )
    env.reset()
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(1)
        steps += 1
        if terminated or truncated:
            break
    assert (terminated, truncated) == (False, True)
    assert steps == 10 + 30 and info["episode"]["length"] == 40
    assert info["episode"]["return"] == 40.0 - 40.0  # progress 40, then backed up 40 (10 steps of -4)


def test_stall_limit_resets_with_new_progress_and_is_off_by_default() -> None:
    rewards = [1.0] * 4 + [0.0] * 100  # one step of progress every 26 agent steps
    env = wrap_contest(
        ScriptedSonicEnv(rewards=rewards), LEVEL, seed=0, options=EnvOptions(stall_limit_steps=30)
    )
    env.reset()
    for _ in range(300):
        _, _, terminated, truncated, _ = env.step(1)
        assert not (terminated or truncated)
    with pytest.raises(ConfigError, match="stall_limit_steps"):
        EnvOptions(stall_limit_steps=-1)
    plain = wrap_contest(ScriptedSonicEnv(rewards=[0.0]), LEVEL, seed=0)
    plain.reset()
    assert not any(plain.step(1)[3] for _ in range(1000))
