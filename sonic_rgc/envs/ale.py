"""The ALE backend: real Atari 2600 ROMs (shipped by ale-py) under the Atari 100k benchmark's protocol.

The preprocessing is Machado et al. (2018) as Data-efficient Rainbow, SPR and Dopamine's
``atari_100k`` use it, and is chosen for this backend only (the Sonic backends keep the contest's):

- up to 30 no-op actions at reset, frame skip 4 with the maximum over the last two frames, 84x84
  grayscale (``cv2.INTER_AREA``): gymnasium's ``AtariPreprocessing``, which does exactly this;
- sticky actions off (``repeat_action_probability`` 0) and at most 108k frames per episode: ALE's
  own settings (``max_num_frames_per_episode`` counts the no-op frames too, as Dopamine's cap does);
- 4 stacked frames (the harness's ``FrameStack``);
- rewards clipped to [-1, 1] for learning (:class:`ClipReward`), while ``LevelMonitor`` below it
  reports the game's own score;
- a lost life ends the *learner's* episode but not the game (:class:`LifeLossSignal` marks the step
  with ``info["life_lost"]``, and the trainer cuts the replay episode there with a terminal). This is
  where ``AtariPreprocessing`` is not used as it stands: its ``terminal_on_life_loss`` ends the env's
  episode, and the next ``reset`` then restarts the whole game, so no episode would ever be played to
  its end; evaluation plays whole games and ignores the signal.

A level is a game and a flavour (``sonic_rgc.levels.ale_flavour``); switching flavour within a game
reloads the ROM in the same process with the new mode and difficulty. Never imports torch.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sonic_rgc.levels import Level, ale_flavour, ale_game_settings, validate_level

FULL_ACTION_COUNT = 18
"""Actions of the Atari 2600's full action set (a split over several games plays with all 18)."""


def ale_action_count(games: tuple[str, ...], full_action_space: bool) -> int:
    """Actions of the agent on ``games``: the game's minimal set, or all 18."""
    if full_action_space or len(set(games)) != 1:
        return FULL_ACTION_COUNT
    return ale_game_settings(games[0])[3]


class AleLevelEnv(gym.Wrapper):
    """ale-py's ``AtariEnv`` (one frame per step) with ``load_state(flavour)``: switch mode and
    difficulty of the same game for the next ``reset``."""

    def __init__(self, env: gym.Env, level: Level) -> None:
        super().__init__(env)
        self.game = level.game

    def load_state(self, state: str) -> None:
        flavour = ale_flavour(Level(self.game, state))
        raw = self.env.unwrapped
        raw._game_mode, raw._game_difficulty = flavour.mode, flavour.difficulty
        # a fresh ALE seed drawn from the env's own generator, so one seed still drives the stack
        raw.ale.setInt("random_seed", np.int32(raw.np_random.integers(2**31 - 1)))
        raw.load_game()


def make_ale_env(
    level: Level,
    *,
    sticky_prob: float = 0.0,
    max_frames: int = 108_000,
    full_action_space: bool = False,
) -> AleLevelEnv:
    """The raw ALE env of ``level``: one emulated frame per step, the game's score as reward."""
    import ale_py
    from ale_py import ALEInterface, LoggerMode

    validate_level(level)
    flavour = ale_flavour(level)
    ALEInterface.setLoggerMode(LoggerMode.Error)
    env = ale_py.AtariEnv(
        game=flavour.rom,
        mode=flavour.mode,
        difficulty=flavour.difficulty,
        obs_type="grayscale",
        frameskip=1,
        repeat_action_probability=sticky_prob,
        full_action_space=full_action_space,
        max_num_frames_per_episode=max_frames,
    )
    return AleLevelEnv(env, level)


class LifeLossSignal(gym.Wrapper):
    """Marks the agent step on which a life was lost, the game going on, with ``info["life_lost"]``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._lives = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._lives = int(self.env.unwrapped.ale.lives())
        return obs, info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        lives = int(self.env.unwrapped.ale.lives())
        if lives < self._lives and not (terminated or truncated):
            info = {**info, "life_lost": True}
        self._lives = lives
        return obs, reward, terminated, truncated, info


class ClipReward(gym.RewardWrapper):
    """Rewards clipped to [-1, 1] (what the learner sees; the game's score is reported below it)."""

    def reward(self, reward: SupportsFloat) -> float:
        return float(np.clip(float(reward), -1.0, 1.0))


BASELINE_POLICIES = ("random", "constant")
"""Scripted baselines a trained agent is compared with: uniformly random actions, or one action
every step (Freeway's always-UP, action 1, scores about 21 without learning anything)."""


def play_baseline(
    level: Level, policy: str, *, episodes: int, seed: int, action: int = 0
) -> list[float]:
    """The game scores of ``episodes`` whole games of ``level`` played by a scripted ``policy`` under
    the Atari 100k protocol (the same env a trained agent is evaluated on)."""
    from sonic_rgc.envs import ATARI_100K, make_env
    from sonic_rgc.errors import check_choice, check_positive_int

    check_choice("--policy", policy, BASELINE_POLICIES)
    check_positive_int("--episodes", episodes)
    env = make_env(level, backend="ale", seed=seed, options=ATARI_100K)
    rng = np.random.default_rng(seed)
    scores = []
    for _ in range(episodes):
        env.reset()
        while True:
            chosen = int(rng.integers(env.action_space.n)) if policy == "random" else action
            _, _, terminated, truncated, info = env.step(chosen)
            if terminated or truncated:
                scores.append(float(info["episode"]["return"]))
                break
    env.close()
    return scores
