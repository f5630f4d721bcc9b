"""Everything that makes an environment: backends, the contest preprocessing, subprocess workers.

``make_env(level, backend="retro"|"synthetic", seed=..., **options)`` returns a Gymnasium env with
uint8 ``(4, 84, 84)`` observations and ``Discrete(7)`` actions, exactly as the Retro Contest's
Rainbow baseline saw Sonic (options switch the pieces the baselines differ on). Never imports torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from gymnasium.wrappers import TimeLimit

from sonic_rgc.envs.synthetic.difficulty import DIFFICULTIES
from sonic_rgc.envs.wrappers import (
    NUM_ACTIONS,
    AllowBacktracking,
    FrameStack,
    LevelMonitor,
    RewardScaler,
    SonicDiscretizer,
    StallLimit,
    StochasticFrameSkip,
    WarpFrame,
)
from sonic_rgc.errors import (
    ConfigError,
    check_choice,
    check_fraction,
    check_non_negative_int,
    check_number,
    check_positive_int,
)
from sonic_rgc.levels import Level

BACKENDS = ("retro", "synthetic")


@dataclass(frozen=True)
class EnvOptions:
    """The preprocessing choices the contest baselines differ on (defaults: the joint Rainbow's)."""

    allow_backtracking: bool = True
    """Reward only new progress (AllowBacktracking), as the Rainbow baseline did."""
    reward_scale: float = 1.0
    """Multiply rewards by this (the PPO baseline used 0.01; Rainbow did not scale)."""
    sticky_prob: float = 0.25
    """Probability that the previous action is held on the first frame of an agent step."""
    frames_per_step: int = 4
    """Emulator frames per agent step (StochasticFrameSkip's n); rewards are summed over them."""
    time_limit_steps: int = 4500
    """Agent steps before an episode is truncated (4,500 x 4 frames = 5 minutes of play)."""
    stall_limit_steps: int = 0
    """Truncate an episode after this many agent steps without a new best contest return; 0 = never
    (the contest's rule). For small budgets: a stuck agent otherwise plays out the time limit."""
    frame_stack: int = 4
    """Number of 84x84 frames stacked into one observation."""
    difficulty: str = "full"
    """Synthetic backend only: ``full`` (acts at the real game's scale) or ``short`` (the CPU-scale
    research difficulty: each act's opening 30%, mostly inside the hazard phase-in; see
    ``sonic_rgc.envs.synthetic.difficulty``)."""

    def __post_init__(self) -> None:
        check_fraction("sticky_prob", self.sticky_prob, allow_zero=True)
        check_number("reward_scale", self.reward_scale, minimum=0.0, inclusive=False)
        check_non_negative_int("stall_limit_steps", self.stall_limit_steps, note="0 = off")
        check_choice("difficulty", self.difficulty, DIFFICULTIES)
        for name in ("frames_per_step", "time_limit_steps", "frame_stack"):
            check_positive_int(name, getattr(self, name))


def _options(options: EnvOptions | None, overrides: dict[str, Any]) -> EnvOptions:
    known = {f.name for f in dataclasses.fields(EnvOptions)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ConfigError(f"unknown env option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return dataclasses.replace(options or EnvOptions(), **overrides)


def make_raw_env(level: Level, backend: str, difficulty: str = "full") -> gym.Env:
    """The backend's raw env of ``level``: one frame per step, MultiBinary(12), 224x320x3 RGB.
    ``difficulty`` picks the synthetic game's act lengths; the real games have only ``full``."""
    if backend == "retro":
        if difficulty != "full":
            raise ConfigError(
                f"difficulty {difficulty!r} exists only on the synthetic backend (the real acts are "
                "what they are); drop --env.difficulty or use --backend synthetic"
            )
        from sonic_rgc.envs.retro import make_retro_env

        return make_retro_env(level)
    if backend == "synthetic":
        from sonic_rgc.envs.synthetic import SyntheticSonicEnv

        return SyntheticSonicEnv(level.game, level.state, difficulty=difficulty)
    raise ConfigError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")


def wrap_contest(raw_env: gym.Env, level: Level, seed: int = 0, options: EnvOptions | None = None) -> gym.Env:
    """Stack the contest preprocessing on a raw env (see ``sonic_rgc.envs.wrappers`` for the order)."""
    opts = options or EnvOptions()
    env = SonicDiscretizer(raw_env)
    env = StochasticFrameSkip(env, n=opts.frames_per_step, stickprob=opts.sticky_prob, seed=seed)
    env = TimeLimit(env, max_episode_steps=opts.time_limit_steps)
    if opts.stall_limit_steps:
        env = StallLimit(env, opts.stall_limit_steps)
    env = LevelMonitor(env, level, seed=seed)
    if opts.allow_backtracking:
        env = AllowBacktracking(env)
    if opts.reward_scale != 1.0:
        env = RewardScaler(env, opts.reward_scale)
    env = WarpFrame(env)
    return FrameStack(env, opts.frame_stack)


def make_env(
    level: Level | str,
    backend: str = "retro",
    seed: int = 0,
    options: EnvOptions | None = None,
    **overrides: Any,
) -> gym.Env:
    """Build the contest stack on ``level`` (a Level or ``GAME/STATE``); ``seed`` drives its randomness.

    Options come from ``options`` with any ``EnvOptions`` field overridden by keyword.
    ``env.reset(options={"level": other})`` switches to another level of the same game.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    level = level if isinstance(level, Level) else Level.parse(level)
    opts = _options(options, overrides)
    return wrap_contest(make_raw_env(level, backend, opts.difficulty), level, seed, opts)


@dataclass(frozen=True)
class EnvFactory:
    """Picklable ``(level, seed) -> env`` for :class:`~sonic_rgc.envs.vector.EnvWorkers`: ``make_env``
    with a fixed backend and options."""

    backend: str
    """``retro`` or ``synthetic``."""
    options: EnvOptions = dataclasses.field(default_factory=EnvOptions)
    """Preprocessing options of every env it builds."""

    def __call__(self, level: Level, seed: int) -> gym.Env:
        return make_env(level, backend=self.backend, seed=seed, options=self.options)


__all__ = ["BACKENDS", "NUM_ACTIONS", "EnvFactory", "EnvOptions", "make_env", "make_raw_env", "wrap_contest"]
