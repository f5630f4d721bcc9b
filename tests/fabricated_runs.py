"""Fabricated run and sweep directories with chosen results, and damaged ones, for tests of the readers.

They follow the layout the trainer, the evaluator and the sweep write (:mod:`sonic_rgc.rundir`: the
config, split, DONE marker, final and learning-curve evaluations and curriculum log of a run; and the
sweep's sweep.json), with the returns given by the caller, so aggregation can be checked against
known answers.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sonic_rgc.fsutil import atomic_open, atomic_write_json, atomic_write_text
from sonic_rgc.rundir import CURRICULUM_COLUMNS, CURVE_LEVEL_SET, EVAL_LEVEL_COLUMNS, RUNS, RunDir, run_name

GAME = "SonicTheHedgehog-Genesis-v0"
"""The game of fabricated levels."""


def write_levels_csv(path: Path, level_set: str, returns: Mapping[str, float], game: str = GAME) -> None:
    """An evaluation's levels.csv: one row per state with the given mean return."""
    with atomic_open(path, "w") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(EVAL_LEVEL_COLUMNS)
        for state, value in returns.items():
            writer.writerow([f"{game}/{state}", level_set, 2, value, 0.0, value, value, 0.0, 4500])


def write_run(
    run_dir: Path,
    *,
    curriculum: str = "joint",
    seed: int = 0,
    split: str = "toy-split",
    total_steps: int = 1_000,
    train: Mapping[str, float] | None = None,
    test: Mapping[str, float] | None = None,
    train_levels: Sequence[str] = ("A.Act1", "A.Act2"),
    test_levels: Sequence[str] = ("B.Act1",),
    curve: Mapping[int, Mapping[str, float]] | None = None,
    curriculum_rows: Sequence[tuple[int, str, float]] = (),
    done: bool = True,
    game: str = GAME,
    updates: int | None = None,
) -> Path:
    """A finished run directory; ``train`` / ``test`` map states to mean returns (None: not evaluated);
    ``updates`` is recorded in ``metadata.json`` as the trainer does (None: no metadata)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    run = RunDir(run_dir)
    atomic_write_json(
        run.config,
        {
            "split": split,
            "curriculum": curriculum,
            "curriculum_options": {},
            "seed": seed,
            "backend": "synthetic",
            "total_steps": total_steps,
        },
    )
    rows = [f"{game},{s},train" for s in train_levels] + [f"{game},{s},test" for s in test_levels]
    atomic_write_text(run.split, "game,state,set\n" + "\n".join(rows) + "\n")
    if updates is not None:
        metadata = {"backend": "synthetic", "learning": {"updates": updates}}
        atomic_write_json(run.metadata, metadata)
    if done:
        atomic_write_text(run.done_marker, "")
    for level_set, returns in (("train", train), ("test", test)):
        if returns is not None:
            write_levels_csv(run.final_evaluation(level_set).levels_csv, level_set, returns, game)
    for step, returns in (curve or {}).items():
        checkpoint = run.periodic_checkpoint(step).stem
        levels_csv = run.evaluation(checkpoint, CURVE_LEVEL_SET).levels_csv
        write_levels_csv(levels_csv, CURVE_LEVEL_SET, returns, game)
    if curriculum_rows:
        with atomic_open(run.curriculum, "w") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(CURRICULUM_COLUMNS)
            for step, state, p in curriculum_rows:
                writer.writerow((step, "level", state, p))
    return run_dir


def write_sweep(
    root: Path,
    planned: Sequence[tuple[str, str, int]],
    *,
    total_steps: int = 1_000,
    status: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """sweep.json planning the (split, label, seed) runs, and optionally status.json; returns the entries.

    The run directories themselves are written with :func:`write_run` under ``root/runs/<name>``.
    """
    entries = [
        {
            "name": run_name(split, label, seed),
            "split": split,
            "curriculum": label.split("-")[0],
            "options": {},
            "label": label,
            "seed": seed,
        }
        for split, label, seed in planned
    ]
    atomic_write_json(
        root / "sweep.json",
        {
            "splits": sorted({e["split"] for e in entries}),
            "curricula": list(dict.fromkeys(e["label"] for e in entries)),
            "seeds": sorted({e["seed"] for e in entries}),
            "total_steps": total_steps,
            "train_args": [],
            "eval_episodes": 2,
            "eval_args": [],
            "curve_points": 0,
            "runs": entries,
        },
    )
    if status is not None:
        atomic_write_json(root / "status.json", {"runs": dict(status)})
    return entries


Scores = tuple[Mapping[str, float], Mapping[str, float]]
"""A run's (train, test) per-level mean returns."""


