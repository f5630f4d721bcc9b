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

The store is trusted as the Figure 2 sweep's is (:mod:`sonic_rgc.sweep.manifest`): each stored agent's
manifest (``STORE/manifests/<task>/<method>/seed<NN>.json``, written last) holds its files' sizes and
SHA-256 and its config, and an agent whose copy does not match it (or, stored before manifests, whose
files are missing or cut short) is trained again, with one line saying why; nothing is read or
written through a symbolic link in the store, and one sweep at a time writes it (its lock, which
first removes what an interrupted copy left). ``python -m sonic_rgc.sweep.upgrade STORE`` writes the
manifests of agents stored before them.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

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
from sonic_rgc.fsutil import DirLock, atomic_write_with, ensure_dir
from sonic_rgc.rundir import RUNS, ControlsRunDir, controls_agent_name
from sonic_rgc.sweep.local import launch_local
from sonic_rgc.sweep.manifest import (
    MANIFESTS,
    DamagedRunError,
    Manifest,
    check_csv,
    check_json,
    check_no_link,
    identity_difference,
    read_manifest,
    read_plain,
    read_verified,
    refuse_links,
    remove_partial_writes,
    write_manifest,
)
from sonic_rgc.sweep.runner import RunResult, Stop, StopRequested, subprocess_env
from sonic_rgc.sweep.spec import option_flags

_NAMES = ControlsRunDir(Path())
"""An agent folder's file names."""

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
    """One agent of the grid: its config, where it trains and the store it goes to (picklable, for Ray)."""

    config: ControlsConfig
    work: Path
    store: Path

    @property
    def name(self) -> str:
        return agent_name(self.config)

    @property
    def stored(self) -> Path:
        """The agent's folder in the store."""
        return run_folder(self.store, self.config)

    @property
    def manifest(self) -> Path:
        """The agent's manifest in the store (outside its folder, which keeps the run folder's files)."""
        return Path(self.store) / MANIFESTS / f"{self.name}.json"


def agent_name(config: ControlsConfig) -> str:
    """``<task>/<method>/seed<NN>``: the agent's folder under ``runs/`` (and its manifest's name)."""
    return controls_agent_name(config.task, config.method, config.seed)


def run_folder(root: Path, config: ControlsConfig) -> Path:
    """``root/runs/<task>/<method>/seed<NN>``: an agent's folder in a work dir or a store."""
    return Path(root) / RUNS / agent_name(config)


def plan(sweep: ControlsSweepConfig) -> list[AgentJob]:
    """Every agent, seed by seed; refuses a store that holds an agent of another config."""
    jobs = []
    for seed in range(sweep.first_seed, sweep.first_seed + sweep.agents):
        for method in sweep.methods:
            config = ControlsConfig(task=sweep.task, method=method, seed=seed, train_steps=sweep.train_steps,
                                    ddpg=DDPGConfig(**settings.DDPG_CHANGES[sweep.task]))  # fmt: skip
            job = AgentJob(config, run_folder(sweep.work_dir, config), Path(sweep.store))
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


def _read_agent(folder: Path, what: str) -> dict[str, bytes]:
    """A finished agent's small files (name -> bytes, the metadata last), read without following
    links and checked whole (JSON that parses, CSV rows not cut short, the metadata saying finished);
    a DamagedRunError says what is wrong."""
    files = {name: read_plain(folder, name, what) for name in ControlsRunDir.SMALL_FILES}
    for name, data in files.items():
        if name.endswith(".csv"):
            check_csv(name, data, what)
        else:
            check_json(name, data, what)
    metadata = json.loads(files[_NAMES.metadata.name])
    if not (isinstance(metadata, dict) and metadata.get("finished")):
        raise DamagedRunError(f"{what}: its metadata does not say it finished")
    return files


def _identity(config: ControlsConfig, files: dict[str, bytes]) -> dict[str, Any]:
    """What a stored agent is: its config (as the config class reads it back), and the code's commit."""
    git = json.loads(files[_NAMES.metadata.name]).get("git")
    return {"config": config.to_dict(), "commit": git.get("commit") if isinstance(git, dict) else None}


