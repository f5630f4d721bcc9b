"""PLR: the score-carrying protocol, each formula by hand, the schedule, exact restore, a simulation."""

from __future__ import annotations

import dataclasses
import json
import typing

import numpy as np
import pytest

from sonic_rgc.curricula.base import EPISODE_SCORES, RoundOutcome, TaskSpace
from sonic_rgc.curricula.joint import JointSampling
from sonic_rgc.curricula.plr import (
    PLROptions,
    PrioritizedLevelReplay,
    ScoreKind,
    ranks,
    replay_probability,
    score_distribution,
    staleness_distribution,
)
from sonic_rgc.curricula.registry import make_curriculum
from sonic_rgc.errors import CheckpointError, ConfigError

SPACE = TaskSpace({"level": [f"L{i}" for i in range(5)]})


def _plr(space: TaskSpace = SPACE, seed: int = 0, **options) -> PrioritizedLevelReplay:
    return PrioritizedLevelReplay(space, seed=seed, options=PLROptions(**options))


def _level(round_) -> int:
    return SPACE.index(round_.train_tasks[0])[0]


def _play(curriculum, score_of, rounds: int, progress: float = 0.3) -> list[int]:
    """Run ``rounds`` rounds, each scored ``score_of(level)``; return the levels chosen."""
    levels = []
    for _ in range(rounds):
        round_ = curriculum.next_round(progress)
        level = _level(round_)
        levels.append(level)
        curriculum.observe(
            RoundOutcome(round_.round_id, (1.0,), train_steps=10, train_scores=(score_of(level),))
        )
    return levels


# --- the protocol --------------------------------------------------------------------------------


def test_outcomes_carry_one_finite_score_per_training_episode():
    assert RoundOutcome(0, (1.0, 2.0), train_scores=(0.5, 0.25)).train_scores == (0.5, 0.25)
    assert RoundOutcome(0, (1.0,)).train_scores == ()
    with pytest.raises(ValueError, match="2 train_scores for 1 train_returns"):
        RoundOutcome(0, (1.0,), train_scores=(0.1, 0.2))
    with pytest.raises(ValueError, match="train_scores must be finite"):
        RoundOutcome(0, (1.0,), train_scores=(float("inf"),))


def test_episode_score_names_the_score_kind_and_none_for_the_others():
    assert EPISODE_SCORES == ("kl", "td_abs") == typing.get_args(ScoreKind)
    assert _plr().episode_score == "kl"
    assert _plr(score="td_abs").episode_score == "td_abs"
    assert JointSampling(SPACE, seed=0).episode_score is None
    for name in ("joint", "epopt", "rgc", "tscl"):
        assert make_curriculum(name, SPACE, 0).episode_score is None


def test_an_outcome_without_scores_says_the_trainer_must_supply_them():
    curriculum = _plr()
    round_ = curriculum.next_round(0.0)
    with pytest.raises(ValueError, match=r"trainer must supply RoundOutcome\.train_scores.*'kl'"):
        curriculum.observe(RoundOutcome(round_.round_id, (1.0,)))
    curriculum.observe(RoundOutcome(round_.round_id, (1.0,), train_scores=(0.3,)))


def test_one_training_episode_per_round_and_rounds_may_overlap():
    curriculum = _plr()
    assert curriculum.sequential is False
    first = curriculum.next_round(0.0)
    assert len(first.train_tasks) == 1 and not first.pre_eval_tasks and not first.post_eval_tasks
    second = curriculum.next_round(0.0)  # another worker's episode, issued before the first ends
    assert [r.round_id for r in curriculum.pending_rounds()] == [0, 1]
    with pytest.raises(ValueError, match="one training episode per round"):
        curriculum.observe(RoundOutcome(0, (1.0, 2.0), train_scores=(0.1, 0.2)))
    curriculum.observe(RoundOutcome(second.round_id, (1.0,), train_scores=(0.1,)))
    curriculum.observe(RoundOutcome(first.round_id, (1.0,), train_scores=(0.2,)))
    with pytest.raises(ValueError, match="no unobserved round 1"):
        curriculum.observe(RoundOutcome(1, (1.0,), train_scores=(0.1,)))
    assert curriculum.pending_rounds() == []


