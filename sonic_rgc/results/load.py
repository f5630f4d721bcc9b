"""Read a sweep directory (or a folder of run directories) into one record per run.

Only what the evaluation wrote is read (``eval/final-<set>/levels.csv`` and the learning-curve points
``eval/step_<N>-test/levels.csv``), checked against the run's ``split.csv``: a run whose results are
absent or cover only some of its levels is *reported* as missing (with what is missing), never
silently dropped, so a half-finished sweep cannot pass for a finished one.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sonic_rgc.results.errors import NotASweepError, ResultsError
from sonic_rgc.rundir import CONFIG, CURVE_LEVEL_SET, FINAL_LEVEL_SETS, RunDir

JOINT_LABEL = "joint"
"""The label every other curriculum is normalised by (Joint = 1.0)."""

_VERSION_SUFFIX = re.compile(r"-v\d+$")

NO_RUN_DIRECTORY = "the run directory"
"""What a planned run lacks when its directory does not exist (it never started, or not here)."""


@dataclass(frozen=True)
class RunResult:
    """The evaluation results of one run.

    ``returns[set][level]`` is the level's mean return over the evaluation episodes (``levels.csv``
    ``mean_return``); only level sets whose results cover every level of the set are present.
    ``curve[step][level]`` holds the test-level mean returns of the periodic checkpoint at ``step``
    training agent steps, plus the final checkpoint at ``total_steps``.
    """

    name: str
    path: Path
    split: str
    game: str
    label: str
    seed: int | None
    total_steps: int | None
    returns: Mapping[str, Mapping[str, float]]
    curve: Mapping[int, Mapping[str, float]] = field(default_factory=dict)
    updates: int | None = None
    """Gradient updates the agent made (``metadata.json``'s ``learning``; None for runs older than
    that record), so a table can show that the curricula it compares had equal learning."""

    def score(self, level_set: str) -> float:
        """The agent's score on a level set: the mean over its levels of the per-level mean return.

        Every level is evaluated for the same number of episodes, so this is also the mean over all
        the set's evaluation episodes.
        """
        values = list(self.returns[level_set].values())
        return sum(values) / len(values)


@dataclass(frozen=True)
class MissingRun:
    """A planned (or present) run whose results are incomplete, and what is missing."""

    name: str
    split: str
    label: str
    seed: int | None
    missing: tuple[str, ...]
    state: str | None = None
    """The sweep's status.json state (done / failed / pending) when it records one."""
    error: str | None = None
    """The tail of the run's error from status.json, when it failed."""

    def describe(self) -> str:
        """One line for the user: the run, its state and what is missing."""
        state = f" [{self.state}]" if self.state else ""
        error = (
            f" (error: {self.error.strip().splitlines()[-1]})" if self.error and self.error.strip() else ""
        )
        return f"{self.name}{state}: missing {'; '.join(self.missing)}{error}"


@dataclass(frozen=True)
class SeedSelection:
    """The seeds a figure is drawn from when only the first N are asked for, and what was left out."""

    drawn: tuple[int, ...]
    left_out: tuple[int, ...]
    finished_left_out: int
    """How many runs of the left-out seeds had finished, left out all the same."""

    def note(self) -> str:
        """One line for the table's notes and the console."""
        drawn = f"{len(self.drawn)} seeds ({seed_ranges(self.drawn)})"
        if not self.left_out:
            return f"drawn from all {drawn}"
        one, runs = len(self.left_out) == 1, self.finished_left_out
        seeds = f"seed{'' if one else 's'} {seed_ranges(self.left_out)}"
        finished = f"{'its' if one else 'their'} {runs} finished run{'' if runs == 1 else 's'}"
        return f"drawn from the first {drawn} only; left out: {seeds} and {finished}"


@dataclass(frozen=True)
class SweepResults:
    """Every run's results in one folder, the runs with missing results, and the labels in order."""

    root: Path
    runs: tuple[RunResult, ...]
    missing: tuple[MissingRun, ...]
    labels: tuple[str, ...]
    """Joint first, then the other labels in the order the sweep planned them (else sorted)."""
    from_sweep: bool
    """True when read from a sweep.json; False for a plain folder of run directories."""
    seed_selection: SeedSelection | None = None
    """Which seeds ``first_seeds`` drew from and left out; None when every seed is drawn."""

    def label_rank(self, label: str) -> tuple[int, str]:
        """Sort key of a label: its place in ``labels``, labels not there after them by name."""
        rank = self.labels.index(label) if label in self.labels else len(self.labels)
        return rank, label


