"""The equal-learning rule: when updates and target syncs fall due, from training agent steps alone.

Every comparison between data rules (curricula, EPOpt's filtering) rests on this schedule being the
same for all of them, so it is written once, here, and used by every learner's loop (the Rainbow
agent's and the controls track's DDPG loop). It is pure Python: no torch, no replay, no learner; the
loop tells it how many training agent steps passed and how large the replay is, and it answers how
many updates to make now and whether to copy the target network.

The rule: learning starts at the first call that finds the replay holding ``learning_starts``
transitions (that call's steps count after the start); from then on one update falls due every
``update_period_steps`` training agent steps. Updates that fall due while the replay cannot serve a
batch (fewer than ``batch_size`` sampleable transitions) are owed, not dropped, and made when it can.
So two data rules that reach the same replay size at about the same step make the same number of
updates. The target network (where there is one) is copied every ``target_update_steps`` training
agent steps, counted from step 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rainbow.errors import RainbowError


@dataclass(frozen=True)
class Due:
    """What one :meth:`UpdateSchedule.advance` call asks of the learner."""

    updates: int
    """Updates to make now (owed ones included)."""
    sync_target: bool
    """Whether to copy the online network into the target network after them."""


@dataclass
class UpdateSchedule:
    """The schedule's settings and its clock (serialisable with :meth:`state_dict`)."""

    learning_starts: int
    """Replay size (transitions) at which learning starts (0: at the first call)."""
    update_period_steps: int
    """Training agent steps per update once learning has started."""
    batch_size: int
    """The smallest replay that can serve an update; due updates wait (owed) below it."""
    target_update_steps: int | None = None
    """Training agent steps between target-network copies; None: the learner has no hard target."""
    steps: int = 0
    """Training agent steps seen (the schedule's clock)."""
    updates_owed: int = 0
    """Updates that fell due while the replay could not serve a batch."""
    learning_start_step: int | None = None
    """``steps`` when learning started (the replay first held ``learning_starts`` transitions)."""
    learning_start_replay_size: int | None = None
    """The replay's size when learning started."""

    def __post_init__(self) -> None:
        if self.learning_starts < 0:
            raise RainbowError(f"learning_starts must be non-negative, got {self.learning_starts}")
        for name in ("update_period_steps", "batch_size"):
            if getattr(self, name) < 1:
                raise RainbowError(f"{name} must be at least 1, got {getattr(self, name)}")
        period = self.target_update_steps
        if period is not None and period < 1:
            raise RainbowError(f"target_update_steps must be at least 1 or None, got {period}")

    @property
    def learning_started(self) -> bool:
        """Whether the replay has reached ``learning_starts`` (updates fall due since)."""
        return self.learning_start_step is not None

    def advance(self, agent_steps: int, replay_size: int) -> Due:
        """Count ``agent_steps`` more training agent steps, with the replay now ``replay_size`` long,
        and say which updates and target copy fall due (the caller makes them)."""
        if agent_steps < 0:
            raise RainbowError(f"agent_steps must be non-negative, got {agent_steps}")
        before, self.steps = self.steps, self.steps + agent_steps
        if not self.learning_started and replay_size >= self.learning_starts:
            self.learning_start_step = before
            self.learning_start_replay_size = replay_size
        updates = 0
        if self.learning_started:
            start = self.learning_start_step
            old, new = max(before, start) - start, self.steps - start
            period = self.update_period_steps
            self.updates_owed += new // period - old // period
            if replay_size >= self.batch_size:
                updates, self.updates_owed = self.updates_owed, 0
        period = self.target_update_steps
        sync = period is not None and self.steps // period > before // period
        return Due(updates, sync)

    def state_dict(self) -> dict[str, Any]:
        """The clock (the settings come from the learner's config)."""
        return {
            "steps": self.steps,
            "updates_owed": self.updates_owed,
            "learning_start_step": self.learning_start_step,
            "learning_start_replay_size": self.learning_start_replay_size,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore the clock from :meth:`state_dict` (extra keys of a larger state are ignored)."""
        self.steps = int(state["steps"])
        self.updates_owed = int(state["updates_owed"])
        start, size = state["learning_start_step"], state["learning_start_replay_size"]
        self.learning_start_step = None if start is None else int(start)
        self.learning_start_replay_size = None if size is None else int(size)
