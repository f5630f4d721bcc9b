"""EPOpt-eps (Rajeswaran et al. 2017) for an off-policy learner.

Rollouts come in batches of N episodes on uniformly drawn tasks (one batch is one round). During the
warm-up (the first ``warmup_fraction`` of the training budget) every episode enters the replay;
afterwards, in adversarial rounds, only the worst ``epsilon`` fraction of each batch by return
does (ceil(epsilon * N) episodes, at least one). The paper: adversarial from half of training,
epsilon = 0.2, N = 20.

The round kind (``warmup`` or ``adversarial``) is decided when a round is created, from the
``progress`` given to ``next_round``, and travels in ``Round.kind``, so ``select`` needs nothing but
the round and its returns. Ties between equal returns are broken by a generator seeded with (seed,
round_id): the same round always keeps the same episodes, whatever order the trainer selects
prefetched rounds in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sonic_rgc.curricula.base import Curriculum, Round, RoundOutcome
from sonic_rgc.errors import check_fraction, check_positive_int
from sonic_rgc.seeding import derived_rng

WARMUP = "warmup"
ADVERSARIAL = "adversarial"

_TIE_STREAM = 0x45504F
"""Entropy word that separates the tie-breaking generators from the sampling generator."""


@dataclass(frozen=True)
class EPOptOptions:
    """Options of EPOpt-eps."""

    epsilon: float = 0.2
    """EPOpt's eps: the fraction of each batch, the lowest returns, that enters the replay once the
    adversarial rounds have begun, in (0, 1]; 1 keeps everything (Joint in batches)."""
    batch_episodes: int = 20
    """N: training episodes per batch (one batch is one round), each on a uniformly drawn task (>= 1)."""
    warmup_fraction: float = 0.5
    """Fraction of the training budget, in [0, 1], during which every episode enters the replay; a
    round created at progress >= this value is adversarial (0: adversarial from the start)."""

    def __post_init__(self) -> None:
        check_fraction("epsilon", self.epsilon)
        check_positive_int("batch_episodes", self.batch_episodes)
        check_fraction("warmup_fraction", self.warmup_fraction, allow_zero=True)


def kept_episodes(epsilon: float, batch_episodes: int) -> int:
    """How many episodes of an adversarial batch enter the replay: ceil(epsilon * N), at least 1.

    The product is rounded to 9 decimals first, so that e.g. 0.1 * 30 = 3.0000000000000004 keeps 3.
    """
    return max(1, math.ceil(round(epsilon * batch_episodes, 9)))


class EPOpt(Curriculum):
    """EPOpt-eps: uniform batches; after the warm-up only the worst eps fraction is learned from."""

    name = "epopt"
    sequential = False
    options_type = EPOptOptions

    def filters(self, round: Round) -> bool:
        """Only adversarial batches are filtered; warm-up batches write through like Joint's."""
        return round.kind == ADVERSARIAL

    def probabilities(self) -> dict[str, np.ndarray]:
        """Uniform over each variable's values (EPOpt filters episodes, it does not steer sampling)."""
        return self.task_space.uniform_probabilities()

    def select(self, round: Round, train_returns: Sequence[float]) -> list[bool]:
        """All episodes in a warm-up round; the ceil(eps * N) lowest returns in an adversarial one."""
        self._check_returns(round, train_returns)
        n = len(round.train_tasks)
        if round.kind != ADVERSARIAL:
            return [True] * n
        tie_rng = derived_rng(self.seed, _TIE_STREAM, round.round_id)
        tie_break = tie_rng.permutation(n)
        order = np.lexsort((tie_break, np.asarray(train_returns, dtype=np.float64)))
        keep = np.zeros(n, dtype=bool)
        keep[order[: kept_episodes(self.options.epsilon, n)]] = True
        return keep.tolist()

    def metrics(self) -> dict[str, float]:
        """The base counters and how many episodes an adversarial batch keeps."""
        opts = self.options
        return {
            **super().metrics(),
            "kept_per_adversarial_batch": float(kept_episodes(opts.epsilon, opts.batch_episodes)),
        }

    def _make_round(self, round_id: int, progress: float) -> Round:
        tasks = tuple(self.task_space.uniform_task(self._rng) for _ in range(self.options.batch_episodes))
        kind = WARMUP if progress < self.options.warmup_fraction else ADVERSARIAL
        return Round(round_id=round_id, train_tasks=tasks, kind=kind)

    def _learn(self, outcome: RoundOutcome) -> None:
        """EPOpt's choices ignore outcomes (the filtering happens in :meth:`select`)."""
