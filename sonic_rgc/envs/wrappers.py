"""The Retro Contest's preprocessing, on the Gymnasium API, named as in the contest baselines.

The raw env (stable-retro or the synthetic platformer) emulates one frame per step, takes a
MultiBinary(12) Genesis button array and returns 224x320x3 RGB frames with the contest reward.
``sonic_rgc.envs.make_env`` stacks these wrappers in this order (bottom up):
``SonicDiscretizer -> StochasticFrameSkip -> TimeLimit -> [StallLimit] -> LevelMonitor ->
AllowBacktracking -> RewardScaler -> WarpFrame -> FrameStack`` (StallLimit only when enabled).
``LevelMonitor`` sits under the reward wrappers so that the return it reports is the unscaled
contest return; its ``info`` keys travel up unchanged.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import cv2
import gymnasium as gym
import numpy as np

from sonic_rgc.errors import LevelError
from sonic_rgc.levels import Level

SONIC_ACTIONS: tuple[tuple[str, ...], ...] = (
    ("LEFT",),
    ("RIGHT",),
    ("LEFT", "DOWN"),
    ("RIGHT", "DOWN"),
    ("DOWN",),
    ("DOWN", "B"),
    ("B",),
)
"""The contest's 7 button combinations (no no-op), in the baselines' order."""

NUM_ACTIONS = len(SONIC_ACTIONS)
"""Size of the discrete action space every Sonic env of this harness has (SonicDiscretizer's)."""


class SonicDiscretizer(gym.ActionWrapper):
    """Discrete(7) actions mapped to the raw env's button arrays (built from its ``buttons`` list)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        buttons = list(env.get_wrapper_attr("buttons"))
        missing = sorted({b for combo in SONIC_ACTIONS for b in combo} - set(buttons))
        if missing:
            raise LevelError(f"the game's controller has no {', '.join(missing)} button; buttons: {buttons}")
        self._button_arrays = []
        for combo in SONIC_ACTIONS:
            array = np.zeros(len(buttons), dtype=np.int8)
            for button in combo:
                array[buttons.index(button)] = 1
            self._button_arrays.append(array)
        self.action_space = gym.spaces.Discrete(NUM_ACTIONS)

    def action(self, action: int) -> np.ndarray:
        return self._button_arrays[int(action)].copy()

    @property
    def can_step_blind(self) -> bool:
        """Whether the raw env below offers blind frames (see :class:`StochasticFrameSkip`)."""
        return bool(getattr(self.env, "can_step_blind", False))

    def step_blind(self, action: int) -> tuple[float, bool, bool]:
        """The raw env's ``step_blind`` with the action mapped to its button array."""
        return self.env.step_blind(self._button_arrays[int(action)])

    def observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The raw env's observation and ``info`` of its last blind frame."""
        return self.env.observe()


class StochasticFrameSkip(gym.Wrapper):
    """Each agent step emulates ``n`` frames, sums their rewards and returns the last frame.

    Sticky actions: on the first of the ``n`` frames, with probability ``stickprob`` the previous
    agent action is held for that frame; from the second frame on the new action applies. The first
    action after reset applies at once. Stops early when the episode ends. The stickiness RNG is
    seeded by the constructor and re-seeded by ``reset(seed=...)``.

    Blind frames: when the env below offers them (``can_step_blind``, ``step_blind`` and
    ``observe``; the stable-retro backend does), each frame is emulated without fetching its screen
    and ``info``, and only the frame the agent sees (the last, or the one that ends the episode) is
    observed. Observations, rewards, ``info`` and done flags are the same as with ``blind_frames=False``,
    which steps every frame through ``step`` (the reference the bit-identity test compares against).
    """

    def __init__(
        self,
        env: gym.Env,
        n: int = 4,
        stickprob: float = 0.25,
        seed: int | None = None,
        *,
        blind_frames: bool = True,
    ) -> None:
        super().__init__(env)
        self.n = n
        self.stickprob = stickprob
        self.blind_frames = blind_frames
        self._rng = np.random.default_rng(seed)
        self._current_action: Any = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._current_action = None
        return self.env.reset(seed=seed, options=options)

    def _frame_action(self, frame: int, action: Any) -> Any:
        held = frame == 0 and self._current_action is not None and self._rng.random() < self.stickprob
        if not held:
            self._current_action = action
        return self._current_action

    def step(self, action: Any):
        if self.blind_frames and getattr(self.env, "can_step_blind", False):
            return self._step_blind(action)
        total_reward = 0.0
        terminated = truncated = False
        for frame in range(self.n):
            obs, reward, terminated, truncated, info = self.env.step(self._frame_action(frame, action))
            total_reward += float(reward)
            if terminated or truncated:
                break
        return obs, total_reward, terminated, truncated, info

    def _step_blind(self, action: Any):
        total_reward = 0.0
        terminated = truncated = False
        for frame in range(self.n):
            reward, terminated, truncated = self.env.step_blind(self._frame_action(frame, action))
            total_reward += float(reward)
            if terminated or truncated:
                break
        obs, info = self.env.observe()
        return obs, total_reward, terminated, truncated, info


class StallLimit(gym.Wrapper):
    """Truncate an episode after ``limit_steps`` agent steps without a new best contest return.

    Not part of the contest (which only truncates at 4,500 steps): an aid for small budgets, where an
    agent stuck at a wall would otherwise fill the replay (and its evaluation) with thousands of
    identical steps. Moving back to gain a run-up does not reset the count, so keep the limit well
    above the few dozen steps such a manoeuvre takes.
    """

    def __init__(self, env: gym.Env, limit_steps: int) -> None:
        super().__init__(env)
        if limit_steps < 1:
            raise ValueError(f"limit_steps must be >= 1, got {limit_steps}")
        self.limit_steps = limit_steps
        self._return = 0.0
        self._best = 0.0
        self._idle_steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._return = self._best = 0.0
        self._idle_steps = 0
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        if self._return > self._best:
            self._best = self._return
            self._idle_steps = 0
        else:
            self._idle_steps += 1
        stalled = self._idle_steps >= self.limit_steps
        return obs, reward, terminated, truncated or (stalled and not terminated), info


class LevelMonitor(gym.Wrapper):
    """Adds ``info["level"]``, switches level on ``reset(options={"level": ...})``, reports episodes.

    Every step's ``info["contest_return"]`` is the unscaled contest return so far; at the end of an
    episode (terminated or truncated) ``info["episode"]`` holds that ``return`` and the ``length`` in
    agent steps. Switching uses the raw env's ``load_state`` (same
    emulator); a level of another game needs a new env and raises LevelError. The first reset
    without a seed of its own uses ``seed``, so one seed drives the whole stack and the raw env.
    """

    def __init__(self, env: gym.Env, level: Level, seed: int | None = None) -> None:
        super().__init__(env)
        self.level = level
        self._first_seed = seed
        self._return = 0.0
        self._length = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        level = options.pop("level", None)
        if level is not None:
            self._switch(level if isinstance(level, Level) else Level.parse(str(level)))
        seed = self._first_seed if seed is None else seed
        self._first_seed = None
        self._return = 0.0
        self._length = 0
        obs, info = self.env.reset(seed=seed, options=options or None)
        return obs, {**info, "level": self.level}

    def _switch(self, level: Level) -> None:
        if level.game != self.level.game:
            raise LevelError(
                f"cannot switch from {self.level} to {level}: another game needs a new emulator "
                f"(build a new env with make_env)"
            )
        if level != self.level:
            self.env.get_wrapper_attr("load_state")(level.state)
            self.level = level

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._length += 1
        info = {**info, "level": self.level, "contest_return": self._return}
        if terminated or truncated:
            info["episode"] = {"return": self._return, "length": self._length}
        return obs, reward, terminated, truncated, info


class AllowBacktracking(gym.Wrapper):
    """Rewards only new progress: the agent can move back to explore without losing reward."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._cur_x = 0.0
        self._max_x = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._cur_x = 0.0
        self._max_x = 0.0
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._cur_x += float(reward)
        new_reward = max(0.0, self._cur_x - self._max_x)
        self._max_x = max(self._max_x, self._cur_x)
        return obs, new_reward, terminated, truncated, info


class RewardScaler(gym.RewardWrapper):
    """Multiplies rewards by ``scale`` (0.01 in the contest's PPO baseline)."""

    def __init__(self, env: gym.Env, scale: float = 0.01) -> None:
        super().__init__(env)
        self.scale = scale

    def reward(self, reward: SupportsFloat) -> float:
        return float(reward) * self.scale


class WarpFrame(gym.ObservationWrapper):
    """RGB frame -> 84x84 grayscale uint8 (``cv2.INTER_AREA``), as in the contest baselines."""

    SIZE = 84

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(0, 255, (self.SIZE, self.SIZE), dtype=np.uint8)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        gray = cv2.cvtColor(observation, cv2.COLOR_RGB2GRAY)
        return cv2.resize(gray, (self.SIZE, self.SIZE), interpolation=cv2.INTER_AREA)


class FrameStack(gym.Wrapper):
    """Stacks the last ``k`` frames on a leading axis; at reset, ``k`` copies of the first frame."""

    def __init__(self, env: gym.Env, k: int = 4) -> None:
        super().__init__(env)
        space = env.observation_space
        assert isinstance(space, gym.spaces.Box)
        self.k = k
        self._frames = np.zeros((k, *space.shape), dtype=space.dtype)
        self.observation_space = gym.spaces.Box(0, 255, self._frames.shape, dtype=space.dtype)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._frames[:] = obs
        return self._frames.copy(), info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._frames[:-1] = self._frames[1:]
        self._frames[-1] = obs
        return self._frames.copy(), reward, terminated, truncated, info
