"""Curricula that choose one task per training episode from what the last episodes taught (PLR, TSCL).

Prioritized Level Replay and the Teacher-Student curriculum pick the next level from the outcome of
the episodes played so far (a level's score or learning-progress estimate changes only when an
episode on it ends), so a round is one training episode. As in level-replay's parallel actors, a
worker that frees up gets its next level from what is known at that moment, while the other workers'
episodes are still running: the curriculum is not ``sequential``, rounds are issued one per free
worker (the trainer asks for a round only when a worker needs an episode), and each is observed when
its episode ends. Neither algorithm groups episodes, so there is no ``episodes_per_round`` option.

Every task of the space is one arm (flat order of :meth:`TaskSpace.choice_at`); for Sonic's one
variable, the arms are the training levels. :meth:`probabilities` reports each variable's marginal
of the next episode's distribution. Rounds issued but not yet observed are kept in the state, so a
checkpoint taken in between restores them (:meth:`pending_rounds`).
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
    tasks), :meth:`_choose` (draw the next arm with ``self._rng`` and its round kind),
    :meth:`_learn_episode`, and :meth:`_arm_state` / :meth:`_load_arm_state`.
    """

    sequential: ClassVar[bool] = False

    def __init__(self, task_space: TaskSpace, seed: int, options: Any = None):
        super().__init__(task_space, seed, options)
        self.num_arms = self.task_space.num_tasks
        self._pending: dict[int, tuple[int, str]] = {}
        """round_id -> (arm, round kind) of the rounds issued and not yet observed."""

    def probabilities(self) -> dict[str, np.ndarray]:
        """Each variable's marginal of the distribution the next training episode is drawn from."""
        return self.task_space.marginals(self.arm_probabilities())

    def arm_probabilities(self) -> np.ndarray:
        """The distribution of the next training episode over all tasks (flat order)."""
        return self._arm_probabilities()

    def pending_rounds(self) -> list[Round]:
        """The rounds issued but not yet observed, in issue order (e.g. after restoring a checkpoint)."""
        return [self._build_round(rid, arm, kind) for rid, (arm, kind) in sorted(self._pending.items())]

    def _make_round(self, round_id: int, progress: float) -> Round:
        arm, kind = self._choose()
        self._pending[round_id] = (int(arm), kind)
        return self._build_round(round_id, int(arm), kind)

    def _build_round(self, round_id: int, arm: int, kind: str) -> Round:
        task = self.task_space.task(self.task_space.choice_at(arm))
        return Round(round_id=round_id, train_tasks=(task,), kind=kind)

    def _learn(self, outcome: RoundOutcome) -> None:
        if outcome.round_id not in self._pending:
            raise ValueError(
                f"{self.name} has no unobserved round {outcome.round_id}; the rounds awaiting an outcome "
                f"are {sorted(self._pending)}"
            )
        if len(outcome.train_returns) != 1:
            raise ValueError(
                f"round {outcome.round_id}: {self.name} plays one training episode per round, got "
                f"{len(outcome.train_returns)} training returns"
            )
        score = float(outcome.train_scores[0]) if self.episode_score is not None else None
        arm, _ = self._pending.pop(outcome.round_id)
        self._learn_episode(arm, float(outcome.train_returns[0]), score, self._train_episodes)

    def _extra_state(self) -> dict[str, Any]:
        pending = [
            {"round_id": rid, "arm": arm, "kind": kind}
            for rid, (arm, kind) in sorted(self._pending.items())
        ]
        return {"pending": pending, "arms": self._arm_state()}

    def _load_extra_state(self, extra: Any) -> None:
        try:
            pending = {}
            for raw in extra["pending"]:
                arm = int(raw["arm"])
                if not 0 <= arm < self.num_arms:
                    raise ValueError(f"pending arm {arm} outside 0..{self.num_arms - 1}")
                pending[int(raw["round_id"])] = (arm, str(raw["kind"]))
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
        """Draw the next arm (with ``self._rng``) and name the round's kind; update sampling counters."""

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
