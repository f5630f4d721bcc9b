"""The controls track's learner, as the round runner (:mod:`sonic_rgc.train.loop`) sees it.

A DDPG agent, the flat transition replay the loop owns for it, and the equal-learning rule's clock
(:class:`rainbow.schedule.UpdateSchedule`, the Rainbow agent's own rule; DDPG's targets are soft, so
there are no target copies). A transition is ``(obs, action, reward, next_obs, terminated)``: a
write-through episode's handle remembers the last observation, and a staged episode keeps whole
transitions, laid out as replay rows when committed or scored.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rainbow.schedule import UpdateSchedule
from sonic_rgc.controls.ddpg import DDPGAgent, Replay
from sonic_rgc.errors import ConfigError

Transition = tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]


@dataclass
class OpenEpisode:
    """A write-through episode: the observation its next transition starts from."""

    obs: np.ndarray


@dataclass
class StagedTransitions:
    """A training episode's transitions, in the order played, outside the replay."""

    obs: np.ndarray
    transitions: list[Transition] = field(default_factory=list)

    def add(self, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool,
            truncated: bool) -> None:  # fmt: skip
        self.transitions.append((self.obs, action, float(reward), next_obs, bool(terminated)))
        self.obs = next_obs

    def restart(self, first_obs: np.ndarray) -> None:
        """The controls tasks have no lives: an episode ends only with its game."""
        self.obs = first_obs

    def __len__(self) -> int:
        return len(self.transitions)


class DDPGLearner:
    """:class:`~sonic_rgc.train.loop.Learner` for a :class:`DDPGAgent`, its replay and its schedule.

    One exploring environment at a time: the OU noise is one process, restarted at every training
    episode."""

    def __init__(self, agent: DDPGAgent, replay: Replay, schedule: UpdateSchedule) -> None:
        self.agent = agent
        self.replay = replay
        self.schedule = schedule

    @property
    def learning_started(self) -> bool:
        return self.schedule.learning_started

    def act(self, obs: np.ndarray) -> list[np.ndarray]:
        if len(obs) != 1:
            raise ConfigError(f"the DDPG learner explores in one environment at a time, got {len(obs)}")
        return [self.agent.act(obs[0], explore=True)]

    def act_evaluation(self, obs: np.ndarray, noise: Any) -> np.ndarray:
        """The actor's action, without noise (DDPG evaluates greedily; ``noise`` is always None)."""
        return self.agent.act(obs[0], explore=False)

    def evaluation_noise(self, seed: int) -> Any:
        raise ConfigError("the DDPG learner evaluates greedily; it has no evaluation noise")

    def training_episode_started(self) -> None:
        self.agent.reset_noise()

    def learn(self, train_steps: int) -> list[dict[str, float]]:
        due = self.schedule.advance(train_steps, self.replay.size)
        return [self.agent.update(self.replay) for _ in range(due.updates)]

    def start_episode(self, obs: np.ndarray) -> OpenEpisode:
        return OpenEpisode(obs)

    def add(self, handle: OpenEpisode, action: np.ndarray, reward: float, next_obs: np.ndarray,
            terminated: bool, truncated: bool) -> None:  # fmt: skip
        self.replay.add(handle.obs, action, float(reward), next_obs, bool(terminated))
        handle.obs = next_obs

    def discard(self, handle: OpenEpisode) -> None:
        """Nothing to undo: every transition written is whole."""

    def stage(self, obs: np.ndarray) -> StagedTransitions:
        return StagedTransitions(obs)

    def commit(self, staged: StagedTransitions) -> int:
        self.replay.add_rows(self.replay.rows_of(staged.transitions))
        return len(staged)

    def score(self, tape: StagedTransitions, kind: str) -> float:
        """PLR's ``"td_abs"``: the mean absolute one-step TD error of the episode's transitions."""
        if kind != "td_abs":
            raise ConfigError(f"the DDPG learner scores episodes by 'td_abs' only, not {kind!r}")
        return float(self.agent.td_errors(self.replay.rows_of(tape.transitions)).mean())
