"""Read a sweep directory (or a folder of run directories) into one record per run.

Only what the evaluation wrote is read (``eval/final-<set>/levels.csv`` and the learning-curve points
``eval/step_<N>-test/levels.csv``), checked against the run's ``split.csv``: a run whose results are
absent or cover only some of its levels is *reported* as missing (with what is missing), never
silently dropped, so a half-finished sweep cannot pass for a finished one. A file that is there but
damaged (cut short, not text, a JSON of the wrong kind, a score that is not a finite number) stops the
read instead, with one line per damaged file of every run (:class:`DamagedFilesError`): guessing what
such a file meant would draw a figure from runs other than the ones on disk.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

from sonic_rgc.errors import LevelError
from sonic_rgc.fsutil import os_reason
from sonic_rgc.levels import SPLIT_COLUMNS, bare_game, read_split_rows
from sonic_rgc.results.errors import DamagedFilesError, NotASweepError, ResultsError, damaged
from sonic_rgc.rundir import CONFIG, CURVE_LEVEL_SET, FINAL_LEVEL_SETS, RUNS, RunDir

_T = TypeVar("_T")
_R = TypeVar("_R")

JOINT_LABEL = "joint"
"""The label every other curriculum is normalised by (Joint = 1.0)."""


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
    return bare_game(game), state


def level_state(level: str) -> str:
    """The state of a ``GAME[-v0]/STATE`` level name (``GreenHillZone.Act2``)."""
    return _level_key(level)[1]


class Damages:
    """The damaged files met while reading many of them, so that one error names them all."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def attempt(self, read: Callable[..., _R], *args: Any) -> _R | None:
        """``read(*args)``, or None when it met damaged files (they are noted)."""
        try:
            return read(*args)
        except DamagedFilesError as exc:
            self.problems.extend(exc.problems)
            return None

    def check(self) -> None:
        """Raise the DamagedFilesError of every damaged file noted, if any was."""
        if self.problems:
            raise DamagedFilesError(self.problems)


def read_each(items: Iterable[_T], read: Callable[[_T], _R]) -> list[_R]:
    """``read(item)`` of every item in order; if some meet damaged files, one error naming all of them."""
    damages = Damages()
    outcomes = [damages.attempt(read, item) for item in items]
    damages.check()
    return outcomes  # type: ignore[return-value]  # no None left: every read succeeded


def read_text(path: Path, kind: str = "text") -> str:
    """The whole text of a file the harness wrote; a DamagedFilesError if it cannot be read or is not
    text (binary bytes, NUL bytes), saying it is not ``kind``."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise damaged(path, f"cannot be read ({os_reason(exc)})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        where = f"byte {exc.start} is not UTF-8"
        raise damaged(path, f"is not {kind} ({where}); restore or re-create it") from None
    if "\x00" in text:
        raise damaged(path, f"is not {kind} (it holds NUL bytes); restore or re-create it")
    return text


def read_json(path: Path) -> Any:
    """The JSON a file holds; a DamagedFilesError if it is not text or not valid JSON."""
    try:
        return json.loads(read_text(path, "valid JSON"))
    except json.JSONDecodeError as exc:
        raise damaged(path, f"is not valid JSON ({exc}); restore or re-create it") from None


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object a file holds (config.json, metadata.json); a DamagedFilesError for anything
    else: a JSON list is as unreadable as a cut-off file, since no field can be looked up in it."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise damaged(
            path, f"holds a JSON {type(data).__name__}, not an object; it is not the file the harness wrote"
        )
    return data


class Row(dict[str, str]):
    """One CSV row by column, and the line of the file it was read from (which the messages name)."""

    def __init__(self, values: Iterable[tuple[str, str]], line: int) -> None:
        super().__init__(values)
        self.line = line


def read_rows(path: Path, required: tuple[str, ...]) -> list[Row]:
    """The rows of a CSV file the harness wrote.

    A DamagedFilesError if it cannot be read, is not text, lacks a ``required`` column, has a row
    with more or fewer fields than its header, or does not end with a newline (the harness ends
    every line with one, so a file without it was cut short mid-row).
    """
    return _read_rows(
        path, required, "a file written by sonic-rgc (re-run the evaluation or training that writes it)"
    )


_OLDER_EPISODE_NAMES = {"kind": "stage"}
"""Column names of episodes.csv before 2026-12-23 (``LEGACY_EPISODE_COLUMNS``) -> today's."""


def read_episode_rows(path: Path, required: tuple[str, ...] = ("step", "stage", "return")) -> list[Row]:
    """A run's episodes.csv in today's columns (``EPISODE_COLUMNS``), whichever header wrote it: a run
    from before 2026-12-23 (``LEGACY_EPISODE_COLUMNS``, as the committed stores hold it) names the
    stage ``kind`` and has no round kind, read as ``""``. Damage as :func:`read_rows` says it."""
    return _read_rows(
        path,
        required,
        "a run's episodes.csv (re-run the training that writes it)",
        older_names=_OLDER_EPISODE_NAMES,
        defaults={"round_kind": ""},
    )


