"""``scripts/quickstart.py``: the README's main command. Train an RgC agent on ``sonic1-split1`` with
the synthetic backend for a short budget, evaluate it on the training and held-out levels, play the
same levels with uniformly random actions (the same episodes, evaluation seed and preprocessing), and
print both side by side with one line saying whether the agent beat random play (a few minutes on a
2-core CPU)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import tyro

from rainbow.config import get_preset
from sonic_rgc.cli import guarded
from sonic_rgc.envs import EnvOptions
from sonic_rgc.evaluate import EVAL_SEED, Evaluation, LevelResult, evaluate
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
    eval_seed: int = EVAL_SEED
    """Seed of the evaluation's environments, the same for the agent and for random play."""


SET_NAMES = {"train": "training", "test": "held-out"}
"""How the verdict names the split's level sets, in the order the output shows them."""

MEAN_LABEL = "(mean over levels)"


def number(value: float) -> str:
    """A return with one decimal (``0.0``, never ``-0.0``, for a small loss too)."""
    text = f"{value:.1f}"
    return "0.0" if text == "-0.0" else text


def set_order(set_name: str) -> tuple[int, str]:
    """Training levels first, then held-out ones, then any other set."""
    names = list(SET_NAMES)
    return (names.index(set_name) if set_name in names else len(names), set_name)


def set_means(evaluation: Evaluation) -> dict[str, float]:
    """The mean over levels of each level set's mean returns, training levels first."""
    by_set: dict[str, list[float]] = {}
    for r in evaluation.levels:
        by_set.setdefault(r.set, []).append(r.mean_return)
    return {name: sum(by_set[name]) / len(by_set[name]) for name in sorted(by_set, key=set_order)}


def format_comparison(agent: Evaluation, baseline: Evaluation) -> str:
    """The agent's and random play's (``baseline``) mean return and completion rate on every level, and
    the means over each level set, in columns as wide as their longest entry (long level names do not
    break them); a level random play did not play shows ``-``."""
    played: dict[tuple[str, str], LevelResult] = {(r.set, r.level): r for r in baseline.levels}
    header = ("set", "level", "episodes", "agent return", "random return", "agent completed",
              "random completed")  # fmt: skip
    rows: list[tuple[str, ...]] = []
    for r in sorted(agent.levels, key=lambda r: (set_order(r.set), r.level)):
        other = played.get((r.set, r.level))
        rows.append(
            (
                r.set,
                r.level,
                str(r.episodes),
                number(r.mean_return),
                "-" if other is None else number(other.mean_return),
                f"{r.completion_rate:.0%}",
                "-" if other is None else f"{other.completion_rate:.0%}",
            )
        )
    baseline_means = set_means(baseline)
    for set_name, mean in set_means(agent).items():
        other = number(baseline_means[set_name]) if set_name in baseline_means else "-"
        rows.append((set_name, MEAN_LABEL, "", number(mean), other, "", ""))
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]

    def line(row: tuple[str, ...]) -> str:
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [cell.rjust(width) for cell, width in zip(row[2:], widths[2:], strict=True)]
        return "  ".join(cells).rstrip()

    return "\n".join(line(row) for row in (header, *rows))


def verdict(agent: Evaluation, baseline: Evaluation) -> str:
    """One line: whether the agent's mean over levels beat random play's (``baseline``) on its training
    levels and on its held-out levels (strictly above beats it; a tie does not)."""
    baseline_means = set_means(baseline)
    parts: list[str] = []
    previous: bool | None = None
    for set_name, mean in set_means(agent).items():
        if set_name not in baseline_means:
            continue
        other = baseline_means[set_name]
        won = mean > other
        where = f"on its {SET_NAMES.get(set_name, set_name)} levels ({number(mean)} against {number(other)})"
        if previous is None:
            parts.append(f"{'beat' if won else 'did not beat'} random play {where}")
        elif won == previous:
            parts.append(f"{'and' if won else 'or'} {where}")
        else:
            parts.append(f"but {'beat it' if won else 'not'} {where}")
        previous = won
    if not parts:
        return "The agent and random play share no level set to compare."
    return "The agent " + " ".join(parts) + "."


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

    def play(policy: str, out_dir: Path | None) -> Evaluation:
        return evaluate(
            run_dir.root,
            levels="all",
            episodes_per_level=args.episodes,
            seed=args.eval_seed,  # the same levels, episodes and environment seeds for both
            time_limit_steps=args.eval_time_limit_steps,
            policy=policy,
            out_dir=out_dir,
        )

    agent = play(args.policy, None)
    baseline = play("random", run_dir.evaluation("random", "all").root)
    print(
        f"mean return per level, the agent ({args.policy} policy) beside random play (uniformly random "
        f"actions; the same levels, {args.episodes} episode(s) each, evaluation seed {args.eval_seed}):"
    )
    print(format_comparison(agent, baseline))
    print(verdict(agent, baseline))
    print(f"run directory: {run_dir.root} (tensorboard --logdir {run_dir.tensorboard})")


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
