"""``scripts/quickstart.py``: the README's main command. Train an RgC agent on ``sonic1-split1`` with
the synthetic backend for a short budget, evaluate it on the training and held-out levels, and print
a table of the returns (a few minutes on a 2-core CPU)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import tyro

from rainbow.config import get_preset
from sonic_rgc.cli import guarded
from sonic_rgc.cli.evaluate import format_table
from sonic_rgc.envs import EnvOptions
from sonic_rgc.evaluate import evaluate
from sonic_rgc.train.config import TrainConfig
from sonic_rgc.train.trainer import train


@dataclass
class QuickstartArgs:
    """Train RgC on sonic1-split1 (synthetic) briefly, then evaluate on train and test levels."""

    run_dir: Path = Path("runs/quickstart")
    """Run directory (overwritten on every quickstart)."""
    total_steps: int = 10_000
    """Training budget in agent steps."""
    episodes: int = 1
    """Evaluation episodes per level."""
    curriculum_eval_max_steps: int = 300
    """Cut RgC's pre/post evaluation episodes after this many agent steps."""
    eval_time_limit_steps: int = 1_000
    """Time limit of the final evaluation episodes (a quick look; reported results play the full
    4,500-step episodes)."""
    stall_limit_steps: int = 150
    """End an episode after this many agent steps without progress (training and evaluation)."""
    policy: str = "noisy"
    """Policy of the final evaluation: ``noisy`` (as the agent trains) or ``greedy`` (mean weights)."""
    curriculum: str = "rgc"
    """joint, epopt or rgc."""
    split: str = "sonic1-split1"
    """The level split."""
    seed: int = 0
    """Run seed."""


def run(argv: list[str]) -> None:
    args = tyro.cli(QuickstartArgs, args=argv, prog="quickstart.py")
    config = TrainConfig(
        split=args.split,
        curriculum=args.curriculum,
        backend="synthetic",
        preset="cpu",
        rainbow=get_preset("cpu"),
        env=EnvOptions(stall_limit_steps=args.stall_limit_steps),
        total_steps=args.total_steps,
        seed=args.seed,
        checkpoint_interval_steps=max(1, args.total_steps // 2),
        eval_max_steps=args.curriculum_eval_max_steps,
    )
    run_dir = train(config, args.run_dir, force=True)
    evaluation = evaluate(
        run_dir.root,
        levels="all",
        episodes_per_level=args.episodes,
        time_limit_steps=args.eval_time_limit_steps,
        policy=args.policy,
    )
    print(format_table(evaluation))
    print(f"run directory: {run_dir.root} (tensorboard --logdir {run_dir.tensorboard})")


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
