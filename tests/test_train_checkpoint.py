"""Checkpoint files that cannot be used get one message saying what is wrong and what to do."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from sonic_rgc.errors import CheckpointError
from sonic_rgc.rundir import RunDir
from sonic_rgc.train.checkpoint import load_checkpoint, load_resume_checkpoint, save_checkpoint


class Payload:
    """A pickle that would run a command if loaded without weights_only."""

    def __reduce__(self) -> tuple:
        return (os.system, ("echo loaded",))


def corrupt_files(folder: Path) -> dict[str, Path]:
    save_checkpoint(folder / "good.pt", {"w": torch.zeros(1000)})
    data = (folder / "good.pt").read_bytes()
    files = {
        "truncated": data[: len(data) // 2],
        "text": b"not a checkpoint at all",
        "empty": b"",
    }
    paths = {}
    for name, content in files.items():
        paths[name] = folder / f"{name}.pt"
        paths[name].write_bytes(content)
    paths["pickle"] = folder / "pickle.pt"
    torch.save({"x": Payload()}, paths["pickle"])
    return paths


def test_unusable_checkpoints_say_why_without_torchs_weights_only_advice(tmp_path: Path) -> None:
    expected = {
        "truncated": "PytorchStreamReader failed reading zip archive: failed finding central directory)",
        "text": "torch refused to unpickle it safely: Unsupported operand",
        "empty": "the file is empty or cut short",
        "pickle": "torch refused to unpickle it safely: Trying to load unsupported GLOBAL posix.system",
    }
    for name, path in corrupt_files(tmp_path).items():
        with pytest.raises(CheckpointError) as caught:
            load_checkpoint(path)
        message = str(caught.value)
        assert message.startswith(f"checkpoint {path} is corrupt or not a torch file (")
        assert expected[name] in message, message
        assert "weights_only" not in message and "will likely succeed" not in message, message
        assert message.endswith(
            "give another checkpoint of the run (RUN_DIR/checkpoints/step_*.pt) or retrain it"
        )
        assert "\n" not in message


def test_a_corrupt_newest_checkpoint_says_to_delete_it_and_from_where_the_run_resumes(tmp_path: Path) -> None:
    run = RunDir(tmp_path / "run")
    run.checkpoints.mkdir(parents=True)
    save_checkpoint(run.periodic_checkpoint(100), {"w": torch.zeros(1)})
    run.periodic_checkpoint(200).write_bytes(b"cut sho")
    with pytest.raises(CheckpointError) as caught:
        load_resume_checkpoint(run)
    newest = run.periodic_checkpoint(200)
    assert str(caught.value).endswith(
        f"delete it (rm {newest}) and run --resume {run.root} again: the run then continues from "
        "step_000000000100.pt, the previous checkpoint"
    )
    newest.unlink()
    path, data = load_resume_checkpoint(run)
    assert path == run.periodic_checkpoint(100) and data["w"].shape == (1,)
    path.write_bytes(b"")
    with pytest.raises(
        CheckpointError, match=r"again: the run then starts over from step 0 \(there is no older"
    ):
        load_resume_checkpoint(run)
    path.unlink()
    assert load_resume_checkpoint(run) is None
