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
    env_fault.txt      the environment's traceback, when an error inside an env stopped the run
    eval/, figures/    what evaluate.py and figure6.py write by default
    sweep.log          the sweep's log of the run's commands (only in a sweep)
    .sonic-rgc.lock    the lock of the process writing the run (see :func:`claim_run_dir`)

One process at a time writes a run directory: :func:`claim_run_dir` (a new run) and
:func:`open_run_dir` (a resume) hold its :class:`~sonic_rgc.fsutil.DirLock` while it trains. ``--force``
only wipes a folder holding nothing but the entries above, so a mistyped ``--run-dir`` cannot delete
anything else.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sonic_rgc.errors import CheckpointError, ConfigError, PathError
from sonic_rgc.fsutil import (
    LOCK_FILE,
    DirLock,
    atomic_write_json,
    atomic_write_text,
    ensure_dir,
    os_reason,
    partial_writes,
)

SWEEP_LOG = "sweep.log"
"""The sweep's log of a run's commands, in the run directory (kept by ``--force``: the sweep appends
to it while the trainer runs)."""

CHECKOUT = Path(__file__).resolve().parents[2]
"""The folder holding the ``sonic_rgc`` package (the repository checkout when run from source)."""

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
    def env_fault(self) -> Path:
        """The traceback of the environment error that stopped the run, if one did."""
        return self.root / "env_fault.txt"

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

    @property
    def sweep_log(self) -> Path:
        return self.root / SWEEP_LOG

    def lock(self) -> DirLock:
        """The directory's lock (not yet taken): one process at a time trains in a run directory."""
        return DirLock(self.root, "run directory")

    def partial_writes(self) -> list[Path]:
        """Temporary files of atomic writes a killed process left (checkpoints, config, metadata)."""
        return partial_writes(self.root) + partial_writes(self.checkpoints)

    def read_config(self) -> dict[str, Any]:
        """The saved config, or a CheckpointError saying why the folder is not a readable run directory."""
        if self.root.is_file():
            raise CheckpointError(
                f"{self.root} is a file, not a run directory; give the folder train.py created (for a "
                "checkpoint file: its run directory is two levels up, RUN_DIR/checkpoints/NAME.pt)"
            )
        if not self.root.is_dir():
            raise CheckpointError(f"run directory {self.root} does not exist")
        try:
            data = json.loads(self.config.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise CheckpointError(
                f"{self.root} is not a sonic-rgc run directory (no config.json); give the folder that "
                "train.py created"
            ) from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise CheckpointError(
                f"{self.config} is corrupt ({_first_line(exc)}); the run cannot be resumed or evaluated: "
                "restore the file or train the run again"
            ) from None
        except OSError as exc:
            raise CheckpointError(f"cannot read {self.config}: {os_reason(exc)}") from None
        if not isinstance(data, dict):
            raise CheckpointError(
                f"{self.config} holds a JSON {type(data).__name__}, not a run's config; it is not a "
                "sonic-rgc run directory"
            )
        return data


def _first_line(exc: Exception) -> str:
    return str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__


_TB_EVENTS = re.compile(r"events\.out\.tfevents\..+")
_EVAL_FILES = re.compile(r"(episodes|levels)\.(csv|json)|[^/]+\.gif")
_FIGURE_FILES = re.compile(r"figure6\.(png|pdf)")
_TOP_FILES = frozenset(
    {
        "config.json",
        "split.csv",
        "metadata.json",
        "episodes.csv",
        "curriculum.csv",
        "DONE",
        "env_fault.txt",
        SWEEP_LOG,
    }
)


def _is_partial_write(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


def foreign_entries(root: Path) -> list[Path]:
    """What in ``root`` this harness never writes (a run directory's layout, see the module docstring).

    Symbolic links count as foreign anywhere: the harness makes none, and deleting through one could
    reach outside the folder.
    """
    foreign: list[Path] = []

    def files_like(folder: Path, pattern: re.Pattern[str]) -> None:
        for entry in folder.iterdir():
            ok = entry.is_file() and not entry.is_symlink()
            if not (ok and (pattern.fullmatch(entry.name) or _is_partial_write(entry.name))):
                foreign.append(entry)

    for entry in sorted(root.iterdir()):
        name = entry.name
        if entry.is_symlink():
            foreign.append(entry)
        elif entry.is_file() and (name in _TOP_FILES or name == LOCK_FILE or _is_partial_write(name)):
            continue
        elif entry.is_dir() and name == "tb":
            files_like(entry, _TB_EVENTS)
        elif entry.is_dir() and name == "checkpoints":
            files_like(entry, re.compile(r"step_\d+\.pt|final\.pt"))
        elif entry.is_dir() and name == "figures":
            files_like(entry, _FIGURE_FILES)
        elif entry.is_dir() and name == "eval":
            for sub in entry.iterdir():
                if sub.is_dir() and not sub.is_symlink():
                    files_like(sub, _EVAL_FILES)
                else:
                    foreign.append(sub)
        else:
            foreign.append(entry)
    return foreign


def _has_run_content(root: Path) -> bool:
    """Whether ``root`` holds anything but the lock and the sweep's log (which precede a run)."""
    return any(entry.name not in (LOCK_FILE, SWEEP_LOG) for entry in root.iterdir())


def check_force_target(root: Path) -> None:
    """Raise unless ``--force`` may wipe ``root``: a recognisable run directory of this harness, which is
    neither the current directory, the checkout, nor a folder above either."""
    resolved = root.resolve()
    for protected, what in ((Path.cwd().resolve(), "the current directory"), (CHECKOUT, "the checkout")):
        if resolved == protected or resolved in protected.parents:
            where = what if resolved == protected else f"a folder above {what} ({protected})"
            raise PathError(
                f"refusing --force on {root}: it is {where}; --force only replaces a run directory, "
                "so give --run-dir a folder of its own (e.g. runs/NAME)"
            )
    if root.is_symlink():
        raise PathError(
            f"refusing --force on {root}: it is a symbolic link (to {os.readlink(root)}); --force does not "
            "delete through links: give the real folder, or remove the link yourself"
        )
    foreign = foreign_entries(root)
    if foreign:
        shown = ", ".join(str(p.relative_to(root)) for p in foreign[:3])
        raise PathError(
            f"refusing --force on {root}: it is not (only) a sonic-rgc run directory; it holds "
            f"{shown}{' ...' if len(foreign) > 3 else ''}, which train.py never writes; move those away, "
            "delete the folder yourself, or choose another --run-dir"
        )
    has_config = any((root / name).is_file() for name in ("config.json", "metadata.json"))
    run_files = [
        p
        for p in root.rglob("*")
        if p.is_file() and p.name not in (LOCK_FILE, SWEEP_LOG) and not _is_partial_write(p.name)
    ]
    if run_files and not has_config:
        raise PathError(
            f"refusing --force on {root}: it holds run files ({run_files[0].relative_to(root)}...) but no "
            "config.json or metadata.json, so it is not recognisably a sonic-rgc run directory; delete "
            "it yourself or choose another --run-dir"
        )


def _wipe(root: Path) -> None:
    """Remove a run's files, keeping the lock (held by this process) and the sweep's open log."""
    for entry in root.iterdir():
        if entry.name in (LOCK_FILE, SWEEP_LOG):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _check_fresh(run: RunDir, *, force: bool) -> None:
    if not run.root.is_dir() or not _has_run_content(run.root):
        return
    if not force:
        raise ConfigError(
            f"run directory {run.root} already exists; pass --resume {run.root} to continue it, "
            "--force to overwrite it, or --run-dir to choose another folder"
        )
    check_force_target(run.root)


@contextlib.contextmanager
def claim_run_dir(root: Path, *, force: bool) -> Iterator[RunDir]:
    """A fresh run directory at ``root``, locked for this process while the ``with`` body runs.

    An existing folder with a run in it needs ``force``, and then it must be a recognisable run
    directory (:func:`check_force_target`); it is checked before anything is written (a refused
    folder gets no lock file) and again under the lock (another process may have started meanwhile).
    """
    run = RunDir(Path(root))
    try:
        if run.root.is_symlink() and force:
            check_force_target(run.root)
        if run.root.exists() and not run.root.is_dir():
            raise PathError(
                f"run directory {run.root} exists and is not a folder (a file?); choose another --run-dir"
            )
        _check_fresh(run, force=force)
        ensure_dir(run.root, "run directory")
    except OSError as exc:  # e.g. a folder that cannot be listed
        raise PathError(f"cannot use run directory {run.root}: {os_reason(exc)}") from None
    with run.lock():
        try:
            _check_fresh(run, force=force)
            _wipe(run.root)
            run.checkpoints.mkdir(exist_ok=True)
        except OSError as exc:
            raise PathError(f"cannot prepare run directory {run.root}: {os_reason(exc)}") from None
        yield run


@contextlib.contextmanager
def open_run_dir(root: Path) -> Iterator[RunDir]:
    """An existing run directory to continue, locked for this process while the ``with`` body runs;
    temporary files of writes a killed process left are removed first (nobody else is writing)."""
    run = RunDir(Path(root))
    run.read_config()  # says what is wrong with a folder that is no run directory, before locking it
    with run.lock():
        for leftover in run.partial_writes():
            leftover.unlink(missing_ok=True)
        yield run


def write_static_files(run: RunDir, config: dict[str, Any], split_csv: str, metadata: dict[str, Any]) -> None:
    """config.json, split.csv, metadata.json (atomically; called once when a run starts)."""
    atomic_write_json(run.config, config)
    atomic_write_text(run.split, split_csv)
    atomic_write_json(run.metadata, metadata)
