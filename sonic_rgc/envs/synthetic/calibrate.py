"""Difficulty calibration: the contest return of simple policies and of the solver on each level.

``python -m sonic_rgc.envs.synthetic.calibrate [--levels GAME/STATE ...] [--csv FILE ...]
[--difficulty full|short]`` plays, at
the agent's level (the contest's 7 actions, 4 frames each, 4,500 steps, no sticky actions): a uniform
random policy (mean over seeds), "hold RIGHT", "RIGHT with a jump every k steps" and the solver's plan,
and prints a markdown table of contest returns (the act's progress reward + the time bonus). Each
``--csv`` file (a level list ``game,state``, like the contest's, read by ``sonic_rgc.levels``) adds a
row with its levels' means.
Without levels, every state of Sonic 1 and Sonic 2 is played, grouped by game and zone.
"""

from __future__ import annotations

import argparse
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from sonic_rgc.envs.synthetic import physics
from sonic_rgc.envs.synthetic.contest_actions import ACTION_BITS, FRAME_SKIP, RIGHT, B
from sonic_rgc.envs.synthetic.difficulty import DIFFICULTIES
from sonic_rgc.envs.synthetic.env import ContestReward, load_level
from sonic_rgc.envs.synthetic.layout import Layout
from sonic_rgc.envs.synthetic.level_spec import GAMES, game_states, resolve_level
from sonic_rgc.envs.synthetic.solver import MAX_AGENT_STEPS, solve
from sonic_rgc.levels import (
    COMPLETION_RETURN,
    SPLIT_COLUMNS,
    Level,
    bare_game,
    load_levels,
    load_split,
    read_split_header,
)

Policy = Callable[[int], int]  # agent step -> action index


@dataclass(frozen=True)
class Episode:
    """One episode's contest return and length."""

    contest_return: float
    agent_steps: int
    completed: bool


def play(layout: Layout, policy: Policy, max_agent_steps: int = MAX_AGENT_STEPS) -> Episode:
    """Run ``policy`` on the physics alone (no frames): what SyntheticSonicEnv's rewards would sum to."""
    st = physics.new_player(layout)
    reward = ContestReward(st.x, layout.goal_x)
    total = 0.0
    for t in range(max_agent_steps):
        bits = ACTION_BITS[policy(t)]
        for _ in range(FRAME_SKIP):
            physics.step(layout, st, bits)
            r, done = reward.update(st.x, st.frame)
            total += r
            if done or st.dead:
                return Episode(total, t + 1, done)
    return Episode(total, max_agent_steps, False)


def random_policy(seed: int) -> Policy:
    rng = random.Random(seed)
    return lambda _t: rng.randrange(len(ACTION_BITS))


def jump_every(k: int) -> Policy:
    """RIGHT, with a one-step [B] every k-th agent step."""
    return lambda t: B if t % k == k - 1 else RIGHT


def calibrate_level(
    game: str, state: str, jump_periods: Sequence[int], random_seeds: int, difficulty: str = "full"
) -> dict[str, float]:
    """Contest returns of every policy on one level (random: mean over ``random_seeds`` seeds)."""
    layout = load_level(game, state, difficulty).layout
    row = {
        "random": sum(play(layout, random_policy(s)).contest_return for s in range(random_seeds))
        / random_seeds,
        "right": play(layout, lambda _t: RIGHT).contest_return,
    }
    for k in jump_periods:
        row[f"jump{k}"] = play(layout, jump_every(k)).contest_return
    plan = solve(layout)
    episode = play(layout, lambda t: plan.actions[t], len(plan.actions))
    row["solver"] = episode.contest_return
    row["solver_steps"] = float(episode.agent_steps)
    return row


def _file_levels(path: str) -> tuple[Level, ...]:
    """Every level of a split file (``game,state,set``) or a level list (``game,state``)."""
    if tuple(read_split_header(path)) == SPLIT_COLUMNS:
        split = load_split(path)
        return split.train + split.test
    return load_levels(path)


def main(argv: list[str] | None = None) -> None:
    """Print the calibration table (markdown) for the chosen levels."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", nargs="*", default=[], help="GAME/STATE levels (default: all states)")
    parser.add_argument("--csv", nargs="*", default=[], help="level lists (game,state); adds mean rows")
    parser.add_argument("--jump-every", type=int, nargs="*", default=[5, 10, 20], help="k of 'jump every k'")
    parser.add_argument("--random-seeds", type=int, default=5, help="episodes of the random policy per level")
    parser.add_argument("--difficulty", choices=DIFFICULTIES, default="full", help="the synthetic difficulty")
    args = parser.parse_args(argv)
    groups = {path: _file_levels(path) for path in args.csv}
    levels = [Level.parse(text) for text in args.levels]
    levels += [level for members in groups.values() for level in members]
    if not levels:
        levels = [Level(g, s) for g in GAMES for s in game_states(g)]
    levels = list(dict.fromkeys(levels))
    for level in levels:
        resolve_level(level.game, level.state)
    rows = {
        level: calibrate_level(level.game, level.state, args.jump_every, args.random_seeds, args.difficulty)
        for level in levels
    }
    columns = list(next(iter(rows.values())))
    print("| game | level | " + " | ".join(columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for level, row in rows.items():
        game = bare_game(level.game).removesuffix("-Genesis")
        print(f"| {game} | {level.state} | " + " | ".join(f"{v:.0f}" for v in row.values()) + " |")
    for path, members in groups.items():
        chosen = [rows[level] for level in members]
        means = [sum(r[c] for r in chosen) / len(chosen) for c in columns]
        print(f"| mean | {path} ({len(chosen)}) | " + " | ".join(f"{v:.0f}" for v in means) + " |")
    beaten = [str(level) for level, row in rows.items() if row["right"] >= COMPLETION_RETURN]
    print(f"\nlevels beaten by holding RIGHT: {len(beaten)} {beaten if beaten else ''}")


if __name__ == "__main__":
    from sonic_rgc.cli import guarded

    guarded(main)
