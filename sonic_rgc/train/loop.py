"""The round runner of both tracks: curriculum rounds -> environments -> the learner's replay -> updates.

The protocol is written here once; what differs between the tracks comes in as two parts:

- the **learner** (:class:`Learner`): how to act, how transitions enter the replay or wait staged, how
  updates are made and how an episode is scored: :class:`sonic_rgc.train.learner.RainbowLearner`
  (frame stacks, n-step replay) and :class:`sonic_rgc.controls.learner.DDPGLearner` (state vectors);
- the **environments** (:class:`Envs`): :class:`sonic_rgc.envs.vector.EnvWorkers` (one emulator per
  subprocess, Sonic and Atari) and :class:`sonic_rgc.controls.inprocess.InProcessEnvs` (the controls tasks).

One iteration steps every busy environment once, in lockstep (so a seed gives the same run): training
episodes act with the learner's exploration; curriculum evaluation episodes act greedily or under
their own noise and never touch the replay. With ``overlap_learning`` (subprocess workers) the updates
for one iteration's training steps run while the workers emulate the next one (``step_async`` /
``step_wait``), so learning and emulation overlap; without it (in-process environments, which cannot
overlap) the updates due for a training step are made as soon as its transition is stored, before the
next action. Either way the order of actions, transitions and updates is fixed by the seed.

A round runs its stages in order (pre-evaluation, training, post-evaluation), each stage's episodes
in parallel across workers; non-sequential curricula (Joint, EPOpt) have several rounds in flight so
no worker idles.

Equal learning for every curriculum. Training transitions write through to the replay as they are
played (counted in ``transitions_written``), except in a round the curriculum ``filters`` (EPOpt's
adversarial batches): those episodes are staged and committed or dropped whole when the round's
training stage ends (the curriculum's ``select``; ``transitions_committed`` and
``transitions_discarded``). The learner starts learning when the replay holds its learning-starts size
and from then on owes an update per update period of training steps whatever the data rule
(:class:`rainbow.schedule.UpdateSchedule`), so every curriculum makes the same number of updates.

Common random numbers for paired evaluations. The k-th pre- and post-evaluation episodes of a round
share an env seed (the sticky actions' draws) and, for a noisy evaluation policy, a noise seed, and
evaluation episodes act one at a time (a batch's composition cannot change their numerics). The
updates due for a sequential round's training are made before its post-evaluation starts. So with no
update in between, the paired difference of returns is exactly 0.

The budget. The run ends when its training steps (plus evaluation steps, where those are charged)
reach the budget, inside an episode if need be. A round not observed by then never is: its staged
episodes are discarded and its remaining evaluations are not played (a round whose training ends
exactly at the budget included).

Checkpoints are taken between rounds: when one is due the trainer stops issuing rounds, lets the
rounds in flight finish (training goes on meanwhile), and saves with nothing in flight, so a resumed
run continues exactly from a consistent state of agent, replay, curriculum and counters.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from sonic_rgc.curricula.base import Curriculum, Round, RoundOutcome
from sonic_rgc.envs.vector import StepResult
from sonic_rgc.seeding import derive_seed

STAGES = ("pre_eval", "train", "post_eval")
"""A round's stages, run in this order; a stage with no episodes is skipped."""


class Staged(Protocol):
    """A training episode's transitions kept outside the replay (a staged episode, a scoring tape)."""

    def add(self, action: Any, reward: float, next_obs: np.ndarray, terminated: bool,
            truncated: bool) -> None:  # fmt: skip
        """Keep one transition."""

    def restart(self, first_obs: np.ndarray) -> None:
        """The last kept step ended the learner's episode but not the game (a lost life)."""

    def __len__(self) -> int:
        """Transitions kept."""


class Learner(Protocol):
    """A track's agent and the replay it learns from, as the round runner sees them."""

    @property
    def learning_started(self) -> bool:
        """Whether the replay has reached the learning-starts size (updates fall due since)."""

    def act(self, obs: np.ndarray) -> Sequence[Any]:
        """Exploring actions for a batch of training observations."""

    def act_evaluation(self, obs: np.ndarray, noise: Any) -> Any:
        """One evaluation action for a batch of one observation: greedy, or under ``noise``."""

    def evaluation_noise(self, seed: int) -> Any:
        """A noisy evaluation episode's own noise, from its seed."""

    def training_episode_started(self) -> None:
        """A training episode was reset (exploration that lives per episode starts again)."""

    def learn(self, train_steps: int) -> list[dict[str, float]]:
        """Count ``train_steps`` more training steps and make the updates that fall due; their metrics."""

    def start_episode(self, obs: np.ndarray) -> Any:
        """Open a write-through episode in the replay at its first observation; its handle."""

    def add(self, handle: Any, action: Any, reward: float, next_obs: np.ndarray, terminated: bool,
            truncated: bool) -> None:  # fmt: skip
        """Write one transition of the episode ``handle`` through to the replay."""

    def discard(self, handle: Any) -> None:
        """Close the episode ``handle`` unfinished (what it wrote stays)."""

    def stage(self, obs: np.ndarray) -> Staged:
        """A new staged episode (or scoring tape) starting at ``obs``."""

    def commit(self, staged: Any) -> int:
        """Write a staged episode into the replay, in order; the transitions written."""

    def score(self, tape: Any, kind: str) -> float:
        """A finished training episode's learning-potential score of ``kind`` (PLR's)."""


