"""The curriculum protocol: task spaces, rounds, outcomes, counters and state checks."""

from __future__ import annotations

import numpy as np
import pytest

from sonic_rgc.curricula.base import (
    Round,
    RoundOutcome,
    TaskSpace,
    generator_from_state,
    generator_state,
)
from sonic_rgc.curricula.joint import JointOptions, JointSampling
from sonic_rgc.errors import CheckpointError, ConfigError


def test_task_space_orders_variables_and_values():
    space = TaskSpace({"pole_mass": [0.1, 0.2, 0.3], "cart_mass": (1.0, 2.0)})
    assert space.names == ("pole_mass", "cart_mass")
    assert space.sizes == (3, 2)
    assert space.num_tasks == 6
    assert space.task((2, 0)) == {"pole_mass": 0.3, "cart_mass": 1.0}
    assert space.index({"cart_mass": 2.0, "pole_mass": 0.1}) == (0, 1)
    assert space.values("cart_mass") == (1.0, 2.0)


@pytest.mark.parametrize(
    ("variables", "message"),
    [
        ({}, "no task variables"),
        ({"level": []}, "'level' has no values"),
        ({"level": ["a", "a"]}, "more than once"),
        ({"level": [["unhashable"]]}, "hashable"),
        ({"level": "abc"}, "sequence of values"),
    ],
)
def test_task_space_rejects_bad_variables(variables, message):
    with pytest.raises(ConfigError, match=message):
        TaskSpace(variables)


def test_task_space_rejects_bad_choices_and_tasks():
    space = TaskSpace({"level": ["a", "b"]})
    with pytest.raises(ValueError, match="does not fit"):
        space.task((2,))
    with pytest.raises(ValueError, match="outside"):
        space.index({"level": "z"})
    with pytest.raises(ValueError, match="exactly the variables"):
        space.index({"other": "a"})


def test_fingerprint_tells_spaces_apart():
    assert TaskSpace({"level": ["a", "b"]}).fingerprint() == TaskSpace({"level": ["a", "b"]}).fingerprint()
    assert TaskSpace({"level": ["a", "b"]}).fingerprint() != TaskSpace({"level": ["b", "a"]}).fingerprint()


def test_round_and_outcome_validation():
    with pytest.raises(ValueError, match="at least one training episode"):
        Round(round_id=0, train_tasks=())
    with pytest.raises(ValueError, match="finite"):
        RoundOutcome(round_id=0, train_returns=(float("nan"),))
    with pytest.raises(ValueError, match="eval_steps"):
        RoundOutcome(round_id=0, train_returns=(1.0,), eval_steps=-1)


def test_generator_state_round_trip():
    rng = np.random.default_rng(5)
    rng.random(3)
    restored = generator_from_state(generator_state(rng))
    assert restored.random() == rng.random()
    with pytest.raises(CheckpointError, match="PCG64"):
        generator_from_state({"bit_generator": "MT19937"})


def _joint(**options) -> JointSampling:
    return JointSampling(TaskSpace({"level": ["a", "b", "c"]}), seed=1, options=JointOptions(**options))


def test_progress_must_be_a_fraction():
    curriculum = _joint()
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="progress"):
            curriculum.next_round(bad)


def test_counters_accumulate_train_and_eval_steps_apart():
    curriculum = _joint()
    for _ in range(3):
        round_ = curriculum.next_round(0.0)
        curriculum.observe(
            RoundOutcome(round_.round_id, (1.0,), (2.0,), (3.0,), train_steps=100, eval_steps=40)
        )
    assert curriculum.train_steps == 300 and curriculum.eval_steps == 120
    metrics = curriculum.metrics()
    assert metrics["rounds"] == 3 and metrics["train_episodes"] == 3 and metrics["eval_episodes"] == 6


def test_outcome_of_a_round_never_issued_is_refused():
    curriculum = _joint()
    with pytest.raises(ValueError, match="were issued"):
        curriculum.observe(RoundOutcome(0, (1.0,)))


def test_select_checks_the_number_of_returns():
    curriculum = _joint()
    round_ = curriculum.next_round(0.0)
    assert curriculum.select(round_, [5.0]) == [True]
    with pytest.raises(ValueError, match="training returns"):
        curriculum.select(round_, [1.0, 2.0])


def test_state_of_another_curriculum_space_or_options_is_refused():
    state = _joint().state_dict()
    other_space = JointSampling(TaskSpace({"level": ["a", "b"]}), seed=1)
    with pytest.raises(CheckpointError, match="task space"):
        other_space.load_state_dict(state)
    with pytest.raises(CheckpointError, match="options"):
        _joint(episodes_per_round=2).load_state_dict(state)
    with pytest.raises(CheckpointError, match="'joint'"):
        _joint().load_state_dict({**state, "kind": "rgc"})
    with pytest.raises(CheckpointError, match="malformed"):
        _joint().load_state_dict({k: v for k, v in state.items() if k != "next_round_id"})
