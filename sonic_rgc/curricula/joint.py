"""Joint sampling: every training episode on a task drawn uniformly from the training set.

The contest's "joint" baseline and the paper's Figure 2 reference (Joint = 1.0). Choices never
depend on outcomes, so rounds may be prefetched (``sequential = False``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sonic_rgc.curricula.base import Curriculum, Round, RoundOutcome
from sonic_rgc.errors import check_positive_int


@dataclass(frozen=True)
class JointOptions:
    """Options of Joint sampling."""

    episodes_per_round: int = 1
    """Training episodes per round, each on its own uniformly drawn task (>= 1). Only the grouping
    changes with it, not the distribution: one episode per round lets workers take rounds freely."""

    def __post_init__(self) -> None:
        check_positive_int("episodes_per_round", self.episodes_per_round)


class JointSampling(Curriculum):
    """Each training episode on a task drawn uniformly (every variable's value independently)."""

    name = "joint"
    sequential = False
    options_type = JointOptions

    def probabilities(self) -> dict[str, np.ndarray]:
        """Uniform over each variable's values."""
        return self.task_space.uniform_probabilities()

    def _make_round(self, round_id: int, progress: float) -> Round:
        tasks = tuple(self.task_space.uniform_task(self._rng) for _ in range(self.options.episodes_per_round))
        return Round(round_id=round_id, train_tasks=tasks, kind="uniform")

    def _learn(self, outcome: RoundOutcome) -> None:
        """Joint sampling ignores outcomes (the base class counts steps and episodes)."""
