"""Train Rainbow on Catch (an 84x84 pixel task) for a few thousand steps; print greedy vs random vs optimal.

Usage: ``python scripts/demo_rainbow.py [--agent-steps 3000] [--seed 0]``. Takes about a minute on
two CPU cores.
"""

from __future__ import annotations

import argparse

import torch

from rainbow.toy import train_toy
from sonic_rgc.cli import guarded


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent-steps", type=int, default=3_000, help="agent steps of training")
    parser.add_argument("--seed", type=int, default=0, help="the one seed of the run")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (1 by default: on a shared 2-core machine two OpenMP threads stall each other)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    result = train_toy(agent_steps=args.agent_steps, seed=args.seed, progress=True)
    print(
        f"Catch after {result.agent_steps} agent steps ({result.updates} updates, {result.seconds:.0f} s): "
        f"greedy return {result.greedy_return:+.2f}, random {result.random_return:+.2f}, "
        f"optimal {result.optimal_return:+.2f}"
    )


if __name__ == "__main__":
    guarded(main)
