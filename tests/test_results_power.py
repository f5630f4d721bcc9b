"""The power table: simulated experiments from a store's agents, every cell, and figure2.py's power.md."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sonic_rgc.results import load_sweep
from sonic_rgc.results.errors import ResultsError
from sonic_rgc.results.power import agents_needed, power, power_markdown, power_rows
from tests.fabricated_runs import write_scored_sweep

REPO = Path(__file__).resolve().parents[1]


def test_power_grows_with_agents_and_stays_low_without_an_effect() -> None:
    scores = np.random.default_rng(1).lognormal(mean=8.0, sigma=0.4, size=10)
    few, many = power(scores, 3, experiments=200, reps=400), power(scores, 60, experiments=200, reps=400)
    assert few < 0.5 < many
    assert power(scores, 20, effect=1.0, experiments=200, reps=400) <= 0.1
    assert power(np.full(5, 100.0), 2, experiments=20, reps=100) == 1.0  # no spread: always resolved
    with pytest.raises(ResultsError, match="at least two agents"):
        power([1.0], 5)


def test_agents_needed_stops_at_the_first_count_with_enough_power() -> None:
    n, tried = agents_needed(np.full(5, 100.0), candidates=[2, 5, 10])
    assert n == 2 and list(tried) == [2]
    noisy = np.array([1.0, 100.0, 1.0, 100.0])
    n, tried = agents_needed(noisy, candidates=[2, 3])
    assert n is None and list(tried) == [2, 3]


def spread_store(root: Path) -> Path:
    """Joint agents that barely differ on split a, RgC agents that differ tenfold; one EPOpt agent."""
    planned = [("a", label, s) for label in ("joint", "rgc") for s in range(6)] + [("a", "epopt", 0)]

    def scores(split: str, label: str, seed: int) -> tuple[dict[str, float], dict[str, float]]:
        test = 100.0 + seed if label == "joint" else 10.0 ** (1 + seed % 2)
        return {"A.Act1": 50.0 + seed, "A.Act2": 50.0}, {"B.Act1": test}

    return write_scored_sweep(root, planned, scores)


def test_every_cell_with_two_agents_gets_its_spread_and_power(tmp_path: Path) -> None:
    results = load_sweep(spread_store(tmp_path / "store"))
    rows = power_rows(results, candidates=[2, 6, 40])
    cells = [(r.level_set, r.label) for r in rows]
    # EPOpt has one agent: no spread, no row
    assert cells == [("train", "joint"), ("train", "rgc"), ("test", "joint"), ("test", "rgc")]
    joint_test = next(r for r in rows if r.level_set == "test" and r.label == "joint")
    assert joint_test.agents == 6
    assert joint_test.mean == pytest.approx(102.5)
    assert joint_test.sd == pytest.approx(np.std(np.arange(100.0, 106.0), ddof=1))
    assert joint_test.needed == 2 and joint_test.power_here == 1.0  # a 1.7% spread resolves 15% at once
    rgc_test = next(r for r in rows if r.level_set == "test" and r.label == "rgc")
    assert rgc_test.cv == pytest.approx(rgc_test.sd / 55.0)
    assert rgc_test.needed is None and list(rgc_test.tried) == [2, 6, 40]
    assert rgc_test.power_here < 0.5
    text = power_markdown(rows, 1.15)
    assert "| a | test | rgc | 6 | 55 |" in text and "| > 40 |" in text
    with pytest.raises(ResultsError, match="increasing"):
        power_rows(results, candidates=[6, 2])


def test_figure2_writes_the_power_table_only_when_asked(tmp_path: Path) -> None:
    store = spread_store(tmp_path / "store")
    base = [sys.executable, str(REPO / "scripts" / "figure2.py"), str(store), "--reps", "200"]
    plain = subprocess.run([*base, "--out-dir", str(tmp_path / "plain")], capture_output=True, text=True)
    assert plain.returncode == 0, plain.stderr
    assert not (tmp_path / "plain" / "power.md").exists()
    asked_args = [*base, "--out-dir", str(tmp_path / "out"), "--power-agents", "2", "6"]
    asked = subprocess.run(asked_args, capture_output=True, text=True)
    assert asked.returncode == 0, asked.stderr
    table = (tmp_path / "out" / "power.md").read_text()
    assert "| a | test | joint | 6 | 102 |" in table and "power at n agents" in table
    bad = subprocess.run([*base, "--out-dir", str(tmp_path / "bad"), "--power-agents", "6", "2"],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode != 0 and "increasing" in bad.stderr and "Traceback" not in bad.stderr
