"""Everything that makes an environment: backends, their preprocessing, subprocess workers.

``make_env(level, backend="retro"|"synthetic"|"ale", seed=..., **options)`` returns a Gymnasium env
with uint8 ``(4, 84, 84)`` observations. On the Sonic backends it has ``Discrete(7)`` actions, exactly
as the Retro Contest's Rainbow baseline saw Sonic (options switch the pieces the baselines differ
on); on ``ale`` it is an Atari game under the Atari 100k protocol (``sonic_rgc.envs.ale``) with the
game's minimal action set. Never imports torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal, get_args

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
from sonic_rgc.levels import Level, is_ale_game

BackendName = Literal["retro", "synthetic", "ale"]
"""The environment backends: the real Sonic emulator, the synthetic stand-in, the Atari games."""
BACKENDS: tuple[str, ...] = get_args(BackendName)
SONIC_BACKENDS = BACKENDS[:2]
"""The backends that play Sonic (real or synthetic) under the contest's preprocessing."""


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
    noop_max: int = 0
    """ALE backend only: up to this many no-op actions at reset (a uniform count from 1); 0 = none."""
    clip_rewards: bool = False
    """ALE backend only: the learner's rewards clipped to [-1, 1] (the game's score is still what is
    logged and reported)."""
    terminal_on_life_loss: bool = False
    """ALE backend only: a lost life ends the learner's episode (a terminal in the replay) but not the
    game; evaluation always plays whole games."""
    full_action_space: bool = False
    """ALE backend only: act with all 18 Atari actions instead of the game's minimal set (always on
    for a split over several games)."""

    def __post_init__(self) -> None:
        check_fraction("sticky_prob", self.sticky_prob, allow_zero=True)
        check_number("reward_scale", self.reward_scale, minimum=0.0, inclusive=False)
        check_non_negative_int("stall_limit_steps", self.stall_limit_steps, note="0 = off")
        check_non_negative_int("noop_max", self.noop_max, note="0 = no no-op starts")
        check_choice("difficulty", self.difficulty, DIFFICULTIES)
        for name in ("frames_per_step", "time_limit_steps", "frame_stack"):
            check_positive_int(name, getattr(self, name))


ATARI_100K = EnvOptions(
    allow_backtracking=False,
    sticky_prob=0.0,
    frames_per_step=4,
    time_limit_steps=27_000,
    noop_max=30,
    clip_rewards=True,
    terminal_on_life_loss=True,
)
"""The Atari 100k benchmark's preprocessing (Machado et al. 2018 as DER, SPR and Dopamine's
``atari_100k`` use it): 30 no-op starts, frame skip 4 (max over the last two frames), sticky actions
off, 108k frames per episode at most (27k agent steps), 4 stacked 84x84 grayscale frames, rewards
clipped for learning, a lost life ending the learner's episode. The ``ale`` backend starts from it."""

ALE_ONLY_OPTIONS = ("noop_max", "clip_rewards", "terminal_on_life_loss", "full_action_space")
"""EnvOptions fields that only the ``ale`` backend reads."""


def backend_options(backend: str, options: EnvOptions) -> EnvOptions:
    """The preprocessing a run on ``backend`` gets: for ``ale``, the Atari 100k protocol with every
    field the user changed from the contest's defaults applied on top; for the Sonic backends, the
    options as given (ConfigError if they set an ALE-only field)."""
    defaults = EnvOptions()
    changed = {
        f.name: getattr(options, f.name)
        for f in dataclasses.fields(EnvOptions)
        if getattr(options, f.name) != getattr(defaults, f.name)
    }
    if backend == "ale":
        if changed.get("allow_backtracking") or changed.get("difficulty"):
            name = "allow_backtracking" if "allow_backtracking" in changed else "difficulty"
            raise ConfigError(
                f"--env.{name.replace('_', '-')} belongs to the Sonic preprocessing; the ale backend "
                "plays Atari games under the Atari 100k protocol"
            )
        return dataclasses.replace(ATARI_100K, **changed)
    set_ale = sorted(name for name in ALE_ONLY_OPTIONS if name in changed)
    if set_ale:
        flags = ", ".join(f"--env.{name.replace('_', '-')}" for name in set_ale)
        raise ConfigError(f"{flags}: ale backend only (this run plays Sonic on the {backend} backend)")
    return options


