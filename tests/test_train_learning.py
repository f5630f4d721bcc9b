"""The learning check: Joint Rainbow with the ``cpu`` preset beats the random policy on its training
levels within a CI budget (real CLI in subprocesses, synthetic backend).

Split: SpringYardZone.Act3 and MarbleZone.Act2 of Sonic 1 for training (GreenHillZone.Act2 held out,
unused here). Budget: 12k agent steps on 2 workers, episodes cut after 150 steps without progress.
The agent is scored with the policy it trains with (``--policy noisy``), 4 episodes per level,
against uniformly random actions under the same preprocessing, 12 episodes per level. The margin
was set below the measured ratios, which are in docs/results/fair-loop.md."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sonic_rgc.envs import make_env

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
LEVELS = ("SonicTheHedgehog-Genesis/SpringYardZone.Act3", "SonicTheHedgehog-Genesis/MarbleZone.Act2")
TRAIN_STEPS = 12_000
STALL_LIMIT_STEPS = 150
EVAL_EPISODES = 4
RANDOM_EPISODES = 12
MARGIN = 1.5
"""The trained agent's mean return (noisy policy) must exceed the random policy's by this factor."""


def random_policy_return(level: str, episodes: int, seed: int = 0) -> float:
    """Mean contest return of uniformly random actions, under the same preprocessing."""
    env = make_env(level, backend="synthetic", seed=seed, stall_limit_steps=STALL_LIMIT_STEPS)
    rng = np.random.default_rng(seed)
    returns = []
    for _ in range(episodes):
        env.reset(seed=int(rng.integers(2**31)))
        while True:
            _, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
            if terminated or truncated:
                returns.append(info["episode"]["return"])
                break
    return float(np.mean(returns))


@pytest.mark.slow
def test_joint_agent_beats_the_random_policy_on_its_training_levels(tmp_path: Path) -> None:
    split = tmp_path / "split.csv"
    split.write_text(
        "game,state,set\n"
        + "".join(f"{lvl.split('/')[0]},{lvl.split('/')[1]},train\n" for lvl in LEVELS)
        + "SonicTheHedgehog-Genesis,GreenHillZone.Act2,test\n"
    )
    run_dir = tmp_path / "run"
    train = [
        sys.executable, str(REPO / "scripts" / "train.py"),
        "--split", str(split), "--curriculum", "joint", "--backend", "synthetic", "--preset", "cpu",
        "--total-steps", str(TRAIN_STEPS), "--num-envs", "2", "--seed", "0",
        "--env.stall-limit-steps", str(STALL_LIMIT_STEPS), "--run-dir", str(run_dir), "--quiet",
    ]  # fmt: skip
    done = subprocess.run(train, capture_output=True, text=True, timeout=1500, cwd=REPO, env=ENV)
    assert done.returncode == 0, done.stderr[-3000:]
    evaluate = [
        sys.executable, str(REPO / "scripts" / "evaluate.py"), str(run_dir),
        "--levels", "train", "--episodes", str(EVAL_EPISODES), "--policy", "noisy",
    ]  # fmt: skip
    done = subprocess.run(evaluate, capture_output=True, text=True, timeout=600, cwd=REPO, env=ENV)
    assert done.returncode == 0, done.stderr[-3000:]
    levels = json.loads((run_dir / "eval" / "final-train" / "levels.json").read_text())["levels"]
    trained = float(np.mean([row["mean_return"] for row in levels]))
    random = float(np.mean([random_policy_return(level, RANDOM_EPISODES) for level in LEVELS]))
    assert trained > MARGIN * random, f"trained agent {trained:.0f} vs random policy {random:.0f}"
