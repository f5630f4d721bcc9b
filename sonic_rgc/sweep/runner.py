"""One run of a sweep, the same under every launcher: train (fresh or resumed), then evaluate.

Everything happens in real subprocesses of ``sys.executable -m sonic_rgc.cli.train`` /
``sonic_rgc.cli.evaluate``; their output goes to ``runs/<name>/sweep.log``. Whatever is already on
disk is not redone, so calling this again after a crash picks up where the run stopped.
"""

from __future__ import annotations

import collections
import os
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import sonic_rgc
from sonic_rgc.rundir import RunDir
from sonic_rgc.sweep.spec import RunSpec, SweepPlan
from sonic_rgc.sweep.status import DiskState, EvalJob, disk_state, eval_jobs

TAIL_LINES = 20
"""Lines of a failed run's log kept in status.json."""


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs (picklable, so a Ray worker can execute it)."""

    sweep_dir: Path
    plan: SweepPlan
    run: RunSpec
    torch_threads: int | None = None
    """--torch-threads for the trainer (and OMP_NUM_THREADS for evaluation); None: their defaults."""
    restart_interrupted: bool = False
    """Train an interrupted run afresh (--force) instead of resuming it (see SweepConfig)."""


@dataclass(frozen=True)
class RunResult:
    """How a run ended: done or failed, with the seconds spent and, if it failed, why."""

    name: str
    state: str
    seconds: float
    skipped: bool = False
    error: str | None = None


def package_root() -> Path:
    """The folder holding the imported ``sonic_rgc`` package (the repository root when not installed)."""
    return Path(sonic_rgc.__file__).resolve().parents[1]


def subprocess_env(torch_threads: int | None) -> dict[str, str]:
    """This process's environment, with the package importable and the thread count applied."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(package_root()), env.get("PYTHONPATH")]))
    env["PYTHONUNBUFFERED"] = "1"
    if torch_threads is not None:
        env.setdefault("OMP_NUM_THREADS", str(torch_threads))
    return env


class RunLog:
    """Appends to ``runs/<name>/sweep.log`` (never overwrites it: each attempt's commands and output
    follow the earlier ones), keeping the last lines for the error report.

    The trainer treats a folder holding only this log (and the lock) as empty, and ``--force`` keeps
    it, so the log can be open before the trainer creates the run.
    """

    def __init__(self, root: Path) -> None:
        self.root = root
        self.path = RunDir(root).sweep_log
        self.tail: collections.deque[str] = collections.deque(maxlen=TAIL_LINES)
        self.file: IO[str] | None = None

    def write(self, text: str) -> None:
        self.tail.extend(text.splitlines())
        if self.file is None:
            self.root.mkdir(parents=True, exist_ok=True)
            # line-buffered: a sweep killed mid-run keeps its log up to the last line
            self.file = open(self.path, "a", buffering=1, encoding="utf-8")  # noqa: SIM115
        self.file.write(text)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


def train_command(task: RunTask, state: DiskState) -> list[str]:
    """train.py arguments: --resume for an interrupted run (unless the task restarts those), else a
    fresh run (forced over a husk or a restarted run)."""
    root = task.run.root(task.sweep_dir)
    base = [sys.executable, "-m", "sonic_rgc.cli.train"]
    if state is DiskState.INTERRUPTED and not task.restart_interrupted:
        return [*base, "--resume", str(root)]
    plan, run = task.plan, task.run
    cmd = [*base, "--split", run.split, *run.spec().train_args(), "--seed", str(run.seed)]
    cmd += ["--total-steps", str(plan.total_steps), "--run-dir", str(root)]
    if state in (DiskState.EMPTY, DiskState.INTERRUPTED):
        cmd.append("--force")
    if plan.curve_points:
        cmd += ["--checkpoint-interval-steps", str(plan.checkpoint_interval_steps)]
        cmd += ["--keep-checkpoints", str(plan.curve_points)]
    if task.torch_threads is not None:
        cmd += ["--torch-threads", str(task.torch_threads)]
    return [*cmd, *plan.train_args]


def eval_command(task: RunTask, job: EvalJob) -> list[str]:
    """evaluate.py arguments for one evaluation job."""
    source = job.checkpoint if job.checkpoint is not None else task.run.root(task.sweep_dir)
    return [
        *(sys.executable, "-m", "sonic_rgc.cli.evaluate", str(source)),
        *("--levels", job.levels, "--episodes", str(task.plan.eval_episodes), "--out-dir", str(job.out_dir)),
        *task.plan.eval_args,
    ]


def _call(cmd: list[str], log: RunLog, cwd: Path, env: dict[str, str]) -> int:
    """Run ``cmd``, streaming its output into the log; its exit status."""
    log.write(f"[sweep] {time.strftime('%Y-%m-%d %H:%M:%S')} $ {shlex.join(cmd)}\n")
    with subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace", cwd=cwd, env=env
    ) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            log.write(line)
        status = proc.wait()
    log.write(f"[sweep] exit status {status}\n")
    return status


def execute_run(task: RunTask) -> RunResult:
    """Bring one run to done (train, then evaluate), skipping what is on disk; never raises for a
    failing subprocess: the result says what failed, with the end of its log."""
    started = time.monotonic()
    name, curve_points = task.run.name, task.plan.curve_points
    root = task.run.root(task.sweep_dir)
    state = disk_state(task.sweep_dir, task.run, curve_points)
    if state is DiskState.DONE:
        return RunResult(name, "done", 0.0, skipped=True)
    env = subprocess_env(task.torch_threads)
    log = RunLog(root)
    error = None
    try:
        if state is not DiskState.TRAINED and _call(train_command(task, state), log, task.sweep_dir, env):
            error = "training failed"
        for job in [] if error else eval_jobs(root, curve_points):
            if not job.is_done() and _call(eval_command(task, job), log, task.sweep_dir, env):
                error = f"evaluation {job.out_dir.name} failed"
                break
        if error is None and disk_state(task.sweep_dir, task.run, curve_points) is not DiskState.DONE:
            error = "the commands succeeded but the run's DONE marker or evaluation results are missing"
    except OSError as exc:
        error = f"could not run the commands: {exc}"
    finally:
        if error is not None:
            log.write(f"[sweep] {error}\n")
        log.close()
    seconds = time.monotonic() - started
    if error is None:
        return RunResult(name, "done", seconds)
    return RunResult(name, "failed", seconds, error="\n".join(log.tail))
