"""Training episodes kept aside until a curriculum decides whether the agent learns from them.

EPOpt's adversarial batches keep only their worst episodes, and which ones are worst is known only
once every episode of the batch has ended. Until then each episode's transitions wait here, outside
the replay (which knows nothing of curricula), and are then written in order or dropped whole.
Only the newest frame of each next observation is kept, as the replay stores it. A lost life (the
ALE backend) cuts the learner's episode while the game goes on: :meth:`StagedEpisode.restart` opens
the next learner's episode inside the same staged game, written as its own replay episode.
"""

from __future__ import annotations

import numpy as np

from rainbow.replay import ReplayBuffer


class StagedEpisode:
    """One training episode's first observation and steps, in the order they were played."""

    def __init__(self, first_obs: np.ndarray) -> None:
        self.first_obs = np.array(first_obs, copy=True)
        self._steps: list[tuple[int, float, np.ndarray, bool, bool]] = []
        self._restarts: list[tuple[int, np.ndarray]] = []
        """(steps kept before it, first observation) of each learner's episode after the first."""

    def restart(self, first_obs: np.ndarray) -> None:
        """The last kept step ended the learner's episode (a terminal) but not the game: the next
        steps belong to a new learner's episode starting at ``first_obs``."""
        self._restarts.append((len(self._steps), np.array(first_obs, copy=True)))

    @property
    def learner_episodes(self) -> int:
        """Learner's episodes kept (1 + the restarts)."""
        return 1 + len(self._restarts)

    def add(
        self, action: int, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool
    ) -> None:
        """Keep one transition (only ``next_obs``'s newest frame, copied)."""
        frame = np.array(next_obs[-1], copy=True)
        self._steps.append((int(action), float(reward), frame, bool(terminated), bool(truncated)))

    def __len__(self) -> int:
        """Transitions kept."""
        return len(self._steps)

    @property
    def ended(self) -> bool:
        """Whether the last kept step ended the episode."""
        return bool(self._steps) and (self._steps[-1][3] or self._steps[-1][4])

    def write_to(self, replay: ReplayBuffer) -> int:
        """Write the episode into ``replay`` as if it had been played into it; returns the transitions
        written. An episode that never ended is closed (its last n-step windows stay incomplete)."""
        starts = dict(self._restarts)
        handle = replay.start_episode(self.first_obs)
        for index, step in enumerate(self._steps):
            if index in starts:
                handle = replay.start_episode(starts[index])
            replay.add_frame(handle, *step)
        if not self.ended:
            replay.discard(handle)
        return len(self._steps)
