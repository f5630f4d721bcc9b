"""Random play beside Figure 2: read per split, averaged over the set's levels, divided by Joint's mean."""

from __future__ import annotations

from pathlib import Path

import pytest

from sonic_rgc.results import ResultsError, aggregate, load_sweep
from sonic_rgc.results.random_play import random_markdown, random_ratios, random_rows, read_random_dir
from sonic_rgc.rundir import RUNS, EvalDir
from tests.fabricated_runs import run_name, write_levels_csv, write_run, write_sweep


def joint_sweep(root: Path) -> Path:
    write_sweep(root, [("toy-split", "joint", 0)])
    write_run(
        root / RUNS / run_name("toy-split", "joint", 0),
        train={"A.Act1": 100.0, "A.Act2": 300.0},
        test={"B.Act1": 50.0},
    )
    return root


def write_random(random_dir: Path, train: dict[str, float], test: dict[str, float]) -> None:
    levels_csv = EvalDir(random_dir / "toy-split").levels_csv
    levels_csv.parent.mkdir(parents=True)
    write_levels_csv(levels_csv, "train", train)
    rows = levels_csv.read_text().splitlines()
    write_levels_csv(levels_csv, "test", test)
    levels_csv.write_text("\n".join([*rows, *levels_csv.read_text().splitlines()[1:]]) + "\n")


def test_random_play_is_divided_by_joints_mean_on_the_same_set(tmp_path: Path) -> None:
    rows = aggregate(load_sweep(joint_sweep(tmp_path / "sweep")), reps=20).rows
    write_random(tmp_path / "random", {"A.Act1": 50.0, "A.Act2": 150.0}, {"B.Act1": 25.0})
    random = read_random_dir(tmp_path / "random", ["toy-split"])
    table = random_rows(rows, random)
    assert [(r.level_set, r.mean_return, r.joint_mean_return, r.ratio) for r in table] == [
        ("train", 100.0, 200.0, 0.5), ("test", 25.0, 50.0, 0.5),
    ]  # fmt: skip
    game = table[0].game
    assert random_ratios(table) == {(game, "toy-split", "train"): 0.5, (game, "toy-split", "test"): 0.5}
    assert "| toy-split | train | 100.0 | 200.0 | 0.50 |" in random_markdown(table)


def test_a_missing_evaluation_or_level_set_says_how_to_make_it(tmp_path: Path) -> None:
    with pytest.raises(ResultsError, match="--levels all --policy random"):
        read_random_dir(tmp_path / "random", ["toy-split"])
    rows = aggregate(load_sweep(joint_sweep(tmp_path / "sweep")), reps=20).rows
    with pytest.raises(ResultsError, match="no test levels; evaluate it with --levels all"):
        random_rows(rows, {"toy-split": {"train": {"x/A.Act1": 1.0}}})
