"""The CPU-scale benchmark's report: does Joint learn, is there a generalization gap, how many agents?

Read from a sweep (or its results store) of Joint runs and a random-play evaluation per split:

* **curves**: the training-act return per window of training (the mean contest return of the
  training episodes that ended in each of K equal windows of the budget) and the held-out-act return
  at each learning-curve checkpoint, both as the mean over agents with a 95% bootstrap band;
* **final**: the final evaluation's training-act and held-out-act scores, the held-out / training
  ratio of means with a 95% CI from resampling whole agents, the share of training acts completed at
  least once, and random play's scores and ratio beside them;
* **power**: how many agents per curriculum resolve a given ratio (the Figure 2 protocol: a 95%
  percentile bootstrap CI of the ratio of mean scores, agents resampled independently per side, that
  excludes 1), estimated by simulating experiments whose agents are drawn from the measured Joint
  agents, one side's scores multiplied by the ratio (``sonic_rgc.results.power``); beside it, how
  much of the agents' spread the evaluation episodes alone explain (the rest is agents that differ,
  which more evaluation episodes would not remove).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sonic_rgc.errors import check_positive_int
from sonic_rgc.results.errors import NoResultsError, ResultsError
from sonic_rgc.results.figures import mean_band, pool_curve_points, save_figure
from sonic_rgc.results.load import (
    RunResult,
    SweepResults,
    number,
    read_each,
    read_level_returns,
    read_rows,
    training_windows,
)
from sonic_rgc.rundir import RunDir

TRAIN, TEST = "train", "test"


@dataclass(frozen=True)
class Band:
    """A mean over agents with its 95% bootstrap interval."""

    mean: float
    low: float
    high: float


@dataclass(frozen=True)
class CurvePoint:
    """One checkpoint of a split's learning curves (steps are the window's end)."""

    step: int
    train: Band | None
    """Training episodes that ended in the window ``(step - window, step]``; None if none did."""
    test: Band | None
    """The held-out-act evaluation of the checkpoint nearest ``step``; None without one."""


@dataclass(frozen=True)
class RandomPlay:
    """Random play's mean return per level set (``evaluate.py --policy random`` on the split)."""

    train: float
    test: float

    @property
    def ratio(self) -> float:
        return self.test / self.train


@dataclass(frozen=True)
class SplitReport:
    """Everything the benchmark says about one split."""

    split: str
    agents: int
    curve: tuple[CurvePoint, ...]
    train: Band
    test: Band
    ratio: Band
    """Held-out / training: the ratio of the agents' mean scores."""
    completed_share: Band
    """Per agent: the share of training acts it completed in at least one final evaluation episode."""
    test_scores: tuple[float, ...]
    """Each agent's final held-out score (what the power analysis resamples)."""
    test_episode_variance: float | None
    """The mean over agents of :func:`episode_noise_variance` of the held-out score (None where a run
    lacks its final evaluation's episodes)."""
    updates: tuple[int | None, ...]
    random: RandomPlay | None


def _completed_share(run: RunResult) -> float:
    """Share of the run's training levels with a completion in the final evaluation."""
    path = RunDir(run.path).final_evaluation(TRAIN).levels_csv
    rows = read_rows(path, ("completion_rate",))
    return sum(number(path, r, "completion_rate") > 0 for r in rows) / len(rows)


def episode_noise_variance(run: RunResult, level_set: str) -> float | None:
    """The part of the variance of the agent's score on ``level_set`` that its evaluation episodes
    alone would give an agent of fixed quality: the squared standard error of a mean of per-level
    means, ``sum_l var_l / n_l / L^2``. None without the final evaluation's ``episodes.csv`` or with a
    level played fewer than twice."""
    path = RunDir(run.path).final_evaluation(level_set).episodes_csv
    if not path.is_file():
        return None
    by_level: dict[str, list[float]] = {}
    for row in read_rows(path, ("level", "contest_return")):
        by_level.setdefault(row["level"], []).append(number(path, row, "contest_return"))
    if not by_level or min(len(v) for v in by_level.values()) < 2:
        return None
    total = sum(float(np.var(v, ddof=1)) / len(v) for v in by_level.values())
    return total / len(by_level) ** 2


