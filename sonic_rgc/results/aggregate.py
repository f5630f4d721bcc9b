"""Figure 2's statistics: each curriculum's score relative to Joint, with bootstrap confidence intervals.

Per (game, split, level set, label), on the matrix of per-level mean returns (agents x levels):

* ``mean_ratio``: the label's mean agent score divided by Joint's mean agent score on the same levels
  (the paper's normalisation, Joint = 1.0);
* ``iqm``: the interquartile mean (``rliable.metrics.aggregate_iqm``) of the label's scores normalised
  per level by Joint's per-level mean.

Both get a percentile CI from rliable's ``StratifiedIndependentBootstrap`` (through
``get_interval_estimates``): the label's agents and Joint's agents are resampled independently, so
the CI carries the uncertainty of the denominator too, and whole agents are resampled (see
:func:`interval` for why not per level).

rliable draws its resamples from NumPy's global generator; :func:`aggregate` seeds it per row from
``seed`` and the row's key (so adding a label does not move the others' intervals) and restores the
global state afterwards.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sonic_rgc.errors import check_positive_int
from sonic_rgc.results.errors import NoJointError, NoResultsError, ResultsError
from sonic_rgc.results.load import JOINT_LABEL, RunResult, SweepResults
from sonic_rgc.rundir import FINAL_LEVEL_SETS
from sonic_rgc.seeding import derive_seed

DEFAULT_REPS = 2_000
"""Bootstrap replications per interval."""


@dataclass(frozen=True)
class Estimate:
    """One row of the Figure 2 table."""

    game: str
    split: str
    level_set: str
    label: str
    n_agents: int
    n_joint: int
    mean_ratio: float
    ci_low: float
    ci_high: float
    iqm: float
    iqm_ci_low: float
    iqm_ci_high: float
    mean_return: float
    """The label's mean agent score (mean return over the set's levels and episodes)."""
    joint_mean_return: float
    """Joint's mean agent score on the same levels."""
    updates_min: int | None = None
    """Fewest gradient updates among the label's agents (None when the runs did not record them)."""
    updates_max: int | None = None
    """Most gradient updates among the label's agents: equal learning shows as a narrow range."""


@dataclass(frozen=True)
class Aggregate:
    """The table's rows (ordered by game, split, set, label) and notes on what could not be estimated."""

    rows: tuple[Estimate, ...]
    notes: tuple[str, ...]


def _rliable() -> tuple[Any, Any]:
    """rliable's library and metrics modules, or a ResultsError saying why they do not import."""
    try:
        from rliable import library, metrics
    except Exception as exc:  # rliable imports arch, which breaks on some pandas releases
        raise ResultsError(
            f"rliable cannot be imported ({type(exc).__name__}: {exc}); with rliable 1.2 and arch 7.2 "
            "install pandas<3 (pip install 'pandas<3')"
        ) from exc
    return library, metrics


@contextlib.contextmanager
def seeded_global_numpy(seed: int) -> Iterator[None]:
    """Seed NumPy's global generator (which rliable's bootstrap draws from) and restore it after."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


def _row_seed(seed: int, key: Sequence[str]) -> int:
    return derive_seed(seed, *key)


def ratio_of_means(scores: np.ndarray, joint: np.ndarray) -> np.ndarray:
    """The label's mean score over Joint's (both agents x levels), as rliable's 1-element array."""
    return np.array([scores.mean() / joint.mean()])


def iqm_normalised(scores: np.ndarray, joint: np.ndarray) -> np.ndarray:
    """IQM of the label's scores, each divided by Joint's mean on the same level (NaN where a
    bootstrap sample of Joint scores 0 on a level: the ratio is undefined there)."""
    _, metrics = _rliable()
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.array([metrics.aggregate_iqm(scores / joint.mean(axis=0))])


def interval(
    func: Any, scores: np.ndarray, joint: np.ndarray, *, reps: int, seed: int, confidence: float = 0.95
) -> tuple[float, float, float]:
    """(point, low, high) of ``func(scores, joint)`` with a percentile CI from resampling whole agents.

    ``scores`` and ``joint`` are agents x levels. rliable's ``StratifiedIndependentBootstrap`` (through
    ``get_interval_estimates``) resamples the label's agents and Joint's agents independently; it is
    given each side's agent indices as a single stratum, so an agent's scores on all levels stay
    together. (Resampling each level's column separately, levels as strata, treats an agent's levels
    as independent: a good agent is good on every level, and those intervals come out too narrow.)
    """
    library, _ = _rliable()

    def on_agents(label_rows: np.ndarray, joint_rows: np.ndarray) -> np.ndarray:
        return func(scores[label_rows[:, 0]], joint[joint_rows[:, 0]])

    agents = [np.arange(len(scores))[:, None], np.arange(len(joint))[:, None]]
    with seeded_global_numpy(seed):
        points, intervals = library.get_interval_estimates(
            {"x": agents}, on_agents, reps=reps, confidence_interval_size=confidence
        )
    return float(points["x"][0]), float(intervals["x"][0, 0]), float(intervals["x"][1, 0])