def test_task_space_flat_arms_and_marginals():
    space = TaskSpace({"mass": [1.0, 2.0], "length": [0.5, 1.0, 1.5]})
    assert [space.choice_at(k) for k in range(6)] == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]
    assert all(space.flat_index(space.choice_at(k)) == k for k in range(6))
    marginals = space.marginals(np.array([0.1, 0.2, 0.1, 0.3, 0.1, 0.2]))
    np.testing.assert_allclose(marginals["mass"], [0.4, 0.6])
    np.testing.assert_allclose(marginals["length"], [0.4, 0.3, 0.3])
    with pytest.raises(ValueError, match="outside"):
        space.choice_at(6)


# --- the formulas ----------------------------------------------------------------------------------


def test_rank_ties_get_distinct_ranks_later_level_first_as_the_reference():
    scores = np.array([0.5, 0.2, 0.5, 0.9, 0.2])
    np.testing.assert_array_equal(ranks(scores), [3, 5, 2, 1, 4])
    # The reference: temp = np.flip(scores.argsort()); ranks[temp] = arange + 1 (with a stable sort).
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = rng.integers(0, 4, size=13).astype(float)
        order = np.flip(np.argsort(s, kind="stable"))
        reference = np.empty(13, dtype=int)
        reference[order] = np.arange(13) + 1
        np.testing.assert_array_equal(ranks(s), reference)


def test_rank_transform_with_temperature():
    seen = np.ones(5, dtype=bool)
    scores = np.array([0.5, 0.2, 0.5, 0.9, 0.2])  # ranks 3, 5, 2, 1, 4
    weights = np.array([1 / 9, 1 / 25, 1 / 4, 1, 1 / 16])  # (1 / rank) ** (1 / 0.5)
    np.testing.assert_allclose(score_distribution(scores, seen, "rank", 0.5), weights / weights.sum())
    # beta = 0.1: rank 2 gets 2 ** -10 of rank 1's weight.
    p = score_distribution(np.array([0.3, 0.7]), np.ones(2, dtype=bool), "rank", 0.1)
    np.testing.assert_allclose(p, [1 / 1025, 1024 / 1025])


def test_unseen_levels_take_ranks_but_get_no_weight():
    # Scores 0, 0.3, 0, 0 with level 3 unseen: ranks 4, 1, 3, 2 (ties later first); weights 1/4, 1, 1/3.
    p = score_distribution(np.array([0.0, 0.3, 0.0, 0.0]), np.array([True, True, True, False]), "rank", 1.0)
    np.testing.assert_allclose(p, [3 / 19, 12 / 19, 4 / 19, 0.0])


def test_power_transform():
    seen = np.array([True, True, True, True, False])
    p = score_distribution(np.array([1.0, 2.0, 0.0, -3.0, 9.0]), seen, "power", 0.5)
    np.testing.assert_allclose(p, [1 / 5, 4 / 5, 0.0, 0.0, 0.0])  # S ** 2; a negative score counts as 0
    # Every seen score 0: uniform over the seen levels. Tiny temperatures do not overflow.
    np.testing.assert_allclose(score_distribution(np.zeros(3), seen[:3], "power", 0.1), [1 / 3] * 3)
    p = score_distribution(np.array([1e30, 2e30]), np.ones(2, dtype=bool), "power", 0.01)
    np.testing.assert_allclose(p, np.array([2.0**-100, 1.0]) / (1.0 + 2.0**-100))  # (S1 / S2) ** 100


def test_staleness_distribution():
    seen = np.array([True, True, True, False])
    np.testing.assert_allclose(staleness_distribution(np.array([3, 0, 1, 5]), seen), [0.75, 0, 0.25, 0])
    np.testing.assert_allclose(staleness_distribution(np.array([0, 0, 0, 7]), seen), [1 / 3, 1 / 3, 1 / 3, 0])