def stored_state(job: AgentJob) -> str | None:
    """``verified`` (its manifest vouches for it), ``unverified`` (stored before manifests: its files
    are there and whole), or None (not stored); a DamagedRunError when the copy cannot be trusted."""
    what = f"the store's {job.name}"
    manifest = read_manifest(job.manifest)
    if manifest is None:
        if not ControlsRunDir(job.stored).is_finished():
            return None
        _read_agent(job.stored, what)
        return "unverified"
    files = read_verified(job.stored, manifest, what)
    if sorted(files) != sorted(ControlsRunDir.SMALL_FILES):
        raise DamagedRunError(f"{what}: its manifest lists {sorted(files)}, not the agent's files")
    try:
        config = ControlsConfig.from_dict(manifest.identity.get("config") or {}).to_dict()
    except (ConfigError, TypeError, ValueError):
        raise DamagedRunError(f"{what}: its manifest's config does not read back") from None
    difference = identity_difference({"config": config}, {"config": job.config.to_dict()})
    if difference is not None:
        raise DamagedRunError(f"{what}: {difference}")
    return "verified"


def unstored(jobs: Sequence[AgentJob], log: Callable[[str], None]) -> list[AgentJob]:
    """The agents to train: those the store lacks or holds damaged (one line each says why), with one
    line for those it holds unverified (stored before manifests)."""
    todo, unverified = [], 0
    for job in jobs:
        try:
            state = stored_state(job)
        except DamagedRunError as exc:
            log(f"[controls] {job.name}: not used from the store ({exc}); it is trained again")
            state = None
        unverified += state == "unverified"
        if state is None:
            todo.append(job)
    if unverified:
        log(
            f"[controls] {unverified} stored agent(s) have no manifest (stored before manifests): their "
            "files are there and whole, unverified; `python -m sonic_rgc.sweep.upgrade STORE` writes them"
        )
    return todo


def store_run(job: AgentJob) -> None:
    """Copy a finished agent's small files into the store, the metadata last (it marks it finished),
    then its manifest; never through a link in the store (a PathError)."""
    files = _read_agent(job.work, f"agent {job.name} in {job.work}")
    what = f"results store {job.store}"
    for name, data in files.items():
        path = check_no_link(job.store, f"{RUNS}/{job.name}/{name}", what)
        ensure_dir(path.parent, what)
        atomic_write_with(path, lambda out, data=data: out.write(data))
    check_no_link(job.store, f"{MANIFESTS}/{job.name}.json", what)
    write_manifest(job.manifest, Manifest.seal(_identity(job.config, files), files))


def clean_store(store: Path) -> list[str]:
    """Before a sweep writes the store (under its lock): refuse links in it, and remove the temporary
    files an interrupted copy left, one line per agent (or folder) they were found in."""
    refuse_links(store, f"results store {store}")
    removed = [*remove_partial_writes(Path(store) / RUNS), *remove_partial_writes(Path(store) / MANIFESTS)]
    folders = sorted({path.parent.relative_to(store).as_posix() for path in removed})
    return [
        f"[controls] {folder}: a copy into the store was interrupted; removed its temporary files (the "
        "agent is used only if its copy checks out whole, else trained again)"
        for folder in folders
    ]


def upgrade_store(store: Path) -> tuple[list[str], int]:
    """Write the manifest of every finished agent the store holds without one, after checking its
    files (there and whole) and that its config is that of its folder's task, method and seed;
    under the store's lock. The lines to print and how many finished agents could not be sealed."""
    root = Path(store)
    ensure_dir(root, "results store")
    with DirLock(root, "results store"):
        lines = clean_store(root)
        counts, failed = {"sealed": 0, "verified": 0, "unfinished": 0}, 0
        for folder in sorted((root / RUNS).glob("*/*/seed*")):
            try:
                config = ControlsConfig.from_dict(json.loads(read_plain(folder, _NAMES.config.name, "agent")))
                job = AgentJob(config, folder, root)
                if job.stored != folder:
                    raise DamagedRunError(f"its config is {job.name}'s")
                state = stored_state(job)
                if state == "unverified":
                    files = _read_agent(folder, job.name)
                    write_manifest(job.manifest, Manifest.seal(_identity(config, files), files))
                    counts["sealed"] += 1
                else:
                    counts["verified" if state == "verified" else "unfinished"] += 1
            except (SonicRgcError, ValueError) as exc:
                lines.append(f"{folder.relative_to(root)}: not sealed ({exc})")
                failed += 1
        lines.append(
            f"{root}: {counts['sealed']} agents sealed now, {counts['verified']} already sealed and checked, "
            f"{counts['unfinished']} unfinished, {failed} not sealed"
        )
    return lines, failed


