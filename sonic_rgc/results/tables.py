"""The Figure 2 table as a tidy CSV (one row per game, split, level set, label) and as Markdown."""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

from sonic_rgc.fsutil import atomic_open, atomic_write_text
from sonic_rgc.results.aggregate import Estimate
from sonic_rgc.results.load import NO_RUN_DIRECTORY, MissingRun, seed_ranges

CSV_COLUMNS = tuple("set" if f.name == "level_set" else f.name for f in dataclasses.fields(Estimate))
"""Columns of the CSV: game, split, set, label, n_agents, n_joint, mean_ratio, ci_low, ci_high, iqm,
iqm_ci_low, iqm_ci_high, mean_return, joint_mean_return, updates_min, updates_max."""


def write_csv(rows: Sequence[Estimate], path: str | Path) -> Path:
    """Write the table's rows to ``path`` (atomically); NaN (undefined) values are left empty."""
    path = Path(path)
    with atomic_open(path, "w") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for row in rows:
            writer.writerow(
                "" if v is None or (isinstance(v, float) and math.isnan(v)) else v
                for v in dataclasses.astuple(row)
            )
    return path


def _interval(point: float, low: float, high: float) -> str:
    if math.isnan(point):
        return "n/a"
    return f"{point:.2f} [{low:.2f}, {high:.2f}]"


def markdown(rows: Sequence[Estimate]) -> str:
    """A Markdown table: ratio to Joint and IQM with their 95% CIs, agent counts, raw mean returns."""
    lines = [
        "| game | split | set | label | agents (Joint) | mean / Joint [95% CI] | IQM [95% CI] "
        "| mean return | Joint mean return | updates per agent |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r.game} | {r.split} | {r.level_set} | {r.label} | {r.n_agents} ({r.n_joint}) "
            f"| {_interval(r.mean_ratio, r.ci_low, r.ci_high)} "
            f"| {_interval(r.iqm, r.iqm_ci_low, r.iqm_ci_high)} "
            f"| {r.mean_return:.1f} | {r.joint_mean_return:.1f} | {_updates(r)} |"
        )
    return "\n".join(lines) + "\n"


def _updates(row: Estimate) -> str:
    if row.updates_min is None:
        return "n/a"
    if row.updates_min == row.updates_max:
        return f"{row.updates_min:,}"
    return f"{row.updates_min:,}-{row.updates_max:,}"


def missing_markdown(missing: Sequence[MissingRun]) -> str:
    """A Markdown list of the runs whose results are missing (empty string when none are); runs
    planned but never started share one line, so a sweep in parts stays readable."""
    waiting = [m for m in missing if m.missing == (NO_RUN_DIRECTORY,) and m.state is None]
    text = "".join(f"- {m.describe()}\n" for m in missing if m not in waiting)
    cells: dict[tuple[str, str], list[int | None]] = {}
    for m in waiting:
        cells.setdefault((m.split, m.label), []).append(m.seed)
    for (split, label), seeds in cells.items():
        text += f"- {split} {label}: {len(seeds)} planned runs not here yet (seeds {seed_ranges(seeds)})\n"
    return text


STATISTICS_NOTE = (
    "How the intervals are made: an agent's score is its mean return over the set's levels and "
    "episodes; mean / Joint is the ratio of the label's mean agent score to Joint's, its 95% CI a "
    "percentile bootstrap that resamples whole agents of the label and of Joint independently "
    "(rliable). The IQM is rliable's interquartile mean of per-level Joint-normalised scores, with "
    "the same bootstrap: each replicate also resamples Joint's agents and re-normalises by their "
    "per-level means, so it carries the normaliser's uncertainty and is wider than a bootstrap with "
    "Joint's means held fixed. Every agent and random play are evaluated with one evaluation seed "
    "(common random numbers), so the intervals are conditional on that draw of evaluation episodes "
    "(docs/sweeps.md)."
)
"""The standing note under every Figure 2 table: which bootstrap each interval uses."""


def write_markdown(
    rows: Sequence[Estimate],
    path: str | Path,
    missing: Sequence[MissingRun] = (),
    notes: Sequence[str] = (),
    sections: Sequence[tuple[str, str]] = (),
) -> Path:
    """Write the Markdown table, then the (title, Markdown) ``sections``, the missing runs, the
    notes (if any) and :data:`STATISTICS_NOTE`, to ``path`` atomically."""
    text = markdown(rows)
    for title, body in sections:
        text += f"\n{title}:\n\n{body}"
    if missing:
        text += f"\nRuns with missing results ({len(missing)}):\n\n{missing_markdown(missing)}"
    text += "\nNotes:\n\n" + "".join(f"- {n}\n" for n in (*notes, STATISTICS_NOTE))
    atomic_write_text(path, text)
    return Path(path)
