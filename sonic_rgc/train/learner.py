"""The Sonic and Atari tracks' learner, as the round runner (:mod:`sonic_rgc.train.loop`) sees it.

A Rainbow agent and the n-step, frame-stacked replay the loop owns for it: transitions write through
to the replay by episode handle, staged episodes wait in :class:`~sonic_rgc.train.staging.StagedEpisode`
(only the newest frame of each observation, as the replay stores it), and an episode's score is
measured through the replay's own n-step code (:mod:`sonic_rgc.train.scoring`).
"""

from __future__ import annotations

import numpy as np
import torch

from rainbow.agent import RainbowAgent
from rainbow.replay import ReplayBuffer
from sonic_rgc.train.scoring import episode_score
from sonic_rgc.train.staging import StagedEpisode


class RainbowLearner:
    """:class:`~sonic_rgc.train.loop.Learner` for a :class:`RainbowAgent` and its replay."""

    def __init__(self, agent: RainbowAgent, replay: ReplayBuffer) -> None:
        self.agent = agent
        self.replay = replay

    @property
    def learning_started(self) -> bool:
        return self.agent.learning_started

    def act(self, obs: np.ndarray) -> list[int]:
        return [int(a) for a in self.agent.act(obs)]

    def act_evaluation(self, obs: np.ndarray, noise: torch.Generator | None) -> int:
        if noise is None:
            return int(self.agent.act(obs, greedy=True)[0])
        return int(self.agent.act_noisy(obs, noise)[0])

    def evaluation_noise(self, seed: int) -> torch.Generator:
        return self.agent.noise_stream(seed)

    def training_episode_started(self) -> None:
        """Nothing: noisy nets draw their noise per action, not per episode."""

    def learn(self, train_steps: int) -> list[dict[str, float]]:
        return self.agent.learn_on_schedule(self.replay, train_steps)

    def start_episode(self, obs: np.ndarray) -> int:
        return self.replay.start_episode(obs)

    def add(self, handle: int, action: int, reward: float, next_obs: np.ndarray, terminated: bool,
            truncated: bool) -> None:  # fmt: skip
        self.replay.add(handle, action, reward, next_obs, terminated, truncated)

    def discard(self, handle: int) -> None:
        self.replay.discard(handle)

    def stage(self, obs: np.ndarray) -> StagedEpisode:
        return StagedEpisode(obs)

    def commit(self, staged: StagedEpisode) -> int:
        return staged.write_to(self.replay)

    def score(self, tape: StagedEpisode, kind: str) -> float:
        return episode_score(self.agent, tape, kind)

