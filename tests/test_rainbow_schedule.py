"""The equal-learning rule: learning start, one update per period, owed updates, target copies."""

from __future__ import annotations

import json

import pytest

from rainbow.errors import RainbowError
from rainbow.schedule import Due, UpdateSchedule


def test_learning_starts_at_the_replay_threshold_and_counts_that_calls_steps_after_it() -> None:
    schedule = UpdateSchedule(learning_starts=10, update_period_steps=2, batch_size=4)
    assert schedule.advance(5, replay_size=9) == Due(0, False) and not schedule.learning_started
    assert schedule.advance(4, replay_size=10) == Due(2, False)  # steps 5..9 count, 4 of them: 2 updates
    assert (schedule.learning_start_step, schedule.learning_start_replay_size) == (5, 10)
    assert [schedule.advance(1, 11 + i).updates for i in range(4)] == [0, 1, 0, 1]


def test_one_update_per_step_at_period_one_from_the_first_step_the_replay_holds_enough() -> None:
    schedule = UpdateSchedule(learning_starts=3, update_period_steps=1, batch_size=2)
    updates = [schedule.advance(1, replay_size=step + 1).updates for step in range(6)]
    assert updates == [0, 0, 1, 1, 1, 1] and schedule.learning_start_step == 2


def test_updates_due_while_the_replay_cannot_serve_a_batch_are_owed_then_made() -> None:
    schedule = UpdateSchedule(learning_starts=1, update_period_steps=1, batch_size=8)
    assert schedule.advance(5, replay_size=5) == Due(0, False) and schedule.updates_owed == 5
    assert schedule.advance(3, replay_size=8) == Due(8, False) and schedule.updates_owed == 0


def test_equal_steps_make_equal_updates_whatever_the_call_sizes() -> None:
    one = UpdateSchedule(learning_starts=4, update_period_steps=3, batch_size=4)
    many = UpdateSchedule(learning_starts=4, update_period_steps=3, batch_size=4)
    made_one = sum(one.advance(1, replay_size=10).updates for _ in range(60))
    made_many = sum(many.advance(4, replay_size=10).updates for _ in range(15))
    assert made_one == made_many == 20


def test_the_target_is_copied_every_period_of_agent_steps_from_step_zero() -> None:
    schedule = UpdateSchedule(learning_starts=100, update_period_steps=1, batch_size=1, target_update_steps=5)
    syncs = [schedule.advance(2, replay_size=0).sync_target for _ in range(6)]  # steps 2, 4, ..., 12
    assert syncs == [False, False, True, False, True, False]
    assert not any(UpdateSchedule(1, 1, 1).advance(1, 1).sync_target for _ in range(3))


def test_the_clock_survives_a_json_round_trip_and_resumes_identically() -> None:
    schedule = UpdateSchedule(learning_starts=6, update_period_steps=2, batch_size=10, target_update_steps=7)
    for size in range(1, 9):
        schedule.advance(1, size)
    resumed = UpdateSchedule(learning_starts=6, update_period_steps=2, batch_size=10, target_update_steps=7)
    resumed.load_state_dict(json.loads(json.dumps(schedule.state_dict())))
    assert resumed == schedule
    assert [resumed.advance(1, 9 + i) for i in range(9)] == [schedule.advance(1, 9 + i) for i in range(9)]


@pytest.mark.parametrize(
    ("kwargs", "says"),
    [
        ({"learning_starts": -1, "update_period_steps": 1, "batch_size": 1}, "learning_starts"),
        ({"learning_starts": 1, "update_period_steps": 0, "batch_size": 1}, "update_period_steps"),
        ({"learning_starts": 1, "update_period_steps": 1, "batch_size": 0}, "batch_size"),
        ({"learning_starts": 1, "update_period_steps": 1, "batch_size": 1, "target_update_steps": 0}, "targ"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs: dict, says: str) -> None:
    with pytest.raises(RainbowError, match=says):
        UpdateSchedule(**kwargs)


def test_negative_steps_are_refused() -> None:
    with pytest.raises(RainbowError, match="non-negative"):
        UpdateSchedule(1, 1, 1).advance(-1, 0)
