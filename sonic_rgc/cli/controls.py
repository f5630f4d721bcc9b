"""``scripts/controls.py``: the paper's controls track (Figures 3-5), one command per figure.

- ``controls.py pendulum`` (``cartpole``, ``ball``): train every agent of the task's figure that the
  results store lacks (15 seeds x Joint, EPOpt-0.2, RgC, oracle by default), test each on the whole
  test grid, store its small files (``docs/results/controls/runs/...``) and draw the figure and its
  tables into the store. Running it again continues: stored agents are skipped, interrupted ones
  resume from their checkpoints. SIGINT (Ctrl-C) or SIGTERM stops it within seconds: no agent starts,
  the training ones stop (finished ones are stored), and the exit status is 130 or 143.
- ``controls.py train``: one agent in one run folder (what the sweep runs in each subprocess).
- ``controls.py draw TASK``: draw a task's figure from the store alone (no training).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Annotated

import torch
import tyro

from sonic_rgc.cli import guarded
from sonic_rgc.controls.config import ControlsConfig, Task
from sonic_rgc.controls.sweep import ControlsSweepConfig, run_sweep
from sonic_rgc.controls.train import train_agent
from sonic_rgc.sweep.runner import stop_on_signals


@dataclasses.dataclass(frozen=True)
class TrainCommand:
    """Train and test one agent (resumes the run folder's checkpoint if it has one)."""

    run_dir: Path
    """The agent's run folder (created; a finished one is left as it is)."""
    config: Annotated[ControlsConfig, tyro.conf.arg(name="")] = dataclasses.field(
        default_factory=ControlsConfig
    )
    """The agent's configuration."""
    torch_threads: int = 1
    """Torch threads (one is fastest for these small networks; see ``scripts/bench.py ddpg``)."""


@dataclasses.dataclass(frozen=True)
class DrawCommand:
    """Draw a task's figure and tables from the results store alone."""

    task: tyro.conf.Positional[Task]
    """pendulum (Figure 3), cartpole (Figure 4) or ball (Figure 5)."""
    store: Path = Path("docs/results/controls")
    """The results store to read."""
    out_dir: Path | None = None
    """Where to write the figure; None: the store."""


def _sweep(task: str) -> type:
    """The sweep's options with the task fixed by the subcommand's name."""
    return Annotated[
        ControlsSweepConfig,
        tyro.conf.subcommand(
            task, default=ControlsSweepConfig(task=task), description=f"Train, test, store and draw {task}."
        ),
    ]


def run(argv: list[str]) -> None:
    command = tyro.cli(
        _sweep("pendulum") | _sweep("cartpole") | _sweep("ball")
        | Annotated[TrainCommand, tyro.conf.subcommand("train")]
        | Annotated[DrawCommand, tyro.conf.subcommand("draw")],
        args=argv,
        prog="controls.py",
    )  # fmt: skip
    if isinstance(command, TrainCommand):
        torch.set_num_threads(command.torch_threads)
        learning = train_agent(command.config, command.run_dir)["learning"]
        print(
            f"[controls] {command.run_dir}: {learning['updates']} updates, {learning['train_steps']} "
            f"training steps, {learning['eval_steps']} evaluation steps"
        )
    elif isinstance(command, DrawCommand):
        from sonic_rgc.controls.report import draw_report

        for path in draw_report(command.store, command.task, command.out_dir or command.store):
            print(path)
    else:
        with stop_on_signals() as stop:
            run_sweep(command, stop=stop)
        if stop.requested:
            print(
                f"stopped by {stop.signal_name}: stored agents are kept, none more started; run the same "
                "command again to resume the others",
                file=sys.stderr,
            )
            raise SystemExit(stop.exit_status)


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
