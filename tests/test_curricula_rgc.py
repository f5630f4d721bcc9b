"""RgC: round structure, paired payoff, bandit update, exact restore, and a non-stationary simulation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sonic_rgc.curricula.base import RoundOutcome, TaskSpace
from sonic_rgc.curricula.exp3s import MultiExp3S, PayoffScaler
from sonic_rgc.curricula.joint import JointSampling
from sonic_rgc.curricula.rgc import RewardGuidedCurriculum, RgCOptions
from sonic_rgc.errors import ConfigError

SPACE = TaskSpace({"level": [f"L{i}" for i in range(5)]})


def _rgc(space: TaskSpace = SPACE, seed: int = 0, **options) -> RewardGuidedCurriculum:
    return RewardGuidedCurriculum(space, seed=seed, options=RgCOptions(**options))


def _outcome(round_, pre, post, train=None, steps=(30, 20)):
    k = len(round_.train_tasks)
    train = tuple(train if train is not None else [0.0] * k)
    return RoundOutcome(
        round_.round_id, train, tuple(pre), tuple(post), train_steps=steps[0], eval_steps=steps[1]
    )


def test_round_trains_and_evaluates_on_the_chosen_task():
    curriculum = _rgc(episodes_per_round=3)
    round_ = curriculum.next_round(0.0)
    assert round_.kind == "bandit" and len(round_.train_tasks) == 3
    assert len(set(map(str, round_.train_tasks))) == 1
    assert round_.pre_eval_tasks == round_.post_eval_tasks == round_.train_tasks


def test_distribution_scope_evaluates_the_same_uniform_tasks_before_and_after():
    curriculum = _rgc(episodes_per_round=4, eval_scope="distribution", seed=2)
    seen = set()
    for _ in range(30):
        round_ = curriculum.next_round(0.0)
        assert round_.pre_eval_tasks == round_.post_eval_tasks and len(round_.pre_eval_tasks) == 4
        seen.update(t["level"] for t in round_.pre_eval_tasks)
        curriculum.observe(_outcome(round_, [0.0] * 4, [0.0] * 4))
    assert seen == set(SPACE.values("level"))


def test_rgc_is_sequential():
    curriculum = _rgc()
    assert curriculum.sequential is True
    round_ = curriculum.next_round(0.0)
    with pytest.raises(RuntimeError, match="observe round 0"):
        curriculum.next_round(0.0)
    with pytest.raises(ValueError, match="expected 2 training"):
        curriculum.observe(_outcome(round_, [0.0], [1.0]))
    curriculum.observe(_outcome(round_, [0.0, 0.0], [1.0, 1.0]))
    curriculum.next_round(0.0)


def test_payoff_is_paired_mean_gain_scaled_then_applied_to_the_bandit():
    space = TaskSpace({"mass": [1.0, 2.0], "length": [0.5, 1.0, 1.5]})
    curriculum = _rgc(space, seed=4, episodes_per_round=2, eta=0.7, epsilon=0.2, beta=0.1)
    bandit = MultiExp3S(space.sizes, epsilon=0.2, beta=0.1, eta=0.7)
    scaler = PayoffScaler()
    rng = np.random.default_rng(0)
    for _ in range(12):
        round_ = curriculum.next_round(0.0)
        choice = space.index(round_.train_tasks[0])
        pre, post = rng.normal(size=2), rng.normal(size=2) + 1.0
        curriculum.observe(_outcome(round_, pre, post))
        raw = float(np.mean(post - pre))
        assert curriculum.metrics()["raw_payoff"] == pytest.approx(raw)
        bandit.update(choice, scaler.scale(raw))
    for got, want in zip(curriculum.probabilities().values(), bandit.probabilities(), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_a_round_before_learning_started_pays_the_bandit_nothing():
    curriculum = _rgc(seed=1)
    before = curriculum.probabilities()["level"].copy()
    round_ = curriculum.next_round(0.0)
    outcome = _outcome(round_, [0.0, 0.0], [500.0, 500.0])
    curriculum.observe(RoundOutcome(**{**outcome.__dict__, "learning_started": False}))
    np.testing.assert_array_equal(curriculum.probabilities()["level"], before)
    metrics = curriculum.metrics()
    assert metrics["bandit_updates"] == 0 and metrics["unpaid_rounds"] == 1
    assert metrics["rounds"] == 1  # counted as a round, not as a bandit step
    restored = _rgc(seed=1)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    assert restored.metrics()["unpaid_rounds"] == 1
    for gain in (500.0, -100.0, 900.0):
        round_ = curriculum.next_round(0.0)
        curriculum.observe(_outcome(round_, [0.0, 0.0], [gain, gain]))
    assert curriculum.metrics()["bandit_updates"] == 3
    assert not np.array_equal(curriculum.probabilities()["level"], before)


def test_evaluation_steps_are_counted_apart():
    curriculum = _rgc()
    for _ in range(4):
        round_ = curriculum.next_round(0.0)
        curriculum.observe(_outcome(round_, [0.0, 0.0], [1.0, 2.0], steps=(300, 600)))
    assert (curriculum.train_steps, curriculum.eval_steps) == (1200, 2400)
    assert curriculum.metrics()["eval_episodes"] == 16


def _drive(curriculum, rounds, rng):
    choices = []
    for _ in range(rounds):
        round_ = curriculum.next_round(0.3)
        choices.append(SPACE.index(round_.train_tasks[0]))
        curriculum.observe(_outcome(round_, rng.normal(size=2), rng.normal(size=2)))
    return choices


def test_restore_mid_run_makes_the_same_next_choices():
    curriculum = _rgc(seed=5, reservoir_size=7, eval_scope="distribution")
    _drive(curriculum, 20, np.random.default_rng(1))
    restored = _rgc(seed=0, reservoir_size=7, eval_scope="distribution")
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    rng_a, rng_b = np.random.default_rng(2), np.random.default_rng(2)
    for _ in range(15):
        a, b = curriculum.next_round(0.5), restored.next_round(0.5)
        assert a == b
        curriculum.observe(_outcome(a, rng_a.normal(size=2), rng_a.normal(size=2)))
        restored.observe(_outcome(b, rng_b.normal(size=2), rng_b.normal(size=2)))
    for name in SPACE.names:
        np.testing.assert_array_equal(curriculum.probabilities()[name], restored.probabilities()[name])


def test_a_round_pending_at_checkpoint_time_can_be_rerun_after_restore():
    curriculum = _rgc(seed=6)
    _drive(curriculum, 3, np.random.default_rng(0))
    pending = curriculum.next_round(0.4)
    restored = _rgc(seed=6)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    assert restored.pending_round() == pending
    restored.observe(_outcome(pending, [0.0, 0.0], [1.0, 1.0]))
    curriculum.observe(_outcome(pending, [0.0, 0.0], [1.0, 1.0]))
    assert restored.next_round(0.5) == curriculum.next_round(0.5)


class SimulatedLearner:
    """A learner whose per-level skill rises by a level-dependent gain each time it trains there.

    The gains change over time: before ``switch_round`` level 1 teaches the most; afterwards level 1
    is mastered (no gain) and level 3 teaches the most. Evaluation returns are skill plus noise.
    """

    def __init__(self, n_levels: int, switch_round: int, seed: int):
        self.skill = np.zeros(n_levels)
        self.switch_round = switch_round
        self.rng = np.random.default_rng(seed)

    def best(self, round_id: int) -> int:
        return 1 if round_id < self.switch_round else 3

    def gains(self, round_id: int) -> np.ndarray:
        gains = np.full(self.skill.size, 0.2)
        if round_id < self.switch_round:
            gains[1] = 1.0
        else:
            gains[1], gains[3] = 0.0, 1.0
        return gains

    def evaluate(self, levels: list[int]) -> list[float]:
        return [float(self.skill[i] + 0.5 * self.rng.standard_normal()) for i in levels]

    def run(self, curriculum, rounds: int) -> tuple[float, list[float]]:
        """Play ``rounds`` rounds; return the total skill gained and P(current best) after each."""
        gained, best_probability = 0.0, []
        for t in range(rounds):
            round_ = curriculum.next_round(t / rounds)
            levels = [SPACE.index(task)[0] for task in round_.train_tasks]
            pre = self.evaluate([SPACE.index(task)[0] for task in round_.pre_eval_tasks])
            for level in levels:
                gain = self.gains(t)[level] / len(levels)
                self.skill[level] += gain
                gained += gain
            post = self.evaluate([SPACE.index(task)[0] for task in round_.post_eval_tasks])
            curriculum.observe(RoundOutcome(round_.round_id, (0.0,) * len(levels), tuple(pre), tuple(post)))
            best_probability.append(float(curriculum.probabilities()["level"][self.best(t)]))
        return gained, best_probability


def test_simulation_concentrates_on_the_current_best_level_and_beats_uniform():
    rounds, switch = 600, 300
    rgc_gain, p_best = SimulatedLearner(5, switch, seed=0).run(_rgc(seed=0, episodes_per_round=1), rounds)
    joint_gain, _ = SimulatedLearner(5, switch, seed=0).run(JointSampling(SPACE, seed=0), rounds)
    p_best = np.asarray(p_best)
    # Within 150 bandit steps of the start and of the switch, the best level holds most of the
    # probability, and it still does before and after the switch.
    assert (p_best[:150] > 0.5).any() and p_best[switch - 1] > 0.5
    assert (p_best[switch : switch + 150] > 0.5).any() and p_best[-1] > 0.5
    assert p_best[switch:].mean() > 0.5
    # Uniform sampling gains 0.36 per round on average; RgC gains at least half as much again.
    assert rgc_gain > 1.5 * joint_gain


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"episodes_per_round": 0}, "episodes_per_round"),
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": 1.01}, "epsilon"),
        ({"eta": -1.0}, "eta"),
        ({"beta": -1.0}, "beta"),
        ({"eval_scope": "everything"}, "eval_scope"),
        ({"reservoir_size": 0}, "reservoir_size"),
    ],
)
def test_bad_options_name_the_option(options, name):
    with pytest.raises(ConfigError, match=name):
        RgCOptions(**options)