def seed_ranges(seeds: Sequence[int | None]) -> str:
    """``0-4, 7`` for seeds 0, 1, 2, 3, 4, 7 (``?`` for runs without a seed)."""
    known = sorted(s for s in seeds if s is not None)
    spans: list[list[int]] = []
    for seed in known:
        if spans and seed == spans[-1][1] + 1:
            spans[-1][1] = seed
        else:
            spans.append([seed, seed])
    text = [f"{a}" if a == b else f"{a}-{b}" for a, b in spans]
    return ", ".join(text + (["?"] if len(known) < len(seeds) else []))


def _first_seeds(
    seeds: Sequence[object], first_seeds: int | None, where: Path
) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
    """The first ``first_seeds`` distinct seeds in ``seeds``' order and the rest (None: every seed)."""
    if first_seeds is None:
        return None
    order = list(dict.fromkeys(seed for seed in seeds if isinstance(seed, int)))
    if not 1 <= first_seeds <= len(order):
        raise ResultsError(
            f"first seeds (--first-seeds) is {first_seeds}, but {where} has {len(order)} seeds "
            f"({seed_ranges(order)}); give a number from 1 to {len(order)}, or leave it out to draw "
            "from every seed"
        )
    return tuple(order[:first_seeds]), tuple(order[first_seeds:])


def split_stem(split: str) -> str:
    """A split's short name: ``sonic1-split1`` for ``sonic1-split1`` and for ``path/sonic1-split1.csv``."""
    name = Path(split).name
    return name[: -len(".csv")] if name.endswith(".csv") else name


def _level_key(level: str) -> tuple[str, str]:
    """(game without its ``-vN`` suffix, state) of a ``GAME[-v0]/STATE`` level name."""
    game, _, state = level.rpartition("/")
    return _VERSION_SUFFIX.sub("", game), state


def level_state(level: str) -> str:
    """The state of a ``GAME[-v0]/STATE`` level name (``GreenHillZone.Act2``)."""
    return _level_key(level)[1]


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:  # binary bytes are not JSON either
        raise ResultsError(f"{path} is not valid JSON ({exc}); rewrite or remove it") from None


def read_rows(path: Path, required: tuple[str, ...]) -> list[dict[str, str]]:
    """The rows of a CSV file the harness wrote; ResultsError if it cannot be read or lacks a
    ``required`` column."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            absent = [c for c in required if c not in (reader.fieldnames or ())]
            if absent:
                raise ResultsError(
                    f"{path} lacks the column(s) {', '.join(absent)}; it is not a file written by "
                    "sonic-rgc (re-run the evaluation or training that writes it)"
                )
            return list(reader)
    except OSError as exc:
        raise ResultsError(f"cannot read {path}: {exc}") from exc


def _read_split(run_dir: RunDir) -> dict[str, list[tuple[str, str]]]:
    """The run's levels per set, as (game without version, state) keys, in the split's order."""
    levels: dict[str, list[tuple[str, str]]] = {s: [] for s in FINAL_LEVEL_SETS}
    for row in read_rows(run_dir.split, ("game", "state", "set")):
        if row["set"] in levels:
            levels[row["set"]].append((_VERSION_SUFFIX.sub("", row["game"]), row["state"]))
    return levels


def _read_levels(
    run_dir: RunDir, path: Path, expected: list[tuple[str, str]]
) -> tuple[dict[str, float] | None, str | None]:
    """Per-level mean returns of one ``levels.csv``, or None and why when it does not cover ``expected``."""
    shown = path.relative_to(run_dir.root)
    if not path.exists():
        return None, str(shown)
    returns: dict[str, float] = {}
    for row in read_rows(path, ("level", "mean_return")):
        try:
            returns[row["level"]] = float(row["mean_return"])
        except ValueError:
            raise ResultsError(
                f"{path}: mean_return {row['mean_return']!r} of level {row['level']} is not a number; "
                "re-run the evaluation"
            ) from None
    present = {_level_key(level) for level in returns}
    lacking = [f"{g}/{s}" for g, s in expected if (g, s) not in present]
    if lacking:
        return None, f"{shown} lacks level(s) {', '.join(lacking)}"
    wanted = set(expected)
    return {level: r for level, r in returns.items() if _level_key(level) in wanted}, None


def training_windows(run: RunResult, windows: int, *, kept_only: bool = True) -> list[float | None]:
    """Mean return of the training episodes ending in each of ``windows`` equal parts of the budget.

    ``kept_only``: only the episodes that entered the replay (EPOpt's adversarial batches keep their
    worst few), i.e. what the agent learned from; False: every training episode it played, a measure
    of the policy on the tasks its curriculum drew. Joint keeps every episode, so both agree there.
    """
    if run.total_steps is None:
        raise ResultsError(f"{run.name}: config.json has no total_steps")
    sums, counts = [0.0] * windows, [0] * windows
    for row in read_rows(RunDir(run.path).episodes, ("step", "kind", "return")):
        if row["kind"] != "train" or (kept_only and row.get("kept", "1") != "1"):
            continue
        k = min(windows - 1, max(0, (int(row["step"]) - 1) * windows // run.total_steps))
        sums[k] += float(row["return"])
        counts[k] += 1
    return [s / c if c else None for s, c in zip(sums, counts, strict=True)]


def read_level_returns(levels_csv: Path) -> dict[str, dict[str, float]]:
    """An evaluation's per-level mean returns by level set: ``{set: {level: mean_return}}`` (e.g. random
    play's, ``evaluate.py --policy random --levels all``)."""
    returns: dict[str, dict[str, float]] = {}
    for row in read_rows(levels_csv, ("level", "set", "mean_return")):
        try:
            returns.setdefault(row["set"], {})[row["level"]] = float(row["mean_return"])
        except ValueError:
            raise ResultsError(
                f"{levels_csv}: mean_return {row['mean_return']!r} of level {row['level']} is not a number"
            ) from None
    return returns