class Envs(Protocol):
    """The environments the round runner steps, one episode each at a time."""

    num_envs: int
    restarts: int
    """Environments restarted after dying or hanging (their episodes are played again)."""

    def reset(self, assignments: Mapping[int, Any], seeds: Mapping[int, int]) -> dict[int, np.ndarray]:
        """Start an episode of each assigned task (seeded where ``seeds`` says); first observations."""

    def step_async(self, actions: Mapping[int, Any]) -> None:
        """Send one action to each listed environment."""

    def step_wait(self) -> dict[int, StepResult]:
        """The results of the last ``step_async``."""


def evaluation_seed(base_seed: int, round_id: int, index: int) -> int:
    """The env and noise seed of the ``index``-th evaluation episode of round ``round_id``: the same
    before and after training, so the pair differs only by what was learned in between."""
    return derive_seed(base_seed, "evaluation episode", round_id, index)


@dataclass
class Episode:
    """One scheduled episode of a round."""

    round_id: int
    stage: str
    """``pre_eval``, ``train`` or ``post_eval``: where in its round the episode is played."""
    index: int
    level: Any
    """The task as the environments take it (a Sonic or Atari :class:`~sonic_rgc.levels.Level`, a
    controls task's values)."""
    seed: int | None = None
    """Evaluation episodes: the env (and noise) seed shared by the k-th pre and post episode."""
    round_kind: str = ""
    """What sort of round it belongs to (``Round.kind``)."""

    @property
    def is_train(self) -> bool:
        return self.stage == "train"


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


class RoundInFlight:
    """Book-keeping of one round in flight: its current stage, queued episodes, returns and steps."""

    def __init__(
        self,
        round_: Round,
        level_of: Callable[[Any], Any],
        *,
        filtered: bool,
        learning_started: bool,
        evaluation_seed: Callable[[int, int], int],
    ) -> None:
        self.round = round_
        self.filtered = filtered
        """The curriculum filters this round: its training episodes wait in StagedEpisodes."""
        self.learning_started = learning_started
        self.tasks = {
            "pre_eval": round_.pre_eval_tasks,
            "train": round_.train_tasks,
            "post_eval": round_.post_eval_tasks,
        }
        self.returns: dict[str, list[float | None]] = {p: [None] * len(t) for p, t in self.tasks.items()}
        self.scores: list[float | None] = [None] * len(round_.train_tasks)
        """Training episodes' learning-potential scores (for a curriculum with an ``episode_score``)."""
        self.staged_episodes: list[Staged | None] = [None] * len(round_.train_tasks)
        self.finished_train: list[FinishedEpisode] = []
        self.train_steps = 0
        self.eval_steps = 0
        self.pending: collections.deque[Episode] = collections.deque()
        self.running = 0
        self.stage_index = -1
        self._level_of = level_of
        self._evaluation_seed = evaluation_seed
        self.advance()

    @property
    def stage(self) -> str | None:
        return STAGES[self.stage_index] if self.stage_index < len(STAGES) else None

    @property
    def finished(self) -> bool:
        return self.stage is None

    def advance(self) -> None:
        """Move to the next stage that has episodes and queue them."""
        self.stage_index += 1
        while self.stage is not None and not self.tasks[self.stage]:
            self.stage_index += 1
        if self.stage is not None:
            rid = self.round.round_id
            self.pending.extend(
                Episode(
                    rid,
                    self.stage,
                    i,
                    self._level_of(task),
                    None if self.stage == "train" else self._evaluation_seed(rid, i),
                    self.round.kind,
                )
                for i, task in enumerate(self.tasks[self.stage])
            )

    def stage_complete(self) -> bool:
        return not self.pending and self.running == 0

    def outcome(self) -> RoundOutcome:
        def done(stage: str) -> tuple[float, ...]:
            return tuple(float(r) for r in self.returns[stage] if r is not None)

        scores = tuple(float(s) for s in self.scores if s is not None)

        return RoundOutcome(
            round_id=self.round.round_id,
            train_returns=done("train"),
            pre_eval_returns=done("pre_eval"),
            post_eval_returns=done("post_eval"),
            train_steps=self.train_steps,
            eval_steps=self.eval_steps,
            learning_started=self.learning_started,
            train_scores=scores,
        )


