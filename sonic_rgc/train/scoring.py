"""A finished training episode's learning potential, for curricula that rank levels by it (PLR).

The curriculum package never sees a network, so the trainer measures the score a curriculum names in
``Curriculum.episode_score``: the mean, over the episode's transitions, of the update's own error
under the current networks (``RainbowAgent.transition_errors``: the KL of the projected n-step target
against the prediction, or the absolute TD error of the expected Q). The episode is written into a
scratch replay built from the learner's own config (``ReplayBuffer.from_config``), so its n-step
returns and bootstraps are exactly the ones the learner would sample, truncation rules and reward
scale included.
"""

from __future__ import annotations

from rainbow.agent import RainbowAgent
from rainbow.replay import ReplayBuffer
from sonic_rgc.train.staging import StagedEpisode


def episode_score(agent: RainbowAgent, episode: StagedEpisode, kind: str) -> float:
    """The mean ``kind`` error ("kl" or "td_abs") of the episode's transitions, no gradient."""
    stack = agent.obs_shape[0]
    floor = ReplayBuffer.min_capacity(stack, agent.config.n_step)
    capacity = max(len(episode) + (stack + 1) * episode.learner_episodes, floor)
    scratch = ReplayBuffer.from_config(agent.config, agent.obs_shape, capacity=capacity, prioritized=False)
    episode.write_to(scratch)
    errors = agent.transition_errors(scratch.transitions(scratch.sampleable_indices()), kind)
    return float(errors.mean()) if errors.size else 0.0