def read_random_play(levels_csv: Path) -> RandomPlay:
    """Random play's mean over levels per set, from an evaluation's ``levels.csv``."""
    returns = read_level_returns(levels_csv)
    means = {}
    for level_set in (TRAIN, TEST):
        if not returns.get(level_set):
            raise ResultsError(f"{levels_csv}: no {level_set} levels; evaluate random play with --levels all")
        means[level_set] = float(np.mean(list(returns[level_set].values())))
    return RandomPlay(means[TRAIN], means[TEST])


def _run_files(run: RunResult, windows: int) -> tuple[list[float | None], float, float | None]:
    """What the report reads of a run beyond its scores: its training windows, the share of training
    acts it completed and the evaluation episodes' part of its held-out variance."""
    return training_windows(run, windows), _completed_share(run), episode_noise_variance(run, TEST)


def _band(values: Sequence[float], reps: int, rng: np.random.Generator) -> Band:
    return Band(*mean_band(np.asarray(values, dtype=float), reps, rng))


def ratio_band(numerators: np.ndarray, denominators: np.ndarray, reps: int, rng: np.random.Generator) -> Band:
    """mean(numerators) / mean(denominators) over paired agents, with a percentile CI (agents resampled)."""
    point = float(numerators.mean() / denominators.mean())
    picks = rng.integers(0, len(numerators), size=(reps, len(numerators)))
    ratios = numerators[picks].mean(axis=1) / denominators[picks].mean(axis=1)
    low, high = np.quantile(ratios, [0.025, 0.975])
    return Band(point, float(low), float(high))


def split_report(
    runs: Sequence[RunResult], windows: int, random: RandomPlay | None, *, reps: int, seed: int
) -> SplitReport:
    """The report of one split's Joint agents (``windows`` equal parts of the budget for the curves)."""
    check_positive_int("windows", windows)
    if not runs:
        raise NoResultsError("no finished runs to report on")
    rng = np.random.default_rng(seed)
    total_steps = max(run.total_steps or 0 for run in runs)
    read = read_each(runs, lambda run: _run_files(run, windows))  # one error names every damaged file
    per_run = [windows_of_run for windows_of_run, _, _ in read]
    pooled = pool_curve_points([run.curve for run in runs], total_steps)
    tests = {point.grid_step: point.scores for point in pooled}
    curve = []
    for k in range(windows):
        step = round(total_steps * (k + 1) / windows)
        train = [w[k] for w in per_run if w[k] is not None]
        test = next((scores for grid, scores in tests.items() if abs(grid - step) < 1), None)
        curve.append(
            CurvePoint(
                step,
                _band(train, reps, rng) if train else None,
                _band(test, reps, rng) if test is not None else None,
            )
        )
    train_scores = np.array([run.score(TRAIN) for run in runs])
    test_scores = np.array([run.score(TEST) for run in runs])
    noise = [variance for _, _, variance in read]
    return SplitReport(
        split=runs[0].split,
        agents=len(runs),
        curve=tuple(curve),
        train=_band(train_scores, reps, rng),
        test=_band(test_scores, reps, rng),
        ratio=ratio_band(test_scores, train_scores, reps, rng),
        completed_share=_band([share for _, share, _ in read], reps, rng),
        test_scores=tuple(float(s) for s in test_scores),
        test_episode_variance=None if None in noise else float(np.mean(noise)),
        updates=tuple(run.updates for run in runs),
        random=random,
    )


def group_joint_runs(results: SweepResults) -> Mapping[str, list[RunResult]]:
    """The finished Joint runs of each split, in the sweep's order."""
    groups: dict[str, list[RunResult]] = {}
    for run in results.runs:
        if run.label == "joint":
            groups.setdefault(run.split, []).append(run)
    if not groups:
        raise NoResultsError(f"{results.root}: no finished Joint runs")
    return groups


def _fmt(band: Band | None, digits: int = 0) -> str:
    if band is None:
        return "-"
    return f"{band.mean:,.{digits}f} [{band.low:,.{digits}f}, {band.high:,.{digits}f}]"


