"""The controls track's environments, as the round runner (:mod:`sonic_rgc.train.loop`) steps them.

The controls tasks are small numpy simulations, so they run in the trainer's process (no worker
restarts, nothing to overlap with learning). Every episode starts from a seed: an evaluation episode
from the one the round runner gives (paired pre- and post-evaluations share it), a training episode
from the run's seed and its number among the run's training episodes, so a resumed run plays the
same episodes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sonic_rgc.controls.envs import TaskEnv
from sonic_rgc.envs.vector import StepResult
from sonic_rgc.seeding import derive_seed

TRAIN_STREAM = "controls-train"
"""The seed stream of training episodes (see :func:`training_seed`)."""


def training_seed(seed: int, episode: int) -> int:
    """The env seed of a run's ``episode``-th training episode."""
    return derive_seed(seed, TRAIN_STREAM, episode)


class InProcessEnvs:
    """:class:`~sonic_rgc.train.loop.Envs` over task environments in this process.

    ``reset`` takes the task's values (``{name: value}``) per environment; an environment without an
    evaluation seed starts the next training episode, ``first_train_episode`` counting from where a
    resumed run left off."""

    restarts = 0

    def __init__(self, envs: list[TaskEnv], seed: int, first_train_episode: int = 0) -> None:
        self.envs = envs
        self.num_envs = len(envs)
        self.seed = seed
        self.train_episodes = first_train_episode
        """Training episodes started so far (the next one's seed index)."""
        self._returns = [0.0] * self.num_envs
        self._lengths = [0] * self.num_envs
        self._actions: dict[int, Any] = {}

    def reset(
        self, assignments: Mapping[int, dict[str, Any]], seeds: Mapping[int, int]
    ) -> dict[int, np.ndarray]:
        first: dict[int, np.ndarray] = {}
        for index in sorted(assignments):
            seed = seeds.get(index)
            if seed is None:
                seed = training_seed(self.seed, self.train_episodes)
                self.train_episodes += 1
            first[index], _ = self.envs[index].reset(seed=seed, options=dict(assignments[index]))
            self._returns[index], self._lengths[index] = 0.0, 0
        return first

    def step_async(self, actions: Mapping[int, Any]) -> None:
        self._actions = dict(actions)

    def step_wait(self) -> dict[int, StepResult]:
        results: dict[int, StepResult] = {}
        for index, action in sorted(self._actions.items()):
            obs, reward, terminated, truncated, info = self.envs[index].step(action)
            self._returns[index] += float(reward)
            self._lengths[index] += 1
            info = dict(info)
            if terminated or truncated:
                info["episode"] = {"return": self._returns[index], "length": self._lengths[index]}
            results[index] = StepResult(obs, float(reward), bool(terminated), bool(truncated), info)
        self._actions = {}
        return results