def test_replay_probability_schedules():
    assert replay_probability(0, 4, "fixed", 0.25, 0.5) == 0.0
    assert replay_probability(1, 4, "fixed", 0.5, 0.3) == 0.0  # 1/4 seen < 0.5
    assert replay_probability(2, 4, "fixed", 0.5, 0.3) == 0.3
    assert replay_probability(3, 4, "proportionate", 0.5, 0.3) == 0.75
    assert replay_probability(4, 4, "fixed", 1.0, 0.0) == 1.0  # all seen: always replay
    assert replay_probability(3, 4, "proportionate", 1.0, 0.3) == 0.0


def test_staleness_mixing_and_the_score_update_in_the_curriculum():
    space = TaskSpace({"level": ["a", "b", "c"]})
    curriculum = _plr(space, seed=3, alpha=0.5)
    given = {"a": 0.4, "b": 1.0, "c": 0.6}
    order = []
    for _ in range(3):  # the unseen levels first, each once
        round_ = curriculum.next_round(0.0)
        assert round_.kind == "explore"
        level = round_.train_tasks[0]["level"]
        order.append(level)
        curriculum.observe(RoundOutcome(round_.round_id, (0.0,), train_scores=(given[level],)))
    assert sorted(order) == ["a", "b", "c"]
    # alpha = 0.5 from a score of 0: S = 0.5 * s.
    np.testing.assert_allclose(curriculum.scores, [0.2, 0.5, 0.3])
    # Staleness: episodes sampled since each level was last chosen (2, 1, 0 in play order).
    staleness = {level: 2 - i for i, level in enumerate(order)}
    np.testing.assert_array_equal(curriculum.staleness, [staleness[x] for x in "abc"])
    # P = 0.9 * P_S + 0.1 * P_C, P_S by rank (b 1, c 2, a 3) with beta = 0.1.
    h = np.array([3.0**-10, 1.0, 2.0**-10])
    p_c = np.array([staleness[x] for x in "abc"]) / 3
    expected = 0.9 * h / h.sum() + 0.1 * p_c
    np.testing.assert_allclose(curriculum.probabilities()["level"], expected)
    assert curriculum.metrics()["replay_probability"] == 1.0
    # A replayed level: S <- 0.5 * S + 0.5 * 0.8.
    round_ = curriculum.next_round(0.5)
    assert round_.kind == "replay"
    arm = space.index(round_.train_tasks[0])[0]
    before = curriculum.scores[arm]
    curriculum.observe(RoundOutcome(round_.round_id, (0.0,), train_scores=(0.8,)))
    assert curriculum.scores[arm] == pytest.approx(0.5 * before + 0.4)
    assert curriculum.metrics()["last_score"] == 0.8


def test_unseen_levels_are_tried_first_uniformly():
    curriculum = _plr(seed=1)
    chosen = []
    for k in range(5):
        p = curriculum.probabilities()["level"]
        unseen = [i for i in range(5) if i not in chosen]
        np.testing.assert_allclose(p[unseen], 1 / len(unseen))
        assert p[chosen].sum() == 0.0
        chosen += _play(curriculum, lambda level: 0.1, 1)
        assert curriculum.metrics()["seen_fraction"] == pytest.approx((k + 1) / 5)
    assert sorted(chosen) == [0, 1, 2, 3, 4]


def test_fixed_schedule_mixes_replay_and_unseen_levels():
    space = TaskSpace({"level": ["a", "b", "c", "d"]})
    curriculum = _plr(space, seed=2, min_seen_fraction=0.5, replay_prob=0.25, staleness_coef=0.0)
    first = curriculum.next_round(0.0)  # nothing seen: explore
    curriculum.observe(RoundOutcome(first.round_id, (0.0,), train_scores=(0.5,)))
    np.testing.assert_allclose(curriculum.probabilities()["level"].sum(), 1.0)
    assert curriculum.replay_probability() == 0.0  # 1 of 4 seen < 0.5
    second = curriculum.next_round(0.0)
    assert second.kind == "explore"
    curriculum.observe(RoundOutcome(second.round_id, (0.0,), train_scores=(0.1,)))
    seen = [space.index(r.train_tasks[0])[0] for r in (first, second)]
    unseen = [i for i in range(4) if i not in seen]
    p = curriculum.probabilities()["level"]
    # 0.25 * P_S over the two seen (ranks 1 and 2, beta = 0.1) + 0.75 uniform over the two unseen.
    np.testing.assert_allclose(p[seen], 0.25 * np.array([1024, 1]) / 1025)
    np.testing.assert_allclose(p[unseen], [0.375, 0.375])


