"""Where each run of a sweep stands, read from its files on disk, and the sweep's ``status.json``.

The disk is the source of truth (a killed sweep leaves no other record): a run is done when the
trainer wrote its DONE marker and every evaluation it needs has its results.
"""

from __future__ import annotations

import enum
import json
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sonic_rgc.fsutil import atomic_write_json
from sonic_rgc.rundir import CURVE_LEVEL_SET, EvalDir, RunDir
from sonic_rgc.sweep.spec import RunSpec, SweepPlan

STATUS_JSON = "status.json"


class DiskState(str, enum.Enum):
    """A run directory's progress."""

    NEW = "new"  # no run directory: train from scratch
    EMPTY = "empty"  # a folder without config.json (killed while starting): train from scratch, --force
    INTERRUPTED = "interrupted"  # config.json but no DONE: train --resume
    TRAINED = "trained"  # DONE, some evaluation results missing
    DONE = "done"  # DONE and every evaluation result present


@dataclass(frozen=True)
class EvalJob:
    """One evaluation of a run: a checkpoint (None = the run's final one) on a level set."""

    checkpoint: Path | None
    levels: str
    out_dir: Path

    def is_done(self) -> bool:
        return EvalDir(self.out_dir).is_done()


def eval_jobs(root: Path, curve_points: int) -> list[EvalJob]:
    """The evaluations a finished run needs: final on train and test (train only for a split without
    test levels), and the kept periodic checkpoints on test when learning curves are asked for (known
    only once training is done)."""
    run_dir = RunDir(root)
    level_sets = run_dir.final_level_sets()
    jobs = [EvalJob(None, levels, run_dir.final_evaluation(levels).root) for levels in level_sets]
    if curve_points:
        for checkpoint in run_dir.periodic_checkpoints():
            out_dir = run_dir.evaluation(checkpoint.stem, CURVE_LEVEL_SET).root
            jobs.append(EvalJob(checkpoint, CURVE_LEVEL_SET, out_dir))
    return jobs


def disk_state(sweep_dir: Path, run: RunSpec, curve_points: int) -> DiskState:
    """Where ``run`` stands according to its files."""
    root = run.root(sweep_dir)
    rundir = RunDir(root)
    if not root.exists():
        return DiskState.NEW
    if not rundir.config.exists():
        return DiskState.EMPTY
    if not rundir.is_done():
        return DiskState.INTERRUPTED
    if all(job.is_done() for job in eval_jobs(root, curve_points)):
        return DiskState.DONE
    return DiskState.TRAINED


STATES = ("done", "failed", "interrupted", "running", "pending")
"""A run's states in ``status.json``: ``running`` from when the launcher starts it to its end;
``interrupted`` when the sweep was stopped (SIGINT, SIGTERM) while it ran, so it resumes next time
(as does every run not done: a new invocation starts them all ``pending``)."""


def now() -> str:
    """A local timestamp with its offset, as ``status.json`` writes them."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


@dataclass
class RunStatus:
    """One entry of ``status.json``: its state (STATES), when this sweep started it, the seconds it
    took and the tail of its error."""

    state: str = "pending"
    seconds: float | None = None
    error: str | None = None
    started: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"state": self.state, "started": self.started, "seconds": self.seconds, "error": self.error}


class StatusFile:
    """The sweep's ``status.json``, kept by the one process that drives the sweep (its launcher's
    threads may update it at once, so updates are serialised)."""

    def __init__(self, sweep_dir: Path, plan: SweepPlan) -> None:
        self.path = Path(sweep_dir) / STATUS_JSON
        self._lock = threading.Lock()
        previous = self._read_previous()
        self.runs: dict[str, RunStatus] = {}
        for run in plan.runs:
            done = disk_state(sweep_dir, run, plan.curve_points) is DiskState.DONE
            before = previous.get(run.name, {})
            if done and before.get("state") == "done":
                self.runs[run.name] = RunStatus("done", before.get("seconds"), started=before.get("started"))
            else:
                self.runs[run.name] = RunStatus("done" if done else "pending")

    def _read_previous(self) -> dict[str, Any]:
        """The entries of an earlier invocation (to keep the seconds of runs done then)."""
        try:
            runs = json.loads(self.path.read_text(encoding="utf-8")).get("runs", {})
        except (OSError, ValueError, AttributeError):
            return {}
        return runs if isinstance(runs, dict) else {}

    def start(self, name: str) -> None:
        """Mark a run ``running`` as its launcher starts it (a run already done stays done: the
        launcher only checks its files and skips it)."""
        with self._lock:
            if self.runs[name].state != "done":
                self.runs[name] = RunStatus("running", started=now())
                self._write()

    def finish(self, name: str, state: str, seconds: float, error: str | None = None) -> None:
        """Record a run's end, keeping when it started."""
        with self._lock:
            self.runs[name] = RunStatus(state, round(seconds, 1), error, self.runs[name].started)
            self._write()

    def counts(self) -> dict[str, int]:
        states = [status.state for status in self.runs.values()]
        return {state: states.count(state) for state in STATES}

    def write(self) -> None:
        with self._lock:
            self._write()

    def _write(self) -> None:
        atomic_write_json(
            self.path,
            {
                "updated": now(),
                "counts": self.counts(),
                "runs": {name: status.to_dict() for name, status in self.runs.items()},
            },
        )
