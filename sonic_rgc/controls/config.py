"""One controls agent's configuration: task, method, seed, budget, curricula options and DDPG's.

Every field has its default in :mod:`sonic_rgc.controls.settings` (the track's choices, with why), so
a run changed from the command line records the change in its ``config.json`` and nowhere else.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from sonic_rgc.controls import settings
from sonic_rgc.controls.ddpg import DDPGConfig
from sonic_rgc.curricula import EPOptOptions, PLROptions, RgCOptions, TaskSpace, TSCLOptions
from sonic_rgc.errors import ConfigError, check_choice, check_non_negative_int, check_positive_int

Method = Literal["joint", "epopt", "rgc", "plr", "tscl", "oracle"]
METHODS: tuple[str, ...] = get_args(Method)
"""The methods, in the figures' order: the curricula by registry name, and the oracle (Joint sampling
over the one setting of ``settings.ORACLE_TASKS``)."""

Task = Literal["pendulum", "cartpole", "ball"]


@dataclass(frozen=True)
class ControlsConfig:
    """One agent of the controls track: trained on its task's training grid, then tested on the test grid."""

    task: Task = "pendulum"
    """Which task: pendulum (Figure 3), cartpole (Figure 4) or ball (Figure 5)."""
    method: Method = "joint"
    """How each training episode's setting is chosen: a curriculum, or the single-setting oracle."""
    seed: int = 0
    """Seeds everything: the networks, the replay's sampling, the noise, the curriculum, the episodes."""
    train_steps: int | None = None
    """Training budget in agent steps (evaluation episodes not counted); None: the task's
    ``settings.TRAIN_STEPS``."""
    learning_starts_transitions: int = settings.LEARNING_STARTS_TRANSITIONS
    """Updates start once the replay holds this many transitions (the same rule for every method)."""
    update_period_steps: int = settings.UPDATE_PERIOD_STEPS
    """One update every this many training steps once learning has started."""
    checkpoint_interval_steps: int = 10_000
    """A checkpoint (agent with replay, curriculum, records) at the first round end after every this
    many training steps, so a killed run resumes from there."""
    epopt: EPOptOptions = field(
        default_factory=lambda: EPOptOptions(epsilon=0.2, batch_episodes=settings.EPOPT_BATCH_EPISODES)
    )
    """EPOpt's options: the paper's EPOpt-0.2, batches of ``settings.EPOPT_BATCH_EPISODES``."""
    rgc: RgCOptions = field(
        default_factory=lambda: RgCOptions(episodes_per_round=settings.RGC_EPISODES_PER_ROUND)
    )
    """RgC's options: one bandit per task variable, K from ``settings.RGC_EPISODES_PER_ROUND``."""
    plr: PLROptions = field(default_factory=lambda: PLROptions(score="td_abs"))
    """PLR's options: the score is the mean absolute one-step TD error of DDPG's critic."""
    tscl: TSCLOptions = field(default_factory=TSCLOptions)
    """TSCL's options (the defaults of the curricula package)."""
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    """DDPG's hyperparameters (Lillicrap et al.'s defaults). The figures' sweeps apply their task's
    ``settings.DDPG_CHANGES`` (the cart-pole's and the ball's departures) and pass them to each
    agent's ``train``."""

    def __post_init__(self) -> None:
        check_choice("task", self.task, settings.TASKS)
        check_choice("method", self.method, METHODS)
        check_non_negative_int("seed", self.seed)
        if self.train_steps is not None:
            check_positive_int("train_steps", self.train_steps)
        check_positive_int("learning_starts_transitions", self.learning_starts_transitions)
        if self.learning_starts_transitions < self.ddpg.batch_size:
            raise ConfigError(
                f"learning_starts_transitions ({self.learning_starts_transitions}) must be at least the "
                f"batch size ({self.ddpg.batch_size}): an update needs a batch"
            )
        check_positive_int("update_period_steps", self.update_period_steps)
        check_positive_int("checkpoint_interval_steps", self.checkpoint_interval_steps)

    @property
    def budget_steps(self) -> int:
        """The training budget in force (``train_steps`` or the task's default)."""
        return self.train_steps if self.train_steps is not None else settings.TRAIN_STEPS[self.task]

    @property
    def curriculum_name(self) -> str:
        """The curricula package's name for the method (the oracle is Joint over one setting)."""
        return "joint" if self.method == "oracle" else self.method

    @property
    def curriculum_options(self) -> Any:
        """The options dataclass of the method's curriculum (None: the curriculum's defaults)."""
        return {"epopt": self.epopt, "rgc": self.rgc, "plr": self.plr, "tscl": self.tscl}.get(self.method)

    def task_space(self) -> TaskSpace:
        """The settings the method trains on: the task's training grid, or the oracle's one setting."""
        if self.method == "oracle":
            return TaskSpace({name: (value,) for name, value in settings.ORACLE_TASKS[self.task].items()})
        return TaskSpace(settings.TRAIN_GRIDS[self.task])

    def to_dict(self) -> dict[str, Any]:
        """Primitives for ``config.json`` (the budget in force written out), as JSON reads them back
        (lists for tuples), so a config compares equal to the one saved on disk."""
        data = dataclasses.asdict(self)
        data["train_steps"] = self.budget_steps
        return json.loads(json.dumps(data))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ControlsConfig:
        """The inverse of :meth:`to_dict` (nested options rebuilt and checked)."""
        data = dict(data)
        try:
            nested = {
                "epopt": EPOptOptions(**data.pop("epopt")),
                "rgc": RgCOptions(**data.pop("rgc")),
                "plr": PLROptions(**data.pop("plr")),
                "tscl": TSCLOptions(**data.pop("tscl")),
                "ddpg": DDPGConfig(**{**data["ddpg"], "hidden": tuple(data.pop("ddpg")["hidden"])}),
            }
            return cls(**data, **nested)
        except (KeyError, TypeError) as exc:
            raise ConfigError(f"controls config: not a config.json of this version ({exc})") from None