def report_markdown(
    reports: Sequence[SplitReport], needed: Mapping[str, tuple[int | None, dict[int, float]]]
) -> str:
    """The benchmark's tables: curves per split, the final scores and gap, and the power analysis
    (``needed`` per split, from :func:`agents_needed`; a split without an entry had too few agents)."""
    lines = ["## Learning curves (mean over agents, 95% bootstrap CI)", ""]
    for rep in reports:
        lines += [
            f"`{rep.split}`, {rep.agents} Joint agents"
            + (
                f"; random play: training acts {rep.random.train:,.0f}, held-out {rep.random.test:,.0f}"
                if rep.random
                else ""
            ),
            "",
            "| training steps | training-act return (training episodes in the window) "
            "| held-out-act return (evaluation) |",
            "| ---: | --- | --- |",
        ]
        lines += [f"| {p.step:,} | {_fmt(p.train)} | {_fmt(p.test)} |" for p in rep.curve]
        lines.append("")
    lines += [
        "## At the end of training (final evaluation)",
        "",
        "| split | agents | updates | training acts | held-out acts | held-out / training "
        "| training acts completed | random: training / held-out (ratio) | training score / random |",
        "| --- | ---: | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for rep in reports:
        updates = sorted({u for u in rep.updates if u is not None})
        shown = (
            "-"
            if not updates
            else f"{updates[0]:,}"
            if len(updates) == 1
            else f"{updates[0]:,}-{updates[-1]:,}"
        )
        random = (
            f"{rep.random.train:,.0f} / {rep.random.test:,.0f} ({rep.random.ratio:.2f})"
            if rep.random
            else "-"
        )
        multiple = f"{rep.train.mean / rep.random.train:.2f}x" if rep.random else "-"
        lines.append(
            f"| {rep.split} | {rep.agents} | {shown} | {_fmt(rep.train)} | {_fmt(rep.test)} "
            f"| {_fmt(rep.ratio, 2)} | {_fmt(rep.completed_share, 2)} | {random} | {multiple} |"
        )
    lines += [
        "",
        "## Power: agents per curriculum to resolve a 15% ratio",
        "",
        "| split | agents' held-out scores: mean, sd (cv) | of the variance, from evaluation episodes "
        "| power at n agents | n for 80% power |",
        "| --- | --- | --- | --- | ---: |",
    ]
    for rep in reports:
        if rep.split not in needed:
            lines.append(f"| {rep.split} | {rep.agents} agent: no spread to resample | - | - | - |")
            continue
        scores = np.asarray(rep.test_scores)
        n, tried = needed[rep.split]
        powers = ", ".join(f"{k}: {v:.2f}" for k, v in tried.items())
        sd = scores.std(ddof=1)
        noise = (
            "-"
            if rep.test_episode_variance is None or sd == 0
            else f"{rep.test_episode_variance / sd**2:.0%} (sd {rep.test_episode_variance**0.5:,.0f})"
        )
        lines.append(
            f"| {rep.split} | {scores.mean():,.0f}, {sd:,.0f} ({sd / scores.mean():.2f}) | {noise} "
            f"| {powers} | {n if n is not None else f'> {max(tried)}'} |"
        )
    return "\n".join(lines) + "\n"


def curves_figure(reports: Sequence[SplitReport], stem: str | Path) -> list[Path]:
    """Training-act and held-out-act return over training, a panel per split, random play dashed."""
    fig = Figure(figsize=(5.0 * len(reports), 3.8))
    axes = fig.subplots(1, len(reports), squeeze=False)[0]
    for ax, rep in zip(axes, reports, strict=True):
        for i, (name, key) in enumerate(
            (("training acts (training episodes)", TRAIN), ("held-out acts (evaluation)", TEST))
        ):
            points = [(p.step, getattr(p, key)) for p in rep.curve if getattr(p, key) is not None]
            steps = [s for s, _ in points]
            ax.plot(steps, [b.mean for _, b in points], marker="o", markersize=3, color=f"C{i}", label=name)
            ax.fill_between(
                steps,
                [b.low for _, b in points],
                [b.high for _, b in points],
                color=f"C{i}",
                alpha=0.2,
                linewidth=0,
            )
            if rep.random is not None:
                ax.axhline(
                    getattr(rep.random, key),
                    color=f"C{i}",
                    linestyle="--",
                    linewidth=1,
                    label=f"random play, {key}",
                )
        ax.set_title(f"{rep.split}: Joint, {rep.agents} agents", fontsize=9)
        ax.set_xlabel("training agent steps")
        ax.set_ylabel("mean contest return (95% CI)")
        ax.legend(fontsize=7)
    return save_figure(fig, stem)