def write_scored_sweep(
    root: Path, planned: Sequence[tuple[str, str, int]], scores: Callable[[str, str, int], Scores]
) -> Path:
    """A sweep of finished runs: sweep.json planning ``planned`` and each run, whose (train, test)
    returns are ``scores(split, label, seed)`` (the curriculum is the label's first word)."""
    write_sweep(root, planned)
    for split, label, seed in planned:
        train, test = scores(split, label, seed)
        write_run(
            root / RUNS / run_name(split, label, seed),
            curriculum=label.split("-")[0], seed=seed, split=split, train=train, test=test,
        )  # fmt: skip
    return root


def finished_sweep(root: Path, seeds: int = 2) -> list[Path]:
    """A sweep of finished Joint runs with learning-curve points and metadata; their directories."""
    write_sweep(root, [("toy-split", "joint", seed) for seed in range(seeds)])
    return [
        write_run(
            root / RUNS / run_name("toy-split", "joint", seed),
            seed=seed,
            updates=100,
            train={"A.Act1": 1, "A.Act2": 2},
            test={"B.Act1": 3},
            curve={500: {"B.Act1": 2}},
        )
        for seed in range(seeds)
    ]


def replace_line(path: Path, number: int, line: str) -> None:
    """Put ``line`` in place of line ``number`` (1-based) of a text file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    lines[number - 1] = line
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def cut(size: int) -> Callable[[Path], object]:
    """Cut a file's last ``size`` bytes off, as a full disk or a killed copy leaves it."""
    return lambda path: path.write_bytes(path.read_bytes()[:-size])


def drop_last_line(path: Path) -> None:
    """Drop a text file's last line, as a copy cut short at a row boundary leaves it."""
    path.write_text("".join(path.read_text(encoding="utf-8").splitlines(True)[:-1]), encoding="utf-8")


@dataclass(frozen=True)
class Damage:
    """A way a file of a run of :func:`finished_sweep` gets damaged, and what the readers then say."""

    file: Callable[[RunDir], Path]
    """Which file of the run."""
    spoil: Callable[[Path], object]
    """What is done to it."""
    says: str
    """What the one line naming the file says is wrong."""


def _split(run: RunDir) -> Path:
    return run.split


def _config(run: RunDir) -> Path:
    return run.config


def _test_levels(run: RunDir) -> Path:
    return run.final_evaluation("test").levels_csv


def _curve_levels(run: RunDir) -> Path:
    return run.evaluation(run.periodic_checkpoint(500).stem, CURVE_LEVEL_SET).levels_csv


def _write(data: bytes | str) -> Callable[[Path], object]:
    return lambda path: path.write_bytes(data) if isinstance(data, bytes) else path.write_text(data)


def _score(text: str) -> Callable[[Path], object]:
    """Put ``text`` in place of B.Act1's mean return (3) in a levels.csv of :func:`finished_sweep`."""
    return lambda path: path.write_text(path.read_text().replace(",3,0.0,3,3,", f",{text},0.0,3,3,"))


_A2, _B1 = "SonicTheHedgehog-Genesis,A.Act2", "SonicTheHedgehog-Genesis-v0/B.Act1"
DAMAGED_RUN_FILES: dict[str, Damage] = {
    "split cut mid-row": Damage(_split, cut(9), "is cut short"),
    "split cut at a row": Damage(_split, drop_last_line, f"lacks level(s) {_B1} that the run's evaluations"),
    "split with a short row": Damage(_split, lambda p: replace_line(p, 3, _A2), ", line 3 has 2 fields"),
    "split with an unknown set": Damage(_split, lambda p: replace_line(p, 3, f"{_A2},tr"), ": set must"),
    "split of binary bytes": Damage(_split, _write(bytes(range(128, 256))), "is not text"),
    "levels.csv cut mid-row": Damage(_test_levels, cut(5), "is cut short"),
    "levels.csv with a short row": Damage(_test_levels, lambda p: replace_line(p, 2, f"{_B1},x"), "2 fields"),
    "levels.csv of binary bytes": Damage(_test_levels, _write(b"\x00\x01\xff" * 50), "is not text"),
    "levels.csv with NUL bytes": Damage(_test_levels, lambda p: _write(p.read_bytes() + b"\x00\n")(p), "NUL"),
    "a NaN mean_return": Damage(_test_levels, _score("nan"), ", line 2: mean_return is 'nan', not a finite"),
    "an infinite mean_return": Damage(_test_levels, _score("-inf"), "mean_return is '-inf', not a finite"),
    "a learning-curve point cut mid-row": Damage(_curve_levels, cut(3), "is cut short"),
    "config.json holding a list": Damage(_config, _write("[1, 2]\n"), "holds a JSON list"),
    "config.json cut short": Damage(_config, cut(20), "is not valid JSON"),
    "config.json of binary bytes": Damage(_config, _write(b"\x80\xff"), "is not valid JSON"),
    "metadata.json holding a list": Damage(lambda run: run.metadata, _write("[]\n"), "holds a JSON list"),
}
"""Damaged files of a run that the readers must name, one line each (issue 33: each gave a traceback
or a silently smaller table)."""