def ddpg_flags(ddpg: DDPGConfig) -> list[str]:
    """The ``train`` command's flags that set every DDPG field differing from the defaults."""
    fields = dataclasses.fields(DDPGConfig)
    changed = {f.name: getattr(ddpg, f.name) for f in fields if getattr(ddpg, f.name) != f.default}
    return option_flags("ddpg", changed)


def execute(job: AgentJob, stop: Stop | None = None) -> RunResult:
    """Train (or resume) and test one agent in a subprocess, then store it. Through ``stop`` (see
    :class:`~sonic_rgc.sweep.runner.Stop`): once it is requested the agent is not started, or its
    subprocess is stopped, and it ends ``interrupted`` (its checkpoint resumes it) unless it finished."""
    stop = Stop() if stop is None else stop
    started = time.perf_counter()
    ensure_dir(job.work, "controls work folder")
    cfg = job.config
    command = [sys.executable, "-m", "sonic_rgc.cli.controls", "train", "--run-dir", str(job.work),
               "--task", cfg.task, "--method", cfg.method, "--seed", str(cfg.seed),
               "--train-steps", str(cfg.budget_steps), *ddpg_flags(cfg.ddpg)]  # fmt: skip
    log_path = job.work / "train.log"
    try:
        with (
            open(log_path, "a") as log,
            stop.running(command, stdout=log, stderr=subprocess.STDOUT, env=subprocess_env(1)) as proc,
        ):
            pass  # the block's end waits for it
    except StopRequested:
        return RunResult(job.name, "interrupted", 0.0, error=f"not started: stopping ({stop.signal_name})")
    seconds, code = time.perf_counter() - started, proc.returncode
    if code != 0 or not ControlsRunDir(job.work).is_finished():
        if stop.requested:
            return RunResult(job.name, "interrupted", seconds, error=f"stopped ({stop.signal_name})")
        return RunResult(job.name, "failed", seconds, error=f"exit {code}; see {log_path}")
    store_run(job)
    return RunResult(job.name, "done", seconds)


def launch(
    jobs: Sequence[AgentJob], sweep: ControlsSweepConfig, on_result: Callable[[RunResult], None], stop: Stop
) -> None:
    """Run ``jobs`` with the sweep's launcher (the Figure 2 sweep's, one core per agent) until ``stop``."""
    if sweep.launcher == "local":
        launch_local(jobs, sweep.max_parallel, on_result, functools.partial(execute, stop=stop), stop=stop)
        return
    from sonic_rgc.sweep.ray_launcher import launch_ray

    launch_ray(jobs, address=sweep.ray_address, max_parallel=sweep.max_parallel, cpus_per_run=1,
               gpus_per_run=0.0, on_result=on_result, execute=execute, name=lambda job: job.name,
               stop=stop)  # fmt: skip


def run_sweep(
    sweep: ControlsSweepConfig, *, log: Callable[[str], None] = print, stop: Stop | None = None
) -> list[Path]:
    """Train what the store lacks, store it, and draw the figure when complete: the figure's files.
    Once ``stop`` is requested no agent starts, the running ones stop, and nothing is drawn (the
    caller reports the stop).

    One sweep at a time writes a store: this one holds its lock throughout (a second is refused,
    naming this one's PID), and first removes what an interrupted copy left."""
    ensure_dir(sweep.store, "results store")
    with DirLock(sweep.store, "results store"):
        for line in clean_store(sweep.store):
            log(line)
        return _run_locked(sweep, log, Stop() if stop is None else stop)


def _run_locked(sweep: ControlsSweepConfig, log: Callable[[str], None], stop: Stop) -> list[Path]:
    jobs = plan(sweep)
    todo = unstored(jobs, log)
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
                if result.state == "failed":
                    failed.append(f"{result.name}: {state}")
                log(f"[controls] {done}/{len(todo)} {result.name} {state} in {result.seconds:.0f} s")

            launch(todo, sweep, on_result, stop)
    if stop.requested:
        return []
    if failed:
        raise SonicRgcError(f"{len(failed)} agent(s) failed; run the command again to retry them:\n  "
                            + "\n  ".join(failed))  # fmt: skip
    if not sweep.draw:
        return []
    from sonic_rgc.controls.report import draw_report

    paths = draw_report(Path(sweep.store), sweep.task, Path(sweep.store))
    log(f"[controls] drew {', '.join(str(p) for p in paths)}")
    return paths
