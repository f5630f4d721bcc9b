"""A sweep's results store: the small files of its finished runs, kept where they outlive the machine.

A sweep directory holds checkpoints and TensorBoard logs that are too large to keep; its results are
a few small files per run. With ``--store`` (a folder inside the repository, committed as the sweep
goes), every run that finishes is exported there: the plan (``sweep.json``) and, per run,
``config.json``, ``split.csv``, ``metadata.json``, ``episodes.csv``, ``curriculum.csv``, every
evaluation's episodes and levels files, and the DONE marker, written last. Never checkpoints,
TensorBoard events or the replay. The store has a sweep directory's layout, so ``scripts/figure2.py
STORE`` reads it as it reads a sweep. On a fresh machine the same sweep command first restores the
runs the store holds complete into the sweep directory (they then count as done) and trains only
the rest.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from sonic_rgc.fsutil import atomic_write_with, ensure_dir
from sonic_rgc.rundir import EvalDir, RunDir
from sonic_rgc.sweep.spec import RunSpec, SweepPlan, merge_plans, read_plan, write_plan

RUNS = "runs"
"""The store's folder of runs, as in a sweep directory."""


def _eval_files(evaluation: EvalDir) -> list[Path]:
    return [evaluation.episodes_csv, evaluation.episodes_json, evaluation.levels_csv, evaluation.levels_json]


def small_files(run: RunDir) -> list[Path]:
    """The files of a finished run that the store keeps, those present, DONE last."""
    files = [run.config, run.split, run.metadata, run.episodes, run.curriculum]
    evaluations = [run.final_evaluation(s) for s in run.final_level_sets()]
    evaluations += [evaluation for _, evaluation in run.curve_evaluations()]
    for evaluation in evaluations:
        files += _eval_files(evaluation)
    return [path for path in [*files, run.done_marker] if path.is_file()]


def is_complete(run: RunDir) -> bool:
    """Whether ``run`` finished training and has its final evaluation on every level set."""
    return run.is_done() and all(run.final_evaluation(s).is_done() for s in run.final_level_sets())


def _copy(source: Path, target: Path) -> None:
    ensure_dir(target.parent, "results store")
    with open(source, "rb") as fh:
        data = fh.read()
    atomic_write_with(target, lambda out: out.write(data))


def _copy_run(source: RunDir, target: RunDir) -> int:
    files = small_files(source)
    for path in files:
        _copy(path, target.root / path.relative_to(source.root))
    return len(files)


class ResultsStore:
    """The store of one sweep (see the module docstring)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def run(self, spec: RunSpec) -> RunDir:
        """Where the store keeps ``spec``'s run."""
        return RunDir(self.root / RUNS / spec.name)

    def holds(self, spec: RunSpec) -> bool:
        """Whether the store holds ``spec``'s run complete (a sweep would restore it, not train it)."""
        return is_complete(self.run(spec))

    def merged_plan(self, plan: SweepPlan) -> SweepPlan:
        """The store's plan once ``plan`` is saved to it (see :func:`merge_plans`); a ConfigError
        when the store holds another sweep's runs."""
        return merge_plans(read_plan(self.root), plan, self.root)

    def save_plan(self, plan: SweepPlan) -> None:
        """Save ``plan`` into the store, merged with the runs it planned before (so the store can be
        read like a sweep, and a command that runs part of it hides none of its runs)."""
        write_plan(self.root, self.merged_plan(plan))

    def export(self, sweep_dir: Path, spec: RunSpec) -> bool:
        """Copy a finished run's small files into the store; False when the run is not finished."""
        run = RunDir(spec.root(sweep_dir))
        if not is_complete(run):
            return False
        _copy_run(run, self.run(spec))
        return True

    def restore(self, sweep_dir: Path, spec: RunSpec) -> bool:
        """Copy a run the store holds complete into the sweep directory, where none is finished;
        True when it did. A half-trained run directory there is replaced (its work is redone by
        nobody: the store's copy is the finished run)."""
        stored, local = self.run(spec), RunDir(spec.root(sweep_dir))
        if not self.holds(spec) or is_complete(local):
            return False
        if local.root.exists():
            shutil.rmtree(local.root)
        _copy_run(stored, local)
        return True
