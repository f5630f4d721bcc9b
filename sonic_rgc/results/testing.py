"""Fabricated run and sweep directories with chosen results, for tests of the results code.

They follow the layout the trainer, the evaluator and the sweep write (:mod:`sonic_rgc.rundir`: the
config, split, DONE marker, final and learning-curve evaluations and curriculum log of a run; and the
sweep's sweep.json), with the returns given by the caller, so aggregation can be checked against
known answers.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from sonic_rgc.fsutil import atomic_open, atomic_write_json, atomic_write_text
from sonic_rgc.rundir import CURRICULUM_COLUMNS, CURVE_LEVEL_SET, EVAL_LEVEL_COLUMNS, RunDir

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


def run_name(split: str, label: str, seed: int) -> str:
    """The sweep's run name: ``<split-stem>-<label>-s<seed>``."""
    return f"{split}-{label}-s{seed}"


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
            root / "runs" / run_name(split, label, seed),
            curriculum=label.split("-")[0], seed=seed, split=split, train=train, test=test,
        )  # fmt: skip
    return root
