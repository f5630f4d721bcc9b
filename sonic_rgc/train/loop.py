"""The trainer loop: curriculum rounds -> env workers -> staged replay episodes -> agent updates.

One iteration steps every busy worker once, in lockstep (so a seed gives the same run): training
episodes act with the agent's exploration (noisy nets), curriculum evaluation episodes act greedily
and never touch the replay. The agent's updates for one iteration's training steps run while the
workers emulate the next iteration (``step_async`` / ``step_wait``), so learning and emulation
overlap; the order of actions, transitions and updates is still fixed by the seed.

A round runs its phases in order (pre-evaluation, training, post-evaluation), each phase's episodes
in parallel across workers; non-sequential curricula (Joint, EPOpt) have several rounds in flight so
no worker idles. When the curriculum may drop episodes (``selects_episodes``: EPOpt), training
episodes are staged in the replay and committed or discarded as a whole when their round's training
phase ends (the curriculum's ``select``); otherwise they write through as they are played. The
agent's updates fall due per training agent step (``RainbowAgent.step``), so every curriculum has
the same update schedule for the same budget; updates due while the replay holds less than a batch
are skipped, so EPOpt, whose first batch enters the replay only when that batch ends, does fewer.

Checkpoints are taken between rounds: when one is due the trainer stops issuing rounds, lets the
rounds in flight finish (training goes on meanwhile), and saves with nothing in flight, so a resumed
run continues exactly from a consistent state of agent, replay, curriculum and counters.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sonic_rgc.curricula.base import Curriculum, Round, RoundOutcome
from sonic_rgc.envs.vector import EnvWorkers, StepResult
from sonic_rgc.levels import Level

PHASES = ("pre_eval", "train", "post_eval")
"""A round's phases, run in this order; a phase with no episodes is skipped."""


@dataclass
class Episode:
    """One scheduled episode of a round."""

    round_id: int
    phase: str
    index: int
    level: Level

    @property
    def is_train(self) -> bool:
        return self.phase == "train"


@dataclass
class FinishedEpisode:
    """What the trainer reports when an episode ends (for records and logs)."""

    episode: Episode
    contest_return: float
    length_steps: int
    step: int
    """Training agent steps (the run's clock) when the episode ended."""
    eval_step: int
    """Evaluation agent steps when the episode ended."""
    kept: bool | None = None
    """Training episodes: whether it entered the replay (None for evaluation episodes)."""


class RoundRun:
    """Book-keeping of one round in flight: its current phase, queued episodes, returns and steps."""

    def __init__(self, round_: Round, level_of: Callable[[Any], Level]) -> None:
        self.round = round_
        self.tasks = {
            "pre_eval": round_.pre_eval_tasks,
            "train": round_.train_tasks,
            "post_eval": round_.post_eval_tasks,
        }
        self.returns: dict[str, list[float | None]] = {p: [None] * len(t) for p, t in self.tasks.items()}
        self.handles: list[int | None] = [None] * len(round_.train_tasks)
        self.finished_train: list[FinishedEpisode] = []
        self.train_steps = 0
        self.eval_steps = 0
        self.pending: collections.deque[Episode] = collections.deque()
        self.running = 0
        self.phase_index = -1
        self._level_of = level_of
        self.advance()

    @property
    def phase(self) -> str | None:
        return PHASES[self.phase_index] if self.phase_index < len(PHASES) else None

    @property
    def finished(self) -> bool:
        return self.phase is None

    def advance(self) -> None:
        """Move to the next phase that has episodes and queue them."""
        self.phase_index += 1
        while self.phase is not None and not self.tasks[self.phase]:
            self.phase_index += 1
        if self.phase is not None:
            rid = self.round.round_id
            self.pending.extend(
                Episode(rid, self.phase, i, self._level_of(task))
                for i, task in enumerate(self.tasks[self.phase])
            )

    def phase_complete(self) -> bool:
        return not self.pending and self.running == 0

    def outcome(self) -> RoundOutcome:
        def done(phase: str) -> tuple[float, ...]:
            return tuple(float(r) for r in self.returns[phase] if r is not None)

        return RoundOutcome(
            round_id=self.round.round_id,
            train_returns=done("train"),
            pre_eval_returns=done("pre_eval"),
            post_eval_returns=done("post_eval"),
            train_steps=self.train_steps,
            eval_steps=self.eval_steps,
        )


@dataclass
class Slot:
    """One env worker's current episode."""

    episode: Episode | None = None
    round_run: RoundRun | None = None
    obs: np.ndarray | None = None
    handle: int | None = None
    steps: int = 0


