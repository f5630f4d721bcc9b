"""The Atari 100k table: this project's Rainbow (the ``der`` preset) beside published Data-efficient Rainbow.

Reads a results store of one-game runs (``docs/results/atari100k``: each run trained 100k agent steps
on one game and evaluated on whole games, ``eval/final-train``), and reports per game: the mean
final score over seeds with a 95% percentile bootstrap CI over seeds, the human-normalised score,
the published figures beside it, scripted baselines measured under the same protocol
(``baselines.csv``), learning curves of the training games' scores, and the cost. Like the rest of
``sonic_rgc.results`` it reads only files and never imports torch or an environment.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sonic_rgc.fsutil import atomic_write_text
from sonic_rgc.results.errors import NoResultsError, ResultsError
from sonic_rgc.results.figures import mean_band, save_figure
from sonic_rgc.results.load import read_episode_rows, read_rows
from sonic_rgc.rundir import EVAL_LEVEL_COLUMNS, RUNS, RunDir

BASELINES_CSV = "baselines.csv"
BASELINE_COLUMNS = ("game", "policy", "episodes", "mean_score", "std_score", "min_score", "max_score")


@dataclass(frozen=True)
class Published:
    """A game's published reference scores (facts, from the papers)."""

    random: float
    """Random play (the scores every Atari 100k paper normalises with)."""
    human: float
    """Human play (same source)."""
    der: float
    """Data-efficient Rainbow at 100k agent steps (van Hasselt, Hessel and Aslanides 2019, Table)."""


PUBLISHED: dict[str, Published] = {
    "RoadRunner": Published(random=11.5, human=7_845.0, der=9_600.0),
    "Freeway": Published(random=0.0, human=29.6, der=27.9),
    "KungFuMaster": Published(random=258.5, human=22_736.3, der=14_346.1),
}
"""The issue's table of published scores (random and human as the Atari 100k papers use them; DER's
from van Hasselt et al. 2019)."""

SHORTFALL_SCORE: dict[str, float] = {"RoadRunner": 4_800.0, "Freeway": 24.0, "KungFuMaster": 7_173.05}
"""Below these, the learner differs from DER: half of DER's score, or for Freeway 24 (a policy that
always presses UP scores about 21 there, so only scores above that show learning)."""


@dataclass(frozen=True)
class AtariRun:
    """One run of the store: a game, a seed, its final evaluation and its training games."""

    name: str
    game: str
    seed: int
    final_score: float
    """Mean game score of the final agent's evaluation games."""
    eval_episodes: int
    train_steps: np.ndarray
    """Agent step at which each training game ended."""
    train_scores: np.ndarray
    """Game score of each training game (whole games; lost lives only cut the learner's episodes)."""
    train_minutes: float
    """Wall-clock minutes of training (the last training game's ``wall_time_s``)."""
    updates: int | None


@dataclass(frozen=True)
class GameRow:
    """One row of the table."""

    game: str
    seeds: tuple[int, ...]
    mean: float
    low: float
    high: float
    published: Published
    baselines: dict[str, float]
    minutes: float

    def normalised(self, score: float) -> float:
        """Human-normalised score: (score - random) / (human - random), published random and human."""
        p = self.published
        return (score - p.random) / (p.human - p.random)

    @property
    def verdict(self) -> str:
        """Against the shortfall score, read from the whole 95% interval (the project's one rule)."""
        threshold = SHORTFALL_SCORE[self.game]
        if self.low >= threshold:
            return "reaches"
        if self.high < threshold:
            return "falls short"
        return "not resolved"


def game_name(level: str) -> str:
    """``ALE/RoadRunner-v5/default`` -> ``RoadRunner``."""
    return level.split("/")[1].rsplit("-v", 1)[0] if level.startswith("ALE/") else level


