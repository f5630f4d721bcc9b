"""Rainbow hyperparameters: one documented dataclass and its named presets.

Intervals carry their unit: ``*_steps`` are agent steps (one action of one environment; with N
environments in parallel, one vectorised step is N agent steps), ``*_updates`` are learn steps.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

from rainbow.errors import RainbowError


@dataclass(frozen=True)
class RainbowConfig:
    """Every hyperparameter of the Rainbow agent, its replay and its networks.

    The defaults are the ``contest`` preset (the Retro Contest's joint Rainbow baseline).
    Each Rainbow component can be switched off for ablations.
    """

    # --- network -------------------------------------------------------------------------------
    encoder: Literal["nature", "small"] = "nature"
    """Convolutional encoder: ``nature`` (32x8 s4, 64x4 s2, 64x3 s1) or ``small`` (16x8 s4, 32x4 s2,
    32x3 s1, about a quarter of the compute, for CPU experiments)."""
    hidden_size: int = 512
    """Width of the dense layer between the encoder and the output heads."""
    dueling: bool = True
    """Dueling head (value + mean-centred advantage); off gives a single advantage-free head."""
    distributional: bool = True
    """C51 distributional head and cross-entropy loss; off gives scalar Q-values and a Huber loss."""
    num_atoms: int = 51
    """Atoms of the categorical return distribution (distributional only)."""
    v_min: float = -200.0
    """Lowest atom of the support, in the units of the rewards the agent is given (after any scaling)."""
    v_max: float = 200.0
    """Highest atom of the support, in the units of the rewards the agent is given (after any scaling)."""
    huber_delta: float = 1.0
    """Huber-loss threshold of the scalar (non-distributional) loss."""

    # --- exploration ---------------------------------------------------------------------------
    noisy: bool = True
    """Factorised-Gaussian noisy dense layers for exploration; off gives epsilon-greedy acting."""
    noisy_sigma0: float = 0.5
    """Initial noise scale sigma0 of the noisy layers (sigma = sigma0 / sqrt(fan_in))."""
    noise_resample_period_steps: int = 1
    """The online network draws fresh noise for acting every this many act() calls (one call acts
    for every environment of the batch with one shared noise sample). learn() always draws fresh noise
    for the online and the target network before its forward passes."""
    epsilon_start: float = 1.0
    """Epsilon-greedy (noisy off only): exploration rate at agent step 0."""
    epsilon_final: float = 0.01
    """Epsilon-greedy (noisy off only): exploration rate after the decay."""
    epsilon_decay_steps: int = 250_000
    """Epsilon-greedy (noisy off only): agent steps of the linear decay from start to final."""

    # --- targets -------------------------------------------------------------------------------
    gamma: float = 0.99
    """Discount factor per agent step."""
    n_step: int = 3
    """Multi-step return length (1 = one-step returns, i.e. multi-step off)."""
    double_q: bool = True
    """Double Q: the online network picks the next action, the target network evaluates it."""
    bootstrap_on_truncation: bool = True
    """Bootstrap from the last observation when an episode is cut by a time limit. False treats a
    truncation as a terminal, as the contest baseline did."""

    # --- optimisation --------------------------------------------------------------------------
    learning_rate: float = 1e-4
    """Adam learning rate."""
    adam_eps: float = 1.5e-4
    """Adam epsilon."""
    batch_size: int = 32
    """Transitions per learn step."""
    max_grad_norm: float | None = None
    """Clip the global gradient norm to this value; None disables clipping (the contest baseline did
    not clip)."""

    # --- schedule ------------------------------------------------------------------------------
    learning_starts_steps: int = 20_000
    """No learn step before this many agent steps (and never before the replay holds a batch)."""
    random_warmup: bool = True
    """Act uniformly at random until ``learning_starts_steps`` (Dopamine's warm-up), so the first
    replay holds varied data; False acts with the untrained network from the start (Kaixhin/Rainbow),
    whose near-constant choice can keep a whole run from ever seeing a reward."""
    update_period_steps: int = 1
    """One learn step every this many agent steps (1 = one update per agent step)."""
    target_update_steps: int = 8_192
    """Copy the online network into the target network every this many agent steps."""

    # --- replay --------------------------------------------------------------------------------
    replay_capacity: int = 500_000
    """Replay size in frame slots: one 84x84 frame per transition plus one final frame per episode."""
    prioritized: bool = True
    """Proportional prioritized replay; off gives uniform sampling and unit importance weights."""
    priority_alpha: float = 0.5
    """Priority exponent alpha: P(i) is proportional to (loss_i + priority_epsilon) ** alpha."""
    priority_beta: float = 0.4
    """Importance-weight exponent beta at agent step 0."""
    priority_beta_final: float = 0.4
    """Importance-weight exponent beta after the annealing."""
    priority_beta_anneal_steps: int = 0
    """Agent steps of the linear beta annealing (0 = beta held at priority_beta)."""
    priority_epsilon: float = 0.1
    """Added to each loss before the exponent, so that no transition gets priority zero."""

    # --- performance ---------------------------------------------------------------------------
    channels_last: bool = False
    """Run the convolutions in channels-last memory format."""
    amp_bf16: bool = False
    """bfloat16 autocast for the forward passes on CPU (AMX) and CUDA; the loss stays in fp32."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise RainbowError naming the first field with an impossible value."""
        positive_ints = (
            "hidden_size",
            "num_atoms",
            "noise_resample_period_steps",
            "n_step",
            "batch_size",
            "update_period_steps",
            "target_update_steps",
            "replay_capacity",
        )
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise RainbowError(f"{name} must be a positive integer, got {value!r}")
        for name in ("learning_starts_steps", "epsilon_decay_steps", "priority_beta_anneal_steps"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise RainbowError(f"{name} must be a non-negative integer, got {value!r}")
        if self.encoder not in ("nature", "small"):
            raise RainbowError(f"encoder must be 'nature' or 'small', got {self.encoder!r}")
        if self.distributional and self.num_atoms < 2:
            raise RainbowError(f"num_atoms must be at least 2, got {self.num_atoms}")
        if not self.v_min < self.v_max:
            raise RainbowError(f"v_min must be below v_max, got v_min={self.v_min}, v_max={self.v_max}")
        if not 0.0 <= self.gamma <= 1.0:
            raise RainbowError(f"gamma must be in [0, 1], got {self.gamma}")
        for name in ("learning_rate", "adam_eps", "huber_delta", "priority_epsilon"):
            if not getattr(self, name) > 0:
                raise RainbowError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.noisy_sigma0 < 0:
            raise RainbowError(f"noisy_sigma0 must be non-negative, got {self.noisy_sigma0}")
        if self.max_grad_norm is not None and not self.max_grad_norm > 0:
            raise RainbowError(f"max_grad_norm must be positive or None, got {self.max_grad_norm}")
        for name in ("epsilon_start", "epsilon_final", "priority_beta", "priority_beta_final"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise RainbowError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.priority_alpha < 0:
            raise RainbowError(f"priority_alpha must be non-negative, got {self.priority_alpha}")

    def replace(self, **changes: object) -> RainbowConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


CONTEST = RainbowConfig()
"""The Retro Contest's joint Rainbow baseline (anyrl-py), as the paper reuses it: Nature CNN, dueling,
noisy dense layers (sigma0 0.5), C51 on [-200, 200], double Q, 3-step returns, gamma 0.99, Adam 1e-4
(eps 1.5e-4), batch 32, PER 500k (alpha 0.5, beta 0.4 constant, epsilon 0.1), learning from 20k
steps, one update per agent step, target sync every 8,192 steps, truncation bootstrapped (set
``bootstrap_on_truncation=False`` for the baseline's exact treatment)."""

HESSEL = RainbowConfig(
    v_min=-10.0,
    v_max=10.0,
    learning_rate=6.25e-5,
    update_period_steps=4,
    target_update_steps=8_000,
    learning_starts_steps=20_000,
    replay_capacity=1_000_000,
    priority_beta_final=1.0,
    priority_beta_anneal_steps=50_000_000,
    priority_epsilon=1e-6,
)
"""Hessel et al. (2018), Atari Rainbow: lr 6.25e-5, support [-10, 10], an update every 4 agent steps,
target every 32K frames (8K steps), learning from 80K frames (20K steps), replay 1M, beta 0.4 -> 1
over the 200M-frame (50M-step) run. Rewards are expected clipped to [-1, 1], as in the paper."""

CPU = RainbowConfig(
    encoder="small",
    hidden_size=256,
    v_min=-1000.0,
    v_max=1000.0,
    learning_rate=2.5e-4,
    max_grad_norm=10.0,
    learning_starts_steps=1_000,
    update_period_steps=2,
    target_update_steps=2_000,
    replay_capacity=100_000,
)
"""Short experiments on two CPU cores (runs of 10k-100k agent steps). The small encoder and 256
hidden units cut a learn step to about a third of the contest network's compute (1.1 vs 3.4 GFLOP).
The support [-1000, 1000] covers the unscaled contest reward's discounted returns (a running agent
earns 5-20 per step, so returns reach the hundreds to thousands at gamma 0.99); the contest's
[-200, 200] saturates there, and a saturated support cannot tell running from standing at a wall.
One update every 2 agent steps, learning from 1k steps (random actions until then) and a target
sync every 2k steps make a 12k-step run do 5.5k updates. The larger lr (2.5e-4, Nature DQN's) and
gradient clipping at 10 suit so few updates. Measured on this project's 2-core machine, Joint on
two synthetic levels for 12k steps (stall limit 150): the noisy policy scores 2.0x and 2.9x the
random policy (seeds 0 and 1), see tests/test_train_learning.py."""


PRESETS: dict[str, RainbowConfig] = {"contest": CONTEST, "hessel": HESSEL, "cpu": CPU}
"""The named presets."""


def get_preset(name: str) -> RainbowConfig:
    """The preset called ``name``; RainbowError listing the valid names otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise RainbowError(
            f"unknown Rainbow preset {name!r}; choose one of: {', '.join(sorted(PRESETS))}"
        ) from None
