"""The run directory: one folder per training run, never overwritten by accident.

Layout::

    config.json        the resolved TrainConfig (what --resume reads back)
    split.csv          the split the run trained on (a copy, so the run stays self-describing)
    metadata.json      backend and why, device, package versions, git commit, machine, start time
    episodes.csv       one row per finished episode: step, kind (train/pre_eval/post_eval), level, ...
    curriculum.csv     the curriculum's sampling probabilities per level over training (Figure 6)
    tb/                TensorBoard event files
    checkpoints/       step_<N>.pt (periodic), final.pt; written atomically
    DONE               written last, when the run reached its budget
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sonic_rgc.errors import CheckpointError, ConfigError
from sonic_rgc.fsutil import atomic_write_json, atomic_write_text

EPISODE_COLUMNS = (
    "step",
    "eval_step",
    "wall_time_s",
    "kind",
    "level",
    "return",
    "length",
    "round",
    "index",
    "kept",
)
"""Columns of ``episodes.csv``. ``step``: training agent steps when the episode ended; ``kind``:
``train`` or ``pre_eval`` / ``post_eval`` (curriculum evaluations); ``round`` and ``index``: the
curriculum round and the episode's position in that round's phase; ``kept``: whether a training
episode entered the replay (EPOpt filters)."""

CURRICULUM_COLUMNS = ("step", "variable", "value", "probability")
"""Columns of ``curriculum.csv``: one row per (log step, task variable, value)."""


@dataclass(frozen=True)
class RunDir:
    """Paths inside one run directory."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.json"

    @property
    def split(self) -> Path:
        return self.root / "split.csv"

    @property
    def metadata(self) -> Path:
        return self.root / "metadata.json"

    @property
    def episodes(self) -> Path:
        return self.root / "episodes.csv"

    @property
    def curriculum(self) -> Path:
        return self.root / "curriculum.csv"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tb"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def done_marker(self) -> Path:
        return self.root / "DONE"

    @property
    def final_checkpoint(self) -> Path:
        return self.checkpoints / "final.pt"

    def periodic_checkpoint(self, step: int) -> Path:
        return self.checkpoints / f"step_{step:012d}.pt"

    def periodic_checkpoints(self) -> list[Path]:
        """Periodic checkpoints, oldest first."""
        return sorted(self.checkpoints.glob("step_*.pt"))

    def latest_checkpoint(self) -> Path | None:
        """The checkpoint a resume continues from: the final one, else the newest periodic one."""
        if self.final_checkpoint.exists():
            return self.final_checkpoint
        periodic = self.periodic_checkpoints()
        return periodic[-1] if periodic else None

    def is_done(self) -> bool:
        return self.done_marker.exists()

    def read_config(self) -> dict[str, Any]:
        """The saved config, or a CheckpointError saying the folder is no run directory."""
        try:
            return json.loads(self.config.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise CheckpointError(
                f"{self.root} is not a sonic-rgc run directory (no config.json); give the folder that "
                "train.py created"
            ) from None
        except json.JSONDecodeError as exc:
            raise CheckpointError(f"{self.config} is corrupt ({exc}); the run cannot be resumed") from exc


def create_run_dir(root: Path, *, force: bool) -> RunDir:
    """A fresh run directory at ``root``; an existing non-empty one needs ``force`` (then it is wiped)."""
    run = RunDir(Path(root))
    if run.root.exists() and any(run.root.iterdir()):
        if not force:
            raise ConfigError(
                f"run directory {run.root} already exists; pass --resume {run.root} to continue it, "
                "--force to overwrite it, or --run-dir to choose another folder"
            )
        shutil.rmtree(run.root)
    run.checkpoints.mkdir(parents=True, exist_ok=True)
    return run


def write_static_files(run: RunDir, config: dict[str, Any], split_csv: str, metadata: dict[str, Any]) -> None:
    """config.json, split.csv, metadata.json (atomically; called once when a run starts)."""
    atomic_write_json(run.config, config)
    atomic_write_text(run.split, split_csv)
    atomic_write_json(run.metadata, metadata)
