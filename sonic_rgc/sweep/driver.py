"""A sweep end to end: plan, check it against the sweep directory, launch the runs, report.

Running the same command again continues the sweep: done runs are skipped, interrupted runs are
resumed by the trainer, failed runs are tried again. With a results store (``--store``), finished
runs are exported to it and runs it holds complete are restored from it first. A sweep told to stop
(a :class:`~sonic_rgc.sweep.runner.Stop`, requested by SIGINT or SIGTERM) starts no more runs and
stops the running ones, which end ``interrupted`` and resume next time.
"""

from __future__ import annotations

import functools
import sys
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from sonic_rgc.errors import SonicRgcError
from sonic_rgc.fsutil import DirLock, ensure_dir
from sonic_rgc.rundir import RUNS, RunDir
from sonic_rgc.sweep.runner import RunResult, RunTask, Stop, execute_run, train_command
from sonic_rgc.sweep.spec import SweepConfig, SweepPlan, build_plan, read_plan, reconcile, write_plan
from sonic_rgc.sweep.status import DiskState, StatusFile, disk_state
from sonic_rgc.sweep.store import ResultsStore


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep invocation did."""

    sweep_dir: Path
    plan: SweepPlan
    results: list[RunResult]

    @property
    def failed(self) -> list[str]:
        return [result.name for result in self.results if result.state == "failed"]

    @property
    def interrupted(self) -> list[str]:
        return [result.name for result in self.results if result.state == "interrupted"]


def torch_threads(config: SweepConfig, plan: SweepPlan) -> int | None:
    """The learner's thread count: cpus_per_run, else 1 when runs share the machine (the trainer's
    default, half the cores per run, oversubscribes), else the trainer's default; train_args win."""
    if any(arg.split("=", 1)[0] == "--torch-threads" for arg in plan.train_args):
        return None
    if config.cpus_per_run is not None:
        return config.cpus_per_run
    return 1 if config.launcher == "ray" or config.max_parallel > 1 else None


def make_tasks(config: SweepConfig, sweep_dir: Path, plan: SweepPlan) -> list[RunTask]:
    """The plan's runs as tasks, in launch order."""
    threads = torch_threads(config, plan)
    return [RunTask(sweep_dir, plan, run, threads, config.restart_interrupted) for run in plan.launch_order()]


def describe(plan: SweepPlan, tasks: list[RunTask], store: ResultsStore | None = None) -> str:
    """The plan as text: each run's state on disk and the command it would start with (or, for a run
    the results store holds complete, that it would be restored from there)."""
    lines = [f"{len(plan.runs)} runs, {plan.total_steps} training steps each:"]
    for task in tasks:
        state = disk_state(task.sweep_dir, task.run, plan.curve_points)
        if state is not DiskState.DONE and store is not None and store.holds(task.run):
            action = f"in the store, restored from {store.root}"
        elif state is DiskState.DONE:
            action = "done, skipped"
        elif state is DiskState.TRAINED:
            action = "trained; evaluations to do"
        else:
            action = " ".join(train_command(task, state)[1:])
        lines.append(f"  {task.run.name:<40} {state.value:<12} {action}")
    return "\n".join(lines)


def run_sweep(config: SweepConfig, stop: Stop | None = None) -> SweepOutcome:
    """Execute (or with dry_run describe) the sweep ``config`` describes, until done or ``stop``.

    One process at a time drives a sweep directory: the driver holds its lock (an flock, released on
    any exit) from before it reads ``sweep.json`` until the last run is reported, so a second
    invocation stops at once, naming this one's PID, instead of resuming runs this one is training.
    """
    sweep_dir = Path(config.out_dir).resolve()
    if config.dry_run:
        plan = reconcile(read_plan(sweep_dir), build_plan(config), sweep_dir)
        tasks = make_tasks(config, sweep_dir, plan)
        print(describe(plan, tasks, ResultsStore(config.store) if config.store is not None else None))
        return SweepOutcome(sweep_dir, plan, [])
    plan = build_plan(config)  # a bad command creates nothing
    store = ResultsStore(config.store) if config.store is not None else None
    if store is not None:
        store.merged_plan(plan)  # nor does a store of another sweep (or of other runs by these names)
    ensure_dir(sweep_dir, "sweep directory")
    # the store has one writer too: its own lock, held as long as the sweep's
    with DirLock(sweep_dir, "sweep directory"), store.lock() if store is not None else nullcontext():
        plan = reconcile(read_plan(sweep_dir), plan, sweep_dir)
        return _run_locked(config, sweep_dir, plan, store, Stop() if stop is None else stop)


def _run_locked(
    config: SweepConfig, sweep_dir: Path, plan: SweepPlan, store: ResultsStore | None, stop: Stop
) -> SweepOutcome:
    tasks = make_tasks(config, sweep_dir, plan)
    ensure_dir(sweep_dir / RUNS, "sweep directory")
    write_plan(sweep_dir, plan)
    if store is not None:
        for line in store.prepare(sweep_dir, plan):  # saves the plan, restores what it holds
            tqdm.write(f"[sweep] {line}", file=sys.stdout)
    specs = {run.name: run for run in plan.runs}
    status = StatusFile(sweep_dir, plan)
    status.write()
    results: list[RunResult] = []
    logs = {run.name: RunDir(run.root(sweep_dir)).sweep_log for run in plan.runs}
    bar = tqdm(total=len(tasks), desc="sweep", unit="run", file=sys.stderr, disable=not sys.stderr.isatty())

    def on_start(task: RunTask) -> None:
        status.start(task.run.name)

    def on_result(result: RunResult) -> None:
        results.append(result)
        if store is not None and result.state == "done":
            store.export(sweep_dir, specs[result.name], plan)
        if not result.skipped:  # a skipped run keeps its entry (and the seconds it took back then)
            status.finish(result.name, result.state, result.seconds, result.error)
        what = "done (already)" if result.skipped else result.state
        tqdm.write(f"[sweep] {result.name}: {what}, {result.seconds / 60:.1f} min", file=sys.stdout)
        if result.state != "done":
            tqdm.write(f"[sweep]   see {logs[result.name]}", file=sys.stdout)
        bar.update()

    try:
        if config.launcher == "ray":
            from sonic_rgc.sweep.ray_launcher import launch_ray

            launch_ray(
                tasks,
                address=config.ray_address,
                max_parallel=config.max_parallel,
                cpus_per_run=config.cpus_per_run or 1,
                gpus_per_run=config.gpus_per_run,
                on_result=on_result,
                on_start=on_start,
                stop=stop,
            )
        else:
            from sonic_rgc.sweep.local import launch_local

            execute = functools.partial(execute_run, stop=stop)
            launch_local(tasks, config.max_parallel, on_result, execute, on_start=on_start, stop=stop)
    finally:
        bar.close()
    return SweepOutcome(sweep_dir, plan, results)


def check_outcome(outcome: SweepOutcome) -> None:
    """Raise a SonicRgcError listing the failed runs (the CLI then exits non-zero)."""
    if outcome.failed:
        raise SonicRgcError(
            f"{len(outcome.failed)} of {len(outcome.plan.runs)} runs failed: {', '.join(outcome.failed)}; "
            f"their errors are in {outcome.sweep_dir / 'status.json'} and runs/<name>/sweep.log; "
            "run the same command again to retry them"
        )
