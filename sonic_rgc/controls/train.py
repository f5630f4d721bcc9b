"""The controls training loop: one DDPG agent, one environment, rounds of a curriculum; resumable.

A round (see :mod:`sonic_rgc.curricula.base`) is run in order: its pre-evaluation episodes (RgC), its
training episodes, its post-evaluation episodes; then ``curriculum.observe``. The rules are the Sonic
loop's, so every method learns alike:

- **Equal learning.** :class:`rainbow.schedule.UpdateSchedule`, the Rainbow agent's own rule:
  updates start when the replay holds ``learning_starts_transitions`` and then fall due once every
  ``update_period_steps`` *training* steps, whatever the method; evaluation episodes make no update
  and store nothing. Every method's agent therefore makes the same number of
  updates in the same budget (``metadata.json`` records it).
- **EPOpt's filtering.** A round the curriculum ``filters`` (an adversarial batch) has its episodes
  staged; when the batch has been played, ``select`` names the worst ones and only those enter the
  replay. Learning goes on during the batch, on the replay as it was.
- **Paired evaluations.** RgC's k-th pre- and post-evaluation episodes start from the same seed and
  act greedily, so without an update in between their returns are equal (the payoff is the effect of
  the training episodes alone).
- **Budget.** Training stops at ``budget_steps`` training steps, inside an episode if need be; a round
  cut short is not observed (EPOpt's staged batch is dropped).

Checkpoints are taken between rounds: the agent (with its replay), the curriculum, the loop's counters
and the records so far, in one atomic file. A run killed at any moment resumes from its last checkpoint
and, since everything is seeded and the CPU arithmetic is deterministic, ends exactly as an
uninterrupted run would. When training ends, the agent is tested on every setting of the test grid
(:mod:`sonic_rgc.controls.evaluation`) and the run is marked finished.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rainbow.schedule import UpdateSchedule
from sonic_rgc.controls.config import ControlsConfig
from sonic_rgc.controls.ddpg import DDPGAgent, Replay
from sonic_rgc.controls.envs import TaskEnv, make_env
from sonic_rgc.controls.evaluation import play_test_grid, rows_csv, write_evaluation
from sonic_rgc.curricula import Curriculum, Round, RoundOutcome, make_curriculum
from sonic_rgc.errors import CheckpointError, ConfigError
from sonic_rgc.fsutil import DirLock, atomic_write_json, atomic_write_text, ensure_dir
from sonic_rgc.rundir import ControlsRunDir
from sonic_rgc.seeding import derive_seed
from sonic_rgc.train.checkpoint import load_checkpoint, save_checkpoint, saved_replay
from sonic_rgc.train.metadata import run_metadata

Transition = tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]

_TRAIN_STREAM = "controls-train"
_EVAL_STREAM = "controls-rgc-eval"


@dataclass
class LoopState:
    """The loop's counters and records: everything a checkpoint holds besides the agent and curriculum."""

    train_steps: int = 0
    eval_steps: int = 0
    train_episodes: int = 0
    transitions_written: int = 0
    """Training transitions written through to the replay as they were played."""
    transitions_committed: int = 0
    """Staged training transitions that the curriculum's select let into the replay."""
    transitions_discarded: int = 0
    """Staged training transitions that never entered the replay (not selected, or cut off)."""
    seconds: float = 0.0
    episodes: list[dict[str, Any]] = field(default_factory=list)
    curriculum: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class ControlsTrainer:
    """Trains one agent under one config in one run folder (see the module docstring)."""

    def __init__(self, config: ControlsConfig, run_dir: Path):
        self.config = config
        self.run = ControlsRunDir(Path(run_dir))
        self.env: TaskEnv = make_env(config.task)
        obs_dim, action_dim = self.env.observation_space.shape[0], self.env.action_space.shape[0]
        self.agent = DDPGAgent(obs_dim, action_dim, config.ddpg, seed=config.seed)
        self.replay = Replay(obs_dim, action_dim, config.ddpg.replay_capacity)
        """The training transitions the agent learns from (the loop's, not the agent's)."""
        self.curriculum: Curriculum = make_curriculum(
            config.curriculum_name, config.task_space(), config.seed, config.curriculum_options
        )
        self.state = LoopState()
        self.schedule = UpdateSchedule(
            learning_starts=config.learning_starts_transitions,
            update_period_steps=config.update_period_steps,
            batch_size=config.ddpg.batch_size,
        )
        """The equal-learning rule's clock (DDPG has soft target updates, so no target copies)."""

    # --- the run -----------------------------------------------------------------------------------

    def run_to_end(self) -> dict[str, Any]:
        """Train (fresh or resumed) to the budget, test, write the results; the metadata's summary."""
        ensure_dir(self.run.root, "controls run folder")
        with DirLock(self.run.root, "controls run"):
            self._check_config()
            if self.run.is_finished():
                return json.loads(self.run.metadata.read_text())
            if self.run.checkpoint.is_file():
                advice = f"delete {self.run.checkpoint} to retrain the run"
                self._load(load_checkpoint(self.run.checkpoint, advice=advice))
            self._train()
            return self._finish()

    def _check_config(self) -> None:
        """Write the config of a new run; refuse a folder that holds a run of another config."""
        saved = self.config.to_dict()
        if not self.run.config.is_file():
            atomic_write_json(self.run.config, saved)
            return
        on_disk = json.loads(self.run.config.read_text())
        if on_disk != saved:
            changed = sorted(k for k in set(on_disk) | set(saved) if on_disk.get(k) != saved.get(k))
            raise ConfigError(
                f"{self.run.root} holds a run with another config (differs in {', '.join(changed)}); "
                "give a new run folder, or the same options to resume it"
            )

    def _train(self) -> None:
        budget = self.config.budget_steps
        last_checkpoint = self.state.train_steps
        started = time.perf_counter()
        while self.state.train_steps < budget:
            round_ = self.curriculum.next_round(min(1.0, self.state.train_steps / budget))
            outcome = self._play_round(round_, budget)
            if outcome is None:
                break
            self.curriculum.observe(outcome)
            self._record_curriculum(round_)
            if self.state.train_steps - last_checkpoint >= self.config.checkpoint_interval_steps:
                self.state.seconds += time.perf_counter() - started
                started = time.perf_counter()
                self._save()
                last_checkpoint = self.state.train_steps
        self.state.seconds += time.perf_counter() - started

    def _play_round(self, round_: Round, budget: int) -> RoundOutcome | None:
        """Play one round; None when the budget ran out inside it (the round is not observed)."""
        learning_started = self.schedule.learning_started
        seeds = [
            derive_seed(self.config.seed, _EVAL_STREAM, round_.round_id, k)
            for k in range(len(round_.pre_eval_tasks))
        ]
        pre = [self._evaluate(task, seed) for task, seed in zip(round_.pre_eval_tasks, seeds, strict=True)]
        staged = self.curriculum.filters(round_)
        returns: list[float] = []
        episodes: list[list[Transition]] = []
        end_steps: list[int] = []
        train_steps = 0
        for task in round_.train_tasks:
            played = self._train_episode(task, budget, stage=staged)
            if played is None:
                return None
            episode_return, transitions = played
            returns.append(episode_return)
            episodes.append(transitions)
            end_steps.append(self.state.train_steps)
            train_steps += len(transitions)
            self.state.train_episodes += 1
        kept = self.curriculum.select(round_, returns) if staged else [True] * len(returns)
        for keep, transitions in zip(kept, episodes, strict=True):
            if staged and keep:
                self.replay.add_rows(self.replay.rows_of(transitions))
                self.state.transitions_committed += len(transitions)
            elif staged:
                self.state.transitions_discarded += len(transitions)
        post_seeds = seeds[: len(round_.post_eval_tasks)]
        post = [
            self._evaluate(task, seed) for task, seed in zip(round_.post_eval_tasks, post_seeds, strict=True)
        ]
        scores: tuple[float, ...] = ()
        if self.curriculum.episode_score is not None:
            scores = tuple(
                float(self.agent.td_errors(self.replay.rows_of(t)).mean()) for t in episodes
            )
        eval_steps = sum(steps for _, steps in pre) + sum(steps for _, steps in post)
        self.state.eval_steps += eval_steps
        played = zip(round_.train_tasks, returns, kept, episodes, end_steps, strict=True)
        for task, ret, keep, transitions, end_step in played:
            self.state.episodes.append(
                {
                    "step": end_step,
                    "stage": "train",
                    "round_kind": round_.kind,
                    "round": round_.round_id,
                    **{k: float(v) for k, v in task.items()},
                    "return": ret,
                    "length": len(transitions),
                    "kept": int(keep),
                }
            )
        return RoundOutcome(
            round_id=round_.round_id,
            train_returns=tuple(returns),
            pre_eval_returns=tuple(r for r, _ in pre),
            post_eval_returns=tuple(r for r, _ in post),
            train_steps=train_steps,
            eval_steps=eval_steps,
            learning_started=learning_started,
            train_scores=scores,
        )

    def _train_episode(
        self, task: dict[str, Any], budget: int, *, stage: bool
    ) -> tuple[float, list[Transition]] | None:
        """One exploring episode; its transitions go to the replay as played unless ``stage``."""
        cfg, agent, state = self.config, self.agent, self.state
        seed = derive_seed(cfg.seed, _TRAIN_STREAM, state.train_episodes)
        obs, _ = self.env.reset(seed=seed, options=dict(task))
        agent.reset_noise()
        transitions: list[Transition] = []
        total = 0.0
        while True:
            if state.train_steps >= budget:
                return None
            action = agent.act(obs, explore=True)
            next_obs, reward, terminated, truncated, _ = self.env.step(action)
            transitions.append((obs, action, float(reward), next_obs, bool(terminated)))
            if not stage:
                self.replay.add(obs, action, float(reward), next_obs, bool(terminated))
                state.transitions_written += 1
            state.train_steps += 1
            total += float(reward)
            self._learn_on_schedule()
            obs = next_obs
            if terminated or truncated:
                return total, transitions

    def _learn_on_schedule(self) -> None:
        """Count one training step and make the updates that fall due (the equal-learning rule)."""
        for _ in range(self.schedule.advance(1, self.replay.size).updates):
            self.agent.update(self.replay)

    def _evaluate(self, task: dict[str, Any], seed: int) -> tuple[float, int]:
        """One greedy episode (stores nothing, updates nothing): its return and steps."""
        obs, _ = self.env.reset(seed=seed, options=dict(task))
        total, steps = 0.0, 0
        while True:
            obs, reward, terminated, truncated, _ = self.env.step(self.agent.act(obs, explore=False))
            total += float(reward)
            steps += 1
            if terminated or truncated:
                return total, steps

    def _record_curriculum(self, round_: Round) -> None:
        row: dict[str, Any] = {
            "round": round_.round_id,
            "kind": round_.kind,
            "train_steps": self.state.train_steps,
        }
        space = self.curriculum.task_space
        for name, probs in self.curriculum.probabilities().items():
            for value, p in zip(space.values(name), probs, strict=True):
                row[f"p_{name}={value}"] = float(p)
        self.state.curriculum.append(row)

    # --- state ---------------------------------------------------------------------------------------

    def _save(self) -> None:
        save_checkpoint(
            self.run.checkpoint,
            {
                "kind": "controls",
                "agent": self.agent.state_dict(),
                "replay": self.replay.state_dict(),
                "curriculum": self.curriculum.state_dict(),
                "loop": self.state.to_dict(),
                "schedule": self.schedule.state_dict(),
            },
        )
        self._write_records()

    def _load(self, data: dict[str, Any]) -> None:
        if data.get("kind") != "controls":
            raise CheckpointError(f"{self.run.checkpoint} is not a controls checkpoint")
        self.agent.load_state_dict(data["agent"])
        replay = saved_replay(data)
        if replay is None:
            raise CheckpointError(f"{self.run.checkpoint} holds no replay; delete it to retrain the run")
        self.replay.load_state_dict(replay)
        self.curriculum.load_state_dict(data["curriculum"])
        self.state = LoopState(**data["loop"])
        self.schedule.load_state_dict(data["schedule"])

    def _write_records(self) -> None:
        atomic_write_text(self.run.episodes, rows_csv(self.state.episodes))
        atomic_write_text(self.run.curriculum, rows_csv(self.state.curriculum))

    def _finish(self) -> dict[str, Any]:
        self._write_records()
        started = time.perf_counter()
        rows = play_test_grid(self.agent, self.config.task)
        write_evaluation(self.run.evaluation, self.config.task, rows)
        state = self.state
        learning_start = self.schedule.learning_start_step
        metadata = run_metadata(
            finished=True,
            task=self.config.task,
            method=self.config.method,
            seed=self.config.seed,
            learning={
                "updates": self.agent.updates,
                "learning_started_step": learning_start,
                "train_steps": state.train_steps,
                "eval_steps": state.eval_steps,
                "train_episodes": state.train_episodes,
                "transitions_written": state.transitions_written,
                "transitions_committed": state.transitions_committed,
                "transitions_discarded": state.transitions_discarded,
                "replay_size": self.replay.size,
            },
            train_seconds=round(state.seconds, 2),
            test_seconds=round(time.perf_counter() - started, 2),
        )
        save_checkpoint(
            self.run.agent, {"kind": "controls-agent", "agent": self.agent.state_dict()}
        )
        atomic_write_json(self.run.metadata, metadata)
        self.run.checkpoint.unlink(missing_ok=True)
        return metadata


def train_agent(config: ControlsConfig, run_dir: Path) -> dict[str, Any]:
    """Train and test one agent in ``run_dir`` (resuming it if it holds a checkpoint); its metadata."""
    return ControlsTrainer(config, run_dir).run_to_end()