def _read_rows(
    path: Path,
    required: tuple[str, ...],
    what: str,
    *,
    older_names: Mapping[str, str] | None = None,
    defaults: Mapping[str, str] | None = None,
) -> list[Row]:
    """:func:`read_rows` for a file that is ``what`` (the message when a required column is absent).
    ``older_names``: a column an earlier version wrote under another name is read under today's,
    where today's is absent; ``defaults``: the value of a column the header lacks."""
    text = read_text(path)
    if text and not text.endswith("\n"):
        raise damaged(path, "is cut short: its last line has no end; restore or re-create it")
    try:
        lines = csv.reader(io.StringIO(text))
        header = next(lines, [])
        renames = {old: new for old, new in (older_names or {}).items() if new not in header}
        names = [renames.get(c, c) for c in header]
        absent = [c for c in required if c not in names]
        if absent:
            raise damaged(path, f"lacks the column(s) {', '.join(absent)}; it is not {what}")
        missing = {c: v for c, v in (defaults or {}).items() if c not in names}
        rows = []
        for cells in lines:
            if not cells:
                continue  # a blank line, as csv.DictReader skips them
            if len(cells) != len(header):
                raise damaged(
                    path,
                    f", line {lines.line_num} has {len(cells)} fields, not the header's {len(header)} "
                    "(a row cut short or run together); restore or re-create it",
                )
            rows.append(Row([*zip(names, cells, strict=True), *missing.items()], lines.line_num))
    except csv.Error as exc:
        raise damaged(path, f"is not a readable CSV file ({exc}); restore or re-create it") from None
    return rows


