"""The controls track's grid of agents: every (method, seed) of one task, trained, tested and stored.

Each agent is a real subprocess (``python -m sonic_rgc.cli.controls train``, one torch thread) in
its own work folder ``WORK/runs/<task>/<method>/seed<NN>/``, which holds its checkpoint while it
trains, so a killed sweep picks each agent up where its checkpoint left it. A finished agent's small
files (``ControlsRunDir.SMALL_FILES``: config, metadata, episode and curriculum records, test results;
never the checkpoint) are copied into the results store ``STORE/runs/<task>/<method>/seed<NN>/``, a
folder meant to be committed: on a fresh machine the same command finds them there and trains only the
agents still missing. Agents run seed by seed (seed 0 of every method, then seed 1, ...), so a sweep
stopped early leaves the methods with equal numbers of agents. When every agent is stored, the task's
figure is drawn into the store (:mod:`sonic_rgc.controls.figures`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from sonic_rgc.controls import settings
from sonic_rgc.controls.config import METHODS, ControlsConfig, Task
from sonic_rgc.controls.ddpg import DDPGConfig
from sonic_rgc.errors import (
    ConfigError,
    SonicRgcError,
    check_choice,
    check_non_negative_int,
    check_positive_int,
)
from sonic_rgc.fsutil import DirLock, atomic_write_text, ensure_dir
from sonic_rgc.rundir import ControlsRunDir
from sonic_rgc.sweep.local import launch_local
from sonic_rgc.sweep.runner import RunResult, subprocess_env
from sonic_rgc.sweep.spec import option_flags

CORE_METHODS: tuple[str, ...] = ("joint", "epopt", "rgc", "oracle")
"""The paper's methods for every task (PLR and TSCL are available but cost another half of the budget)."""


@dataclass(frozen=True)
class ControlsSweepConfig:
    """Train, test and store every agent of one task's figure, resumably (run it again to continue)."""

    task: Annotated[Task, tyro.conf.Suppress] = "pendulum"
    """The task, set by the command's name: pendulum (Figure 3), cartpole (Figure 4), ball (Figure 5)."""
    methods: tuple[str, ...] = CORE_METHODS
    """The methods to train: any of joint, epopt, rgc, plr, tscl, oracle."""
    agents: int = 15
    """Agents (seeds) per method: the paper's 15."""
    first_seed: int = 0
    """Seeds are first_seed, first_seed + 1, ..., first_seed + agents - 1."""
    train_steps: int | None = None
    """Training budget per agent in agent steps; None: ``settings.TRAIN_STEPS`` of the task."""
    store: Path = Path("docs/results/controls")
    """The results store (committed): finished agents' small files and the figures."""
    work_dir: Path = Path("runs/controls")
    """Where agents train (checkpoints, logs); not committed."""
    launcher: Literal["local", "ray"] = "local"
    """local: a pool of subprocesses; ray: Ray tasks (a local loopback-only cluster, or --ray-address)."""
    max_parallel: int = field(default_factory=lambda: os.cpu_count() or 1)
    """Agents training at once (each uses one core)."""
    ray_address: str | None = None
    """Address of a running Ray cluster; None starts a local one of max_parallel CPUs."""
    draw: bool = True
    """Draw the task's figure and tables into the store once every agent is stored."""

    def __post_init__(self) -> None:
        check_choice("task", self.task, settings.TASKS)
        if not self.methods:
            raise ConfigError("methods: give at least one of " + ", ".join(METHODS))
        for method in self.methods:
            check_choice("method", method, METHODS)
        check_positive_int("agents", self.agents)
        check_non_negative_int("first_seed", self.first_seed)
        check_positive_int("max_parallel", self.max_parallel)


@dataclass(frozen=True)
class AgentJob:
    """One agent of the grid: its config and where it trains and is stored (picklable, for Ray)."""

    config: ControlsConfig
    work: Path
    stored: Path

    @property
    def name(self) -> str:
        return f"{self.config.task}/{self.config.method}/seed{self.config.seed:02d}"


def run_folder(root: Path, config: ControlsConfig) -> Path:
    """``root/runs/<task>/<method>/seed<NN>``: an agent's folder in a work dir or a store."""
    return Path(root) / "runs" / config.task / config.method / f"seed{config.seed:02d}"