def action_count(backend: str, games: tuple[str, ...], options: EnvOptions) -> int:
    """Size of the agent's discrete action space on ``games``."""
    if backend == "ale":
        from sonic_rgc.envs.ale import ale_action_count

        return ale_action_count(games, options.full_action_space)
    return NUM_ACTIONS


def _options(options: EnvOptions | None, overrides: dict[str, Any]) -> EnvOptions:
    known = {f.name for f in dataclasses.fields(EnvOptions)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ConfigError(f"unknown env option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return dataclasses.replace(options or EnvOptions(), **overrides)


def make_raw_env(level: Level, backend: str, difficulty: str = "full") -> gym.Env:
    """The Sonic backend's raw env of ``level``: one frame per step, MultiBinary(12), 224x320x3 RGB.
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


def wrap_atari100k(
    raw_env: gym.Env, level: Level, seed: int = 0, options: EnvOptions | None = None
) -> gym.Env:
    """The Atari 100k preprocessing on a raw ALE env (see ``sonic_rgc.envs.ale`` for the order)."""
    from gymnasium.wrappers import AtariPreprocessing

    from sonic_rgc.envs.ale import ClipReward, LifeLossSignal

    opts = options or ATARI_100K
    env: gym.Env = AtariPreprocessing(
        raw_env,
        noop_max=opts.noop_max,
        frame_skip=opts.frames_per_step,
        screen_size=WarpFrame.SIZE,
        terminal_on_life_loss=False,
        grayscale_obs=True,
        scale_obs=False,
    )
    if opts.terminal_on_life_loss:
        env = LifeLossSignal(env)
    env = TimeLimit(env, max_episode_steps=opts.time_limit_steps)
    if opts.stall_limit_steps:
        env = StallLimit(env, opts.stall_limit_steps)
    env = LevelMonitor(env, level, seed=seed)
    if opts.clip_rewards:
        env = ClipReward(env)
    if opts.reward_scale != 1.0:
        env = RewardScaler(env, opts.reward_scale)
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
    if backend == "ale":
        from sonic_rgc.envs.ale import make_ale_env

        raw = make_ale_env(
            level,
            sticky_prob=opts.sticky_prob,
            max_frames=opts.time_limit_steps * opts.frames_per_step,
            full_action_space=opts.full_action_space,
        )
        return wrap_atari100k(raw, level, seed, opts)
    if is_ale_game(level.game):
        raise ConfigError(f"{level} is an Atari game: play it with backend 'ale' (--backend ale)")
    return wrap_contest(make_raw_env(level, backend, opts.difficulty), level, seed, opts)


@dataclass(frozen=True)
class EnvFactory:
    """Picklable ``(level, seed) -> env`` for :class:`~sonic_rgc.envs.vector.EnvWorkers`: ``make_env``
    with a fixed backend and options."""

    backend: str
    """``retro``, ``synthetic`` or ``ale``."""
    options: EnvOptions = dataclasses.field(default_factory=EnvOptions)
    """Preprocessing options of every env it builds."""

    def __call__(self, level: Level, seed: int) -> gym.Env:
        return make_env(level, backend=self.backend, seed=seed, options=self.options)


__all__ = [
    "ATARI_100K",
    "BACKENDS",
    "NUM_ACTIONS",
    "SONIC_BACKENDS",
    "BackendName",
    "EnvFactory",
    "EnvOptions",
    "action_count",
    "backend_options",
    "make_env",
    "make_raw_env",
    "wrap_atari100k",
    "wrap_contest",
]
