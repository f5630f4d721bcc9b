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
from sonic_rgc.rundir import RunDir

FORMAT = "sonic-rgc/train-checkpoint"
"""Value of the ``format`` key of every checkpoint this project writes."""
VERSION = 1
"""Layout version of the checkpoint dict."""


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (plus format and version keys) to ``path`` atomically.

    A disk that fills meanwhile is a :class:`~sonic_rgc.fsutil.DiskFullError` naming ``path``: the
    temporary file is removed and every checkpoint written before stands, so nothing is lost.
    """
    data = {"format": FORMAT, "version": VERSION, **payload}
    atomic_write_with(path, lambda fh: torch.save(data, fh))


def _torch_reason(exc: BaseException) -> str:
    """What torch found wrong, in a few words.

    Torch's messages run long, and the weights-only one suggests loading with ``weights_only=False``,
    which would execute whatever the file holds: that advice is never passed on. For a refused pickle
    only torch's diagnosis (e.g. "Unsupported operand 110") is kept; otherwise its first sentence.
    """
    text = str(exc).strip()
    if isinstance(exc, pickle.UnpicklingError) or "weights_only" in text:
        skip = ("Weights only load failed", "Please file an issue", "Check the documentation", "In PyTorch")
        details = [
            line.strip().removeprefix("WeightsUnpickler error:").strip()
            for line in text.splitlines()
            if line.strip() and not line.strip().startswith(skip)
        ]
        detail = next((d for d in details if d), "not a tensor archive")
        return f"torch refused to unpickle it safely: {detail[:160]}"
    if not text:
        return "the file is empty or cut short" if isinstance(exc, EOFError) else type(exc).__name__
    return text.splitlines()[0].split(". ")[0][:200]


def load_checkpoint(
    path: Path, map_location: str | torch.device = "cpu", *, advice: str | None = None
) -> dict[str, Any]:
    """Read and check a checkpoint written by :func:`save_checkpoint`.

    ``advice`` ends the message of a corrupt file (what the caller's user can do about it); the default
    suits a command that takes a checkpoint path (evaluate).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError, ValueError, OSError) as exc:
        raise CheckpointError(
            f"checkpoint {path} is corrupt or not a torch file ({_torch_reason(exc)}); "
            + (advice or "give another checkpoint of the run (RUN_DIR/checkpoints/step_*.pt) or retrain it")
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


def load_resume_checkpoint(run: RunDir) -> tuple[Path, dict[str, Any]] | None:
    """The newest checkpoint of ``run`` and its content, or None when it has none.

    ``--resume`` always continues from the newest checkpoint, so a corrupt one gets a message that says
    how to fall back: delete it, and the next ``--resume`` continues from the one before it (named), or
    starts the run over when there is none.
    """
    latest = run.latest_checkpoint()
    if latest is None:
        return None
    older = [p for p in run.periodic_checkpoints() if p != latest]
    then = (
        f"continues from {older[-1].name}, the previous checkpoint"
        if older
        else "starts over from step 0 (there is no older checkpoint)"
    )
    advice = f"delete it (rm {latest}) and run --resume {run.root} again: the run then {then}"
    return latest, load_checkpoint(latest, advice=advice)


def saved_replay(checkpoint: dict[str, Any]) -> dict[str, Any] | None:
    """The replay state a training checkpoint holds, or None: under its own ``replay`` key beside the
    agent's (the loop owns the replay), or inside the agent's state, where checkpoints written before
    2026-12-23 keep it. Both tracks' trainers read it through here."""
    return checkpoint.get("replay", checkpoint["agent"].get("replay"))
