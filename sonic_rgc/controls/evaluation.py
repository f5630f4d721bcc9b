"""Testing a trained agent on every setting of its task's test grid, the paper's way.

Each setting gets ``settings``' number of greedy episodes (the pendulum 4 per mass, 48 in all; the
cart-pole 15 per cell; the ball 15 per mass). Episode ``e`` of setting ``s`` starts from the seed
``derive_seed(settings.TEST_SEED, task, s, e)``, the same for every agent of every method, so methods
are compared on identical test episodes. All of an agent's test episodes are stepped together, one
batched actor call per step (the actor is deterministic, so batching changes no action).

The result, one row per episode, is what ``evaluation.csv`` holds and what
:mod:`sonic_rgc.controls.figures` reads: the setting's variables, ``episode``, ``return``, ``success``
(pendulum, cart-pole: 1 or 0; empty for the ball) and ``error`` (ball: final distance in metres; empty
otherwise), and ``steps``.
"""

from __future__ import annotations

import csv
import io
import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sonic_rgc.controls import settings
from sonic_rgc.controls.ddpg import DDPGAgent
from sonic_rgc.controls.envs import make_env
from sonic_rgc.fsutil import atomic_write_text
from sonic_rgc.seeding import derive_seed

EPISODES_PER_SETTING: dict[str, int] = {
    "pendulum": settings.PENDULUM_TEST_EPISODES_PER_MASS,
    "cartpole": settings.CARTPOLE_TEST_EPISODES,
    "ball": settings.BALL_TEST_EPISODES_PER_MASS,
}
"""Test episodes per setting of each task (the paper's counts, see ``settings``)."""

COLUMNS = ("episode", "return", "success", "error", "steps")
"""The columns of ``evaluation.csv`` after the task variables."""


def grid_settings(task: str) -> list[dict[str, float]]:
    """The test grid's settings in order (row-major: the last variable fastest)."""
    grid = settings.TEST_GRIDS[task]
    return [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]


def play_test_grid(
    agent: DDPGAgent, task: str, episodes_per_setting: int | None = None
) -> list[dict[str, Any]]:
    """Every test episode of ``task`` played greedily by ``agent``: one row per episode."""
    per_setting = EPISODES_PER_SETTING[task] if episodes_per_setting is None else episodes_per_setting
    jobs = [(s, e, setting) for s, setting in enumerate(grid_settings(task)) for e in range(per_setting)]
    envs = [make_env(task) for _ in jobs]
    obs = np.stack([env.reset(seed=derive_seed(settings.TEST_SEED, task, s, e), options=setting)[0]
                    for env, (s, e, setting) in zip(envs, jobs, strict=True)])  # fmt: skip
    returns = np.zeros(len(jobs))
    steps = np.zeros(len(jobs), dtype=int)
    outcome: list[dict[str, Any] | None] = [None] * len(jobs)
    alive = list(range(len(jobs)))
    while alive:
        with torch.no_grad():
            x = torch.as_tensor(obs[alive], dtype=torch.float32, device=agent.device)
            actions = agent.actor(x).cpu().numpy()
        still = []
        for i, action in zip(alive, actions, strict=True):
            next_obs, reward, terminated, truncated, info = envs[i].step(np.clip(action, -1.0, 1.0))
            obs[i] = next_obs
            returns[i] += reward
            steps[i] += 1
            if terminated or truncated:
                outcome[i] = info
            else:
                still.append(i)
        alive = still
    rows = []
    for (_, e, setting), ret, n, info in zip(jobs, returns, steps, outcome, strict=True):
        assert info is not None
        success = info.get("success")
        rows.append({
            **setting,
            "episode": e,
            "return": float(ret),
            "success": "" if success is None else int(success),
            "error": "" if "error" not in info else float(info["error"]),
            "steps": int(n),
        })  # fmt: skip
    return rows


def rows_csv(rows: list[dict[str, Any]], columns: Sequence[str] = ()) -> str:
    """Rows of dicts as CSV text: ``columns`` first, then every other key in first-seen order (floats
    written in full, as ``repr``)."""
    names = dict.fromkeys(columns)
    for row in rows:
        names.update(dict.fromkeys(row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(names), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def write_evaluation(path: Path, task: str, rows: list[dict[str, Any]]) -> None:
    """Write the rows of :func:`play_test_grid` as ``evaluation.csv``, atomically."""
    atomic_write_text(path, rows_csv(rows, [*settings.TEST_GRIDS[task], *COLUMNS]))
