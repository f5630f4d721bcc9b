"""How many agents resolve a given ratio between curricula, estimated from the agents a store holds.

The Figure 2 protocol resolves a ratio of mean scores when its 95% percentile bootstrap CI (agents
resampled independently on each side) excludes 1. :func:`power` simulates that experiment with
agents drawn from measured scores, one side multiplied by the ratio; :func:`power_rows` does it for
every cell (split, level set, curriculum) of a sweep or store, so the power statements on the
results pages are drawn from every stored agent by this code, never typed in.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sonic_rgc.errors import check_positive_int
from sonic_rgc.results.errors import ResultsError
from sonic_rgc.results.load import RunResult, SweepResults
from sonic_rgc.rundir import FINAL_LEVEL_SETS

TARGET_POWER = 0.8
"""The power a design should reach (the usual 80%)."""


def power(
    scores: Sequence[float],
    agents: int,
    *,
    effect: float = 1.15,
    experiments: int = 400,
    reps: int = 1_000,
    seed: int = 0,
) -> float:
    """Share of simulated experiments with ``agents`` agents per curriculum that resolve ``effect``.

    Each experiment draws two groups of agents (with replacement) from the measured ``scores``,
    multiplies one group by ``effect``, and counts as resolved when the 95% percentile bootstrap CI
    of the ratio of the groups' mean scores (each group resampled on its own, ``reps`` times) lies
    above 1.
    """
    check_positive_int("agents", agents)
    values = np.asarray(scores, dtype=float)
    if len(values) < 2:
        raise ResultsError("a power analysis needs the scores of at least two agents")
    rng = np.random.default_rng(seed)
    resolved = 0
    for _ in range(experiments):
        base = rng.choice(values, size=agents)
        better = rng.choice(values, size=agents) * effect
        low = np.quantile(
            better[rng.integers(0, agents, size=(reps, agents))].mean(axis=1)
            / base[rng.integers(0, agents, size=(reps, agents))].mean(axis=1),
            0.025,
        )
        resolved += bool(low > 1.0)
    return resolved / experiments


def agents_needed(
    scores: Sequence[float],
    *,
    effect: float = 1.15,
    target: float = TARGET_POWER,
    candidates: Sequence[int],
    seed: int = 0,
) -> tuple[int | None, dict[int, float]]:
    """The fewest candidate agent counts whose :func:`power` reaches ``target`` (None if none does),
    and the power of every candidate tried (in order, stopping at the first that reaches it)."""
    tried: dict[int, float] = {}
    for n in candidates:
        tried[n] = power(scores, n, effect=effect, seed=seed)
        if tried[n] >= target:
            return n, tried
    return None, tried


@dataclass(frozen=True)
class PowerRow:
    """One cell's spread of agents and what it lets an experiment resolve."""

    split: str
    level_set: str
    label: str
    agents: int
    mean: float
    sd: float
    """Standard deviation of the agents' scores (ddof 1)."""
    power_here: float
    """The power to resolve the ratio with as many agents per side as this cell holds."""
    needed: int | None
    """The fewest candidate agent counts that reach :data:`TARGET_POWER`; None if none tried does."""
    tried: dict[int, float]

    @property
    def cv(self) -> float:
        """Coefficient of variation of the agents' scores (sd over mean)."""
        return self.sd / self.mean if self.mean else float("inf")


def power_rows(
    results: SweepResults, *, candidates: Sequence[int], effect: float = 1.15, seed: int = 0
) -> list[PowerRow]:
    """The power of every (split, level set, curriculum) cell with two or more agents, from the
    agents' final scores; ``candidates`` are the agent counts tried, in increasing order."""
    if not candidates or list(candidates) != sorted(set(candidates)):
        raise ResultsError(f"--power-agents must be increasing agent counts, got {list(candidates)}")
    for n in candidates:
        check_positive_int("--power-agents", n)
    cells: dict[tuple[str, str, str], list[RunResult]] = {}
    for run in results.runs:
        for level_set in FINAL_LEVEL_SETS:
            if level_set in run.returns:
                cells.setdefault((run.split, level_set, run.label), []).append(run)
    rows = []
    order = sorted(cells, key=lambda k: (k[0], FINAL_LEVEL_SETS.index(k[1]), results.label_rank(k[2])))
    for split, level_set, label in order:
        scores = np.array([run.score(level_set) for run in cells[split, level_set, label]])
        if len(scores) < 2:
            continue
        needed, tried = agents_needed(scores, effect=effect, candidates=candidates, seed=seed)
        rows.append(
            PowerRow(
                split=split,
                level_set=level_set,
                label=label,
                agents=len(scores),
                mean=float(scores.mean()),
                sd=float(scores.std(ddof=1)),
                power_here=power(scores, len(scores), effect=effect, seed=seed),
                needed=needed,
                tried=tried,
            )
        )
    return rows


def power_markdown(rows: Sequence[PowerRow], effect: float) -> str:
    """The power table, with the notes that say how it was computed."""
    gain = f"{effect - 1:.0%}"
    lines = [
        f"| split | level set | curriculum | agents | mean score | sd (cv) | power to resolve {gain} "
        f"with this many agents | power at n agents | n for {TARGET_POWER:.0%} power |",
        "| --- | --- | --- | ---: | ---: | --- | ---: | --- | ---: |",
    ]
    for row in rows:
        powers = ", ".join(f"{n}: {p:.2f}" for n, p in row.tried.items())
        needed = f"{row.needed:,}" if row.needed is not None else f"> {max(row.tried):,}"
        lines.append(
            f"| {row.split} | {row.level_set} | {row.label} | {row.agents} | {row.mean:,.0f} "
            f"| {row.sd:,.0f} ({row.cv:.2f}) | {row.power_here:.2f} | {powers} | {needed} |"
        )
    lines += [
        "",
        f"Each cell's agents' final scores (mean return over the level set's levels) are the population: "
        f"an experiment draws n agents per side from them with replacement, multiplies one side by "
        f"{effect:g}, and resolves the ratio when the 95% percentile bootstrap CI of the ratio of mean "
        "scores (each side resampled on its own) lies above 1; power is the share of 400 experiments "
        "that resolve it. It assumes both curricula spread as this cell's agents do. Cells with fewer "
        "than two agents are left out.",
        "",
    ]
    return "\n".join(lines)
