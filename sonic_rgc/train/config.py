"""The training run's configuration: one documented dataclass, saved resolved in every run directory."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from rainbow.config import RainbowConfig, get_preset
from sonic_rgc.envs import BackendName, EnvOptions, action_count
from sonic_rgc.envs.wrappers import WarpFrame
from sonic_rgc.errors import ConfigError, check_choice, check_non_negative_int, check_positive_int
from sonic_rgc.levels import Split, load_split
from sonic_rgc.rundir import RUNS, run_name

FRAME_SIZE = WarpFrame.SIZE
"""Height and width of every observation frame."""

Backend = Literal["auto", BackendName]
"""A run's backend: one of ``sonic_rgc.envs.BACKENDS``, or ``auto`` (chosen from the split's games)."""


POLICIES = ("greedy", "noisy")
"""How an evaluation acts. ``greedy``: argmax of Q with the noisy layers at their mean weights (no
exploration noise); ``noisy``: argmax of Q under a fresh noise sample every step, the policy the agent
trains with (and the way the contest's Rainbow played, whose noisy layers had no noise-free mode)."""


@dataclass
class TrainConfig:
    """Everything that decides a training run (the CLI mirrors these fields)."""

    split: str = "sonic1-split1"
    """Split name (a file in ``splits/``, e.g. ``sonic1-split1``) or a path to a split CSV."""
    curriculum: str = "rgc"
    """Which curriculum picks the training levels: ``joint``, ``epopt``, ``rgc``, ``plr`` or ``tscl``."""
    curriculum_options: dict[str, Any] = field(default_factory=dict)
    """Options of the curriculum (fields of its options dataclass); unset fields take its defaults."""
    backend: Backend = "auto"
    """``retro`` (the real games; needs the ROMs), ``synthetic`` (the procedural stand-in), ``ale``
    (Atari games under the Atari 100k protocol; ale-py ships the ROMs), or ``auto``: ale for a split
    of Atari games, else retro when the split's game ROM is imported, else synthetic (the choice is
    printed and recorded)."""
    preset: str = "cpu"
    """Rainbow preset the ``rainbow`` fields start from: ``contest``, ``hessel``, ``cpu``, ``cpu-short``,
    ``cpu-short-100k`` or ``der`` (Data-efficient Rainbow, for the Atari 100k benchmark)."""
    rainbow: RainbowConfig | None = None
    """The resolved Rainbow hyperparameters (the preset with any overrides applied); None takes the
    ``preset``'s own, so a config built in Python trains with the preset it records."""
    env: EnvOptions = field(default_factory=EnvOptions)
    """Preprocessing options (backtracking, reward scale, sticky actions, time limit). On the ale
    backend the run starts from the Atari 100k protocol instead, with the options you change applied
    on top; config.json records what was used."""
    total_steps: int = 200_000
    """Training budget in agent steps of training episodes, summed over all environments."""
    charge_eval_steps: bool = False
    """If set, the agent steps of curriculum evaluation episodes (RgC) also count against
    ``total_steps``; by default they are counted and logged apart, as the paper reports them."""
    eval_max_steps: int = 0
    """Cut curriculum evaluation episodes (RgC's pre/post evaluations) after this many agent steps and
    score them by the contest return so far; 0 plays them to the end like training episodes (the
    paper's protocol). A greedy agent that stalls at a wall otherwise spends the whole 4,500-step
    time limit on every evaluation."""
    eval_policy: str = "greedy"
    """How curriculum evaluation episodes act: ``greedy`` (noisy layers at their mean weights) or
    ``noisy`` (a fresh noise sample every step, as training episodes act)."""
    num_envs: int = 2
    """Parallel environments, one subprocess each (stable-retro allows one emulator per process)."""
    seed: int = 0
    """The one seed that derives every generator: torch, numpy, curriculum, env workers."""
    device: str = "auto"
    """Torch device: ``auto`` (CUDA when present, else CPU), ``cpu``, ``cuda`` or ``cuda:N``."""
    torch_threads: int = 0
    """Torch CPU threads of the learner; 0 = half the machine's cores (at least 1). The env workers
    need cores too, and spinning OpenMP threads stall them on small machines."""
    checkpoint_interval_steps: int = 50_000
    """Write a checkpoint after about this many training agent steps (and always at the end)."""
    keep_checkpoints: int = 2
    """How many periodic checkpoints to keep on disk (the newest ones); the final one is always kept."""
    save_replay: bool = False
    """Put the replay buffer into checkpoints (large: about 7 KB per transition). Without it, a
    resumed run refills the replay from scratch (and says so)."""
    log_interval_steps: int = 2_000
    """TensorBoard scalars (losses, rates, replay size, curriculum probabilities) every this many
    training agent steps; episode returns are logged as they end."""
    heatmap_interval_steps: int = 25_000
    """Curriculum heat-map image in TensorBoard every this many training agent steps."""

    def __post_init__(self) -> None:
        if self.rainbow is None:
            self.rainbow = get_preset(self.preset)

    def validate(self) -> TrainConfig:
        """Check ranges; raises ConfigError naming the option as the command line spells it."""
        positive = ("total_steps", "num_envs", "checkpoint_interval_steps", "keep_checkpoints")
        for name in (*positive, "log_interval_steps", "heatmap_interval_steps"):
            check_positive_int(_flag(name), getattr(self, name))
        check_choice("--eval-policy", self.eval_policy, POLICIES)
        check_non_negative_int("--eval-max-steps", self.eval_max_steps, note="0 = no cap")
        check_non_negative_int("--torch-threads", self.torch_threads, note="0 = automatic")
        check_non_negative_int("--seed", self.seed)
        return self

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (what ``config.json`` holds)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Rebuild a config from :meth:`to_dict` output (as read back from ``config.json``)."""
        data = dict(data)
        try:
            data["rainbow"] = RainbowConfig(**data.get("rainbow", {}))
            data["env"] = EnvOptions(**data.get("env", {}))
            known = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(set(data) - known)
            if unknown:
                raise ConfigError(f"config.json has unknown fields {unknown}; was it written by sonic-rgc?")
            return cls(**data)
        except TypeError as exc:
            raise ConfigError(f"config.json does not describe a sonic-rgc run: {exc}") from exc


def _flag(field_name: str) -> str:
    """The command-line option of a field: ``total_steps`` -> ``--total-steps``."""
    return f"--{field_name.replace('_', '-')}"


def observation_shape(env: EnvOptions) -> tuple[int, int, int]:
    """The agent's observation: ``frame_stack`` stacked 84x84 grayscale frames (every backend's)."""
    return (env.frame_stack, FRAME_SIZE, FRAME_SIZE)


def run_action_count(config: TrainConfig, split: Split | None = None) -> int:
    """The agent's action count for a run of ``config`` (a resolved backend): Sonic's 7, or the Atari
    game's minimal action set (all 18 for several games)."""
    split = split if split is not None else load_split(config.split)
    return action_count(config.backend, split.games, config.env)


def learner_threads(requested: int) -> int:
    """The torch thread count for ``torch_threads`` (0 = half the cores, at least 1)."""
    return requested if requested > 0 else max(1, (os.cpu_count() or 2) // 2)


def default_run_dir(config: TrainConfig, root: Path = Path(RUNS)) -> Path:
    """``runs/<split>-<curriculum>-s<seed>``: the run directory when none is given."""
    return root / run_name(Path(config.split).stem, config.curriculum, config.seed)
