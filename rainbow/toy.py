"""Catch: a small pixel task for tests and the demo, and a short Rainbow training loop on it.

A ball falls one row per step from a random column of the top row; a paddle on the bottom row moves
left, stays or moves right. Catching the ball gives +1, missing it -1, and the episode ends. The
board is 5 columns x 7 rows, so the paddle can always reach the ball: the optimal return is 1.
Frames are 84x84 uint8 and observations 4-frame stacks, built at reset from 4 copies of the first
frame as FrameStack does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from rainbow.agent import RainbowAgent, replay_for
from rainbow.config import RainbowConfig, get_preset

COLUMNS = 5
ROWS = 7
CELL_PIXELS = 12
FRAME_SIZE = 84
STACK = 4
OPTIMAL_RETURN = 1.0


class CatchEnv(gym.Env):
    """Catch rendered to 84x84 frames with a 4-frame stack; actions 0 left, 1 stay, 2 right."""

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(0, 255, (STACK, FRAME_SIZE, FRAME_SIZE), np.uint8)
        self.action_space = gym.spaces.Discrete(3)
        self._stack = np.zeros((STACK, FRAME_SIZE, FRAME_SIZE), dtype=np.uint8)
        self._ball_row = self._ball_col = self._paddle = 0

    def _frame(self) -> np.ndarray:
        frame = np.zeros((FRAME_SIZE, FRAME_SIZE), dtype=np.uint8)
        left = (FRAME_SIZE - COLUMNS * CELL_PIXELS) // 2

        def fill(row: int, col: int) -> None:
            y, x = row * CELL_PIXELS, left + col * CELL_PIXELS
            frame[y : y + CELL_PIXELS, x : x + CELL_PIXELS] = 255

        fill(self._ball_row, self._ball_col)
        fill(ROWS - 1, self._paddle)
        return frame

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._ball_row = 0
        self._ball_col = int(self.np_random.integers(COLUMNS))
        self._paddle = COLUMNS // 2
        self._stack[:] = self._frame()
        return self._stack.copy(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._paddle = int(np.clip(self._paddle + int(action) - 1, 0, COLUMNS - 1))
        self._ball_row += 1
        terminated = self._ball_row == ROWS - 1
        reward = (1.0 if self._paddle == self._ball_col else -1.0) if terminated else 0.0
        self._stack = np.roll(self._stack, -1, axis=0)
        self._stack[-1] = self._frame()
        return self._stack.copy(), reward, terminated, False, {}


TOY_CONFIG = get_preset("cpu").replace(
    hidden_size=128,
    v_min=-2.0,
    v_max=2.0,
    learning_rate=5e-4,
    learning_starts_transitions=500,
    target_update_steps=250,
    replay_capacity=20_000,
    noisy_sigma0=0.2,
)
"""The cpu preset adjusted to Catch: support [-2, 2] for returns in [-1, 1], early learning, frequent
target syncs, a faster lr and a smaller initial noise for a task this short (an update every 4
agent steps, as in the cpu preset: 3,000 steps are about 625 updates)."""


@dataclass
class ToyResult:
    """Outcome of train_toy: mean returns over the evaluation episodes."""

    greedy_return: float
    random_return: float
    optimal_return: float
    agent_steps: int
    updates: int
    seconds: float


def evaluate(policy, episodes: int, seed: int) -> float:
    """Mean return of ``policy(obs_batch) -> actions`` on ``episodes`` Catch episodes run together."""
    envs = [CatchEnv() for _ in range(episodes)]
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    returns = np.zeros(episodes)
    for _ in range(ROWS - 1):
        actions = policy(obs)
        results = [env.step(int(a)) for env, a in zip(envs, actions, strict=True)]
        obs = np.stack([r[0] for r in results])
        returns += [r[1] for r in results]
    return float(returns.mean())


def train_toy(
    config: RainbowConfig = TOY_CONFIG,
    agent_steps: int = 3_000,
    num_envs: int = 4,
    seed: int = 0,
    eval_episodes: int = 100,
    progress: bool = False,
) -> ToyResult:
    """Train a Rainbow agent on Catch with ``num_envs`` parallel envs writing through to replay."""
    start = time.perf_counter()
    agent = RainbowAgent(
        config, num_actions=3, obs_shape=(STACK, FRAME_SIZE, FRAME_SIZE), device="cpu", seed=seed
    )
    replay = replay_for(agent)
    envs = [CatchEnv() for _ in range(num_envs)]
    obs = np.stack([env.reset(seed=seed * 1000 + i)[0] for i, env in enumerate(envs)])
    handles = [replay.start_episode(o) for o in obs]
    bar = tqdm(total=agent_steps, disable=not progress, desc="catch", unit="step")
    recent: list[float] = []
    while agent.steps < agent_steps:
        actions = agent.act(obs)
        for i, env in enumerate(envs):
            next_obs, reward, terminated, truncated, _ = env.step(int(actions[i]))
            replay.add(handles[i], int(actions[i]), reward, next_obs, terminated, truncated)
            if terminated or truncated:
                recent = [*recent[-99:], reward]
                next_obs, _ = env.reset()
                handles[i] = replay.start_episode(next_obs)
            obs[i] = next_obs
        metrics = agent.learn_on_schedule(replay, num_envs)
        bar.update(num_envs)
        if metrics and recent:
            bar.set_postfix(loss=f"{metrics[-1]['loss']:.3f}", ret100=f"{np.mean(recent):+.2f}")
    bar.close()
    rng = np.random.default_rng(seed)
    return ToyResult(
        greedy_return=evaluate(lambda o: agent.act(o, greedy=True), eval_episodes, seed=10_000),
        random_return=evaluate(lambda o: rng.integers(3, size=len(o)), eval_episodes, seed=10_000),
        optimal_return=OPTIMAL_RETURN,
        agent_steps=agent.steps,
        updates=agent.updates,
        seconds=time.perf_counter() - start,
    )
