"""Which levels an evaluation plays, the message when the run's split has none of the asked set, and
the columns of the levels.csv it writes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from sonic_rgc.errors import ConfigError
from sonic_rgc.evaluate import LevelResult, select_levels
from sonic_rgc.rundir import EVAL_LEVEL_COLUMNS


def test_test_levels_of_a_split_without_any_are_a_clear_error(tmp_path: Path) -> None:
    split = tmp_path / "train-only.csv"
    split.write_text("game,state,set\nSonicTheHedgehog-Genesis,GreenHillZone.Act1,train\n")
    assert [(str(level), name) for level, name in select_levels("all", split)] == [
        ("SonicTheHedgehog-Genesis-v0/GreenHillZone.Act1", "train")
    ]
    with pytest.raises(
        ConfigError, match=r"--levels test: the run's split train-only \(.*\) has no test levels"
    ):
        select_levels("test", split)  # it used to surface as "num_envs must be >= 1, got 0"


def test_levels_csv_has_the_columns_the_results_code_reads() -> None:
    assert tuple(field.name for field in dataclasses.fields(LevelResult)) == EVAL_LEVEL_COLUMNS