def number(path: Path, row: Row, column: str) -> float:
    """A row's cell as a finite float; a DamagedFilesError naming the line otherwise (NaN and infinity
    included: no score the harness writes is either, and one would poison every mean it enters)."""
    text = row[column]
    try:
        value = float(text)
    except ValueError:
        raise damaged(path, f", line {row.line}: {column} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise damaged(path, f", line {row.line}: {column} is {text!r}, not a finite number")
    return value


def count(path: Path, row: Row, column: str) -> int:
    """A row's cell as a non-negative integer; a DamagedFilesError naming the line otherwise."""
    text = row[column]
    if not (text.isascii() and text.isdigit()):
        raise damaged(path, f", line {row.line}: {column} {text!r} is not a whole number >= 0")
    return int(text)


def _read_split(run_dir: RunDir) -> dict[str, list[tuple[str, str]]]:
    """The run's levels per set, as (game without version, state) keys, in the split's order.

    The trainer wrote the file from a validated split, so anything else it holds (a set that is not
    train or test, an empty name, no training level) means the file was damaged since.
    """
    path = run_dir.split
    levels: dict[str, list[tuple[str, str]]] = {s: [] for s in FINAL_LEVEL_SETS}
    read_rows(path, SPLIT_COLUMNS)  # whole and readable (cut short, binary: named as every file is)
    try:
        rows = read_split_rows(path)
    except LevelError as exc:
        where = str(exc).removeprefix(f"{path}:")
        raise damaged(path, f", line {where}; restore it from the split file the run trained on") from None
    for row in rows:
        levels[row.set].append((bare_game(row.game), row.state))
    if not levels[FINAL_LEVEL_SETS[0]]:
        raise damaged(path, "lists no training level (cut short?); restore it from the run's split file")
    return levels


def _read_levels(path: Path) -> dict[str, float]:
    """Per-level mean returns of one ``levels.csv``, every level it holds."""
    rows = read_rows(path, ("level", "mean_return"))
    return {row["level"]: number(path, row, "mean_return") for row in rows}


def training_windows(run: RunResult, windows: int, *, kept_only: bool = True) -> list[float | None]:
    """Mean return of the training episodes ending in each of ``windows`` equal parts of the budget.

    ``kept_only``: only the episodes that entered the replay (EPOpt's adversarial batches keep their
    worst few), i.e. what the agent learned from; False: every training episode it played, a measure
    of the policy on the tasks its curriculum drew. Joint keeps every episode, so both agree there.
    """
    if run.total_steps is None:
        raise ResultsError(f"{run.name}: config.json has no total_steps")
    sums, counts = [0.0] * windows, [0] * windows
    path = RunDir(run.path).episodes
    for row in read_episode_rows(path):
        if row["stage"] != "train" or (kept_only and row.get("kept", "1") != "1"):
            continue
        k = min(windows - 1, max(0, (count(path, row, "step") - 1) * windows // run.total_steps))
        sums[k] += number(path, row, "return")
        counts[k] += 1
    return [s / c if c else None for s, c in zip(sums, counts, strict=True)]


def read_level_returns(levels_csv: Path) -> dict[str, dict[str, float]]:
    """An evaluation's per-level mean returns by level set: ``{set: {level: mean_return}}`` (e.g. random
    play's, ``evaluate.py --policy random --levels all``)."""
    returns: dict[str, dict[str, float]] = {}
    for row in read_rows(levels_csv, ("level", "set", "mean_return")):
        returns.setdefault(row["set"], {})[row["level"]] = number(levels_csv, row, "mean_return")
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
    marker) or neither set has its final evaluation. Damaged files raise a DamagedFilesError naming
    each of them (all the evaluations are read before it is raised).
    """
    run = RunDir(run_dir)
    if not run.config.exists():
        return None, [NO_RUN_DIRECTORY if not run_dir.exists() else f"{CONFIG} (training never started)"]
    if not run.split.exists():
        return None, [run.split.name]
    damages = Damages()
    config = damages.attempt(read_json_object, run.config)
    levels = damages.attempt(_read_split, run)
    updates = damages.attempt(_updates, run)
    damages.check()
    assert config is not None and levels is not None  # read, or check() raised
    if not run.is_done():
        return None, [
            f"the {run.done_marker.name} marker (training did not finish; its results are not used)"
        ]
    missing: list[str] = []
    returns: dict[str, dict[str, float]] = {}
    curve: dict[int, dict[str, float]] = {}
    played: dict[str, set[str]] = {level_set: set() for level_set in FINAL_LEVEL_SETS}
    evaluations: list[tuple[str, int | None, Path]] = [
        (level_set, None, run.final_evaluation(level_set).levels_csv) for level_set in FINAL_LEVEL_SETS
    ]
    evaluations += [(CURVE_LEVEL_SET, step, point.levels_csv) for step, point in run.curve_evaluations()]
    for level_set, step, path in evaluations:
        expected, shown = levels[level_set], str(path.relative_to(run.root))
        point = "" if step is None else " (learning-curve point)"
        got = damages.attempt(_read_levels, path) if path.exists() else None
        if got is None:
            if expected and not path.exists():
                missing.append(shown + point)
            continue
        played[level_set].update(got)
        present = {_level_key(level) for level in got}
        lacking = [f"{g}/{s}" for g, s in expected if (g, s) not in present]
        if lacking:
            missing.append(f"{shown} lacks level(s) {', '.join(lacking)}{point}")
        elif expected:
            if step is None:
                returns[level_set] = got
            else:
                curve[step] = got
    # An evaluation plays exactly a set of the split, so a level one played that the split does not
    # list means split.csv lost rows since: a damaged file, not a score over fewer levels.
    listed = {level_set: set(keys) for level_set, keys in levels.items()}
    unlisted = sorted(
        level
        for level_set, names in played.items()
        for level in names
        if _level_key(level) not in listed[level_set]
    )
    if unlisted:
        damages.problems.append(
            f"{run.split} lacks level(s) {', '.join(unlisted)} that the run's evaluations played (cut "
            "short?); restore it from the split file the run trained on"
        )
    total_steps = config.get("total_steps")
    damages.check()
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
        updates=updates,
    )
    return result, missing


def _updates(run: RunDir) -> int | None:
    if not run.metadata.exists():
        return None
    learning = read_json_object(run.metadata).get("learning")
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
    plan = read_json(root / "sweep.json")
    planned = plan.get("runs") if isinstance(plan, dict) else None
    if not isinstance(planned, list):
        raise NotASweepError(f"{root / 'sweep.json'} has no list of runs; it is not a sonic-rgc sweep plan")
    status = read_json(root / "status.json") if (root / "status.json").exists() else {}
    seeds = [entry.get("seed") if isinstance(entry, dict) else None for entry in planned]
    chosen = _first_seeds(seeds, first_seeds, root)
    runs: list[RunResult] = []
    missing: list[MissingRun] = []
    damages = Damages()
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
            finished_left_out += RunDir(root / RUNS / name).is_done()
            continue
        outcome = damages.attempt(
            partial(read_run, name=name, split=split, label=label, seed=seed), root / RUNS / name
        )
        if outcome is None:
            continue
        result, lacking = outcome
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
    damages.check()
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
    damages = Damages()
    read = {run_dir: damages.attempt(read_json_object, RunDir(run_dir).config) for run_dir in run_dirs}
    configs = {run_dir: config for run_dir, config in read.items() if config is not None}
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
        outcome = damages.attempt(
            partial(read_run, name=run_dir.name, split=split, label=label, seed=seed), run_dir
        )
        if outcome is None:
            continue
        result, lacking = outcome
        if result is not None:
            runs.append(result)
        if lacking:
            missing.append(MissingRun(run_dir.name, split_stem(split), label, seed, tuple(lacking)))
    damages.check()
    selection = SeedSelection(*chosen, finished_left_out) if chosen else None
    labels_in_order = _ordered_labels(sorted(labels))
    return SweepResults(
        root, tuple(runs), tuple(missing), labels_in_order, from_sweep=False, seed_selection=selection
    )