@dataclass
class Lane:
    """What one env worker is playing: its episode, the round in flight it belongs to, and where the
    episode's transitions go (the replay, a staging buffer, a scoring tape)."""

    episode: Episode | None = None
    flight: RoundInFlight | None = None
    obs: np.ndarray | None = None
    handle: Any = None
    """A write-through training episode's replay handle."""
    staged: Staged | None = None
    """A staged training episode's transitions."""
    tape: Staged | None = None
    """A training episode's transitions kept to score it when it ends (the staged ones if staged)."""
    noise: Any = None
    """A noisy evaluation episode's own noise generator."""
    steps: int = 0


@dataclass
class Counters:
    """Counters saved in checkpoints (agent steps are summed over environments)."""

    train_steps: int = 0
    eval_steps: int = 0
    train_episodes: int = 0
    eval_episodes: int = 0
    failed_episodes: int = 0
    """Episodes lost to a worker that died or hung (each was played again)."""
    worker_restarts: int = 0
    """Env worker processes restarted after dying or hanging."""
    rounds: int = 0
    transitions_written: int = 0
    """Training transitions written through to the replay as they were played."""
    transitions_committed: int = 0
    """Staged training transitions that the curriculum's select let into the replay."""
    transitions_discarded: int = 0
    """Staged training transitions that never entered the replay (not selected, or cut off)."""
    scoring_s: float = 0.0
    """Seconds spent scoring training episodes for the curriculum (PLR's learning potential)."""

    def budget_steps(self, charge_eval_steps: bool) -> int:
        return self.train_steps + (self.eval_steps if charge_eval_steps else 0)


@dataclass
class LoopHooks:
    """Callbacks through which the loop reports to the trainer's logging and checkpointing."""

    on_episode: Callable[[FinishedEpisode], None]
    on_iteration: Callable[[int, list[dict[str, float]]], None]
    checkpoint_due: Callable[[], bool]
    save_checkpoint: Callable[[], None]
    on_round: Callable[[Round, RoundOutcome], None] = field(default=lambda round_, outcome: None)
    """Called once a round is observed, with the round and its outcome."""


