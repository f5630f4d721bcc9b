"""``scripts/atari100k.py``: the Atari 100k table, drawn from its results store.

- ``atari100k.py draw [STORE]``: the table (``table.md``, ``table.csv``) and the learning curves of the
  store's finished runs, into ``STORE/figures``.
- ``atari100k.py baselines [STORE]``: play the scripted baselines (uniformly random actions on every
  game, always-UP on Freeway) under the same protocol and write ``STORE/baselines.csv``.
- ``atari100k.py first-actions [STORE]``: how the untrained ``der`` agent acts (its noisy network,
  as in the first 1,600 steps of a run, before any update): each agent seed's share of each action
  over its first steps on every game, into ``STORE/first_actions.csv``. Why: an agent that almost
  always presses one action sees only what that action earns, and on Freeway nothing but UP earns.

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


@dataclasses.dataclass(frozen=True)
class FirstActionsCommand:
    """Measure the untrained der agent's action shares under the Atari 100k protocol."""

    store: tyro.conf.Positional[Path] = DEFAULT_STORE
    """Where ``first_actions.csv`` goes."""
    agents: int = 6
    """Agent seeds per game (0, 1, ...)."""
    steps: int = 1_600
    """Agent steps per agent: DER's learning start, the steps its untrained network acts alone."""


FREEWAY_UP = 1
"""Freeway's UP in its minimal action set (NOOP, UP, DOWN)."""


def run(argv: list[str]) -> None:
    command = tyro.cli(
        Annotated[DrawCommand, tyro.conf.subcommand("draw")]
        | Annotated[BaselinesCommand, tyro.conf.subcommand("baselines")]
        | Annotated[FirstActionsCommand, tyro.conf.subcommand("first-actions")],
        args=argv,
        prog="atari100k.py",
    )
    if isinstance(command, DrawCommand):
        from sonic_rgc.results.atari import write_report

        out = command.out_dir if command.out_dir is not None else command.store / "figures"
        for path in write_report(command.store, out, reps=command.reps, seed=command.seed):
            print(path)
        return
    if isinstance(command, FirstActionsCommand):
        first_actions(command)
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


def first_actions(command: FirstActionsCommand) -> Path:
    """Play each agent seed's untrained der agent for ``command.steps`` steps on every game (the env
    of a run, reset at each end of the learner's episode) and write the share of each action."""
    import numpy as np

    from rainbow.agent import RainbowAgent
    from rainbow.config import DER
    from sonic_rgc.envs import ATARI_100K, make_env
    from sonic_rgc.errors import check_positive_int
    from sonic_rgc.levels import Level
    from sonic_rgc.results.atari import PUBLISHED

    check_positive_int("--agents", command.agents)
    check_positive_int("--steps", command.steps)
    lines = ["game,agent_seed,steps,action,share"]
    for game in PUBLISHED:
        env = make_env(Level(f"ALE/{game}-v5", "default"), backend="ale", seed=0, options=ATARI_100K)
        actions = int(env.action_space.n)
        for seed in range(command.agents):
            agent = RainbowAgent(DER, actions, tuple(env.observation_space.shape), device="cpu", seed=seed)
            counts = np.zeros(actions, dtype=np.int64)
            obs, _ = env.reset(seed=seed)
            for _ in range(command.steps):
                action = int(agent.act(np.asarray(obs)[None])[0])
                counts[action] += 1
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    obs, _ = env.reset()
            shares = counts / command.steps
            lines += [f"{game},{seed},{command.steps},{a},{shares[a]:.4f}" for a in range(actions)]
            top = int(shares.argmax())
            print(f"{game:<14} agent seed {seed}: action {top} on {shares[top]:.1%} of {command.steps} steps")
        env.close()
    ensure_dir(command.store, "results store")
    path = command.store / "first_actions.csv"
    atomic_write_text(path, "\n".join(lines) + "\n")
    print(path)
    return path


def main() -> None:
    guarded(lambda: run(sys.argv[1:]))


if __name__ == "__main__":
    main()
