"""DDPG (Lillicrap et al. 2015, "Continuous control with deep reinforcement learning"), low-dimensional.

The paper's agents all use DDPG "with the hyperparameters proposed in the original paper"; those are
the defaults of :class:`DDPGConfig`, each field saying where it comes from. Batch normalisation, which
the original paper used on low-dimensional inputs too, is **not** used: every observation of this
track is already of order one (cosines, sines, speeds of a few units, positions of a metre), the
paper under reproduction calls it optional, and without it acting and learning see the same network
function (no train/eval mode to keep apart in the state dict).

The agent knows nothing of curricula or tasks, and holds no memory: a loop owns the :class:`Replay`,
acts (:meth:`DDPGAgent.act`), stores each transition (:meth:`Replay.add`), calls
:meth:`DDPGAgent.update` with its replay on its own schedule and resets the exploration noise at each
episode start (:meth:`DDPGAgent.reset_noise`). Evaluation episodes act with ``explore=False`` and
touch neither the noise nor the replay, so RgC's paired evaluations before and after training differ
only by the updates made in between.

Speed. At these sizes (a 400-300 MLP, batch 64) an update is a few small matrix products, so the time
goes to per-operator overhead. One update is: one gather of the batch from a single contiguous numpy
ring (one row per transition), the critic step, the actor step with gradients taken for the actor's
parameters only (``torch.autograd.grad``: no critic gradients computed and thrown away), single-kernel
("fused") Adam steps and one ``torch._foreach_lerp_`` for all four target networks' soft updates.
``sonic_rgc.bench.ddpg`` times it against a plain eager version of the same update.
Torch's thread count is the caller's: at these sizes one thread is fastest on a small CPU (the bench
prints both), and setting it is a process-wide choice the agent should not make behind a loop's back.
Subnormal floats are flushed to zero (``DDPGConfig.flush_denormal``, measured there).

``state_dict`` / ``load_state_dict`` are exact: networks, targets, both optimizers, the OU noise's
state, the sampling generator and the update count, so a restored agent, given the restored replay
(:meth:`Replay.state_dict`), takes the same next actions and makes the same next updates. Everything
is tensors and primitives, so the dicts load with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from sonic_rgc.errors import CheckpointError, ConfigError, check_fraction, check_number, check_positive_int

STATE_VERSION = 1
"""Layout version of :meth:`DDPGAgent.state_dict`; another version is refused on load."""


@dataclass(frozen=True)
class DDPGConfig:
    """Every DDPG hyperparameter; the defaults are Lillicrap et al.'s for low-dimensional inputs."""

    hidden: tuple[int, int] = (400, 300)
    """Hidden units of the actor's and the critic's two layers (ReLU), the original's 400 and 300."""
    actor_lr: float = 1e-4
    """Adam learning rate of the actor (the original's 1e-4)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic (the original's 1e-3)."""
    critic_weight_decay: float = 1e-2
    """L2 weight decay of the critic (the original's 1e-2), added to the gradient as Adam's coupled
    ``weight_decay`` on the critic's weight matrices; biases are not decayed (a bias is an offset, not
    a capacity, and decaying it would pull the Q values towards 0 for nothing)."""
    gamma: float = 0.99
    """Discount factor (the original's 0.99). Truncated episodes bootstrap; terminated ones do not."""
    tau: float = 1e-3
    """Soft target update rate: ``target <- (1 - tau) target + tau online`` after every update."""
    batch_size: int = 64
    """Minibatch size of an update (the original's 64), drawn uniformly with replacement."""
    replay_capacity: int = 1_000_000
    """Transitions the replay holds (the original's 10^6); the oldest are overwritten (a ring)."""
    ou_theta: float = 0.15
    """Ornstein-Uhlenbeck noise's mean reversion (the original's 0.15)."""
    ou_sigma: float = 0.2
    """Ornstein-Uhlenbeck noise's scale (the original's 0.2), in units of the action range [-1, 1]."""
    ou_dt: float = 1.0
    """Time step of the OU process, ``x += theta (0 - x) dt + sigma sqrt(dt) N(0, 1)`` per action: 1,
    the discrete process the original's parameters describe (one noise step per environment step)."""
    final_init: float = 3e-3
    """The actor's and critic's last layers are initialised uniformly in [-3e-3, 3e-3] (weights and
    biases; the original's), so initial actions and Q values are near 0; the other layers uniformly in
    ``[-1/sqrt(fan_in), 1/sqrt(fan_in)]`` (the original's)."""
    actor_preactivation_penalty: float = 0.0
    """Weight ``c`` of an L2 penalty on the actor's output before its tanh, ``z``: the actor minimises
    ``-mean Q(s, tanh z) + c mean(z^2)``. 0, the original's, has none. Why it exists: where the reward
    does not depend on the action (the cart-pole's +1 per step), the young critic's action gradient is
    noise of one sign over most states; Adam scales it to full-size steps, and the actor's output
    saturates at +-1 everywhere within about 2,000 updates (``|z|`` near 10 on the cart-pole), where
    tanh's gradient vanishes and the actor cannot come back when the critic learns. The penalty keeps
    ``z`` of order one (``tanh(2) = 0.96``: full force stays in reach)."""
    flush_denormal: bool = True
    """Have the CPU flush subnormal floats to zero (``torch.set_flush_denormal``, process-wide; set when
    the agent is built). Why: a ReLU unit that is dead on a batch gets an exact zero gradient, and Adam's
    first moment of its weights then decays by 0.9 per update into the subnormal range (below 1e-38)
    after about 800 updates, where x86 arithmetic is many times slower. On the default pendulum the
    updates of episodes 7-12 ran 3-5x slower without it, with the same returns. Not a learning choice:
    the values flushed are below 1e-38."""

    def __post_init__(self) -> None:
        if len(self.hidden) != 2:
            raise ConfigError(f"hidden must be two layer sizes, got {self.hidden!r}")
        for i, units in enumerate(self.hidden):
            check_positive_int(f"hidden[{i}]", units)
        check_number("actor_lr", self.actor_lr, minimum=0.0, inclusive=False)
        check_number("critic_lr", self.critic_lr, minimum=0.0, inclusive=False)
        check_number("critic_weight_decay", self.critic_weight_decay, minimum=0.0, inclusive=True)
        check_fraction("gamma", self.gamma, allow_zero=True)
        check_fraction("tau", self.tau)
        check_positive_int("batch_size", self.batch_size)
        check_positive_int("replay_capacity", self.replay_capacity)
        check_number("ou_theta", self.ou_theta, minimum=0.0, inclusive=True)
        check_number("ou_sigma", self.ou_sigma, minimum=0.0, inclusive=True)
        check_number("ou_dt", self.ou_dt, minimum=0.0, inclusive=False)
        check_number("final_init", self.final_init, minimum=0.0, inclusive=False)
        check_number("actor_preactivation_penalty", self.actor_preactivation_penalty, minimum=0.0,
                     inclusive=True)  # fmt: skip

    def replace(self, **changes: Any) -> DDPGConfig:
        """A copy with ``changes`` applied (and checked)."""
        return dataclasses.replace(self, **changes)


