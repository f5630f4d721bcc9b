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
from typing import Annotated, Any

import tyro

from rainbow.config import RainbowConfig, get_preset
from sonic_rgc.cli import guarded
from sonic_rgc.curricula.registry import CURRICULA
from sonic_rgc.errors import ConfigError
from sonic_rgc.train.config import TrainConfig
from sonic_rgc.train.trainer import resume, train


@dataclass
class TrainArgs(TrainConfig):
    """Train a Rainbow DQN agent on a Sonic level split with a curriculum."""

    curriculum_options: Annotated[dict[str, Any], tyro.conf.Suppress] = field(default_factory=dict)
    """Set through the --<curriculum>.* options instead."""
    rainbow: RainbowConfig = field(default_factory=RainbowConfig)
    """The Rainbow hyperparameters: the --preset's, with any of these overrides."""
    run_dir: Path | None = None
    """Run directory (default runs/<split>-<curriculum>-s<seed>)."""
    resume: Path | None = None
    """Continue the run in this directory from its newest checkpoint (other options are ignored); a
    damaged newest checkpoint is named: delete it and the run continues from the one before."""
    force: bool = False
    """Replace an existing run directory: only one holding nothing but a run's files (never ., the
    checkout, a folder above them, or a symbolic link; anything else is refused, nothing deleted)."""
    quiet: bool = False
    """No progress bar (it is also off when stderr is not a terminal)."""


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
    """The TrainConfig the arguments describe (its own fields, plus the curriculum's options)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)}
    return TrainConfig(**{**values, "curriculum_options": dataclasses.asdict(options)})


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