def _status_entry(status: Any, name: str) -> dict[str, Any]:
    """The run's entry in status.json, whether runs are kept in a mapping or a list, or {}."""
    runs = status.get("runs", status) if isinstance(status, dict) else status
    if isinstance(runs, dict):
        entry = runs.get(name)
    elif isinstance(runs, list):
        entry = next((r for r in runs if isinstance(r, dict) and r.get("name") == name), None)
    else:
        entry = None
    return entry if isinstance(entry, dict) else {}


def read_run(
    run_dir: Path, *, name: str, split: str, label: str, seed: int | None
) -> tuple[RunResult | None, list[str]]:
    """One run's results and the list of what is missing (empty when complete).

    Returns None for the result when nothing usable is there: training did not finish (no DONE
    marker) or neither set has its final evaluation.
    """
    run = RunDir(run_dir)
    if not run.config.exists():
        return None, [NO_RUN_DIRECTORY if not run_dir.exists() else f"{CONFIG} (training never started)"]
    if not run.split.exists():
        return None, [run.split.name]
    config = _read_json(run.config)
    levels = _read_split(run)
    if not run.is_done():
        return None, [
            f"the {run.done_marker.name} marker (training did not finish; its results are not used)"
        ]
    missing: list[str] = []
    returns: dict[str, dict[str, float]] = {}
    for level_set in FINAL_LEVEL_SETS:
        if not levels[level_set]:
            continue
        got, why = _read_levels(run, run.final_evaluation(level_set).levels_csv, levels[level_set])
        if got is None:
            missing.append(why)
        else:
            returns[level_set] = got
    total_steps = config.get("total_steps")
    curve: dict[int, dict[str, float]] = {}
    for step, point in run.curve_evaluations():
        got, why = _read_levels(run, point.levels_csv, levels[CURVE_LEVEL_SET])
        if got is None:
            missing.append(f"{why} (learning-curve point)")
        else:
            curve[step] = got
    if CURVE_LEVEL_SET in returns and curve and isinstance(total_steps, int):
        curve[total_steps] = dict(returns[CURVE_LEVEL_SET])
    if not returns:
        return None, missing
    games = sorted({g for pairs in levels.values() for g, _ in pairs})
    result = RunResult(
        name=name,
        path=run_dir,
        split=split_stem(split),
        game="+".join(games),
        label=label,
        seed=seed,
        total_steps=total_steps if isinstance(total_steps, int) else None,
        returns=returns,
        curve=curve,
        updates=_updates(run),
    )
    return result, missing


def _updates(run: RunDir) -> int | None:
    if not run.metadata.exists():
        return None
    learning = _read_json(run.metadata).get("learning")
    updates = learning.get("updates") if isinstance(learning, Mapping) else None
    return updates if isinstance(updates, int) else None


def _ordered_labels(planned: list[str]) -> tuple[str, ...]:
    seen = dict.fromkeys([JOINT_LABEL, *planned]) if JOINT_LABEL in planned else dict.fromkeys(planned)
    return tuple(seen)


