"""ResultsStore: what a finished run leaves in the store, and what a fresh sweep directory gets back."""

from __future__ import annotations

from pathlib import Path

import pytest

from sonic_rgc.errors import ConfigError
from sonic_rgc.results.testing import write_run
from sonic_rgc.sweep.spec import RunSpec, SweepConfig, build_plan, read_plan
from sonic_rgc.sweep.store import ResultsStore

SPEC = RunSpec(name="toy-joint-s0", split="toy-split", curriculum="joint", options={}, label="joint", seed=0)


def finished_run(sweep_dir: Path, done: bool = True) -> Path:
    root = write_run(
        SPEC.root(sweep_dir), train={"A.Act1": 1.0, "A.Act2": 2.0}, test={"B.Act1": 3.0}, done=done
    )
    for level_set in ("train", "test"):  # evaluate.py writes levels.json last: the evaluation is done
        (root / "eval" / f"final-{level_set}" / "levels.json").write_text("{}")
    (root / "checkpoints").mkdir()
    (root / "checkpoints" / "final.pt").write_bytes(b"large")
    (root / "tb").mkdir()
    (root / "tb" / "events.out.tfevents.1").write_bytes(b"large")
    return root


def test_a_finished_run_is_exported_without_checkpoints_or_tensorboard(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path / "store")
    finished_run(tmp_path / "sweep")
    assert store.export(tmp_path / "sweep", SPEC)
    kept = {p.relative_to(store.run(SPEC).root).as_posix() for p in store.run(SPEC).root.rglob("*")}
    assert {"DONE", "config.json", "split.csv", "eval/final-test/levels.csv"} <= kept
    assert not any(k.startswith(("checkpoints", "tb")) for k in kept)


def test_an_unfinished_run_is_not_exported(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path / "store")
    finished_run(tmp_path / "sweep", done=False)
    assert not store.export(tmp_path / "sweep", SPEC)
    assert not store.run(SPEC).root.exists() and not store.holds(SPEC)


def test_restore_fills_a_fresh_or_half_trained_directory_and_leaves_a_finished_one(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path / "store")
    finished_run(tmp_path / "old")
    store.export(tmp_path / "old", SPEC)
    fresh = tmp_path / "fresh"
    assert store.holds(SPEC)
    assert store.restore(fresh, SPEC)
    assert (SPEC.root(fresh) / "DONE").exists() and not (SPEC.root(fresh) / "checkpoints").exists()
    half = tmp_path / "half"
    finished_run(half, done=False)
    assert store.restore(half, SPEC) and (SPEC.root(half) / "DONE").exists()
    assert not store.restore(fresh, SPEC), "a finished run is left as it is"


def test_the_stores_plan_keeps_the_runs_a_partial_command_leaves_out(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path / "store")
    whole = build_plan(
        SweepConfig(tmp_path / "sweep", splits=["sonic1-split1"], curricula=["joint", "rgc"], seeds=[0, 1])
    )
    store.save_plan(whole)
    part = build_plan(
        SweepConfig(tmp_path / "sweep", splits=["sonic1-split1"], curricula=["rgc"], seeds=[1, 2])
    )
    store.save_plan(part)
    saved = read_plan(store.root)
    assert saved is not None
    assert {run.name for run in saved.runs} == {run.name for run in whole.runs} | {"sonic1-split1-rgc-s2"}
    assert saved.seeds == [0, 1, 2] and saved.curricula == ["rgc", "joint"]
    other = build_plan(SweepConfig(tmp_path / "sweep", splits=["sonic1-split1"], seeds=[0], total_steps=500))
    with pytest.raises(ConfigError, match=r"holds another sweep .*'total_steps'"):
        store.save_plan(other)
    assert read_plan(store.root) == saved, "a refused plan changes nothing"