class TrainingLoop:
    """Runs rounds of a curriculum on env workers until the budget is spent (see module docstring)."""

    def __init__(
        self,
        *,
        learner: Learner,
        curriculum: Curriculum,
        workers: Envs,
        counters: Counters,
        total_steps: int,
        charge_eval_steps: bool,
        level_of: Callable[[Any], Any],
        hooks: LoopHooks,
        evaluation_seed: Callable[[int, int], int],
        eval_max_steps: int = 0,
        eval_greedy: bool = True,
        overlap_learning: bool = True,
    ) -> None:
        """``level_of`` maps a curriculum task to what ``workers.reset`` takes; ``evaluation_seed``
        gives the env (and noise) seed of a round's ``index``-th evaluation episode (the same before
        and after training); ``overlap_learning``: see the module docstring."""
        self.learner = learner
        self.curriculum = curriculum
        self.workers = workers
        self.counters = counters
        self.total_steps = total_steps
        self.charge_eval_steps = charge_eval_steps
        self.level_of = level_of
        self.hooks = hooks
        self.eval_max_steps = eval_max_steps
        self.eval_greedy = eval_greedy
        self.evaluation_seed = evaluation_seed
        self.overlap_learning = overlap_learning
        self.lanes = [Lane() for _ in range(workers.num_envs)]
        self.rounds: list[RoundInFlight] = []
        self.draining = False
        self._pending_train_steps = 0
        self._restarts_seen = workers.restarts
        self.score_kind = curriculum.episode_score
        """The per-episode score the curriculum needs (None: none), see :mod:`sonic_rgc.train.scoring`."""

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

    def _next_episode(self) -> tuple[Episode, RoundInFlight] | None:
        for flight in self.rounds:
            if flight.pending:
                return flight.pending.popleft(), flight
        if self._may_start_round():
            round_ = self.curriculum.next_round(self.progress())
            flight = RoundInFlight(
                round_,
                self.level_of,
                filtered=self.curriculum.filters(round_),
                learning_started=self.learner.learning_started,
                evaluation_seed=self.evaluation_seed,
            )
            self.rounds.append(flight)
            return flight.pending.popleft(), flight
        return None

    def _fill_free_lanes(self) -> None:
        assignments: dict[int, Any] = {}
        seeds: dict[int, int] = {}
        for index, lane in enumerate(self.lanes):
            if lane.episode is not None:
                continue
            nxt = self._next_episode()
            if nxt is None:
                break
            lane.episode, lane.flight = nxt
            lane.flight.running += 1
            assignments[index] = lane.episode.level
            if lane.episode.seed is not None:
                seeds[index] = lane.episode.seed
        if not assignments:
            return
        for index, obs in self.workers.reset(assignments, seeds).items():
            lane = self.lanes[index]
            lane.obs, lane.steps = obs, 0
            if not lane.episode.is_train:
                if not self.eval_greedy:
                    lane.noise = self.learner.evaluation_noise(lane.episode.seed)
                continue
            self.learner.training_episode_started()
            if lane.flight.filtered:
                lane.staged = self.learner.stage(obs)
            else:
                lane.handle = self.learner.start_episode(obs)
            if self.score_kind is not None:
                lane.tape = lane.staged if lane.staged is not None else self.learner.stage(obs)
        self._count_restarts()

    # --- one iteration --------------------------------------------------------------------------
    def _train_actions(self, indices: list[int]) -> dict[int, Any]:
        if not indices:
            return {}
        batch = np.stack([self.lanes[i].obs for i in indices])
        return dict(zip(indices, self.learner.act(batch), strict=True))

    def _eval_actions(self, indices: list[int]) -> dict[int, Any]:
        """One forward pass per evaluation episode, so that its actions depend on nothing but its
        observations, the weights and its own noise (common random numbers)."""
        return {i: self.learner.act_evaluation(self.lanes[i].obs[None], self.lanes[i].noise) for i in indices}

    def _iterate(self) -> None:
        busy = [i for i, s in enumerate(self.lanes) if s.episode is not None]
        train = [i for i in busy if self.lanes[i].episode.is_train]
        evals = [i for i in busy if not self.lanes[i].episode.is_train]
        remaining = self.remaining_steps()
        if self.charge_eval_steps:
            evals = evals[: max(0, remaining)]
            remaining -= len(evals)
        train = train[: max(0, remaining)]
        actions = {**self._train_actions(train), **self._eval_actions(evals)}
        if not actions:
            return
        self.workers.step_async(actions)
        self._learn_pending()
        results = self.workers.step_wait()
        if self.overlap_learning:
            self._pending_train_steps = len(train)
        for index in sorted(results):
            self._handle_result(index, actions[index], results[index])
        self._count_restarts()

    def _learn_pending(self) -> None:
        """The agent's updates for the training steps of the last iteration (run while the workers
        emulate the current one, so learning and env stepping overlap)."""
        if self._pending_train_steps:
            steps, self._pending_train_steps = self._pending_train_steps, 0
            self.hooks.on_iteration(steps, self.learner.learn(steps))

    def _learn_now(self, episode: Episode) -> None:
        """Without overlap: a training step's updates, as soon as its transition is stored."""
        if episode.is_train and not self.overlap_learning:
            self.hooks.on_iteration(1, self.learner.learn(1))

    def _count_restarts(self) -> None:
        restarts = self.workers.restarts
        self.counters.worker_restarts += restarts - self._restarts_seen
        self._restarts_seen = restarts

    def _handle_result(self, index: int, action: Any, result: StepResult) -> None:
        lane = self.lanes[index]
        episode, flight = lane.episode, lane.flight
        lane.steps += 1
        if episode.is_train:
            self.counters.train_steps += 1
            flight.train_steps += 1
        else:
            self.counters.eval_steps += 1
            flight.eval_steps += 1
        if result.failed:
            self._retry(lane)
            self._learn_now(episode)
            return
        r = result
        # a lost life (ALE) ends the learner's episode with a terminal while the game goes on
        cut = episode.is_train and not r.done and bool(r.info.get("life_lost"))
        terminated = r.terminated or cut
        if lane.staged is not None:
            lane.staged.add(action, r.reward, r.obs, terminated, r.truncated)
            if cut:
                lane.staged.restart(r.obs)
        elif lane.handle is not None:
            self.learner.add(lane.handle, action, r.reward, r.obs, terminated, r.truncated)
            self.counters.transitions_written += 1
            if r.done:
                lane.handle = None
            elif cut:
                lane.handle = self.learner.start_episode(r.obs)
        if lane.tape is not None and lane.tape is not lane.staged:
            lane.tape.add(action, r.reward, r.obs, terminated, r.truncated)
            if cut:
                lane.tape.restart(r.obs)
        self._learn_now(episode)
        lane.obs = result.obs
        if result.done:
            self._finish(lane, result.info)
        elif not episode.is_train and 0 < self.eval_max_steps <= lane.steps:
            cut = {"episode": {"return": result.info["contest_return"], "length": lane.steps}}
            self._finish(lane, cut)

    def _retry(self, lane: Lane) -> None:
        """A worker died mid-episode: drop what it gathered (a write-through episode keeps the
        transitions it already wrote) and run that episode again."""
        self._drop_episode_data(lane)
        self.counters.failed_episodes += 1
        lane.flight.pending.appendleft(lane.episode)
        lane.flight.running -= 1
        self._clear(lane)

    def _drop_episode_data(self, lane: Lane) -> None:
        if lane.handle is not None:
            self.learner.discard(lane.handle)
        if lane.staged is not None:
            self.counters.transitions_discarded += len(lane.staged)

    def _clear(self, lane: Lane) -> None:
        lane.episode = lane.flight = lane.obs = lane.handle = lane.staged = lane.tape = lane.noise = None
        lane.steps = 0

    def _finish(self, lane: Lane, info: dict[str, Any]) -> None:
        episode, flight = lane.episode, lane.flight
        stats = info.get("episode", {})
        finished = FinishedEpisode(
            episode,
            contest_return=float(stats.get("return", 0.0)),
            length_steps=int(stats.get("length", lane.steps)),
            step=self.counters.train_steps,
            eval_step=self.counters.eval_steps,
        )
        flight.returns[episode.stage][episode.index] = finished.contest_return
        flight.running -= 1
        if episode.is_train:
            flight.staged_episodes[episode.index] = lane.staged
            if lane.tape is not None:
                started = time.perf_counter()
                flight.scores[episode.index] = self.learner.score(lane.tape, self.score_kind)
                self.counters.scoring_s += time.perf_counter() - started
            flight.finished_train.append(finished)
            self.counters.train_episodes += 1
        else:
            self.counters.eval_episodes += 1
            self.hooks.on_episode(finished)
        self._clear(lane)
        if not flight.stage_complete():
            return
        if flight.stage == "train":
            self._commit_round(flight)
            if self.curriculum.sequential:
                self._learn_pending()  # every update of this training stage before the post-evaluation
        flight.advance()
        if flight.finished:
            self._observe(flight)

    def _commit_round(self, flight: RoundInFlight) -> None:
        """The round's training episodes are all done: the curriculum says which enter the replay."""
        keep = self.curriculum.select(flight.round, [float(r) for r in flight.returns["train"]])
        if not flight.filtered and not all(keep):
            raise RuntimeError(f"{self.curriculum.name} dropped episodes of a round it does not filter")
        for index, kept in enumerate(keep):
            staged = flight.staged_episodes[index]
            if staged is None:
                continue
            if kept:
                self.counters.transitions_committed += self.learner.commit(staged)
            else:
                self.counters.transitions_discarded += len(staged)
            flight.staged_episodes[index] = None
        for finished in sorted(flight.finished_train, key=lambda f: f.step):
            finished.kept = bool(keep[finished.episode.index])
            self.hooks.on_episode(finished)
        flight.finished_train.clear()

    def _observe(self, flight: RoundInFlight) -> None:
        outcome = flight.outcome()
        self.curriculum.observe(outcome)
        self.counters.rounds += 1
        self.rounds.remove(flight)
        self.hooks.on_round(flight.round, outcome)

    # --- the run --------------------------------------------------------------------------------
    def _abandon_in_flight(self) -> None:
        """End of budget: drop staged training episodes of rounds that did not finish (what a
        write-through episode already wrote stays; its incomplete n-step windows are dropped)."""
        for flight in self.rounds:
            for staged in flight.staged_episodes:
                if staged is not None:
                    self.counters.transitions_discarded += len(staged)
        for lane in self.lanes:
            self._drop_episode_data(lane)
            self._clear(lane)
        self.rounds.clear()

    def run_to_budget(self) -> None:
        """Train until the budget is spent, checkpointing between rounds when the hooks ask."""
        while self.remaining_steps() > 0:
            if not self.draining and self.hooks.checkpoint_due():
                self.draining = True
            self._fill_free_lanes()
            if not any(s.episode is not None for s in self.lanes):
                if not self.draining:
                    raise RuntimeError("trainer stalled: no episode to run and the budget is not spent")
                self._learn_pending()
                self.hooks.save_checkpoint()
                self.draining = False
                continue
            self._iterate()
        self._learn_pending()
        self._abandon_in_flight()
