"""Curricula that choose one task per training episode from what the last episodes taught (PLR, TSCL).

Prioritized Level Replay and the Teacher-Student curriculum pick the next level from the outcome of
the episodes played so far (a level's score or learning-progress estimate changes only when an
episode on it ends), so a round is one training episode and the curriculum is ``sequential``: the
trainer observes round t before it asks for round t + 1. Neither algorithm groups episodes, so there
is no ``episodes_per_round`` option. The cost: a sequential curriculum has one round in flight, so the
trainer plays one episode at a time whatever ``--num-envs`` is (the updates per agent step, and so
the learning for a step budget, are the same as for the other curricula; the wall-clock time is not).

Every task of the space is one arm (flat order of :meth:`TaskSpace.choice_at`); for Sonic's one
variable, the arms are the training levels. :meth:`probabilities` reports each variable's marginal
of the next episode's distribution. A round issued but not yet observed is kept in the state, so a
checkpoint taken in between restores it (:meth:`pending_round`).
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any, ClassVar

import numpy as np

from sonic_rgc.curricula.base import Curriculum, Round, RoundOutcome, TaskSpace
from sonic_rgc.errors import CheckpointError


class EpisodeCurriculum(Curriculum):
    """Base of the one-episode-per-round curricula: the pending round, arms, marginals, state.

    Subclasses implement :meth:`_arm_probabilities` (the next episode's distribution over all
    tasks), :meth:`_choose` (draw the next arm with ``self._rng`` and its round phase),
    :meth:`_learn_episode`, and :meth:`_arm_state` / :meth:`_load_arm_state`.
    """

    sequential: ClassVar[bool] = True

    def __init__(self, task_space: TaskSpace, seed: int, options: Any = None):
        super().__init__(task_space, seed, options)
        self.num_arms = self.task_space.num_tasks
        self._pending: tuple[int, int, str] | None = None
        """(round_id, arm, phase) of the round issued and not yet observed."""

    def probabilities(self) -> dict[str, np.ndarray]:
        """Each variable's marginal of the distribution the next training episode is drawn from."""
        return self.task_space.marginals(self.arm_probabilities())

    def arm_probabilities(self) -> np.ndarray:
        """The distribution of the next training episode over all tasks (flat order)."""
        return self._arm_probabilities()

    def pending_round(self) -> Round | None:
        """The round issued but not yet observed (e.g. after restoring a mid-round checkpoint)."""
        if self._pending is None:
            return None
        return self._build_round(*self._pending)

    def _make_round(self, round_id: int, progress: float) -> Round:
        if self._pending is not None:
            raise RuntimeError(
                f"{self.name} is sequential: observe round {self._pending[0]} before asking for the next one"
            )
        arm, phase = self._choose()
        self._pending = (round_id, int(arm), phase)
        return self._build_round(*self._pending)

    def _build_round(self, round_id: int, arm: int, phase: str) -> Round:
        task = self.task_space.task(self.task_space.choice_at(arm))
        return Round(round_id=round_id, train_tasks=(task,), phase=phase)

    def _learn(self, outcome: RoundOutcome) -> None:
        if self._pending is None or outcome.round_id != self._pending[0]:
            expected = None if self._pending is None else self._pending[0]
            raise ValueError(
                f"{self.name} expected the outcome of round {expected}, got round {outcome.round_id}"
            )
        if len(outcome.train_returns) != 1:
            raise ValueError(
                f"round {outcome.round_id}: {self.name} plays one training episode per round, got "
                f"{len(outcome.train_returns)} training returns"
            )
        score = float(outcome.train_scores[0]) if self.episode_score is not None else None
        self._learn_episode(self._pending[1], float(outcome.train_returns[0]), score, self._train_episodes)
        self._pending = None

    def _extra_state(self) -> dict[str, Any]:
        pending = None
        if self._pending is not None:
            round_id, arm, phase = self._pending
            pending = {"round_id": round_id, "arm": arm, "phase": phase}
        return {"pending": pending, "arms": self._arm_state()}

    def _load_extra_state(self, extra: Any) -> None:
        try:
            raw = extra["pending"]
            pending = None
            if raw is not None:
                pending = (int(raw["round_id"]), int(raw["arm"]), str(raw["phase"]))
                if not 0 <= pending[1] < self.num_arms:
                    raise ValueError(f"pending arm {pending[1]} outside 0..{self.num_arms - 1}")
            arms = extra["arms"]
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(
                f"{self.name} curriculum state is incomplete or malformed ({exc!r})"
            ) from exc
        self._load_arm_state(arms)
        self._pending = pending

    def _list_of(self, state: Any, key: str, kind: type) -> list[Any]:
        """``state[key]`` as a list of ``num_arms`` values of ``kind``, else a CheckpointError."""
        try:
            values = [kind(v) for v in state[key]]
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{self.name} curriculum state: unreadable {key!r} ({exc!r})") from exc
        if len(values) != self.num_arms:
            raise CheckpointError(
                f"{self.name} curriculum state: {key!r} has {len(values)} entries for {self.num_arms} tasks"
            )
        return values

    @abstractmethod
    def _arm_probabilities(self) -> np.ndarray:
        """The next episode's distribution over all tasks (sums to 1)."""

    @abstractmethod
    def _choose(self) -> tuple[int, str]:
        """Draw the next arm (with ``self._rng``) and name the round's phase; update sampling counters."""

    @abstractmethod
    def _learn_episode(self, arm: int, train_return: float, score: float | None, episode_index: int) -> None:
        """Learn from the training episode on ``arm``: its return, its score (None unless
        ``episode_score`` is set) and its index among all training episodes observed, from 0."""

    @abstractmethod
    def _arm_state(self) -> dict[str, Any]:
        """The subclass's per-arm state, as primitives."""

    @abstractmethod
    def _load_arm_state(self, state: Any) -> None:
        """Restore :meth:`_arm_state`; raise CheckpointError if it is malformed."""
