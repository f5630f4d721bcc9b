"""The ale backend on real Atari ROMs (ale-py ships them): the Atari 100k preprocessing, pinned."""

from __future__ import annotations

import dataclasses
import functools

import cv2
import numpy as np
import pytest

from rainbow.agent import RainbowAgent, replay_for
from rainbow.config import get_preset
from sonic_rgc.curricula.base import TaskSpace
from sonic_rgc.curricula.registry import make_curriculum
from sonic_rgc.envs import ATARI_100K, EnvFactory, EnvOptions, action_count, backend_options, make_env
from sonic_rgc.envs.ale import make_ale_env
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.errors import ConfigError, LevelError
from sonic_rgc.levels import Level, ale_flavour, load_split, validate_level
from sonic_rgc.train.learner import RainbowLearner
from sonic_rgc.train.loop import Counters, LoopHooks, TrainingLoop, evaluation_seed

BREAKOUT = Level("ALE/Breakout-v5", "default")
"""Random play loses Breakout's five lives within a few hundred agent steps."""
KUNG_FU = Level("ALE/KungFuMaster-v5", "default")
"""Every enemy is worth 100 points or more: rewards above 1 come quickly."""


def atari100k(**changes) -> EnvOptions:
    return dataclasses.replace(ATARI_100K, **changes)


def random_game(env, seed: int = 0, max_steps: int = 20_000):
    """Play one game with uniformly random actions; the steps' rewards, infos and the last flags."""
    rng = np.random.default_rng(seed)
    env.reset()
    rewards, infos = [], []
    for _ in range(max_steps):
        _, reward, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return rewards, infos, terminated, truncated
    raise AssertionError("the game did not end")


def test_the_ale_backend_plays_the_atari_100k_protocol():
    env = make_env(BREAKOUT, backend="ale", seed=0, options=ATARI_100K)
    obs, _ = env.reset()
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    assert env.action_space.n == 4  # Breakout's minimal action set
    ale = env.unwrapped.ale
    assert ale.getFloat("repeat_action_probability") == 0.0  # sticky actions off
    assert ale.getInt("max_num_frames_per_episode") == 108_000
    assert ATARI_100K.time_limit_steps * ATARI_100K.frames_per_step == 108_000


def test_a_lost_life_is_signalled_and_the_game_goes_on():
    env = make_env(BREAKOUT, backend="ale", seed=1, options=ATARI_100K)
    _, infos, terminated, _ = random_game(env)
    lost = [i for i, info in enumerate(infos) if info.get("life_lost")]
    assert len(lost) == 4  # five lives: four lost mid-game, the fifth ends it
    assert terminated and lost[-1] < len(infos) - 1
    assert not infos[-1].get("life_lost")
    assert infos[-1]["lives"] == 0


def test_rewards_are_clipped_for_learning_but_the_game_score_is_reported():
    env = make_env(KUNG_FU, backend="ale", seed=0, options=ATARI_100K)
    rewards, infos, _, _ = random_game(env)
    assert max(rewards) == 1.0 and min(rewards) >= -1.0
    score = infos[-1]["episode"]["return"]
    assert score >= 100 and score % 100 == 0  # game points, not the clipped sum
    assert score > sum(rewards)
    unclipped = make_env(KUNG_FU, backend="ale", seed=0, options=atari100k(clip_rewards=False))
    raw_rewards, raw_infos, _, _ = random_game(unclipped)
    assert sum(raw_rewards) == raw_infos[-1]["episode"]["return"] == score


def test_resets_take_1_to_30_no_ops_drawn_from_the_seed():
    counts = []
    for seed in range(12):
        env = make_env(BREAKOUT, backend="ale", seed=seed, options=ATARI_100K)
        env.reset()
        counts.append(int(env.unwrapped.ale.getEpisodeFrameNumber()))
    assert all(1 <= n <= 30 for n in counts)
    assert len(set(counts)) > 3
    again = make_env(BREAKOUT, backend="ale", seed=5, options=ATARI_100K)
    again.reset()
    assert again.unwrapped.ale.getEpisodeFrameNumber() == counts[5]
    no_noops = make_env(BREAKOUT, backend="ale", seed=0, options=atari100k(noop_max=0))
    no_noops.reset()
    assert no_noops.unwrapped.ale.getEpisodeFrameNumber() == 0


def test_an_agent_step_is_four_frames_max_pooled_over_the_last_two():
    env = make_env(BREAKOUT, backend="ale", seed=3, options=ATARI_100K)
    env.reset()
    raw = env.unwrapped
    for _ in range(200):  # until an agent step whose last two frames differ (the ball moves)
        state = raw.ale.cloneState()
        screens = []
        for _ in range(4):
            raw.ale.act(raw._action_set[1])
            screens.append(raw.ale.getScreenGrayscale())
        raw.ale.restoreState(state)
        obs, *_ = env.step(1)
        if not np.array_equal(screens[2], screens[3]):
            break
    assert not np.array_equal(screens[2], screens[3])
    pooled = np.maximum(screens[2], screens[3])
    np.testing.assert_array_equal(obs[-1], cv2.resize(pooled, (84, 84), interpolation=cv2.INTER_AREA))
    last_only = cv2.resize(screens[3], (84, 84), interpolation=cv2.INTER_AREA)
    assert not np.array_equal(obs[-1], last_only)


