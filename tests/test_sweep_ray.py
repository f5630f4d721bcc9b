"""The sweep CLI with ``--launcher ray``: a real local Ray cluster started by the launcher, each run a
Ray task driving real train/evaluate subprocesses."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from sonic_rgc.errors import ConfigError
from sonic_rgc.sweep import ray_launcher

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_missing_ray_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # what an environment without Ray looks like
    with pytest.raises(ConfigError, match=r"pip install -e \.\[ray\]"):
        ray_launcher.import_ray()


def test_ray_workers_can_import_the_package() -> None:
    assert str(REPO) in ray_launcher.worker_env()["PYTHONPATH"].split(os.pathsep)


@pytest.mark.slow
def test_a_two_run_sweep_on_a_local_ray_cluster(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the Ray launcher needs Ray: pip install -e .[ray] (CI installs it)")
    split = tmp_path / "two.csv"
    split.write_text(
        "game,state,set\n"
        "SonicTheHedgehog-Genesis,GreenHillZone.Act1,train\n"
        "SonicTheHedgehog-Genesis,GreenHillZone.Act2,test\n"
    )
    sweep_dir = tmp_path / "sweep"
    cmd = [
        sys.executable, str(REPO / "scripts" / "sweep.py"), str(sweep_dir), "--splits", str(split),
        "--curricula", "joint", "rgc", "--seeds", "0", "--total-steps", "200", "--eval-episodes", "1",
        "--train-args=--backend synthetic --num-envs 1 --rainbow.learning-starts-steps 100 "
        "--rainbow.replay-capacity 2000 --rainbow.hidden-size 32 --env.time-limit-steps 50 "
        "--log-interval-steps 100 --heatmap-interval-steps 200",
        "--eval-args=--time-limit-steps 50 --num-envs 1",
        "--launcher", "ray", "--max-parallel", "2", "--cpus-per-run", "1",
    ]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=400, cwd=tmp_path, env=ENV)
    assert result.returncode == 0, result.stdout + result.stderr
    status = json.loads((sweep_dir / "status.json").read_text())
    assert status["counts"] == {"done": 2, "failed": 0, "pending": 0}
    assert [r["name"] for r in json.loads((sweep_dir / "sweep.json").read_text())["runs"]] == list(
        status["runs"]
    )
    for name in ("two-joint-s0", "two-rgc-s0"):
        run_dir = sweep_dir / "runs" / name
        assert (run_dir / "DONE").exists()
        final = torch.load(run_dir / "checkpoints" / "final.pt", weights_only=True)
        assert final["counters"]["train_steps"] == 200
        assert json.loads((run_dir / "config.json").read_text())["torch_threads"] == 1
        for level_set in ("train", "test"):
            levels = rows(run_dir / "eval" / f"final-{level_set}" / "levels.csv")
            assert [r["set"] for r in levels] == [level_set]
        assert f"{name}: done" in result.stdout