def test_draws_follow_the_reported_probabilities():
    curriculum = _plr(seed=4, temperature=1.0)
    _play(curriculum, lambda level: [0.1, 0.2, 0.3, 0.4, 0.5][level], 5)
    p = curriculum.probabilities()["level"]
    state = curriculum.state_dict()
    counts = np.zeros(5)
    for k in range(4000):  # the next draw from the same state, with 4000 different generators
        curriculum.load_state_dict({**state, "rng": np.random.default_rng(k).bit_generator.state})
        counts[_level(curriculum.next_round(0.5))] += 1
    np.testing.assert_allclose(counts / counts.sum(), p, atol=0.03)


# --- restore, options ----------------------------------------------------------------------------


def test_restore_mid_run_makes_the_same_next_choices():
    score_rng = np.random.default_rng(0)
    curriculum = _plr(seed=5, alpha=0.7)
    _play(curriculum, lambda level: float(score_rng.random()), 12)
    restored = _plr(seed=99, alpha=0.7)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    for _ in range(15):
        a, b = curriculum.next_round(0.5), restored.next_round(0.5)
        assert a == b
        curriculum.observe(RoundOutcome(a.round_id, (1.0,), train_scores=(float(rng_a.random()),)))
        restored.observe(RoundOutcome(b.round_id, (1.0,), train_scores=(float(rng_b.random()),)))
    np.testing.assert_array_equal(curriculum.probabilities()["level"], restored.probabilities()["level"])
    assert curriculum.metrics() == restored.metrics()


def test_a_pending_round_is_restored():
    curriculum = _plr(seed=6)
    _play(curriculum, lambda level: 0.1 * level, 7)
    pending = curriculum.next_round(0.4)
    restored = _plr(seed=6)
    restored.load_state_dict(json.loads(json.dumps(curriculum.state_dict())))
    assert restored.pending_rounds() == [pending]
    for c in (curriculum, restored):
        c.observe(RoundOutcome(pending.round_id, (0.0,), train_scores=(0.9,)))
    assert restored.next_round(0.5) == curriculum.next_round(0.5)


def test_malformed_state_is_refused():
    state = _plr().state_dict()
    with pytest.raises(CheckpointError, match="'scores' has 4 entries"):
        _plr().load_state_dict(
            {**state, "extra": {**state["extra"], "arms": {**state["extra"]["arms"], "scores": [0.0] * 4}}}
        )
    with pytest.raises(CheckpointError, match="options"):
        _plr(temperature=0.3).load_state_dict(state)


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"score": "value_l1"}, "score"),
        ({"score_transform": "softmax"}, "score_transform"),
        ({"temperature": 0.0}, "temperature"),
        ({"temperature": float("nan")}, "temperature"),
        ({"staleness_coef": 1.5}, "staleness_coef"),
        ({"staleness_coef": -0.1}, "staleness_coef"),
        ({"alpha": 0.0}, "alpha"),
        ({"replay_schedule": "always"}, "replay_schedule"),
        ({"min_seen_fraction": 0.0}, "min_seen_fraction"),
        ({"replay_prob": 2.0}, "replay_prob"),
    ],
)
def test_bad_options_name_the_option(options, name):
    with pytest.raises(ConfigError, match=name):
        PLROptions(**options)


