"""Per-level tables: each label's mean over agents per level, random play beside, counts in the header."""

from __future__ import annotations

import csv
from pathlib import Path

from sonic_rgc.results import load_sweep
from sonic_rgc.results.per_level import per_level_markdown, per_level_rows, write_per_level_csv
from tests.fabricated_runs import GAME, write_scored_sweep


def two_label_sweep(root: Path) -> Path:
    return write_scored_sweep(
        root,
        [("toy-split", label, seed) for label in ("joint", "rgc") for seed in (0, 1)],
        lambda split, label, seed: (
            {"A.Act1": 10.0 + seed, "A.Act2": 20.0},
            {"B.Act1": 1_000.0 * (seed + 1) + (100.0 if label == "rgc" else 0.0)},
        ),
    )


def test_rows_average_agents_per_level_in_set_then_level_order(tmp_path: Path) -> None:
    random = {"toy-split": {"test": {f"{GAME}/B.Act1": 7.0}, "train": {f"{GAME}/A.Act1": 3.0}}}
    rows = per_level_rows(load_sweep(two_label_sweep(tmp_path)), random)
    assert [(r.level_set, r.level) for r in rows] == [
        ("train", "A.Act1"),
        ("train", "A.Act2"),
        ("test", "B.Act1"),
    ]
    assert rows[0].means == {"joint": 10.5, "rgc": 10.5} and rows[0].random == 3.0
    assert rows[1].random is None
    assert rows[2].means == {"joint": 1_500.0, "rgc": 1_600.0} and rows[2].agents == {"joint": 2, "rgc": 2}

    text = per_level_markdown(rows)
    assert "### SonicTheHedgehog-Genesis toy-split: test levels" in text
    assert "| level | joint (n=2) | rgc (n=2) | random play |" in text
    assert "| B.Act1 | 1,500 | 1,600 | 7 |" in text
    assert "| A.Act2 | 20 | 20 | - |" in text

    path = write_per_level_csv(rows, tmp_path / "per_level.csv")
    with open(path, newline="", encoding="utf-8") as fh:
        table = list(csv.DictReader(fh))
    assert {(r["level"], r["label"], r["mean_return"]) for r in table if r["set"] == "test"} == {
        ("B.Act1", "joint", "1500.0"), ("B.Act1", "rgc", "1600.0"), ("B.Act1", "random", "7.0"),
    }  # fmt: skip


def test_without_random_play_there_is_no_random_column(tmp_path: Path) -> None:
    text = per_level_markdown(per_level_rows(load_sweep(two_label_sweep(tmp_path))))
    assert "random" not in text and "| level | joint (n=2) | rgc (n=2) |" in text