def score_matrix(runs: Sequence[RunResult], level_set: str, levels: Sequence[str]) -> np.ndarray:
    """Per-level mean returns, agents x levels."""
    return np.array([[run.returns[level_set][lvl] for lvl in levels] for run in runs], dtype=float)


def aggregate(
    results: SweepResults, *, reps: int = DEFAULT_REPS, seed: int = 0, confidence: float = 0.95
) -> Aggregate:
    """Every label's estimates per (game, split, level set), normalised by that group's Joint runs."""
    check_positive_int("reps", reps)
    if not results.runs:
        raise NoResultsError(
            f"no run under {results.root} has evaluation results yet (eval/final-train|test/levels.csv); "
            "finish the sweep (re-run the sweep command) first"
        )
    groups: dict[tuple[str, str, str], dict[str, list[RunResult]]] = {}
    for run in results.runs:
        for level_set in FINAL_LEVEL_SETS:
            if level_set in run.returns:
                groups.setdefault((run.game, run.split, level_set), {}).setdefault(run.label, []).append(run)
    if not any(JOINT_LABEL in by_label for by_label in groups.values()):
        raise NoJointError(
            f"no run under {results.root} is labelled {JOINT_LABEL!r} with results, so nothing can be "
            "normalised (Joint = 1.0); add the joint curriculum to the sweep"
        )
    rows: list[Estimate] = []
    notes: list[str] = []
    for (game, split, level_set), by_label in sorted(groups.items(), key=lambda kv: _group_order(kv[0])):
        where = f"{game} {split} {level_set}"
        joint_runs = by_label.get(JOINT_LABEL)
        if not joint_runs:
            notes.append(
                f"{where}: no Joint run has results, so {', '.join(sorted(by_label))} not normalised"
            )
            continue
        levels = sorted(joint_runs[0].returns[level_set])
        joint = score_matrix(joint_runs, level_set, levels)
        if joint.mean() <= 0:
            notes.append(f"{where}: Joint's mean return is {joint.mean():.3g} <= 0, so no ratio is defined")
            continue
        level_ok = bool(np.all(joint.mean(axis=0) > 0))
        if not level_ok:
            notes.append(f"{where}: Joint's mean return is <= 0 on some level, so the IQM is undefined")
        for label in sorted(by_label, key=results.label_rank):
            runs = [r for r in by_label[label] if sorted(r.returns[level_set]) == levels]
            if len(runs) < len(by_label[label]):
                notes.append(f"{where} {label}: runs evaluated on other levels than Joint's left out")
            if not runs:
                continue
            scores = score_matrix(runs, level_set, levels)
            updates = [r.updates for r in runs if r.updates is not None]
            if updates and max(updates) == 0:
                notes.append(
                    f"{where} {label}: its agents made 0 gradient updates (learning never started), so "
                    "its ratio compares untrained policies; raise --total-steps or lower "
                    "--rainbow.learning-starts-transitions"
                )
            row_seed = _row_seed(seed, (game, split, level_set, label))
            ratio, low, high = interval(
                ratio_of_means, scores, joint, reps=reps, seed=row_seed, confidence=confidence
            )
            iqm, iqm_low, iqm_high = (
                interval(iqm_normalised, scores, joint, reps=reps, seed=row_seed + 1, confidence=confidence)
                if level_ok
                else (float("nan"),) * 3
            )
            rows.append(
                Estimate(
                    game=game,
                    split=split,
                    level_set=level_set,
                    label=label,
                    n_agents=len(runs),
                    n_joint=len(joint_runs),
                    mean_ratio=ratio,
                    ci_low=low,
                    ci_high=high,
                    iqm=iqm,
                    iqm_ci_low=iqm_low,
                    iqm_ci_high=iqm_high,
                    mean_return=float(scores.mean()),
                    joint_mean_return=float(joint.mean()),
                    updates_min=min(updates) if updates else None,
                    updates_max=max(updates) if updates else None,
                )
            )
    if not rows:
        raise NoJointError(
            "no group of runs could be normalised by Joint: " + "; ".join(notes) + ". Check the Joint runs"
        )
    return Aggregate(tuple(rows), tuple(notes))


def _group_order(key: tuple[str, str, str]) -> tuple[str, str, int]:
    game, split, level_set = key
    return game, split, FINAL_LEVEL_SETS.index(level_set)