def load_sweep(root: str | Path, *, first_seeds: int | None = None) -> SweepResults:
    """Every run's results under ``root``: a sweep directory (with sweep.json) or a folder of runs.

    Without sweep.json every sub-folder holding a config.json is a run, labelled by its config's
    ``curriculum``. ``first_seeds`` keeps only the runs of the first N seeds: in the plan's order
    (the sweep starts its runs seed by seed, so these are the seeds every cell finishes first), or
    ascending in a plain folder, where runs without a seed are then left out too. It lets a figure
    drawn mid-sweep compare the same agents per cell.
    """
    root = Path(root)
    if not root.is_dir():
        raise NotASweepError(f"{root} is not a directory; give a sweep directory (one with sweep.json)")
    if (root / "sweep.json").exists():
        return _load_planned(root, first_seeds)
    if RunDir(root).config.exists():
        raise NotASweepError(
            f"{root} is a single run directory, not a sweep; give the sweep directory (with sweep.json) "
            "or a folder of run directories (figure6 draws one run's curriculum)"
        )
    return _load_plain(root, first_seeds)


def _load_planned(root: Path, first_seeds: int | None) -> SweepResults:
    plan = _read_json(root / "sweep.json")
    planned = plan.get("runs") if isinstance(plan, dict) else None
    if not isinstance(planned, list):
        raise NotASweepError(f"{root / 'sweep.json'} has no list of runs; it is not a sonic-rgc sweep plan")
    status = _read_json(root / "status.json") if (root / "status.json").exists() else {}
    seeds = [entry.get("seed") if isinstance(entry, dict) else None for entry in planned]
    chosen = _first_seeds(seeds, first_seeds, root)
    runs: list[RunResult] = []
    missing: list[MissingRun] = []
    finished_left_out = 0
    for entry in planned:
        try:
            name, split, label = str(entry["name"]), str(entry["split"]), str(entry["label"])
        except (KeyError, TypeError):
            raise NotASweepError(
                f"{root / 'sweep.json'}: run entry {entry!r} lacks name, split or label; "
                "re-create the sweep plan with the sweep command"
            ) from None
        seed = entry.get("seed")
        if chosen is not None and seed not in chosen[0]:
            finished_left_out += RunDir(root / "runs" / name).is_done()
            continue
        result, lacking = read_run(root / "runs" / name, name=name, split=split, label=label, seed=seed)
        if result is not None:
            runs.append(result)
        if lacking:
            state = _status_entry(status, name)
            missing.append(
                MissingRun(
                    name=name,
                    split=split_stem(split),
                    label=label,
                    seed=seed,
                    missing=tuple(lacking),
                    state=state.get("state"),
                    error=state.get("error"),
                )
            )
    labels = _ordered_labels([str(e["label"]) for e in planned])
    selection = SeedSelection(*chosen, finished_left_out) if chosen else None
    return SweepResults(root, tuple(runs), tuple(missing), labels, from_sweep=True, seed_selection=selection)


def _load_plain(root: Path, first_seeds: int | None) -> SweepResults:
    run_dirs = sorted(p for p in root.iterdir() if p.is_dir() and RunDir(p).config.exists())
    if not run_dirs:
        raise NotASweepError(
            f"{root} holds no sweep.json and no run directories (sub-folders with config.json); "
            "give the sweep directory the sweep command wrote"
        )
    configs = {run_dir: _read_json(RunDir(run_dir).config) for run_dir in run_dirs}
    seeds = sorted({seed for config in configs.values() if isinstance(seed := config.get("seed"), int)})
    chosen = _first_seeds(seeds, first_seeds, root)
    runs: list[RunResult] = []
    missing: list[MissingRun] = []
    labels: list[str] = []
    finished_left_out = 0
    for run_dir, config in configs.items():
        label, split = str(config.get("curriculum", "?")), str(config.get("split", "?"))
        seed = config.get("seed")
        if chosen is not None and seed not in chosen[0]:
            finished_left_out += RunDir(run_dir).is_done()
            continue
        labels.append(label)
        result, lacking = read_run(run_dir, name=run_dir.name, split=split, label=label, seed=seed)
        if result is not None:
            runs.append(result)
        if lacking:
            missing.append(MissingRun(run_dir.name, split_stem(split), label, seed, tuple(lacking)))
    selection = SeedSelection(*chosen, finished_left_out) if chosen else None
    labels_in_order = _ordered_labels(sorted(labels))
    return SweepResults(
        root, tuple(runs), tuple(missing), labels_in_order, from_sweep=False, seed_selection=selection
    )
