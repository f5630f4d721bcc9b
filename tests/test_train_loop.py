"""The training loop on real subprocess workers (scripted envs), a real agent and real curricula."""

from __future__ import annotations

import functools
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from rainbow.agent import RainbowAgent, replay_for
from rainbow.config import get_preset
from sonic_rgc.controls.config import ControlsConfig
from sonic_rgc.controls.ddpg import DDPGConfig
from sonic_rgc.controls.train import ControlsTrainer
from sonic_rgc.curricula import EPOptOptions
from sonic_rgc.curricula.base import TaskSpace
from sonic_rgc.curricula.registry import make_curriculum
from sonic_rgc.envs import EnvFactory, EnvOptions
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.levels import Level
from sonic_rgc.train.learner import RainbowLearner
from sonic_rgc.train.loop import Counters, FinishedEpisode, LoopHooks, TrainingLoop, evaluation_seed
from tests.scripted_envs import ScriptedEnvFactory

LEVELS = [Level("ScriptedGame-Genesis", f"Level{i}") for i in range(1, 4)]
EPISODE_STEPS = 10
"""Scripted episodes end at frame 40: 10 agent steps of 4 frames."""


def tiny_agent(seed: int = 0) -> RainbowAgent:
    config = get_preset("cpu").replace(
        hidden_size=32,
        replay_capacity=4_000,
        learning_starts_transitions=40,
        batch_size=8,
        target_update_steps=50,
    )
    return RainbowAgent(config, num_actions=7, device="cpu", seed=seed)


class Recorder:
    """Hooks that record what the loop reports, and optionally checkpoint at given steps."""

    def __init__(self, loop_ref: list, checkpoint_at: tuple[int, ...] = ()) -> None:
        self.episodes: list[FinishedEpisode] = []
        self.saves: list[dict] = []
        self.outcomes: list = []
        self.updates = 0
        self._loop_ref = loop_ref
        self._due = list(checkpoint_at)

    def hooks(self) -> LoopHooks:
        return LoopHooks(
            on_episode=self.episodes.append,
            on_iteration=self.on_iteration,
            checkpoint_due=lambda: bool(self._due) and self._loop_ref[0].counters.train_steps >= self._due[0],
            save_checkpoint=self.save,
            on_round=lambda round_, outcome: self.outcomes.append(outcome),
        )

    def on_iteration(self, train_steps: int, metrics: list[dict]) -> None:
        self.updates += len(metrics)

    def save(self) -> None:
        loop = self._loop_ref[0]
        self._due.pop(0)
        self.saves.append(
            {
                "step": loop.counters.train_steps,
                "busy": sum(lane.episode is not None for lane in loop.lanes),
                "open_replay_episodes": loop.learner.replay.open_episodes,
                "rounds_in_flight": len(loop.rounds),
            }
        )


def run_loop(
    curriculum_name: str,
    total_steps: int,
    *,
    options=None,
    num_envs: int = 2,
    checkpoint_at=(),
    charge_eval_steps: bool = False,
    factory=None,
    before_run=None,
    agent=None,
    levels=LEVELS,
    **loop_options,
):
    agent = agent or tiny_agent()
    curriculum = make_curriculum(curriculum_name, TaskSpace({"level": levels}), seed=3, options=options)
    factory = factory or ScriptedEnvFactory(terminate_at_frame=4 * EPISODE_STEPS)
    ref: list = []
    recorder = Recorder(ref, checkpoint_at)
    with EnvWorkers(factory, num_envs=num_envs, seed=5) as workers:
        loop = TrainingLoop(
            learner=RainbowLearner(agent, replay_for(agent)),
            curriculum=curriculum,
            workers=workers,
            counters=Counters(),
            total_steps=total_steps,
            charge_eval_steps=charge_eval_steps,
            level_of=lambda task: task["level"],
            evaluation_seed=loop_options.pop("evaluation_seed", functools.partial(evaluation_seed, 0)),
            hooks=recorder.hooks(),
            **loop_options,
        )
        ref.append(loop)
        if before_run is not None:
            before_run(loop, workers)
        loop.run_to_budget()
    return loop, recorder, curriculum


