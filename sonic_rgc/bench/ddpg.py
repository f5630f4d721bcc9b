"""DDPG update benchmark: ``python scripts/bench.py ddpg [--threads 1] [--blocks 15] [--block-updates 50]``.

Prints updates/s at batch 64 (the original DDPG's 400-300 networks, on a pendulum-sized problem:
3 observations, 1 action, a replay of 10^4 random transitions) of :meth:`DDPGAgent.update` beside a
plain eager PyTorch version of the same update (:class:`PlainDDPGUpdate`: separate replay arrays
gathered one by one, the per-parameter ``torch.optim.Adam``, ``actor_loss.backward()`` through the
critic, a Python loop of soft target updates), both from the same weights and batches. The two are
timed in alternating blocks in one process, so load from other processes biases both alike; the
figure is the ratio of the medians (the target: the agent at least 0.9x the reference).
"""

from __future__ import annotations

import argparse
import copy
import functools
import time
from collections.abc import Callable

import numpy as np
import torch

from sonic_rgc.controls.ddpg import DDPGAgent, DDPGConfig, Replay

OBS_DIM, ACTION_DIM, REPLAY_SIZE = 3, 1, 10_000


class PlainDDPGUpdate:
    """The DDPG update written plainly, from a copy of ``agent``'s networks and generator and of the
    ``replay`` it learns from (so its updates are the agent's, up to floating-point rounding: a test
    checks it)."""

    def __init__(self, agent: DDPGAgent, replay: Replay):
        cfg = self.config = agent.config
        self.actor, self.critic = copy.deepcopy(agent.actor), copy.deepcopy(agent.critic)
        self.actor_target = copy.deepcopy(agent.actor_target)
        self.critic_target = copy.deepcopy(agent.critic_target)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        weights = [p for n, p in self.critic.named_parameters() if n.endswith("weight")]
        biases = [p for n, p in self.critic.named_parameters() if n.endswith("bias")]
        self.critic_optimizer = torch.optim.Adam(
            [{"params": weights, "weight_decay": cfg.critic_weight_decay}, {"params": biases}],
            lr=cfg.critic_lr,
        )
        rows = replay.rows[: replay.size]
        o, a = agent.obs_dim, agent.action_dim
        self.obs, self.action, self.reward = (
            rows[:, :o].copy(),
            rows[:, o : o + a].copy(),
            rows[:, o + a].copy(),
        )
        self.next_obs, self.done = rows[:, o + a + 1 : 2 * o + a + 1].copy(), 1.0 - rows[:, -1]
        self.rng = copy.deepcopy(agent.rng)

    def update(self) -> float:
        cfg = self.config
        idx = self.rng.integers(0, len(self.obs), size=cfg.batch_size)
        obs, action = torch.as_tensor(self.obs[idx]), torch.as_tensor(self.action[idx])
        reward, next_obs = torch.as_tensor(self.reward[idx]), torch.as_tensor(self.next_obs[idx])
        done = torch.as_tensor(self.done[idx])
        with torch.no_grad():
            y = reward + cfg.gamma * (1.0 - done) * self.critic_target(next_obs, self.actor_target(next_obs))
        critic_loss = ((self.critic(obs, action) - y) ** 2).mean()
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        actor_loss = -self.critic(obs, self.actor(obs)).mean()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()
        for net, target in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
            for p, tp in zip(net.parameters(), target.parameters(), strict=True):
                tp.data.copy_(cfg.tau * p.data + (1.0 - cfg.tau) * tp.data)
        return critic_loss.item()


def filled_agent(
    config: DDPGConfig | None = None, seed: int = 0, size: int = REPLAY_SIZE
) -> tuple[DDPGAgent, Replay]:
    """An agent and a replay of ``size`` random pendulum-like transitions for it to learn from."""
    agent = DDPGAgent(OBS_DIM, ACTION_DIM, config, seed=seed)
    replay = Replay(OBS_DIM, ACTION_DIM, agent.config.replay_capacity)
    rng = np.random.default_rng(seed)
    for _ in range(size):
        replay.add(rng.uniform(-1, 1, OBS_DIM), rng.uniform(-1, 1, ACTION_DIM), float(rng.normal()),
                   rng.uniform(-1, 1, OBS_DIM), bool(rng.random() < 0.01))  # fmt: skip
    return agent, replay


def alternating_block_seconds(fns: list[Callable[[], object]], blocks: int, block_calls: int) -> list[float]:
    """Median seconds per call of each function, timed in alternating blocks of ``block_calls`` calls."""
    for fn in fns:  # warm-up: allocator, first-call paths
        for _ in range(block_calls):
            fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(blocks):
        for fn, record in zip(fns, times, strict=True):
            start = time.perf_counter()
            for _ in range(block_calls):
                fn()
            record.append((time.perf_counter() - start) / block_calls)
    return [float(np.median(t)) for t in times]


def update_rates(blocks: int = 15, block_updates: int = 50) -> dict[str, float]:
    """Updates/s of the agent and of the plain reference at batch 64, measured alternately in this
    process with the current torch thread count, and their ratio (agent / reference)."""
    agent, replay = filled_agent()
    plain = PlainDDPGUpdate(agent, replay)
    agent_s, plain_s = alternating_block_seconds(
        [functools.partial(agent.update, replay), plain.update], blocks, block_updates
    )
    return {"agent": 1.0 / agent_s, "reference": 1.0 / plain_s, "ratio": plain_s / agent_s}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="bench.py ddpg", description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, nargs="+", default=[1], help="torch thread counts to time")
    parser.add_argument("--blocks", type=int, default=15, help="timed blocks per path (median)")
    parser.add_argument("--block-updates", type=int, default=50, help="updates per timed block")
    args = parser.parse_args(argv)
    print(f"torch {torch.__version__} on cpu, batch {DDPGConfig().batch_size}, 400-300 networks, "
          f"median of {args.blocks} alternating blocks of {args.block_updates} updates")  # fmt: skip
    for threads in args.threads:
        torch.set_num_threads(threads)
        rates = update_rates(args.blocks, args.block_updates)
        print(
            f"threads {threads}: DDPGAgent.update {rates['agent']:7.0f} updates/s, "
            f"plain eager reference {rates['reference']:7.0f} updates/s, "
            f"{rates['ratio']:.2f}x the reference"
        )
