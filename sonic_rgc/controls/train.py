"""The controls training run: one DDPG agent, one environment, rounds of a curriculum; resumable.

The rounds are run by the one round runner of both tracks (:class:`sonic_rgc.train.loop.TrainingLoop`),
with the DDPG learner (:mod:`sonic_rgc.controls.learner`) and the task environment in this process
(:mod:`sonic_rgc.controls.inprocess`) as its parts, so the protocol is the Sonic track's:

- **Equal learning.** :class:`rainbow.schedule.UpdateSchedule`, the Rainbow agent's own rule:
  updates start when the replay holds ``learning_starts_transitions`` and then fall due once every
  ``update_period_steps`` *training* steps, whatever the method; evaluation episodes make no update
  and store nothing. Every method's agent therefore makes the same number of updates in the same
  budget (``metadata.json`` records it). In one process the updates due for a step are made as soon
  as its transition is stored, before the next action.
- **EPOpt's filtering.** A round the curriculum ``filters`` (an adversarial batch) has its episodes
  staged; when the batch has been played, ``select`` names the worst ones and only those enter the
  replay. Learning goes on during the batch, on the replay as it was.
- **Paired evaluations.** RgC's k-th pre- and post-evaluation episodes start from the same seed and
  act greedily, so without an update in between their returns are equal (the payoff is the effect of
  the training episodes alone).
- **Budget.** Training stops at ``budget_steps`` training steps, inside an episode if need be; a round
  cut short is not observed (EPOpt's staged batch is dropped).

Checkpoints are taken between rounds: the agent, its replay and schedule, the curriculum, the loop's
counters and the records so far, in one atomic file. A run killed at any moment resumes from its last
checkpoint and, since everything is seeded and the CPU arithmetic is deterministic, ends exactly as an
uninterrupted run would. When training ends, the agent is tested on every setting of the test grid
(:mod:`sonic_rgc.controls.evaluation`) and the run is marked finished. ``episodes.csv`` holds the
training episodes (evaluation episodes make no update and are not recorded).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rainbow.schedule import UpdateSchedule
from sonic_rgc.controls.config import ControlsConfig
from sonic_rgc.controls.ddpg import DDPGAgent, Replay
from sonic_rgc.controls.envs import TaskEnv, make_env
from sonic_rgc.controls.evaluation import play_test_grid, rows_csv, write_evaluation
from sonic_rgc.controls.inprocess import InProcessEnvs
from sonic_rgc.controls.learner import DDPGLearner
from sonic_rgc.curricula import Curriculum, Round, RoundOutcome, make_curriculum
from sonic_rgc.errors import CheckpointError, ConfigError
from sonic_rgc.fsutil import DirLock, atomic_write_json, atomic_write_text, ensure_dir
from sonic_rgc.rundir import ControlsRunDir
from sonic_rgc.seeding import derive_seed
from sonic_rgc.train.checkpoint import load_checkpoint, save_checkpoint, saved_replay
from sonic_rgc.train.loop import Counters, FinishedEpisode, LoopHooks, TrainingLoop
from sonic_rgc.train.metadata import run_metadata

_EVAL_STREAM = "controls-rgc-eval"


@dataclass
class Records:
    """What the run writes besides the agent: its seconds of training and its CSV rows so far."""

    seconds: float = 0.0
    episodes: list[dict[str, Any]] = field(default_factory=list)
    """``episodes.csv``'s rows: the training episodes, in the order they ended."""
    curriculum: list[dict[str, Any]] = field(default_factory=list)
    """``curriculum.csv``'s rows: the curriculum's sampling probabilities after each observed round
    (``step``, ``round``, ``round_kind``, then ``p_<variable>=<value>``)."""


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
        self.counters = Counters()
        self.records = Records()
        self.schedule = UpdateSchedule(
            learning_starts=config.learning_starts_transitions,
            update_period_steps=config.update_period_steps,
            batch_size=config.ddpg.batch_size,
        )
        """The equal-learning rule's clock (DDPG has soft target updates, so no target copies)."""
        self._last_checkpoint_step = 0
        self._started = 0.0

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
        seed = self.config.seed
        loop = TrainingLoop(
            learner=DDPGLearner(self.agent, self.replay, self.schedule),
            curriculum=self.curriculum,
            workers=InProcessEnvs([self.env], seed, first_train_episode=self.counters.train_episodes),
            counters=self.counters,
            total_steps=self.config.budget_steps,
            charge_eval_steps=False,
            level_of=dict,
            hooks=LoopHooks(
                on_episode=self._record_episode,
                on_iteration=lambda train_steps, metrics: None,
                checkpoint_due=self._checkpoint_due,
                save_checkpoint=self._save,
                on_round=self._record_curriculum,
            ),
            evaluation_seed=lambda round_id, index: derive_seed(seed, _EVAL_STREAM, round_id, index),
            overlap_learning=False,
        )
        self._last_checkpoint_step = self.counters.train_steps
        self._started = time.perf_counter()
        loop.run_to_budget()
        self._count_seconds()

    def _checkpoint_due(self) -> bool:
        steps = self.counters.train_steps - self._last_checkpoint_step
        return steps >= self.config.checkpoint_interval_steps

    def _count_seconds(self) -> None:
        now = time.perf_counter()
        self.records.seconds += now - self._started
        self._started = now

    def _record_episode(self, finished: FinishedEpisode) -> None:
        episode = finished.episode
        if not episode.is_train:
            return
        self.records.episodes.append(
            {
                "step": finished.step,
                "stage": "train",
                "round_kind": episode.round_kind,
                "round": episode.round_id,
                **{k: float(v) for k, v in episode.level.items()},
                "return": finished.contest_return,
                "length": finished.length_steps,
                "kept": int(bool(finished.kept)),
            }
        )

    def _record_curriculum(self, round_: Round, outcome: RoundOutcome) -> None:
        row: dict[str, Any] = {
            "step": self.counters.train_steps,
            "round": round_.round_id,
            "round_kind": round_.kind,
        }
        space = self.curriculum.task_space
        for name, probs in self.curriculum.probabilities().items():
            for value, p in zip(space.values(name), probs, strict=True):
                row[f"p_{name}={value}"] = float(p)
        self.records.curriculum.append(row)

    # --- state ---------------------------------------------------------------------------------------

    def _save(self) -> None:
        self._count_seconds()
        self._last_checkpoint_step = self.counters.train_steps
        save_checkpoint(
            self.run.checkpoint,
            {
                "kind": "controls",
                "agent": self.agent.state_dict(),
                "replay": self.replay.state_dict(),
                "curriculum": self.curriculum.state_dict(),
                "counters": dataclasses.asdict(self.counters),
                "records": dataclasses.asdict(self.records),
                "schedule": self.schedule.state_dict(),
            },
        )
        self._write_records()

    def _load(self, data: dict[str, Any]) -> None:
        if data.get("kind") != "controls":
            raise CheckpointError(f"{self.run.checkpoint} is not a controls checkpoint")
        if "counters" not in data:
            raise CheckpointError(
                f"{self.run.checkpoint} was written before the controls track ran on the round runner; "
                "delete it to retrain the run"
            )
        self.agent.load_state_dict(data["agent"])
        replay = saved_replay(data)
        if replay is None:
            raise CheckpointError(f"{self.run.checkpoint} holds no replay; delete it to retrain the run")
        self.replay.load_state_dict(replay)
        self.curriculum.load_state_dict(data["curriculum"])
        self.counters = Counters(**data["counters"])
        self.records = Records(**data["records"])
        self.schedule.load_state_dict(data["schedule"])

    def _write_records(self) -> None:
        atomic_write_text(self.run.episodes, rows_csv(self.records.episodes))
        atomic_write_text(self.run.curriculum, rows_csv(self.records.curriculum))

    def _finish(self) -> dict[str, Any]:
        self._write_records()
        started = time.perf_counter()
        rows = play_test_grid(self.agent, self.config.task)
        write_evaluation(self.run.evaluation, self.config.task, rows)
        counters = self.counters
        learning_start = self.schedule.learning_start_step
        metadata = run_metadata(
            finished=True,
            task=self.config.task,
            method=self.config.method,
            seed=self.config.seed,
            learning={
                "updates": self.agent.updates,
                "learning_started_step": learning_start,
                "train_steps": counters.train_steps,
                "eval_steps": counters.eval_steps,
                "train_episodes": counters.train_episodes,
                "transitions_written": counters.transitions_written,
                "transitions_committed": counters.transitions_committed,
                "transitions_discarded": counters.transitions_discarded,
                "replay_size": self.replay.size,
            },
            train_seconds=round(self.records.seconds, 2),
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
