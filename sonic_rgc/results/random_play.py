"""Random play beside Figure 2: uniformly random actions on the same levels, as a ratio to Joint.

A ratio of curricula says nothing of whether any of them learned; random play's ratio to Joint on
the same levels does (Joint far above 1 / random, or not). It is read from one random-play evaluation
per split, ``RANDOM_DIR/<split>/levels.csv`` (``evaluate.py RUN --levels all --policy random``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sonic_rgc.results.aggregate import Estimate
from sonic_rgc.results.errors import ResultsError
from sonic_rgc.results.load import JOINT_LABEL, Damages, read_level_returns
from sonic_rgc.rundir import EvalDir

RandomReturns = Mapping[str, Mapping[str, Mapping[str, float]]]
"""Random play's mean return per split, level set and level: ``{split: {set: {level: return}}}``."""


def read_random_dir(random_dir: Path, splits: Iterable[str]) -> dict[str, dict[str, dict[str, float]]]:
    """Each split's random-play returns from ``random_dir/<split>/levels.csv``."""
    returns = {}
    damages = Damages()  # every split's file is read before an error names each damaged one
    for split in dict.fromkeys(splits):
        path = EvalDir(Path(random_dir) / split).levels_csv
        if not path.is_file():
            raise ResultsError(
                f"no random-play evaluation of {split} at {path}; write one with "
                f"evaluate.py RUN_OF_{split} --levels all --policy random --out-dir {path.parent}"
            )
        returns[split] = damages.attempt(read_level_returns, path) or {}
    damages.check()
    return returns


@dataclass(frozen=True)
class RandomRow:
    """Random play on one split's level set: its mean return and its ratio to Joint's."""

    game: str
    split: str
    level_set: str
    mean_return: float
    joint_mean_return: float

    @property
    def ratio(self) -> float:
        return self.mean_return / self.joint_mean_return


def random_rows(rows: Sequence[Estimate], random: RandomReturns) -> list[RandomRow]:
    """A row per Joint row of the table whose split random play covers, over the same levels."""
    out = []
    for row in rows:
        if row.label != JOINT_LABEL or row.split not in random:
            continue
        levels = random[row.split].get(row.level_set, {})
        if not levels:
            raise ResultsError(
                f"random play of {row.split} has no {row.level_set} levels; evaluate it with --levels all"
            )
        mean = float(np.mean(list(levels.values())))
        out.append(RandomRow(row.game, row.split, row.level_set, mean, row.joint_mean_return))
    return out


def random_ratios(rows: Sequence[RandomRow]) -> Mapping[tuple[str, str, str], float]:
    """Random play's ratio to Joint by (game, split, level set), as Figure 2 marks it."""
    return {(r.game, r.split, r.level_set): r.ratio for r in rows}


def random_markdown(rows: Sequence[RandomRow]) -> str:
    """The random-play rows as a Markdown table."""
    lines = [
        "| game | split | set | random play mean return | Joint mean return | random / Joint |",
        "| --- | --- | --- | ---: | ---: | ---: |",
    ]
    lines += [
        f"| {r.game} | {r.split} | {r.level_set} | {r.mean_return:.1f} | {r.joint_mean_return:.1f} "
        f"| {r.ratio:.2f} |"
        for r in rows
    ]
    return "\n".join(lines) + "\n"
