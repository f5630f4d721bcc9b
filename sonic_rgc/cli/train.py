"""``scripts/train.py`` / ``sonic-rgc-train``: train a Rainbow agent on a level split with a curriculum.

The options are generated (tyro) from the documented dataclasses: the run's own fields, the Rainbow
config (``--rainbow.*``, starting from ``--preset``), the preprocessing (``--env.*``) and the chosen
curriculum's options (``--joint.*``, ``--epopt.*`` or ``--rgc.*``). ``--resume RUN_DIR`` continues a
run with the configuration it was started with.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path

import tyro

from rainbow.config import RainbowConfig, get_preset
from sonic_rgc.cli import guarded
from sonic_rgc.curricula.registry import CURRICULA
from sonic_rgc.envs import EnvOptions
from sonic_rgc.errors import ConfigError
from sonic_rgc.train.config import Backend, TrainConfig
from sonic_rgc.train.trainer import resume, train


@dataclass
class TrainArgs:
    """Train a Rainbow DQN agent on a Sonic level split with a curriculum."""

    split: str = "sonic1-split1"
    """Split name (sonic1-split1, sonic1-split2, sonic2-split1, sonic2-split2) or a split CSV path."""
    curriculum: str = "rgc"
    """Curriculum: joint, epopt or rgc (its options are --<name>.*)."""
    backend: Backend = "auto"
    """retro (needs the ROMs), synthetic (the procedural stand-in) or auto (retro if the ROM is imported)."""
    preset: str = "cpu"
    """Rainbow preset the --rainbow.* options start from: contest, hessel or cpu."""
    total_steps: int = 200_000
    """Training budget in agent steps of training episodes, summed over environments."""
    num_envs: int = 2
    """Parallel environments (one subprocess each)."""
    seed: int = 0
    """The run seed (derives every generator)."""
    device: str = "auto"
    """Torch device: auto, cpu, cuda or cuda:N."""
    run_dir: Path | None = None
    """Run directory (default runs/<split>-<curriculum>-s<seed>)."""
    resume: Path | None = None
    """Continue the run in this directory from its newest checkpoint (other options are ignored)."""
    force: bool = False
    """Overwrite an existing run directory."""
    torch_threads: int = 0
    """Torch CPU threads of the learner (0 = half the cores)."""
    charge_eval_steps: bool = False
    """Count curriculum evaluation steps (RgC) against --total-steps too."""
    checkpoint_interval_steps: int = 50_000
    """Checkpoint every this many training agent steps."""
    keep_checkpoints: int = 2
    """Periodic checkpoints to keep (the final one is always kept)."""
    save_replay: bool = False
    """Include the replay buffer in checkpoints (large), so a resumed run keeps its experience."""
    log_interval_steps: int = 2_000
    """TensorBoard scalars every this many training agent steps."""
    heatmap_interval_steps: int = 25_000
    """Curriculum heat-map image every this many training agent steps."""
    quiet: bool = False
    """No progress bar (it is also off when stderr is not a terminal)."""
    rainbow: RainbowConfig = field(default_factory=RainbowConfig)
    """Rainbow hyperparameters (defaults: the --preset)."""
    env: EnvOptions = field(default_factory=EnvOptions)
    """Contest preprocessing options."""


def _pre_parse(argv: list[str]) -> argparse.Namespace:
    """Read --preset and --curriculum first: they decide the defaults and options of the rest."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--preset", default=TrainArgs.preset)
    pre.add_argument("--curriculum", default=TrainArgs.curriculum)
    known, _ = pre.parse_known_args(argv)
    if known.curriculum not in CURRICULA:
        raise ConfigError(
            f"--curriculum: unknown curriculum {known.curriculum!r}; choose one of {sorted(CURRICULA)}"
        )
    get_preset(known.preset)
    return known


def parse_args(argv: list[str]) -> tuple[TrainArgs, object]:
    """The parsed arguments and the chosen curriculum's options dataclass."""
    known = _pre_parse(argv)
    options_type = CURRICULA[known.curriculum].options_type
    cli_type = dataclasses.make_dataclass(
        "TrainCommand",
        [(known.curriculum, options_type, field(default_factory=options_type))],
        bases=(TrainArgs,),
    )
    cli_type.__doc__ = TrainArgs.__doc__
    default = cli_type(preset=known.preset, curriculum=known.curriculum, rainbow=get_preset(known.preset))
    args = tyro.cli(cli_type, args=argv, default=default, prog="train.py")
    return args, getattr(args, known.curriculum)


def config_from_args(args: TrainArgs, options: object) -> TrainConfig:
    """The TrainConfig the arguments describe."""
    return TrainConfig(
        split=args.split,
        curriculum=args.curriculum,
        curriculum_options=dataclasses.asdict(options),
        backend=args.backend,
        preset=args.preset,
        rainbow=args.rainbow,
        env=args.env,
        total_steps=args.total_steps,
        charge_eval_steps=args.charge_eval_steps,
        num_envs=args.num_envs,
        seed=args.seed,
        device=args.device,
        torch_threads=args.torch_threads,
        checkpoint_interval_steps=args.checkpoint_interval_steps,
        keep_checkpoints=args.keep_checkpoints,
        save_replay=args.save_replay,
        log_interval_steps=args.log_interval_steps,
        heatmap_interval_steps=args.heatmap_interval_steps,
    )


def run(argv: list[str]) -> Path:
    """Parse ``argv`` and train (or resume); returns the run directory."""
    args, options = parse_args(argv)
    quiet = True if args.quiet else None
    if args.resume is not None:
        return resume(args.resume, quiet=quiet).root
    return train(config_from_args(args, options), args.run_dir, force=args.force, quiet=quiet).root


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
