"""Episodes that earn nothing: how often an agent's final evaluation scores zero, per curriculum.

A policy that collapses for a while (docs/results/learning.md, section 3) stalls at the start of
most acts, and its evaluation episodes end with a contest return of zero; a final checkpoint caught
in a collapse scores far below random play whatever the curriculum. This table says how much of
each curriculum's mean comes from such agents: the mean share of scoreless final-evaluation
episodes, and how many agents had at least ``COLLAPSED_SHARE`` of them (random play beside).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sonic_rgc.results.load import Damages, SweepResults, number, read_rows
from sonic_rgc.rundir import FINAL_LEVEL_SETS, EvalDir, RunDir

SCORELESS_RETURN = 1.0
"""An episode whose contest return is below this (in absolute value) earned nothing."""
COLLAPSED_SHARE = 0.5
"""An agent with at least this share of scoreless final episodes on a set counts as collapsed: most
of its episodes earn nothing, where random play's earn nothing in 17-28% of them, the regime's
healthy Joint checkpoints in 0-30% and its collapsed ones in 85-95% (docs/results/learning.md)."""


def scoreless_shares(episodes_csv: Path) -> dict[str, float]:
    """Per level set, the share of an evaluation's episodes that earned nothing."""
    by_set: dict[str, list[bool]] = {}
    for row in read_rows(episodes_csv, ("set", "contest_return")):
        earned = abs(number(episodes_csv, row, "contest_return"))
        by_set.setdefault(row["set"], []).append(earned < SCORELESS_RETURN)
    return {level_set: float(np.mean(flags)) for level_set, flags in by_set.items()}


@dataclass(frozen=True)
class ScorelessRow:
    """One curriculum on one split's level set."""

    game: str
    split: str
    level_set: str
    label: str
    agents: int
    mean_share: float
    collapsed: int
    random_share: float | None


def scoreless_rows(results: SweepResults, random_dir: Path | None = None) -> list[ScorelessRow]:
    """A row per (game, split, set, label) whose runs kept their final evaluations' episodes.csv;
    ``random_dir`` (RANDOM_DIR/<split>/episodes.csv, as figure2.py's --random-dir) adds random play."""
    shares: dict[tuple[str, str, str, str], list[float]] = {}
    damages = Damages()  # every run's episodes are read before an error names each damaged file
    for run in results.runs:
        for level_set in FINAL_LEVEL_SETS:
            path = RunDir(run.path).final_evaluation(level_set).episodes_csv
            if level_set in run.returns and path.is_file():
                share = (damages.attempt(scoreless_shares, path) or {}).get(level_set)
                if share is not None:
                    shares.setdefault((run.game, run.split, level_set, run.label), []).append(share)
    random: dict[str, Mapping[str, float]] = {}
    if random_dir is not None:
        for split in {key[1] for key in shares}:
            path = EvalDir(Path(random_dir) / split).episodes_csv
            if path.is_file():
                random[split] = damages.attempt(scoreless_shares, path) or {}
    damages.check()
    rows = []
    for (game, split, level_set, label), values in sorted(
        shares.items(),
        key=lambda kv: (kv[0][0], kv[0][1], FINAL_LEVEL_SETS.index(kv[0][2]), results.label_rank(kv[0][3])),
    ):
        rows.append(
            ScorelessRow(
                game=game,
                split=split,
                level_set=level_set,
                label=label,
                agents=len(values),
                mean_share=float(np.mean(values)),
                collapsed=sum(v >= COLLAPSED_SHARE for v in values),
                random_share=random.get(split, {}).get(level_set),
            )
        )
    return rows


def scoreless_markdown(rows: Sequence[ScorelessRow]) -> str:
    """The rows as a Markdown table."""
    lines = [
        "| game | split | set | label | agents | final episodes earning nothing | agents collapsed "
        f"(>= {COLLAPSED_SHARE:.0%} of them) | random play |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        random = "-" if r.random_share is None else f"{r.random_share:.0%}"
        lines.append(
            f"| {r.game} | {r.split} | {r.level_set} | {r.label} | {r.agents} | {r.mean_share:.0%} "
            f"| {r.collapsed} | {random} |"
        )
    return "\n".join(lines) + "\n"