def _number(path: Path, text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ResultsError(f"{path}: {what} is not a number ({text!r})") from None
    if not math.isfinite(value):
        raise ResultsError(f"{path}: {what} is {text}, not a finite score")
    return value


def read_run(root: Path) -> AtariRun:
    """One stored run; ResultsError naming the file when a file is missing or damaged."""
    run = RunDir(root)
    try:
        config = json.loads(run.config.read_text(encoding="utf-8"))
        metadata = json.loads(run.metadata.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{root}: config.json or metadata.json cannot be read ({exc})") from None
    if not isinstance(config, dict) or not isinstance(metadata, dict):
        raise ResultsError(f"{root}: config.json and metadata.json must hold JSON objects")
    levels_csv = run.final_evaluation("train").levels_csv
    levels = read_rows(levels_csv, EVAL_LEVEL_COLUMNS)
    if len(levels) != 1:
        raise ResultsError(
            f"{levels_csv}: expected the one game of an Atari 100k run, got {len(levels)} rows"
        )
    (level,) = levels
    episodes = [r for r in read_episode_rows(run.episodes, ("step", "stage", "return", "wall_time_s"))
                if r["stage"] == "train"]  # fmt: skip
    steps = np.array([_number(run.episodes, r["step"], "step") for r in episodes])
    scores = np.array([_number(run.episodes, r["return"], "return") for r in episodes])
    minutes = _number(run.episodes, episodes[-1]["wall_time_s"], "wall_time_s") / 60 if episodes else 0.0
    learning = metadata.get("learning") or {}
    return AtariRun(
        name=root.name,
        game=game_name(level["level"]),
        seed=int(config.get("seed", -1)),
        final_score=_number(levels_csv, level["mean_return"], "mean_return"),
        eval_episodes=int(level["episodes"]),
        train_steps=steps,
        train_scores=scores,
        train_minutes=minutes,
        updates=learning.get("updates"),
    )


def load_store(root: str | Path) -> tuple[list[AtariRun], list[str]]:
    """The finished runs of the store (those with a DONE marker), and one line per run that could not
    be read (listed, never skipped silently)."""
    folder = Path(root) / RUNS
    if not folder.is_dir():
        raise NoResultsError(f"{root} holds no runs/ folder; give the Atari 100k results store")
    runs, problems = [], []
    for path in sorted(p for p in folder.iterdir() if p.is_dir()):
        if not RunDir(path).is_done():
            problems.append(f"{path.name}: training did not finish (no DONE marker)")
            continue
        try:
            runs.append(read_run(path))
        except ResultsError as exc:
            problems.append(f"{path.name}: {exc}")
    if not runs:
        raise NoResultsError(
            f"{root}: no finished run to report ({'; '.join(problems) or 'the store is empty'})"
        )
    return runs, problems


def read_baselines(path: Path) -> dict[str, dict[str, float]]:
    """``baselines.csv``: {game: {policy: mean score}} (empty when the file is absent)."""
    if not path.exists():
        return {}
    table: dict[str, dict[str, float]] = {}
    for row in read_rows(path, BASELINE_COLUMNS):
        table.setdefault(row["game"], {})[row["policy"]] = _number(path, row["mean_score"], "mean_score")
    return table


def baselines_csv(rows: Sequence[tuple[str, str, Sequence[float]]]) -> str:
    """The text of ``baselines.csv`` for (game, policy, scores) rows."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(BASELINE_COLUMNS)
    for game, policy, scores in rows:
        values = np.asarray(scores, dtype=float)
        writer.writerow(
            [
                game,
                policy,
                len(values),
                f"{values.mean():.2f}",
                f"{values.std():.2f}",
                values.min(),
                values.max(),
            ]
        )
    return out.getvalue()


def game_rows(
    runs: Sequence[AtariRun], baselines: dict[str, dict[str, float]], *, reps: int = 2_000, seed: int = 0
) -> list[GameRow]:
    """One row per game of PUBLISHED that has runs, in PUBLISHED's order."""
    rows = []
    for index, game in enumerate(PUBLISHED):
        mine = sorted((r for r in runs if r.game == game), key=lambda r: r.seed)
        if not mine:
            continue
        scores = np.array([r.final_score for r in mine])
        mean, low, high = mean_band(scores, reps, np.random.default_rng([seed, index]))
        rows.append(
            GameRow(
                game=game,
                seeds=tuple(r.seed for r in mine),
                mean=mean,
                low=low,
                high=high,
                published=PUBLISHED[game],
                baselines=baselines.get(game, {}),
                minutes=float(np.mean([r.train_minutes for r in mine])),
            )
        )
    return rows


def _score(value: float) -> str:
    return f"{value:,.1f}"


def table_markdown(rows: Sequence[GameRow], runs: Sequence[AtariRun], problems: Sequence[str]) -> str:
    """The Atari 100k table as Markdown, with its notes."""
    lines = [
        "| game | seeds | this project (95% CI) | human-normalised | DER (published) | ratio to DER | "
        "random (published) | random (here) | always UP (here) | human | shortfall score | verdict |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for row in rows:
        p, b = row.published, row.baselines
        lines.append(
            f"| {row.game} | {len(row.seeds)} | {_score(row.mean)} [{_score(row.low)}, {_score(row.high)}] | "
            f"{row.normalised(row.mean):.3f} | {_score(p.der)} | {row.mean / p.der:.2f} | "
            f"{_score(p.random)} | "
            f"{_score(b['random']) if 'random' in b else '-'} | "
            f"{_score(b['constant']) if 'constant' in b and row.game == 'Freeway' else '-'} | "
            f"{_score(p.human)} | {_score(SHORTFALL_SCORE[row.game])} | {row.verdict} |"
        )
    episodes = sorted({r.eval_episodes for r in runs})
    lines += [
        "",
        f"Each seed's score is the mean over {', '.join(map(str, episodes))} whole games of its final agent "
        "(greedy: noisy layers at their mean weights); the interval is a 95% percentile bootstrap over "
        "seeds. Human-normalised: (score - random) / (human - random) with the published random and human "
        "scores. The verdict reads the whole interval against the shortfall score (half of DER's, 24 on "
        "Freeway): `reaches` when it lies wholly above, `falls short` when wholly below, else "
        "`not resolved`.",
    ]
    for row in rows:
        per_seed = ", ".join(
            f"s{r.seed} {_score(r.final_score)}"
            for r in sorted(runs, key=lambda r: r.seed)
            if r.game == row.game
        )
        lines.append(f"- {row.game}: {per_seed}; {row.minutes:.0f} minutes of training per run on average.")
    if problems:
        lines += ["", "Runs not in the table:"] + [f"- {p}" for p in problems]
    return "\n".join(lines) + "\n"


def table_csv(rows: Sequence[GameRow]) -> str:
    """The table as CSV (one row per game)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(
        [
            "game",
            "seeds",
            "mean",
            "ci_low",
            "ci_high",
            "human_normalised",
            "der_published",
            "random_published",
            "human",
            "random_here",
            "constant_here",
            "verdict",
        ]
    )
    for row in rows:
        writer.writerow(
            [
                row.game,
                " ".join(map(str, row.seeds)),
                f"{row.mean:.2f}",
                f"{row.low:.2f}",
                f"{row.high:.2f}",
                f"{row.normalised(row.mean):.4f}",
                row.published.der,
                row.published.random,
                row.published.human,
                row.baselines.get("random", ""),
                row.baselines.get("constant", ""),
                row.verdict,
            ]
        )
    return out.getvalue()


def curve_windows(run: AtariRun, window_steps: int, total_steps: int) -> np.ndarray:
    """Mean score of the training games that ended in each window of ``window_steps`` (NaN if none)."""
    edges = np.arange(0, total_steps + window_steps, window_steps)
    values = np.full(len(edges) - 1, np.nan)
    for i in range(len(edges) - 1):
        inside = (run.train_steps > edges[i]) & (run.train_steps <= edges[i + 1])
        if inside.any():
            values[i] = run.train_scores[inside].mean()
    return values


def learning_curves(
    runs: Sequence[AtariRun], stem: str | Path, *, window_steps: int = 10_000, total_steps: int = 100_000
) -> list[Path]:
    """One panel per game: the training games' score over agent steps (each seed thin, their mean bold),
    with DER's published score and random play as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    games = [g for g in PUBLISHED if any(r.game == g for r in runs)]
    fig, axes = plt.subplots(1, len(games), figsize=(4.2 * len(games), 3.2), squeeze=False)
    centres = np.arange(window_steps, total_steps + window_steps, window_steps) - window_steps / 2
    for ax, game in zip(axes[0], games, strict=True):
        curves = np.array([curve_windows(r, window_steps, total_steps) for r in runs if r.game == game])
        for curve in curves:
            ax.plot(centres, curve, color="tab:blue", alpha=0.3, linewidth=0.8)
        with warnings.catch_warnings():  # a window in which no seed finished a game is left blank
            warnings.simplefilter("ignore", RuntimeWarning)
            ax.plot(
                centres, np.nanmean(curves, axis=0), color="tab:blue", linewidth=2, label="der (this project)"
            )
        ax.axhline(PUBLISHED[game].der, color="tab:red", linestyle="--", label="DER (published, final)")
        ax.axhline(PUBLISHED[game].random, color="gray", linestyle=":", label="random (published)")
        ax.set_title(f"{game} ({len(curves)} seeds)")
        ax.set_xlabel("agent steps")
        ax.set_ylabel("training game score")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    paths = save_figure(fig, stem)
    plt.close(fig)
    return paths


def write_report(store: str | Path, out_dir: str | Path, *, reps: int = 2_000, seed: int = 0) -> list[Path]:
    """``table.md``, ``table.csv`` and ``learning_curves.{png,pdf}`` of the store, into ``out_dir``."""
    store, out = Path(store), Path(out_dir)
    runs, problems = load_store(store)
    rows = game_rows(runs, read_baselines(store / BASELINES_CSV), reps=reps, seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "table.md", out / "table.csv"]
    atomic_write_text(paths[0], table_markdown(rows, runs, problems))
    atomic_write_text(paths[1], table_csv(rows))
    return paths + learning_curves(runs, out / "learning_curves")
