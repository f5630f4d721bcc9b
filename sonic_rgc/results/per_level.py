"""Per-level tables: each label's mean return on every level of a split, beside random play's.

Figure 2 averages over a set's levels; this says which levels the averages come from (an act that
one curriculum learns and another never does moves a ratio as much as small gains on every act).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sonic_rgc.fsutil import atomic_open
from sonic_rgc.results.load import SweepResults, level_state
from sonic_rgc.results.random_play import RandomReturns
from sonic_rgc.rundir import FINAL_LEVEL_SETS


@dataclass(frozen=True)
class LevelRow:
    """One level of one split: each label's mean over agents (and agent count), random play's return."""

    game: str
    split: str
    level_set: str
    level: str
    """The level's state, e.g. ``GreenHillZone.Act2``."""
    means: Mapping[str, float]
    agents: Mapping[str, int]
    random: float | None


def per_level_rows(results: SweepResults, random: RandomReturns | None = None) -> list[LevelRow]:
    """The rows, ordered by game, split, set (train first) and level; labels in the sweep's order."""
    cells: dict[tuple[str, str, str, str], dict[str, list[float]]] = {}
    for run in results.runs:
        for level_set, returns in run.returns.items():
            for level, value in returns.items():
                key = (run.game, run.split, level_set, level_state(level))
                cells.setdefault(key, {}).setdefault(run.label, []).append(value)
    random_by_state = {
        (split, level_set, level_state(level)): value
        for split, sets in (random or {}).items()
        for level_set, levels in sets.items()
        for level, value in levels.items()
    }
    rows = []
    for (game, split, level_set, level), by_label in sorted(
        cells.items(), key=lambda kv: (kv[0][0], kv[0][1], FINAL_LEVEL_SETS.index(kv[0][2]), kv[0][3])
    ):
        labels = sorted(by_label, key=results.label_rank)
        rows.append(
            LevelRow(
                game=game,
                split=split,
                level_set=level_set,
                level=level,
                means={label: float(np.mean(by_label[label])) for label in labels},
                agents={label: len(by_label[label]) for label in labels},
                random=random_by_state.get((split, level_set, level)),
            )
        )
    return rows


def _labels(rows: Sequence[LevelRow]) -> list[str]:
    return list(dict.fromkeys(label for row in rows for label in row.means))


def per_level_markdown(rows: Sequence[LevelRow]) -> str:
    """A Markdown table per split and level set; agent counts in the header when every level has them."""
    labels = _labels(rows)
    has_random = any(row.random is not None for row in rows)
    text = ""
    for key in dict.fromkeys((row.game, row.split, row.level_set) for row in rows):
        block = [row for row in rows if (row.game, row.split, row.level_set) == key]
        heads = []
        for label in labels:
            counts = sorted({row.agents.get(label, 0) for row in block})
            heads.append(f"{label} (n={counts[0]})" if len(counts) == 1 else label)
        columns = ["level", *heads, *(["random play"] if has_random else [])]
        text += f"\n### {key[0]} {key[1]}: {key[2]} levels\n\n"
        text += "| " + " | ".join(columns) + " |\n| --- |" + " ---: |" * (len(columns) - 1) + "\n"
        for row in block:
            values = [_number(row.means.get(label)) for label in labels]
            if has_random:
                values.append(_number(row.random))
            text += f"| {row.level} | " + " | ".join(values) + " |\n"
    return text.lstrip("\n")


def _number(value: float | None) -> str:
    return "-" if value is None or math.isnan(value) else f"{value:,.0f}"


def write_per_level_csv(rows: Sequence[LevelRow], path: str | Path) -> Path:
    """A tidy CSV: game, split, set, level, label, agents, mean_return (label ``random`` for random play)."""
    with atomic_open(path, "w") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(("game", "split", "set", "level", "label", "agents", "mean_return"))
        for row in rows:
            head = (row.game, row.split, row.level_set, row.level)
            for label, mean in row.means.items():
                writer.writerow((*head, label, row.agents[label], mean))
            if row.random is not None:
                writer.writerow((*head, "random", "", row.random))
    return Path(path)
