"""The Rainbow agent: batched acting, the learn step, its schedule, and exact checkpoints."""

from __future__ import annotations

import dataclasses
from contextlib import nullcontext

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from rainbow.config import RainbowConfig
from rainbow.errors import RainbowError
from rainbow.networks import RainbowNetwork
from rainbow.projection import categorical_projection
from rainbow.replay import ReplayBatch, ReplayBuffer


def resolve_device(device: str | torch.device) -> torch.device:
    """``auto`` = CUDA when available, else CPU; an unavailable CUDA request is a RainbowError."""
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        resolved = torch.device(device)
    except RuntimeError as exc:
        raise RainbowError(f"unknown device {device!r}; use 'auto', 'cpu' or 'cuda'") from exc
    if resolved.type == "cuda" and not torch.cuda.is_available():
        raise RainbowError(
            f"device {device!r} was requested but CUDA is not available (torch {torch.__version__}); "
            "use device='auto' or 'cpu', or install a CUDA build of torch"
        )
    return resolved


class RainbowAgent:
    """Online and target networks, Adam, the replay, and the agent-step schedule of updates.

    Seeding: ``seed`` fixes network initialisation, the noise generator, epsilon-greedy draws and
    replay sampling, so the same seed on the same device gives the same actions and updates.
    """

    def __init__(
        self,
        config: RainbowConfig,
        num_actions: int,
        obs_shape: tuple[int, int, int] = (4, 84, 84),
        device: str | torch.device = "auto",
        seed: int = 0,
    ) -> None:
        if num_actions <= 0:
            raise RainbowError(f"num_actions must be positive, got {num_actions}")
        self.config = config
        self.num_actions = num_actions
        self.obs_shape = tuple(int(d) for d in obs_shape)
        self.device = resolve_device(device)
        replay_seed, action_seed = np.random.SeedSequence(seed).generate_state(2)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.online = RainbowNetwork(config, num_actions, self.obs_shape)
        self.target = RainbowNetwork(config, num_actions, self.obs_shape)
        self.target.load_state_dict(self.online.state_dict())
        memory_format = torch.channels_last if config.channels_last else torch.contiguous_format
        for net in (self.online, self.target):
            net.to(self.device, memory_format=memory_format)
        self.target.requires_grad_(False)
        # fused Adam: one kernel per step; on this CPU 6 ms instead of 32 ms (foreach) for the contest net.
        self.optimizer = torch.optim.Adam(
            self.online.parameters(), lr=config.learning_rate, eps=config.adam_eps, fused=True
        )
        self.noise_generator = torch.Generator(device=self.device)
        self.noise_generator.manual_seed(seed)
        self.online.reset_noise(self.noise_generator)
        self.target.reset_noise(self.noise_generator)
        self.rng = np.random.default_rng(int(action_seed))
        self.replay = ReplayBuffer.from_config(config, self.obs_shape, seed=int(replay_seed))
        self.steps = 0
        self.updates = 0
        self.act_calls = 0

    # --- helpers -------------------------------------------------------------------------------
    def _autocast(self) -> torch.autocast | nullcontext:
        if not self.config.amp_bf16:
            return nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def _to_device(self, array: np.ndarray) -> torch.Tensor:
        """``array`` (host memory: the replay stays on the host) as a tensor on the agent's device.

        To a GPU it goes through page-locked (pinned) memory with a non-blocking copy: a copy from
        ordinary pageable memory first waits for every kernel queued on the stream, which would
        serialise the host's sampling with the update. torch's caching host allocator recycles the
        pinned blocks only once their copies are done, so no staging buffer is overwritten in flight.
        """
        tensor = torch.from_numpy(array)
        if self.device.type != "cuda":
            return tensor
        return tensor.pin_memory().to(self.device, non_blocking=True)

    def _tensor(self, frames: np.ndarray) -> torch.Tensor:
        tensor = self._to_device(frames)
        if self.config.channels_last:
            tensor = tensor.contiguous(memory_format=torch.channels_last)
        return tensor

    def epsilon(self) -> float:
        """Epsilon-greedy rate at the current agent step (0 with noisy nets)."""
        c = self.config
        if c.noisy:
            return 0.0
        fraction = 1.0 if c.epsilon_decay_steps == 0 else min(1.0, self.steps / c.epsilon_decay_steps)
        return c.epsilon_start + fraction * (c.epsilon_final - c.epsilon_start)

    # --- acting --------------------------------------------------------------------------------
    def act(self, obs: np.ndarray, greedy: bool = False) -> np.ndarray:
        """Actions [N] int64 for a batch of observations [N, *obs_shape] uint8.

        greedy: noisy layers use their mean weights and epsilon is 0 (evaluation). Otherwise, before
        learning starts and with ``random_warmup``, the actions are uniformly random.
        """
        obs = np.asarray(obs)
        if obs.ndim != 4 or obs.shape[1:] != self.obs_shape or obs.dtype != np.uint8:
            raise RainbowError(
                f"act expects uint8 observations of shape (N, {', '.join(map(str, self.obs_shape))}), "
                f"got {obs.dtype} of shape {obs.shape}"
            )
        if not greedy and self.config.random_warmup and self.steps < self.config.learning_starts_steps:
            return self.rng.integers(self.num_actions, size=len(obs)).astype(np.int64)
        if not greedy:
            if self.config.noisy and self.act_calls % self.config.noise_resample_period_steps == 0:
                self.online.reset_noise(self.noise_generator)
            self.act_calls += 1
        with torch.inference_mode(), self._autocast():
            self.online.train(not greedy)
            q = self.online.q_values(self._tensor(obs))
            self.online.train()
        actions = q.argmax(dim=1).cpu().numpy().astype(np.int64)
        if not greedy and not self.config.noisy:
            explore = self.rng.random(len(actions)) < self.epsilon()
            actions[explore] = self.rng.integers(self.num_actions, size=int(explore.sum()))
        return actions

    def seed_acting(self, seed: int) -> None:
        """Reseed the generators acting draws from (noise samples, epsilon and warm-up actions), so an
        evaluation of a loaded agent is reproducible from its own seed."""
        self.noise_generator.manual_seed(int(seed))
        self.rng = np.random.default_rng(int(seed))

    # --- learning ------------------------------------------------------------------------------
    def learn(self, batch: ReplayBatch | None = None) -> dict[str, float]:
        """One update on a replay sample (or on the given batch): loss, gradient step, priorities."""
        if batch is None:
            batch = self.replay.sample(self.config.batch_size, step=self.steps)
        self.online.reset_noise(self.noise_generator)
        self.target.reset_noise(self.noise_generator)
        obs, next_obs = self._tensor(batch.obs), self._tensor(batch.next_obs)
        actions = self._to_device(batch.actions)
        returns = self._to_device(batch.returns)
        discounts = self._to_device(batch.discounts)
        weights = self._to_device(batch.weights)
        rows = torch.arange(actions.shape[0], device=self.device)
        if self.config.distributional:
            losses, q_taken = self._distributional_losses(obs, next_obs, actions, returns, discounts, rows)
        else:
            losses, q_taken = self._scalar_losses(obs, next_obs, actions, returns, discounts, rows)
        loss = (weights * losses).mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.config.max_grad_norm is not None:
            grad_norm = float(nn.utils.clip_grad_norm_(self.online.parameters(), self.config.max_grad_norm))
        else:
            grad_norm = float(nn.utils.get_total_norm([p.grad for p in self.online.parameters()]))
        self.optimizer.step()
        self.replay.update_priorities(batch.indices, losses.detach().cpu().numpy())
        self.updates += 1
        return {"loss": float(loss.detach()), "q_taken": float(q_taken), "grad_norm": grad_norm}

    def _next_actions(self, next_obs: torch.Tensor, target_out: torch.Tensor) -> torch.Tensor:
        """Double Q: the online network picks the bootstrap action; otherwise the target network."""
        values = self.online(next_obs) if self.config.double_q else target_out
        if self.config.distributional:
            values = (values.exp() * self.online.support).sum(-1)
        return values.argmax(dim=1)

    def _distributional_losses(self, obs, next_obs, actions, returns, discounts, rows):
        with self._autocast():
            log_probs = self.online(obs)[rows, actions]
        with torch.no_grad(), self._autocast():
            target_log_probs = self.target(next_obs)
            next_actions = self._next_actions(next_obs, target_log_probs)
        next_probs = target_log_probs[rows, next_actions].exp()
        projected = categorical_projection(next_probs, returns, discounts, self.online.support)
        losses = -(projected * log_probs).sum(-1)
        q_taken = (log_probs.detach().exp() * self.online.support).sum(-1).mean()
        return losses, q_taken

    def _scalar_losses(self, obs, next_obs, actions, returns, discounts, rows):
        with self._autocast():
            q = self.online(obs)[rows, actions]
        with torch.no_grad(), self._autocast():
            target_q = self.target(next_obs)
            next_actions = self._next_actions(next_obs, target_q)
        targets = returns + discounts * target_q[rows, next_actions].float()
        losses = F.huber_loss(q, targets, reduction="none", delta=self.config.huber_delta)
        return losses, q.detach().mean()

    def sync_target(self) -> None:
        """Copy the online network's weights into the target network."""
        self.target.load_state_dict(self.online.state_dict())

    def step(self, num_env_steps: int = 1) -> list[dict[str, float]]:
        """Advance the agent-step counter by ``num_env_steps`` (one per environment that acted) and run
        the learn steps and target syncs that fall due: an update at every multiple of
        update_period_steps from learning_starts_steps on (skipped while the replay holds fewer than a
        batch), a target sync at every multiple of target_update_steps."""
        if num_env_steps < 0:
            raise RainbowError(f"num_env_steps must be non-negative, got {num_env_steps}")
        c = self.config
        before, self.steps = self.steps, self.steps + num_env_steps
        metrics: list[dict[str, float]] = []
        if self.steps >= c.learning_starts_steps:
            start = max(before, c.learning_starts_steps - 1)
            due = self.steps // c.update_period_steps - start // c.update_period_steps
            if len(self.replay) >= c.batch_size:
                metrics = [self.learn() for _ in range(due)]
        if self.steps // c.target_update_steps > before // c.target_update_steps:
            self.sync_target()
        return metrics

    # --- checkpoints ---------------------------------------------------------------------------
    def state_dict(self, include_replay: bool = False) -> dict:
        """Networks, optimizer, counters and RNG states (plus the replay if asked); only tensors and
        Python primitives, so ``torch.load(weights_only=True)`` reads it."""
        state = {
            "config": dataclasses.asdict(self.config),
            "num_actions": self.num_actions,
            "obs_shape": list(self.obs_shape),
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "steps": self.steps,
            "updates": self.updates,
            "act_calls": self.act_calls,
            "noise_generator": self.noise_generator.get_state(),
            "rng": self.rng.bit_generator.state,
        }
        if include_replay:
            state["replay"] = self.replay.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore from state_dict(); the action count and observation shape must match."""
        if state["num_actions"] != self.num_actions or tuple(state["obs_shape"]) != self.obs_shape:
            raise RainbowError(
                f"checkpoint is for {state['num_actions']} actions and obs_shape "
                f"{tuple(state['obs_shape'])}, "
                f"this agent has {self.num_actions} and {self.obs_shape}"
            )
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.steps, self.updates, self.act_calls = state["steps"], state["updates"], state["act_calls"]
        self.noise_generator.set_state(state["noise_generator"])
        self.rng.bit_generator.state = state["rng"]
        if "replay" in state:
            self.replay.load_state_dict(state["replay"])
