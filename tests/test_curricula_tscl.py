"""TSCL: window slope, online update, both selection rules, the warm-up rule, restore, a simulation."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest

from sonic_rgc.curricula.base import RoundOutcome, TaskSpace
from sonic_rgc.curricula.tscl import (
    TeacherStudentCurriculum,
    TSCLOptions,
    boltzmann_probabilities,
    epsilon_greedy_probabilities,
    online_update,
    window_slope,
)
from sonic_rgc.errors import CheckpointError, ConfigError

SPACE = TaskSpace({"level": [f"L{i}" for i in range(5)]})


def _tscl(space: TaskSpace = SPACE, seed: int = 0, **options) -> TeacherStudentCurriculum:
    return TeacherStudentCurriculum(space, seed=seed, options=TSCLOptions(**options))


def _level(round_) -> int:
    return SPACE.index(round_.train_tasks[0])[0]


def _play(curriculum, return_of, rounds: int) -> list[tuple[int, float]]:
    """Run ``rounds`` rounds with returns ``return_of(level, episode_index)``; return (level, return)."""
    played = []
    for _ in range(rounds):
        round_ = curriculum.next_round(0.3)
        level = _level(round_)
        value = float(return_of(level, len(played)))
        played.append((level, value))
        curriculum.observe(RoundOutcome(round_.round_id, (value,), train_steps=10))
    return played


# --- the formulas ----------------------------------------------------------------------------------


def test_window_slope_by_hand():
    # mean x = 8/3, mean y = 3: sum dx dy = 12, sum dx^2 = 114/9, slope = 108/114.
    assert window_slope([0, 3, 5], [1.0, 2.0, 6.0]) == pytest.approx(18 / 19)
    assert window_slope([4, 9], [10.0, 0.0]) == pytest.approx(-2.0)
    with pytest.raises(ValueError, match="two or more"):
        window_slope([1], [1.0])
    with pytest.raises(ValueError, match="distinct"):
        window_slope([2, 2], [1.0, 3.0])


def test_online_update_by_hand():
    assert online_update(0.2, 0.1, 5.0, 3.0) == pytest.approx(0.2 + 0.1 * (2.0 - 0.2))
    assert online_update(1.0, 1.0, 0.0, 4.0) == pytest.approx(-4.0)


def test_epsilon_greedy_shares_the_greedy_mass_among_ties():
    p = epsilon_greedy_probabilities(np.array([0.1, 0.5, 0.5, 0.2]), 0.2)
    np.testing.assert_allclose(p, [0.05, 0.45, 0.45, 0.05])
    np.testing.assert_allclose(epsilon_greedy_probabilities(np.array([3.0, 1.0]), 0.0), [1.0, 0.0])


def test_boltzmann_by_hand_and_without_overflow():
    abs_q = 0.5 * np.log([1.0, 2.0, 3.0])
    np.testing.assert_allclose(boltzmann_probabilities(abs_q, 0.5), [1 / 6, 2 / 6, 3 / 6])
    np.testing.assert_allclose(boltzmann_probabilities(np.array([5000.0, 0.0]), 1.0), [1.0, 0.0])


# --- the curriculum -------------------------------------------------------------------------------


def test_warmup_plays_every_level_twice_in_rounds_of_the_least_played():
    curriculum = _tscl(seed=1)
    assert curriculum.sequential is False and curriculum.episode_score is None
    kinds, levels = [], []
    for k in range(10):
        counts = np.bincount(levels, minlength=5)
        least = counts == counts.min()
        np.testing.assert_allclose(curriculum.probabilities()["level"], least / least.sum())
        round_ = curriculum.next_round(0.0)
        kinds.append(round_.kind)
        levels.append(_level(round_))
        curriculum.observe(RoundOutcome(round_.round_id, (float(k),)))
    assert kinds == ["warmup"] * 10
    assert sorted(levels[:5]) == sorted(levels[5:]) == [0, 1, 2, 3, 4]
    assert curriculum.metrics()["ready_fraction"] == 1.0
    assert curriculum.next_round(0.1).kind == "teacher"


def test_window_q_is_the_slope_of_the_last_k_returns_against_episode_index():
    curriculum = _tscl(seed=2, window=3, epsilon=0.5)
    rng = np.random.default_rng(0)
    played = _play(curriculum, lambda level, t: 10 * level + (level - 2) * t + rng.normal(), 40)
    for level in range(5):
        points = [(t, r) for t, (lv, r) in enumerate(played) if lv == level][-3:]
        assert len(points) >= 2
        slope = np.polyfit([t for t, _ in points], [r for _, r in points], 1)[0]
        assert curriculum.q[level] == pytest.approx(slope)
        assert len(curriculum.history[level]) == len(points)


def test_online_q_follows_the_update_on_each_returns_change():
    curriculum = _tscl(seed=3, variant="online", alpha=0.3, epsilon=0.5)
    rng = np.random.default_rng(1)
    played = _play(curriculum, lambda level, t: level * t + rng.normal(), 40)
    for level in range(5):
        returns = [r for lv, r in played if lv == level]
        q = 0.0
        for previous, current in itertools.pairwise(returns):
            q = q + 0.3 * (current - previous - q)
        assert curriculum.q[level] == pytest.approx(q)


def test_the_teacher_prefers_the_largest_absolute_slope_forgetting_included():
    curriculum = _tscl(seed=4, epsilon=0.1)
    # Level 2 is forgotten fast (its returns fall), level 4 learned slowly: |slope| picks level 2.
    _play(curriculum, lambda level, t: {2: -5.0 * t, 4: 1.0 * t}.get(level, 0.0), 10)
    assert curriculum.q[2] == pytest.approx(-5.0) and curriculum.q[4] == pytest.approx(1.0)
    np.testing.assert_allclose(curriculum.probabilities()["level"], [0.02, 0.02, 0.92, 0.02, 0.02])
    boltzmann = _tscl(seed=4, selection="boltzmann", temperature=2.0)
    _play(boltzmann, lambda level, t: {2: -5.0 * t, 4: 1.0 * t}.get(level, 0.0), 10)
    weights = np.exp(np.array([0.0, 0.0, 5.0, 0.0, 1.0]) / 2.0)
    np.testing.assert_allclose(boltzmann.probabilities()["level"], weights / weights.sum())


def test_draws_follow_the_reported_probabilities():
    curriculum = _tscl(seed=5, selection="boltzmann", temperature=1.0)
    _play(curriculum, lambda level, t: 0.3 * level * t, 10)
    p = curriculum.probabilities()["level"]
    state = curriculum.state_dict()
    counts = np.zeros(5)
    for k in range(4000):  # the next draw from the same state, with 4000 different generators
        curriculum.load_state_dict({**state, "rng": np.random.default_rng(k).bit_generator.state})
        counts[_level(curriculum.next_round(0.5))] += 1
    np.testing.assert_allclose(counts / counts.sum(), p, atol=0.03)


@pytest.mark.parametrize("variant", ["window", "online"])
def test_restore_mid_run_makes_the_same_next_choices(variant):
    rng = np.random.default_rng(0)
    curriculum = _tscl(seed=5, variant=variant, window=4)
    _play(curriculum, lambda level, t: level * t + rng.normal(), 25)
    restored = _tscl(seed=77, variant=variant, window=4)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    rng_a, rng_b = np.random.default_rng(2), np.random.default_rng(2)
    for _ in range(15):
        a, b = curriculum.next_round(0.5), restored.next_round(0.5)
        assert a == b
        curriculum.observe(RoundOutcome(a.round_id, (float(rng_a.normal()),)))
        restored.observe(RoundOutcome(b.round_id, (float(rng_b.normal()),)))
    np.testing.assert_array_equal(curriculum.probabilities()["level"], restored.probabilities()["level"])
    np.testing.assert_array_equal(curriculum.q, restored.q)
    assert curriculum.metrics() == restored.metrics()


def test_a_pending_round_is_restored_and_bad_state_refused():
    curriculum = _tscl(seed=6)
    _play(curriculum, lambda level, t: float(t), 12)
    pending = curriculum.next_round(0.4)
    restored = _tscl(seed=6)
    state = json.loads(json.dumps(curriculum.state_dict()))
    restored.load_state_dict(state)
    assert restored.pending_rounds() == [pending]
    for c in (curriculum, restored):
        c.observe(RoundOutcome(pending.round_id, (3.0,)))
    assert restored.next_round(0.5) == curriculum.next_round(0.5)
    arms = state["extra"]["arms"]
    too_long = {**arms, "history": [[[i, 0.0] for i in range(11)]] * 5}
    with pytest.raises(CheckpointError, match="longer than 10"):
        _tscl().load_state_dict({**state, "extra": {**state["extra"], "arms": too_long}})
    with pytest.raises(CheckpointError, match="'q' has 2 entries"):
        _tscl().load_state_dict({**state, "extra": {**state["extra"], "arms": {**arms, "q": [0.0, 1.0]}}})


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"variant": "sampling"}, "variant"),
        ({"window": 1}, "window"),
        ({"window": 0}, "window"),
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": 1.5}, "alpha"),
        ({"selection": "thompson"}, "selection"),
        ({"epsilon": -0.1}, "epsilon"),
        ({"epsilon": 1.1}, "epsilon"),
        ({"temperature": 0.0}, "temperature"),
    ],
)
def test_bad_options_name_the_option(options, name):
    with pytest.raises(ConfigError, match=name):
        TSCLOptions(**options)


def test_sweep_specs_and_train_flags_accept_tscl():
    from sonic_rgc.sweep.spec import parse_curriculum

    spec = parse_curriculum("tscl:variant=online,selection=boltzmann,temperature=50")
    assert spec.options == {"variant": "online", "selection": "boltzmann", "temperature": 50.0}
    assert spec.train_args()[:4] == ["--curriculum", "tscl", "--tscl.variant", "online"]
    with pytest.raises(ConfigError, match="window"):
        parse_curriculum("tscl:window=1")


def test_train_cli_builds_tscl_flags_from_the_registry():
    from sonic_rgc.cli.train import config_from_args, parse_args

    args, options = parse_args(
        ["--curriculum", "tscl", *["--tscl.variant", "online", "--tscl.epsilon", "0.2"]]
    )
    assert options == TSCLOptions(variant="online", epsilon=0.2)
    config = config_from_args(args, options)
    assert config.curriculum == "tscl" and config.curriculum_options == dataclasses.asdict(options)


# --- simulation ----------------------------------------------------------------------------------


class ShiftingLearner:
    """Per-level skill that grows by 1 each time the teaching level is trained; a training episode's
    return is the skill before it plus noise. Before ``switch`` only level 1 teaches; afterwards level
    1 is mastered (flat) and level 3 teaches."""

    def __init__(self, switch: int, seed: int):
        self.skill = np.zeros(5)
        self.switch = switch
        self.rng = np.random.default_rng(seed)

    def best(self, t: int) -> int:
        return 1 if t < self.switch else 3

    def episode(self, t: int, level: int) -> float:
        value = float(self.skill[level] + 0.01 * self.rng.standard_normal())
        self.skill[level] += 1.0 if level == self.best(t) else 0.0
        return value


@pytest.mark.parametrize("variant", ["window", "online"])
def test_simulation_moves_probability_to_the_steepest_level_and_away_when_it_changes(variant):
    rounds, switch = 600, 200
    learner = ShiftingLearner(switch, seed=0)
    curriculum = _tscl(seed=0, variant=variant)
    p_best, p_old = [], []
    for t in range(rounds):
        round_ = curriculum.next_round(t / rounds)
        curriculum.observe(RoundOutcome(round_.round_id, (learner.episode(t, _level(round_)),)))
        p = curriculum.probabilities()["level"]
        p_best.append(p[learner.best(t)])
        p_old.append(p[1])
    p_best, p_old = np.asarray(p_best), np.asarray(p_old)
    greedy, other = 0.9 + 0.1 / 5, 0.1 / 5
    # Right after the warm-up (10 episodes) the steepest level is the greedy choice until the switch.
    np.testing.assert_allclose(p_best[10:switch], greedy)
    # Then level 1 plateaus and loses it within 100 episodes. The newly steep level 3 is found later:
    # its past returns show no progress, so only epsilon's draws show its rise (Window: a slope over
    # points spread across the run). Over 60 seeds it held the greedy choice for good within 146
    # (Online) and 241 (Window) episodes of the switch.
    assert (~np.isclose(p_old[switch : switch + 100], greedy)).any()
    np.testing.assert_allclose(p_old[switch + 300 :], other)
    np.testing.assert_allclose(p_best[switch + 300 :], greedy)
