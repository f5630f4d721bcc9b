"""``scripts/atari100k.py``: the Atari 100k table, drawn from its results store.

- ``atari100k.py draw [STORE]``: the table (``table.md``, ``table.csv``) and the learning curves of the
  store's finished runs, into ``STORE/figures``.
- ``atari100k.py baselines [STORE]``: play the scripted baselines (uniformly random actions on every
  game, always-UP on Freeway) under the same protocol and write ``STORE/baselines.csv``.

The runs themselves are a sweep (``scripts/sweep.py ... --store STORE``); ``docs/results/atari100k``
gives the command.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Annotated

import tyro

from sonic_rgc.cli import guarded
from sonic_rgc.fsutil import atomic_write_text, ensure_dir

DEFAULT_STORE = Path("docs/results/atari100k")


@dataclasses.dataclass(frozen=True)
class DrawCommand:
    """Draw the table and the learning curves from the store alone."""

    store: tyro.conf.Positional[Path] = DEFAULT_STORE
    """The results store (runs/ of one-game runs)."""
    out_dir: Path | None = None
    """Where the table and figures go; None: STORE/figures."""
    reps: int = 2_000
    """Bootstrap replications per interval."""
    seed: int = 0
    """Seed of the bootstrap (same seed, same intervals)."""


@dataclasses.dataclass(frozen=True)
class BaselinesCommand:
    """Measure the scripted baselines under the Atari 100k protocol."""

    store: tyro.conf.Positional[Path] = DEFAULT_STORE
    """Where ``baselines.csv`` goes."""
    episodes: int = 10
    """Whole games per game and policy."""
    seed: int = 0
    """Seed of the environments and of the random policy."""


FREEWAY_UP = 1
"""Freeway's UP in its minimal action set (NOOP, UP, DOWN)."""


def run(argv: list[str]) -> None:
    command = tyro.cli(
        Annotated[DrawCommand, tyro.conf.subcommand("draw")]
        | Annotated[BaselinesCommand, tyro.conf.subcommand("baselines")],
        args=argv,
        prog="atari100k.py",
    )
    if isinstance(command, DrawCommand):
        from sonic_rgc.results.atari import write_report

        out = command.out_dir if command.out_dir is not None else command.store / "figures"
        for path in write_report(command.store, out, reps=command.reps, seed=command.seed):
            print(path)
        return
    from sonic_rgc.envs.ale import play_baseline
    from sonic_rgc.levels import Level
    from sonic_rgc.results.atari import BASELINES_CSV, PUBLISHED, baselines_csv

    rows = []
    for game in PUBLISHED:
        level = Level(f"ALE/{game}-v5", "default")
        policies = [("random", 0), *([("constant", FREEWAY_UP)] if game == "Freeway" else [])]
        for policy, action in policies:
            scores = play_baseline(level, policy, episodes=command.episodes, seed=command.seed, action=action)
            print(f"{game:<14} {policy:<9} mean {sum(scores) / len(scores):10.1f} over {len(scores)} games")
            rows.append((game, policy, scores))
    ensure_dir(command.store, "results store")
    atomic_write_text(command.store / BASELINES_CSV, baselines_csv(rows))


def main() -> None:
    guarded(lambda: run(sys.argv[1:]))


if __name__ == "__main__":
    main()