def plan(sweep: ControlsSweepConfig) -> list[AgentJob]:
    """Every agent, seed by seed; refuses a store that holds an agent of another config."""
    jobs = []
    for seed in range(sweep.first_seed, sweep.first_seed + sweep.agents):
        for method in sweep.methods:
            config = ControlsConfig(task=sweep.task, method=method, seed=seed, train_steps=sweep.train_steps,
                                    ddpg=DDPGConfig(**settings.DDPG_CHANGES[sweep.task]))  # fmt: skip
            job = AgentJob(config, run_folder(sweep.work_dir, config), run_folder(sweep.store, config))
            stored = ControlsRunDir(job.stored).config
            # Read back through the config class, so a field added since (at its default, which keeps
            # the old behaviour) does not make an agent stored before it look like another config's.
            if stored.is_file() and ControlsConfig.from_dict(json.loads(stored.read_text())).to_dict() != (
                config.to_dict()
            ):
                raise ConfigError(
                    f"the store {sweep.store} already holds {job.name} trained with another config "
                    f"({stored}); give another --store, or the options it was trained with"
                )
            jobs.append(job)
    return jobs


def is_stored(job: AgentJob) -> bool:
    """Whether the agent's results are in the store (its metadata says finished)."""
    return ControlsRunDir(job.stored).is_finished()


def store_run(job: AgentJob) -> None:
    """Copy a finished agent's small files into the store, the metadata last (it marks it finished)."""
    ensure_dir(job.stored, "results store run folder")
    for name in ControlsRunDir.SMALL_FILES:
        atomic_write_text(job.stored / name, (job.work / name).read_text())


def ddpg_flags(ddpg: DDPGConfig) -> list[str]:
    """The ``train`` command's flags that set every DDPG field differing from the defaults."""
    fields = dataclasses.fields(DDPGConfig)
    changed = {f.name: getattr(ddpg, f.name) for f in fields if getattr(ddpg, f.name) != f.default}
    return option_flags("ddpg", changed)


def execute(job: AgentJob) -> RunResult:
    """Train (or resume) and test one agent in a subprocess, then store it."""
    started = time.perf_counter()
    ensure_dir(job.work, "controls work folder")
    cfg = job.config
    command = [sys.executable, "-m", "sonic_rgc.cli.controls", "train", "--run-dir", str(job.work),
               "--task", cfg.task, "--method", cfg.method, "--seed", str(cfg.seed),
               "--train-steps", str(cfg.budget_steps), *ddpg_flags(cfg.ddpg)]  # fmt: skip
    log_path = job.work / "train.log"
    with open(log_path, "a") as log:
        code = subprocess.call(command, stdout=log, stderr=subprocess.STDOUT, env=subprocess_env(1))
    seconds = time.perf_counter() - started
    if code != 0 or not ControlsRunDir(job.work).is_finished():
        return RunResult(job.name, "failed", seconds, error=f"exit {code}; see {log_path}")
    store_run(job)
    return RunResult(job.name, "done", seconds)


def launch(
    jobs: Sequence[AgentJob], sweep: ControlsSweepConfig, on_result: Callable[[RunResult], None]
) -> None:
    """Run ``jobs`` with the sweep's launcher (the Figure 2 sweep's, one core per agent)."""
    if sweep.launcher == "local":
        launch_local(jobs, sweep.max_parallel, on_result, execute)
        return
    from sonic_rgc.sweep.ray_launcher import launch_ray

    launch_ray(jobs, address=sweep.ray_address, max_parallel=sweep.max_parallel, cpus_per_run=1,
               gpus_per_run=0.0, on_result=on_result, execute=execute, name=lambda job: job.name)  # fmt: skip


def run_sweep(sweep: ControlsSweepConfig, *, log: Callable[[str], None] = print) -> list[Path]:
    """Train what the store lacks, store it, and draw the figure when complete: the figure's files."""
    jobs = plan(sweep)
    todo = [job for job in jobs if not is_stored(job)]
    log(f"[controls] {sweep.task}: {len(jobs) - len(todo)} of {len(jobs)} agents stored in {sweep.store}; "
        f"training {len(todo)} ({sweep.launcher}, {sweep.max_parallel} at once)")  # fmt: skip
    failed: list[str] = []
    if todo:
        ensure_dir(sweep.work_dir, "controls work dir")
        with DirLock(sweep.work_dir, "controls sweep"):
            done = 0

            def on_result(result: RunResult) -> None:
                nonlocal done
                done += 1
                state = result.state if result.error is None else f"{result.state} ({result.error})"
                if result.state != "done":
                    failed.append(f"{result.name}: {state}")
                log(f"[controls] {done}/{len(todo)} {result.name} {state} in {result.seconds:.0f} s")

            launch(todo, sweep, on_result)
    if failed:
        raise SonicRgcError(f"{len(failed)} agent(s) failed; run the command again to retry them:\n  "
                            + "\n  ".join(failed))  # fmt: skip
    if not sweep.draw:
        return []
    from sonic_rgc.controls.figures import draw

    paths = draw(Path(sweep.store), sweep.task, Path(sweep.store))
    log(f"[controls] drew {', '.join(str(p) for p in paths)}")
    return paths