def test_sweep_specs_and_train_flags_accept_plr():
    from sonic_rgc.sweep.spec import parse_curriculum

    spec = parse_curriculum("plr:temperature=0.3,score=td_abs")
    assert spec.options == {"score": "td_abs", "temperature": 0.3}
    assert spec.label == "plr-scoretd_abs-temperature0.3"
    assert spec.train_args() == ["--curriculum", "plr", "--plr.score", "td_abs", "--plr.temperature", "0.3"]
    with pytest.raises(ConfigError, match="staleness_coef"):
        parse_curriculum("plr:staleness_coef=2")


def test_train_cli_builds_plr_flags_from_the_registry():
    from sonic_rgc.cli.train import config_from_args, parse_args

    args, options = parse_args(
        ["--curriculum", "plr", *["--plr.temperature", "0.3", "--plr.score", "td_abs"]]
    )
    assert options == PLROptions(temperature=0.3, score="td_abs")
    config = config_from_args(args, options)
    assert config.curriculum == "plr" and config.curriculum_options == dataclasses.asdict(options)


# --- simulation ----------------------------------------------------------------------------------


class ShiftingPotential:
    """Per-level learning potential that moves: level 1 scores highest before ``switch``, afterwards
    level 1 scores nothing (mastered) and level 3 highest. Scores are noisy but non-negative."""

    def __init__(self, switch: int, seed: int):
        self.switch = switch
        self.rng = np.random.default_rng(seed)

    def best(self, t: int) -> int:
        return 1 if t < self.switch else 3

    def score(self, t: int, level: int) -> float:
        mean = np.full(5, 0.3)
        if t < self.switch:
            mean[1] = 1.0
        else:
            mean[1], mean[3] = 0.0, 1.0
        return float(max(0.0, mean[level] + 0.1 * self.rng.standard_normal()))


def test_simulation_moves_probability_to_the_highest_score_and_away_when_it_changes():
    rounds, switch = 300, 150
    world = ShiftingPotential(switch, seed=0)
    curriculum = _plr(seed=0)
    p_best, p_old = [], []
    for t in range(rounds):
        round_ = curriculum.next_round(t / rounds)
        level = _level(round_)
        curriculum.observe(RoundOutcome(round_.round_id, (0.0,), train_scores=(world.score(t, level),)))
        p = curriculum.probabilities()["level"]
        p_best.append(p[world.best(t)])
        p_old.append(p[1])
    p_best, p_old = np.asarray(p_best), np.asarray(p_old)
    # Once every level has been tried, the best holds most of the probability until the switch ...
    assert (p_best[10:switch] > 0.8).all()
    # ... then level 1 loses it at its next episode, and level 3 takes it over within 60 episodes
    # (it is replayed through staleness) and keeps it.
    assert (p_old[switch + 15 :] < 0.1).all()
    assert (p_best[switch : switch + 60] > 0.8).any()
    assert (p_best[switch + 60 :] > 0.8).all()


def test_power_without_staleness_keeps_a_zero_score_level_alive():
    """The reference adds eps = 1e-3 to every score when staleness is off: a 0 is not a death sentence."""
    seen = np.ones(3, dtype=bool)
    scores = np.array([0.0, 1.0, 2.0])
    p = score_distribution(scores, seen, "power", 1.0, staleness_coef=0.0)
    weights = scores + 1e-3
    np.testing.assert_allclose(p, weights / weights.sum())
    assert p[0] > 0
    # with staleness mixed in, the score weight of a 0 stays 0 (its staleness weight keeps it alive)
    assert score_distribution(scores, seen, "power", 1.0, staleness_coef=0.1)[0] == 0.0


def test_ties_are_broken_the_same_on_every_machine():
    """The fixed rule, not numpy's default argsort (a SIMD sort on AVX2 that is not stable)."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        scores = rng.integers(0, 3, size=int(rng.integers(2, 20))).astype(float)
        flipped_stable = np.flip(scores.argsort(kind="stable"))
        expected = np.empty(scores.size, dtype=np.int64)
        expected[flipped_stable] = np.arange(1, scores.size + 1)
        np.testing.assert_array_equal(ranks(scores), expected)