def test_joint_spends_exactly_the_budget_and_commits_every_finished_episode() -> None:
    loop, rec, curriculum = run_loop("joint", total_steps=95)
    assert loop.counters.train_steps == 95
    assert loop.counters.eval_steps == 0
    finished = [e for e in rec.episodes if e.episode.is_train]
    # Two workers in lockstep: 8 episodes end by step 80; the last 15 steps leave two partial ones.
    assert len(finished) == 8
    assert all(e.kept for e in finished)
    assert all(e.length_steps == EPISODE_STEPS for e in finished)
    # Joint writes through: every transition of the finished episodes is sampleable, and of the two
    # partial ones (8 and 7 steps) those whose 3-step window is complete.
    n = loop.learner.agent.config.n_step
    assert loop.counters.transitions_committed == loop.counters.transitions_discarded == 0
    assert loop.counters.transitions_written == 95
    assert len(loop.learner.replay) == 8 * EPISODE_STEPS + (8 - n + 1) + (7 - n + 1)
    assert loop.learner.replay.open_episodes == 0
    assert loop.learner.agent.steps == 95
    agent = loop.learner.agent
    assert 40 <= agent.learning_start_replay_size < 40 + 2 * (n + 1)
    period = agent.config.update_period_steps
    assert rec.updates == agent.updates == (95 - agent.learning_start_step) // period
    assert curriculum.state_dict()["rounds_observed"] == 8


def test_rgc_evaluations_are_counted_apart_and_never_enter_the_replay() -> None:
    loop, rec, curriculum = run_loop("rgc", total_steps=60, options={"episodes_per_round": 2})
    kinds = [e.episode.stage for e in rec.episodes]
    assert loop.counters.train_steps == 60
    # Three rounds trained (2 episodes x 10 steps each); the budget ran out before the third
    # round's post-evaluation, so two rounds were observed.
    assert loop.counters.rounds == 2
    assert kinds.count("pre_eval") == 6 and kinds.count("post_eval") == 4
    assert loop.counters.eval_steps == 10 * EPISODE_STEPS
    assert len(loop.learner.replay) == 6 * EPISODE_STEPS
    # A round's stages run in order: pre-evaluation, training, post-evaluation.
    first_round = [e.episode.stage for e in rec.episodes if e.episode.round_id == 0]
    assert first_round == ["pre_eval", "pre_eval", "train", "train", "post_eval", "post_eval"]
    assert curriculum.eval_steps == 8 * EPISODE_STEPS  # the observed rounds' evaluations


def test_charging_evaluation_steps_shrinks_the_training_budget() -> None:
    loop, _, _ = run_loop("rgc", total_steps=60, options={"episodes_per_round": 2}, charge_eval_steps=True)
    assert loop.counters.train_steps + loop.counters.eval_steps == 60
    assert loop.counters.train_steps == 20


def test_epopt_keeps_only_the_worst_fraction_after_warm_up() -> None:
    options = {"batch_episodes": 4, "epsilon": 0.25, "warmup_fraction": 0.5}
    loop, rec, _ = run_loop("epopt", total_steps=160, options=options)
    train = [e for e in rec.episodes if e.episode.is_train]
    by_round: dict[int, list[bool]] = {}
    for e in train:
        by_round.setdefault(e.episode.round_id, []).append(e.kept)
    kept_counts = [sum(v) for _, v in sorted(by_round.items())]
    assert kept_counts == [4, 4, 1, 1]  # 40-step batches: rounds 0 and 1 start before half the budget
    assert len(loop.learner.replay) == sum(kept_counts) * EPISODE_STEPS


def test_checkpoints_are_taken_with_nothing_in_flight() -> None:
    loop, rec, _ = run_loop("rgc", total_steps=100, options={"episodes_per_round": 2}, checkpoint_at=(25, 70))
    assert [s["busy"] for s in rec.saves] == [0, 0]
    assert [s["open_replay_episodes"] for s in rec.saves] == [0, 0]
    assert [s["rounds_in_flight"] for s in rec.saves] == [0, 0]
    assert all(s["step"] % 20 == 0 and s["step"] >= due for s, due in zip(rec.saves, (25, 70), strict=True))
    assert loop.counters.train_steps == 100


