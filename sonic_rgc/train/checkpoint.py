"""Training checkpoints: one ``torch.save`` dict of tensors and primitives, written atomically.

Loaded with ``torch.load(weights_only=True)`` (no arbitrary pickles). A file that is not a
sonic-rgc checkpoint, is truncated or corrupt, or comes from a newer format gets a CheckpointError
that says so instead of a traceback from deep inside torch.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from sonic_rgc.errors import CheckpointError
from sonic_rgc.fsutil import atomic_write_with

FORMAT = "sonic-rgc/train-checkpoint"
"""Value of the ``format`` key of every checkpoint this project writes."""
VERSION = 1
"""Layout version of the checkpoint dict."""


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (plus format and version keys) to ``path`` atomically."""
    data = {"format": FORMAT, "version": VERSION, **payload}
    atomic_write_with(path, lambda fh: torch.save(data, fh))


def load_checkpoint(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and check a checkpoint written by :func:`save_checkpoint`."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError, ValueError, OSError) as exc:
        raise CheckpointError(
            f"checkpoint {path} is corrupt or not a torch file ({type(exc).__name__}: {str(exc)[:200]}); "
            "use another checkpoint of the run (checkpoints/step_*.pt) or start a new run"
        ) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(
            f"{path} is not a sonic-rgc training checkpoint (no '{FORMAT}' format tag); give a file from "
            "a run directory's checkpoints/ folder"
        )
    if data.get("version") != VERSION:
        raise CheckpointError(
            f"checkpoint {path} has layout version {data.get('version')!r}; this sonic-rgc reads version "
            f"{VERSION}"
        )
    return data