def _init_linear(layer: nn.Linear, bound: float | None, generator: torch.Generator) -> None:
    """Uniform in ``[-bound, bound]``, or ``[-1/sqrt(fan_in), 1/sqrt(fan_in)]`` when ``bound`` is None."""
    if bound is None:
        bound = 1.0 / math.sqrt(layer.in_features)
    with torch.no_grad():
        layer.weight.uniform_(-bound, bound, generator=generator)
        layer.bias.uniform_(-bound, bound, generator=generator)


class Actor(nn.Module):
    """``obs -> 400 -> 300 -> tanh``: a deterministic action in [-1, 1] per actuator."""

    def __init__(self, obs_dim: int, action_dim: int, config: DDPGConfig, generator: torch.Generator):
        super().__init__()
        h1, h2 = config.hidden
        self.fc1, self.fc2, self.out = nn.Linear(obs_dim, h1), nn.Linear(h1, h2), nn.Linear(h2, action_dim)
        _init_linear(self.fc1, None, generator)
        _init_linear(self.fc2, None, generator)
        _init_linear(self.out, config.final_init, generator)

    def preactivation(self, obs: torch.Tensor) -> torch.Tensor:
        """The output before the tanh (what ``DDPGConfig.actor_preactivation_penalty`` penalises)."""
        return self.out(F.relu(self.fc2(F.relu(self.fc1(obs)))))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.preactivation(obs))


class Critic(nn.Module):
    """``Q(obs, a)``: ``obs -> 400``, then ``[h, a] -> 300 -> 1`` (the action enters at the second layer,
    as in the original)."""

    def __init__(self, obs_dim: int, action_dim: int, config: DDPGConfig, generator: torch.Generator):
        super().__init__()
        h1, h2 = config.hidden
        self.fc1, self.fc2, self.out = (
            nn.Linear(obs_dim, h1),
            nn.Linear(h1 + action_dim, h2),
            nn.Linear(h2, 1),
        )
        _init_linear(self.fc1, None, generator)
        _init_linear(self.fc2, None, generator)
        _init_linear(self.out, config.final_init, generator)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        h = F.relu(self.fc1(obs))
        return self.out(F.relu(self.fc2(torch.cat([h, action], dim=1)))).squeeze(1)


