"""scripts/train.py when an environment raises: one line naming the level and the error, exit 2.

The fault is real: a ``sitecustomize`` module on the subprocess's PYTHONPATH (imported by every
Python process it starts, the env workers included) makes the synthetic game's ``step`` raise
after a few frames, as a buggy integration would (the split trains on one level alone).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FAULTY_LEVEL = "MarbleZone.Act1"

SITECUSTOMIZE = '''
from sonic_rgc.envs.synthetic import env as _synthetic

_original_step = _synthetic.SyntheticSonicEnv.step


def _faulty_step(self, action):
    self._faulty_frames = getattr(self, "_faulty_frames", 0) + 1
    if self._faulty_frames > 20:
        raise ValueError("integration table has no entry for zone 1\\nsecond line of the message")
    return _original_step(self, action)


_synthetic.SyntheticSonicEnv.step = _faulty_step
'''


def test_an_env_that_raises_stops_the_run_with_one_line(tmp_path: Path) -> None:
    (tmp_path / "sitecustomize.py").write_text(SITECUSTOMIZE, encoding="utf-8")
    split = tmp_path / "faulty.csv"
    split.write_text(
        "game,state,set\n"
        f"SonicTheHedgehog-Genesis,{FAULTY_LEVEL},train\n"
        "SonicTheHedgehog-Genesis,GreenHillZone.Act1,test\n",
        encoding="utf-8",
    )
    run_dir = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{REPO}", "PYTHONUNBUFFERED": "1"}
    cmd = [
        sys.executable, str(REPO / "scripts" / "train.py"),
        "--split", str(split), "--curriculum", "joint", "--backend", "synthetic",
        "--total-steps", "5000", "--num-envs", "2", "--rainbow.hidden-size", "32",
        "--run-dir", str(run_dir), "--quiet",
    ]  # fmt: skip
    start = time.monotonic()
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=REPO, env=env)
    assert time.monotonic() - start < 60
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1, result.stderr
    assert FAULTY_LEVEL in lines[0] and "ValueError: integration table has no entry for zone 1" in lines[0]
    assert "Traceback" not in result.stderr, result.stderr
    # The run directory is intact, and the environment's traceback is kept in it.
    assert (run_dir / "config.json").exists() and (run_dir / "episodes.csv").exists()
    assert not (run_dir / "DONE").exists()
    assert "Traceback" in (run_dir / "env_fault.txt").read_text(encoding="utf-8")
    assert str(run_dir / "env_fault.txt") in lines[0]