def test_the_frame_cap_truncates_an_episode():
    freeway = Level("ALE/Freeway-v5", "default")
    env = make_env(freeway, backend="ale", seed=0, options=atari100k(time_limit_steps=50))
    env.reset()
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(0)
        steps += 1
        if terminated or truncated:
            break
    # ALE's cap counts every emulated frame, the no-op start's included: 200 frames, not 50 steps
    assert truncated and not terminated
    assert env.unwrapped.ale.getEpisodeFrameNumber() == 200
    assert 50 - 30 // 4 - 1 <= steps < 50 and info["episode"]["length"] == steps


def test_flavours_set_the_mode_and_difficulty_and_switch_within_a_game():
    level = Level("ALE/Freeway-v5", "mode3-difficulty1")
    flavour = ale_flavour(level)
    assert (flavour.rom, flavour.mode, flavour.difficulty) == ("freeway", 3, 1)
    env = make_env(Level("ALE/Freeway-v5", "default"), backend="ale", seed=0, options=ATARI_100K)
    env.reset()
    env.reset(options={"level": level})
    assert env.unwrapped._game_mode == 3 and env.unwrapped._game_difficulty == 1
    assert env.get_wrapper_attr("level") == level


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("ALE/Freewy-v5/default", "unknown Atari game 'ALE/Freewy-v5'.*closest: Freeway-v5"),
        ("ALE/Freeway-v5/mode9", "has no mode 9; its modes are 0, 1, 2, 3, 4, 5, 6, 7"),
        ("ALE/Freeway-v5/difficulty4", "has no difficulty 4; its difficulties are 0, 1"),
        ("ALE/Freeway-v5/fast", "unknown flavour 'fast'.*modes 0, 1, 2, 3, 4, 5, 6, 7, difficulties 0, 1"),
    ],
)
def test_a_bad_game_mode_or_difficulty_is_one_line_naming_the_valid_ones(text, message):
    with pytest.raises(LevelError, match=message) as caught:
        validate_level(Level.parse(text))
    assert "\n" not in str(caught.value)


def test_a_split_file_of_atari_flavours_loads(tmp_path):
    path = tmp_path / "freeway-modes.csv"
    path.write_text("game,state,set\nALE/Freeway,mode0,train\nALE/Freeway-v5,mode1,train\nALE/Freeway,mode2,test\n")
    split = load_split(path)
    assert [str(level) for level in split.train] == ["ALE/Freeway-v5/mode0", "ALE/Freeway-v5/mode1"]
    assert split.games == ("ALE/Freeway-v5",)
    assert action_count("ale", split.games, ATARI_100K) == 3
    assert action_count("ale", ("ALE/Freeway-v5", "ALE/Breakout-v5"), ATARI_100K) == 18
    path.write_text("game,state,set\nALE/Freeway-v5,mode8,train\n")
    with pytest.raises(LevelError, match=r"freeway-modes.csv:2: .*has no mode 8"):
        load_split(path)


def test_options_are_per_backend():
    assert backend_options("ale", EnvOptions()) == ATARI_100K
    assert backend_options("ale", EnvOptions(frame_stack=2)).frame_stack == 2
    assert backend_options("synthetic", EnvOptions()) == EnvOptions()
    with pytest.raises(ConfigError, match=r"--env\.noop-max: ale backend only"):
        backend_options("synthetic", EnvOptions(noop_max=30))
    with pytest.raises(ConfigError, match=r"--env\.difficulty belongs to the Sonic preprocessing"):
        backend_options("ale", EnvOptions(difficulty="short"))
    with pytest.raises(ConfigError, match="play it with backend 'ale'"):
        make_env(BREAKOUT, backend="synthetic")


def test_a_raw_ale_env_switches_flavour_by_reloading_the_rom():
    env = make_ale_env(Level("ALE/Freeway-v5", "mode1"))
    env.reset(seed=0)
    env.load_state("mode2")
    env.reset()
    assert env.unwrapped._game_mode == 2


def test_the_training_loop_ends_the_learners_episode_at_a_lost_life_and_not_the_game():
    config = get_preset("der").replace(replay_capacity=6_000, learning_starts_transitions=100_000)
    agent = RainbowAgent(config, num_actions=4, device="cpu", seed=0)
    replay = replay_for(agent)
    curriculum = make_curriculum("joint", TaskSpace({"level": [BREAKOUT]}), 0, None)
    finished, counters = [], Counters()
    factory = EnvFactory(backend="ale", options=ATARI_100K)
    with EnvWorkers(factory, 1, seed=0) as workers:
        loop = TrainingLoop(
            learner=RainbowLearner(agent, replay),
            curriculum=curriculum,
            workers=workers,
            counters=counters,
            total_steps=4_000,
            charge_eval_steps=False,
            level_of=lambda task: task["level"],
            evaluation_seed=functools.partial(evaluation_seed, 0),
            hooks=LoopHooks(
                on_episode=finished.append,
                on_iteration=lambda steps, metrics: None,
                checkpoint_due=lambda: False,
                save_checkpoint=lambda: None,
            ),
        )
        loop.run_to_budget()
    games = [f for f in finished if f.episode.is_train]
    assert len(games) >= 3
    assert replay.writes < replay.capacity  # nothing overwritten: every terminal is there
    terminals = int(replay.slots["terminated"].sum())
    # every game has 5 lives: 4 terminals at lost lives and 1 at the game's end, for each finished game
    assert terminals >= 5 * len(games)
    assert all(f.length_steps > 100 for f in games)  # a game is longer than one life's episode
    assert all(f.contest_return == int(f.contest_return) for f in games)