class Replay:
    """A numpy ring of transitions, one float32 row each: ``[obs, action, reward, next_obs, not_done]``,
    so a batch is one fancy-indexing gather and one tensor (the columns are views of it)."""

    def __init__(self, obs_dim: int, action_dim: int, capacity: int):
        self.obs_dim, self.action_dim, self.capacity = obs_dim, action_dim, capacity
        self.width = 2 * obs_dim + action_dim + 2
        # np.zeros maps untouched pages lazily, so a 10^6 ring costs memory only as it fills.
        self.rows = np.zeros((capacity, self.width), dtype=np.float32)
        self.size = 0
        self.position = 0

    def write_row(self, row: np.ndarray, obs: np.ndarray, action: np.ndarray, reward: float,
                  next_obs: np.ndarray, terminated: bool) -> None:  # fmt: skip
        """Lay one transition out in ``row`` (a view into the ring, or a row of a staging array)."""
        o, a = self.obs_dim, self.action_dim
        row[:o] = obs
        row[o : o + a] = action
        row[o + a] = reward
        row[o + a + 1 : 2 * o + a + 1] = next_obs
        row[-1] = 0.0 if terminated else 1.0

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
            terminated: bool) -> None:  # fmt: skip
        self.write_row(self.rows[self.position], obs, action, reward, next_obs, terminated)
        self._advance()

    def add_rows(self, rows: np.ndarray) -> None:
        """Store transitions already laid out by :meth:`write_row`, in order."""
        for row in rows:
            self.rows[self.position] = row
            self._advance()

    def _advance(self) -> None:
        self.position = (self.position + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def split(self, batch: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The columns of a gathered batch: obs, action, reward, next_obs, not_done (views)."""
        return split_rows(batch, self.obs_dim, self.action_dim)

    def rows_of(
        self, transitions: list[tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]]
    ) -> np.ndarray:
        """Transitions ``(obs, action, reward, next_obs, terminated)`` as rows (one float32 row each),
        for :meth:`DDPGAgent.td_errors` and :meth:`add_rows`."""
        rows = np.zeros((len(transitions), self.width), dtype=np.float32)
        for row, transition in zip(rows, transitions, strict=True):
            self.write_row(row, *transition)
        return rows

    def state_dict(self) -> dict[str, Any]:
        """The stored rows and the ring's position (tensors and primitives)."""
        rows = torch.from_numpy(self.rows[: self.size].copy())
        return {"rows": rows, "size": self.size, "position": self.position}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output into this ring (of the same width)."""
        size = int(state["size"])
        self.rows[:size] = state["rows"].numpy()  # rows past size are never sampled
        self.size, self.position = size, int(state["position"])


def split_rows(batch: torch.Tensor, obs_dim: int, action_dim: int) -> tuple[torch.Tensor, ...]:
    """The columns of replay rows: obs, action, reward, next_obs, not_done (views)."""
    o, a = obs_dim, action_dim
    return (batch[:, :o], batch[:, o : o + a], batch[:, o + a], batch[:, o + a + 1 : 2 * o + a + 1],
            batch[:, -1])  # fmt: skip


class DDPGAgent:
    """DDPG: a deterministic actor, a Q critic, their soft targets and OU noise; seeded. It learns from
    the loop's :class:`Replay` (:meth:`update`).

    Actions are in [-1, 1] per actuator (the controls envs scale them to torques and forces).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        config: DDPGConfig | None = None,
        *,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        self.config = config if config is not None else DDPGConfig()
        self.obs_dim = check_positive_int("obs_dim", obs_dim)
        self.action_dim = check_positive_int("action_dim", action_dim)
        self.device = torch.device(device)
        if self.config.flush_denormal:
            torch.set_flush_denormal(True)
        generator = torch.Generator().manual_seed(int(seed))
        cfg = self.config
        self.actor = Actor(obs_dim, action_dim, cfg, generator).to(self.device)
        self.critic = Critic(obs_dim, action_dim, cfg, generator).to(self.device)
        self.actor_target = Actor(obs_dim, action_dim, cfg, generator).to(self.device)
        self.critic_target = Critic(obs_dim, action_dim, cfg, generator).to(self.device)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        for p in (*self.actor_target.parameters(), *self.critic_target.parameters()):
            p.requires_grad_(False)
        fused = self.device.type in ("cpu", "cuda")
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, fused=fused)
        weights = [p for n, p in self.critic.named_parameters() if n.endswith("weight")]
        biases = [p for n, p in self.critic.named_parameters() if n.endswith("bias")]
        self.critic_optimizer = torch.optim.Adam(
            [
                {"params": weights, "weight_decay": cfg.critic_weight_decay},
                {"params": biases, "weight_decay": 0.0},
            ],
            lr=cfg.critic_lr,
            fused=fused,
        )
        self._actor_params = list(self.actor.parameters())
        self._online = [*self._actor_params, *self.critic.parameters()]
        self._targets = [*self.actor_target.parameters(), *self.critic_target.parameters()]
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
        self.noise = np.zeros(action_dim)
        self.updates = 0

    # --- acting -------------------------------------------------------------------------------------

    def reset_noise(self) -> None:
        """Start the OU process again at 0: call at the start of every training episode."""
        self.noise = np.zeros(self.action_dim)

    def act(self, obs: np.ndarray, *, explore: bool) -> np.ndarray:
        """The actor's action for one observation, plus the next OU noise step if ``explore``, clipped
        to [-1, 1] (float32, shape ``(action_dim,)``). ``explore=False`` draws nothing."""
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device).view(1, -1)
            action = self.actor(x)[0].cpu().numpy().astype(np.float64)
        if explore:
            cfg = self.config
            step = self.rng.standard_normal(self.action_dim)
            self.noise = (
                self.noise
                - cfg.ou_theta * self.noise * cfg.ou_dt
                + cfg.ou_sigma * math.sqrt(cfg.ou_dt) * step
            )
            action = action + self.noise
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    # --- learning -----------------------------------------------------------------------------------

    def update(self, replay: Replay) -> dict[str, float]:
        """One DDPG update on a uniform minibatch of ``replay``: critic step, actor step, soft target
        updates. The minibatch is drawn from the agent's own generator, so the agent's state and the
        replay's contents fix the update.

        Returns the critic's loss and the actor's (``-mean Q``, without the pre-tanh penalty) as floats.
        The replay must hold at least one batch: when a loop starts learning is the loop's choice.
        """
        cfg = self.config
        if replay.size < cfg.batch_size:
            raise RuntimeError(
                f"DDPGAgent.update: the replay holds {replay.size} transitions, fewer than a batch "
                f"({cfg.batch_size}); store more before updating"
            )
        indices = self.rng.integers(0, replay.size, size=cfg.batch_size)
        batch = torch.from_numpy(replay.rows[indices]).to(self.device, non_blocking=True)
        obs, action, reward, next_obs, not_done = split_rows(batch, self.obs_dim, self.action_dim)
        with torch.no_grad():
            target = reward + cfg.gamma * not_done * self.critic_target(next_obs, self.actor_target(next_obs))
        critic_loss = F.mse_loss(self.critic(obs, action), target)
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optimizer.step()
        preactivation = self.actor.preactivation(obs)
        actor_loss = -self.critic(obs, torch.tanh(preactivation)).mean()
        objective = actor_loss
        if cfg.actor_preactivation_penalty:
            objective = actor_loss + cfg.actor_preactivation_penalty * preactivation.square().mean()
        grads = torch.autograd.grad(objective, self._actor_params)
        for p, g in zip(self._actor_params, grads, strict=True):
            p.grad = g
        self.actor_optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(self._targets, self._online, cfg.tau)
        self.updates += 1
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item()}

    def td_errors(self, rows: np.ndarray) -> np.ndarray:
        """The absolute one-step TD error ``|r + gamma Q'(s', mu'(s')) - Q(s, a)|`` of each transition
        (rows laid out as the replay's, see :meth:`Replay.rows_of`), without gradients: PLR's
        ``"td_abs"`` learning-potential score of an episode is their mean."""
        cfg = self.config
        with torch.no_grad():
            batch = torch.from_numpy(np.ascontiguousarray(rows, dtype=np.float32)).to(self.device)
            obs, action, reward, next_obs, not_done = split_rows(batch, self.obs_dim, self.action_dim)
            target = reward + cfg.gamma * not_done * self.critic_target(next_obs, self.actor_target(next_obs))
            return (target - self.critic(obs, action)).abs().cpu().numpy().astype(np.float64)

    # --- state --------------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly but the replay, which is the loop's (see the module
        docstring); tensors and primitives."""
        return {
            "version": STATE_VERSION,
            "config": dataclasses.asdict(self.config),
            "dims": [self.obs_dim, self.action_dim],
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "noise": [float(x) for x in self.noise],
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output; a state of another version, config or size is refused.
        (A replay saved inside the state, as older checkpoints hold it, is the loop's to restore.)"""
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise CheckpointError(
                f"DDPG state: expected version {STATE_VERSION}, got {state.get('version')!r}"
            )
        saved = dict(state["config"])
        saved["hidden"] = tuple(saved["hidden"])
        if saved != dataclasses.asdict(self.config) or list(state["dims"]) != [self.obs_dim, self.action_dim]:
            raise CheckpointError(
                f"DDPG state: saved for dims {state['dims']} and config {saved}, but this agent has dims "
                f"{[self.obs_dim, self.action_dim]} and config {dataclasses.asdict(self.config)}"
            )
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = dict(state["rng"])
        self.rng = rng
        self.noise = np.asarray(state["noise"], dtype=np.float64)
        self.updates = int(state["updates"])
