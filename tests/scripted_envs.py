"""Scripted fake environments that run the Sonic code path without any ROM, for exact checks.

:class:`ScriptedSonicEnv` is a raw env shaped like stable-retro's with scripted rewards and faults;
:class:`ScriptedEnvFactory` puts the full contest stack on it for ``EnvWorkers`` (picklable: the
worker processes import this module from the repository root, which pytest puts on the path).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sonic_rgc.envs import EnvOptions, wrap_contest
from sonic_rgc.envs.airstriker import GENESIS_BUTTONS
from sonic_rgc.levels import Level


class ScriptedSonicEnv(gym.Env):
    """A fake raw env shaped like stable-retro's (Genesis buttons, 224x320x3 RGB, one frame a step).

    Frame ``t`` of an episode (``t`` = 1, 2, ...) pays ``rewards[(t - 1) % len(rewards)]`` and is an
    image filled with ``t % 256``. Every button array received is recorded in ``actions``.
    ``terminate_at_frame`` ends episodes; ``hang_at_frame`` makes that step block (for timeouts);
    ``raise_at_frame`` makes that step raise (for environment faults).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
        game: str = "ScriptedGame-Genesis-v0",
        state: str = "Level1",
        rewards: Sequence[float] = (1.0,),
        terminate_at_frame: int | None = None,
        hang_at_frame: int | None = None,
        raise_at_frame: int | None = None,
    ) -> None:
        self.game = game
        self.state = state
        self.buttons = list(GENESIS_BUTTONS)
        self.rewards = tuple(rewards)
        self.terminate_at_frame = terminate_at_frame
        self.hang_at_frame = hang_at_frame
        self.raise_at_frame = raise_at_frame
        self.action_space = gym.spaces.MultiBinary(len(self.buttons))
        self.observation_space = gym.spaces.Box(0, 255, (224, 320, 3), dtype=np.uint8)
        self.actions: list[np.ndarray] = []
        self.frame = 0

    def load_state(self, state: str) -> None:
        self.state = state

    def _obs(self) -> np.ndarray:
        return np.full((224, 320, 3), self.frame % 256, dtype=np.uint8)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.frame = 0
        return self._obs(), {}

    def step(self, action: Any):
        self.actions.append(np.asarray(action).copy())
        self.frame += 1
        if self.frame == self.hang_at_frame:
            time.sleep(3600)
        if self.frame == self.raise_at_frame:
            raise RuntimeError(f"scripted fault at frame {self.frame}\nsecond line of the message")
        reward = self.rewards[(self.frame - 1) % len(self.rewards)]
        terminated = self.frame == self.terminate_at_frame
        info = {"x": self.frame, "lives": 3, "state": self.state}
        return self._obs(), reward, terminated, False, info


@dataclass(frozen=True)
class ScriptedEnvFactory:
    """``(level, seed) -> env``: the full contest stack on a :class:`ScriptedSonicEnv` (for workers)."""

    rewards: tuple[float, ...] = (1.0,)
    """Per-frame rewards of the scripted env."""
    terminate_at_frame: int | None = None
    """Frame at which the scripted env's episodes end."""
    hang_at_frame: int | None = None
    """Frame at which the scripted env's step blocks."""
    raise_at_frame: int | None = None
    """Frame at which the scripted env's step raises RuntimeError."""
    options: EnvOptions = field(default_factory=EnvOptions)
    """Preprocessing options of the stack."""

    def __call__(self, level: Level, seed: int) -> gym.Env:
        raw = ScriptedSonicEnv(
            level.game,
            level.state,
            self.rewards,
            self.terminate_at_frame,
            self.hang_at_frame,
            self.raise_at_frame,
        )
        return wrap_contest(raw, level, seed, self.options)