@dataclass
class Counters:
    """Counters saved in checkpoints (all agent steps, summed over environments)."""

    train_steps: int = 0
    eval_steps: int = 0
    train_episodes: int = 0
    eval_episodes: int = 0
    failed_episodes: int = 0
    rounds: int = 0

    def budget_steps(self, charge_eval_steps: bool) -> int:
        return self.train_steps + (self.eval_steps if charge_eval_steps else 0)


@dataclass
class LoopHooks:
    """Callbacks through which the loop reports to the trainer's logging and checkpointing."""

    on_episode: Callable[[FinishedEpisode], None]
    on_iteration: Callable[[int, list[dict[str, float]]], None]
    checkpoint_due: Callable[[], bool]
    save_checkpoint: Callable[[], None]
    on_round: Callable[[RoundOutcome], None] = field(default=lambda outcome: None)


class TrainingLoop:
    """Runs rounds of a curriculum on env workers until the budget is spent (see module docstring)."""

    def __init__(
        self,
        *,
        agent: Any,
        curriculum: Curriculum,
        workers: EnvWorkers,
        counters: Counters,
        total_steps: int,
        charge_eval_steps: bool,
        level_of: Callable[[Any], Level],
        hooks: LoopHooks,
        eval_max_steps: int = 0,
        eval_greedy: bool = True,
    ) -> None:
        self.agent = agent
        self.replay = agent.replay
        self.curriculum = curriculum
        self.workers = workers
        self.counters = counters
        self.total_steps = total_steps
        self.charge_eval_steps = charge_eval_steps
        self.level_of = level_of
        self.hooks = hooks
        self.eval_max_steps = eval_max_steps
        self.eval_greedy = eval_greedy
        self.slots = [Slot() for _ in range(workers.num_envs)]
        self.rounds: list[RoundRun] = []
        self.draining = False
        self._pending_train_steps = 0
        self.staged = curriculum.selects_episodes
        """Stage training episodes until their round's ``select`` (EPOpt); else write through."""

    # --- budget ----------------------------------------------------------------------------------
    def remaining_steps(self) -> int:
        return self.total_steps - self.counters.budget_steps(self.charge_eval_steps)

    def progress(self) -> float:
        return min(1.0, self.counters.budget_steps(self.charge_eval_steps) / self.total_steps)

    # --- scheduling -------------------------------------------------------------------------------
    def _may_start_round(self) -> bool:
        if self.draining or self.remaining_steps() <= 0:
            return False
        return not (self.curriculum.sequential and self.rounds)

    def _next_episode(self) -> tuple[Episode, RoundRun] | None:
        for run in self.rounds:
            if run.pending:
                return run.pending.popleft(), run
        if self._may_start_round():
            run = RoundRun(self.curriculum.next_round(self.progress()), self.level_of)
            self.rounds.append(run)
            return run.pending.popleft(), run
        return None

    def _fill_free_slots(self) -> None:
        assignments: dict[int, Level] = {}
        for index, slot in enumerate(self.slots):
            if slot.episode is not None:
                continue
            nxt = self._next_episode()
            if nxt is None:
                break
            slot.episode, slot.round_run = nxt
            slot.round_run.running += 1
            assignments[index] = slot.episode.level
        if not assignments:
            return
        for index, obs in self.workers.reset(assignments).items():
            slot = self.slots[index]
            slot.obs, slot.steps = obs, 0
            if slot.episode.is_train:
                slot.handle = self.replay.start_episode(obs, staged=self.staged)

    # --- one iteration --------------------------------------------------------------------------
    def _actions(self, indices: list[int], greedy: bool) -> dict[int, int]:
        if not indices:
            return {}
        batch = np.stack([self.slots[i].obs for i in indices])
        return dict(zip(indices, (int(a) for a in self.agent.act(batch, greedy=greedy)), strict=True))

    def _iterate(self) -> None:
        busy = [i for i, s in enumerate(self.slots) if s.episode is not None]
        train = [i for i in busy if self.slots[i].episode.is_train]
        evals = [i for i in busy if not self.slots[i].episode.is_train]
        remaining = self.remaining_steps()
        if self.charge_eval_steps:
            evals = evals[: max(0, remaining)]
            remaining -= len(evals)
        train = train[: max(0, remaining)]
        actions = {**self._actions(train, greedy=False), **self._actions(evals, greedy=self.eval_greedy)}
        if not actions:
            return
        self.workers.step_async(actions)
        self._learn_pending()
        results = self.workers.step_wait()
        for index in sorted(results):
            self._handle_result(index, actions[index], results[index])
        self._pending_train_steps = len(train)

    def _learn_pending(self) -> None:
        """The agent's updates for the training steps of the previous iteration (run while the
        workers emulate the current one, so learning and env stepping overlap)."""
        if self._pending_train_steps:
            metrics = self.agent.step(self._pending_train_steps)
            self.hooks.on_iteration(self._pending_train_steps, metrics)
            self._pending_train_steps = 0

    def _handle_result(self, index: int, action: int, result: StepResult) -> None:
        slot = self.slots[index]
        episode, run = slot.episode, slot.round_run
        slot.steps += 1
        if episode.is_train:
            self.counters.train_steps += 1
            run.train_steps += 1
        else:
            self.counters.eval_steps += 1
            run.eval_steps += 1
        if result.failed:
            self._retry(slot)
            return
        if episode.is_train:
            self.replay.add(
                slot.handle, action, result.reward, result.obs, result.terminated, result.truncated
            )
        slot.obs = result.obs
        if result.done:
            self._finish(slot, result.info)
        elif not episode.is_train and 0 < self.eval_max_steps <= slot.steps:
            cut = {"episode": {"return": result.info["contest_return"], "length": slot.steps}}
            self._finish(slot, cut)

    def _retry(self, slot: Slot) -> None:
        """A worker died mid-episode: drop what it gathered (a write-through episode keeps the
        transitions it already wrote) and run that episode again."""
        if slot.handle is not None:
            self.replay.discard(slot.handle)
        self.counters.failed_episodes += 1
        slot.round_run.pending.appendleft(slot.episode)
        slot.round_run.running -= 1
        self._clear(slot)

    def _clear(self, slot: Slot) -> None:
        slot.episode = slot.round_run = slot.obs = slot.handle = None
        slot.steps = 0

    def _finish(self, slot: Slot, info: dict[str, Any]) -> None:
        episode, run = slot.episode, slot.round_run
        stats = info.get("episode", {})
        finished = FinishedEpisode(
            episode,
            contest_return=float(stats.get("return", 0.0)),
            length_steps=int(stats.get("length", slot.steps)),
            step=self.counters.train_steps,
            eval_step=self.counters.eval_steps,
        )
        run.returns[episode.phase][episode.index] = finished.contest_return
        run.running -= 1
        if episode.is_train:
            run.handles[episode.index] = slot.handle
            run.finished_train.append(finished)
            self.counters.train_episodes += 1
        else:
            self.counters.eval_episodes += 1
            self.hooks.on_episode(finished)
        self._clear(slot)
        if not run.phase_complete():
            return
        if run.phase == "train":
            self._commit_round(run)
        run.advance()
        if run.finished:
            self._observe(run)

    def _commit_round(self, run: RoundRun) -> None:
        """The round's training episodes are all done: the curriculum says which enter the replay."""
        keep = self.curriculum.select(run.round, [float(r) for r in run.returns["train"]])
        for index, (handle, kept) in enumerate(zip(run.handles, keep, strict=True)):
            if self.staged:
                (self.replay.commit if kept else self.replay.discard)(handle)
            elif not kept:
                raise RuntimeError(f"{self.curriculum.name} dropped an episode but does not stage them")
            run.handles[index] = None
        for finished in sorted(run.finished_train, key=lambda f: f.step):
            finished.kept = bool(keep[finished.episode.index])
            self.hooks.on_episode(finished)
        run.finished_train.clear()

    def _observe(self, run: RoundRun) -> None:
        outcome = run.outcome()
        self.curriculum.observe(outcome)
        self.counters.rounds += 1
        self.rounds.remove(run)
        self.hooks.on_round(outcome)

    # --- the run --------------------------------------------------------------------------------
    def _abandon_in_flight(self) -> None:
        """End of budget: drop staged training episodes of rounds that did not finish (what a
        write-through episode already wrote stays; its incomplete n-step windows are dropped)."""
        for run in self.rounds:
            for handle in run.handles:
                if handle is not None and self.staged:
                    self.replay.discard(handle)
        for slot in self.slots:
            if slot.handle is not None:
                self.replay.discard(slot.handle)
            self._clear(slot)
        self.rounds.clear()

    def run(self) -> None:
        """Train until the budget is spent, checkpointing between rounds when the hooks ask."""
        while self.remaining_steps() > 0:
            if not self.draining and self.hooks.checkpoint_due():
                self.draining = True
            self._fill_free_slots()
            if not any(s.episode is not None for s in self.slots):
                if not self.draining:
                    raise RuntimeError("trainer stalled: no episode to run and the budget is not spent")
                self._learn_pending()
                self.hooks.save_checkpoint()
                self.draining = False
                continue
            self._iterate()
        self._learn_pending()
        self._abandon_in_flight()