def test_a_killed_worker_reruns_its_episode() -> None:
    killed = []

    def kill_after_first_steps(loop: TrainingLoop, workers: EnvWorkers) -> None:
        original = loop._iterate

        def iterate() -> None:
            original()
            if not killed and loop.counters.train_steps >= 6:
                pid = workers.pids[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        loop._iterate = iterate

    # EPOpt stages its adversarial batches (here every batch, keeping all), so the killed episode
    # must leave nothing in the replay.
    options = {"batch_episodes": 2, "warmup_fraction": 0.0, "epsilon": 1.0}
    loop, rec, _ = run_loop("epopt", total_steps=60, options=options, before_run=kill_after_first_steps)
    assert killed
    assert loop.counters.failed_episodes == 1
    assert loop.counters.train_steps == 60
    finished = [e for e in rec.episodes if e.episode.is_train]
    assert all(e.length_steps == EPISODE_STEPS for e in finished)
    assert len(loop.learner.replay) == len(finished) * EPISODE_STEPS


def test_evaluation_episodes_can_be_cut_short() -> None:
    agent = tiny_agent()
    curriculum = make_curriculum(
        "rgc", TaskSpace({"level": LEVELS}), seed=3, options={"episodes_per_round": 2}
    )
    ref: list = []
    recorder = Recorder(ref)
    with EnvWorkers(ScriptedEnvFactory(terminate_at_frame=4 * EPISODE_STEPS), num_envs=2, seed=5) as workers:
        loop = TrainingLoop(
            learner=RainbowLearner(agent, replay_for(agent)),
            curriculum=curriculum,
            workers=workers,
            counters=Counters(),
            total_steps=40,
            charge_eval_steps=False,
            level_of=lambda task: task["level"],
            evaluation_seed=functools.partial(evaluation_seed, 0),
            hooks=recorder.hooks(),
            eval_max_steps=3,
        )
        ref.append(loop)
        loop.run_to_budget()
    evals = [e for e in recorder.episodes if not e.episode.is_train]
    trains = [e for e in recorder.episodes if e.episode.is_train]
    assert evals and all(e.length_steps == 3 for e in evals)
    # The scripted env pays 1 per frame: 3 agent steps of 4 frames are worth 12.
    assert all(e.contest_return == 12.0 for e in evals)
    assert all(e.length_steps == EPISODE_STEPS for e in trains)
    assert loop.counters.eval_steps == 3 * len(evals)


# --- equal learning and paired payoffs on the synthetic backend ----------------------------------

SYNTHETIC_LEVELS = [
    Level("SonicTheHedgehog-Genesis-v0", state)
    for state in ("GreenHillZone.Act1", "MarbleZone.Act2", "SpringYardZone.Act3")
]


def run_synthetic(
    curriculum_name: str, total_steps: int, *, options=None, config=None, eval_greedy=True, varied=False
):
    """A loop on synthetic Sonic levels (episodes cut at 30 steps), recording every round's outcome.

    varied: map the network's choice, shifted by a checksum of the observation, onto actions that
    move, so that even an untrained greedy policy (which picks one action everywhere) changes its
    action as the screen changes and sticky actions matter."""
    config = config or get_preset("cpu").replace(
        hidden_size=32, replay_capacity=4_000, learning_starts_transitions=200, batch_size=8
    )
    agent = RainbowAgent(config, num_actions=7, device="cpu", seed=0)
    if varied:
        network_choice = agent._argmax_q

        def varied_choice(obs: np.ndarray, noisy: bool) -> np.ndarray:
            checksum = obs.reshape(len(obs), -1)[:, ::97].astype(np.int64).sum(1)
            moving = np.array([1, 3, 6])  # RIGHT, RIGHT+DOWN, B (jump): the screen keeps changing
            return moving[(network_choice(obs, noisy) + checksum) % len(moving)]

        agent._argmax_q = varied_choice
    loop, recorder, _ = run_loop(
        curriculum_name,
        total_steps,
        options=options,
        factory=EnvFactory(backend="synthetic", options=EnvOptions(time_limit_steps=30)),
        agent=agent,
        levels=SYNTHETIC_LEVELS,
        eval_greedy=eval_greedy,
        evaluation_seed=functools.partial(evaluation_seed, 11),
    )
    return loop, recorder, recorder.outcomes


def test_every_curriculum_gets_the_same_updates_from_the_same_replay_size() -> None:
    budget = 600
    runs = {
        "joint": run_synthetic("joint", budget),
        "rgc": run_synthetic("rgc", budget),
        "epopt": run_synthetic("epopt", budget, options={"batch_episodes": 5, "warmup_fraction": 0.5}),
    }
    epopt_loop, epopt_rec, _ = runs["epopt"]
    kept = [e.kept for e in epopt_rec.episodes if e.episode.is_train]
    assert not all(kept), "the budget must hold an adversarial batch that drops episodes"
    assert epopt_loop.counters.transitions_committed > 0 and epopt_loop.counters.transitions_discarded > 0
    agents = {name: loop.learner.agent for name, (loop, _, _) in runs.items()}
    starts = {name: a.learning_start_replay_size for name, a in agents.items()}
    updates = {name: a.updates for name, a in agents.items()}
    n_step, period = agents["joint"].config.n_step, agents["joint"].config.update_period_steps
    assert all(200 <= size < 200 + 2 * (n_step + 1) for size in starts.values()), starts
    # Learning starts within one iteration's transitions, so the counts differ by at most a batch's
    # worth of transitions (8 / 2 = 4 updates), whatever each curriculum keeps.
    assert max(updates.values()) - min(updates.values()) <= 8 // period, updates
    assert min(updates.values()) >= (budget - 200 - 2 * (n_step + 1)) // period - 1, updates
    for loop, rec, _ in runs.values():
        assert rec.updates == loop.learner.agent.updates and loop.learner.agent.updates_owed == 0
        c = loop.counters  # every training transition is written through, or staged then committed or not
        assert c.transitions_written + c.transitions_committed + c.transitions_discarded == c.train_steps


@pytest.mark.parametrize("eval_greedy", [True, False])
def test_a_round_without_an_update_pays_a_paired_difference_of_exactly_zero(eval_greedy: bool) -> None:
    never = get_preset("cpu").replace(
        hidden_size=32, replay_capacity=4_000, learning_starts_transitions=10**6
    )
    _, _, outcomes = run_synthetic("rgc", 240, config=never, eval_greedy=eval_greedy, varied=True)
    assert len(outcomes) >= 3
    for outcome in outcomes:
        assert not outcome.learning_started
        assert outcome.post_eval_returns == outcome.pre_eval_returns
    # The pairs are not equal by accident: sticky actions make different seeds play differently.
    pre_returns = {r for o in outcomes for r in o.pre_eval_returns}
    assert len(pre_returns) > 1, pre_returns
    # Learning has started, but no update falls due inside the run: still exactly 0, and paid.
    idle = never.replace(learning_starts_transitions=0, update_period_steps=10**6)
    _, _, outcomes = run_synthetic("rgc", 240, config=idle, eval_greedy=eval_greedy, varied=True)
    assert all(o.post_eval_returns == o.pre_eval_returns for o in outcomes)
    assert [o.learning_started for o in outcomes][1:] == [True] * (len(outcomes) - 1)


# --- both tracks on the one round runner ----------------------------------------------------------


def _staged_lengths(episodes: list[tuple[str, int, bool]]) -> tuple[int, int]:
    """(committed, discarded) transitions of finished training episodes of adversarial rounds, from
    (round kind, length, kept) records."""
    committed = sum(length for kind, length, kept in episodes if kind == "adversarial" and kept)
    dropped = sum(length for kind, length, kept in episodes if kind == "adversarial" and not kept)
    return committed, dropped


def test_both_tracks_count_transitions_as_the_one_runner_does(tmp_path: Path) -> None:
    """The Sonic track (Rainbow, subprocess workers) and the controls track (DDPG, in process) run on
    the same TrainingLoop, so its counters mean the same in both: ``transitions_written`` counts the
    write-through steps only, ``transitions_committed`` the staged steps that select kept."""
    loop, rec, _ = run_synthetic("epopt", 360, options={"batch_episodes": 4, "warmup_fraction": 0.3})
    sonic = [(e.episode.round_kind, e.length_steps, bool(e.kept)) for e in rec.episodes if e.episode.is_train]
    config = ControlsConfig(
        task="cartpole", method="epopt", train_steps=900, learning_starts_transitions=300,
        epopt=EPOptOptions(epsilon=0.5, batch_episodes=4, warmup_fraction=0.3),
        ddpg=DDPGConfig(hidden=(16, 16)),
    )  # fmt: skip
    trainer = ControlsTrainer(config, tmp_path / "controls")
    learning = trainer.run_to_end()["learning"]
    controls = [(r["round_kind"], r["length"], bool(r["kept"])) for r in trainer.records.episodes]
    for episodes, counters in ((sonic, loop.counters), (controls, trainer.counters)):
        committed, dropped = _staged_lengths(episodes)
        assert committed > 0 and dropped > 0, "the budget must hold an adversarial batch that drops episodes"
        assert counters.transitions_committed == committed
        # what is not staged is written through; dropped also counts a staged batch the budget cut off
        assert counters.transitions_discarded >= dropped
        staged = counters.transitions_committed + counters.transitions_discarded
        assert counters.transitions_written == counters.train_steps - staged
        written = sum(length for kind, length, _ in episodes if kind != "adversarial")
        assert counters.transitions_written >= written  # and the part of an episode the budget cut
    assert learning["transitions_written"] == trainer.counters.transitions_written
