"""Normalisation by Joint and its bootstrap intervals, on fabricated results with known answers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from sonic_rgc.results import NoJointError, NoResultsError, aggregate, load_sweep
from sonic_rgc.results.aggregate import interval, ratio_of_means
from sonic_rgc.results.tables import markdown
from sonic_rgc.rundir import RUNS
from tests.fabricated_runs import run_name, write_run, write_sweep

TRAIN = ("A.Act1", "A.Act2")
TEST = ("B.Act1", "B.Act2")


def make_sweep(root: Path, scores: dict[str, list[tuple[float, float]]], split: str = "toy-split") -> Path:
    """A sweep where agent i of ``label`` returns scores[label][i] = (train, test) on every level."""
    planned = [(split, label, seed) for label, agents in scores.items() for seed in range(len(agents))]
    write_sweep(root, planned)
    for label, agents in scores.items():
        for seed, (train, test) in enumerate(agents):
            write_run(
                root / RUNS / run_name(split, label, seed),
                curriculum=label,
                seed=seed,
                split=split,
                train=dict.fromkeys(TRAIN, train),
                test=dict.fromkeys(TEST, test),
                train_levels=TRAIN,
                test_levels=TEST,
            )
    return root


def rows_by_key(table) -> dict[tuple[str, str], object]:
    return {(r.level_set, r.label): r for r in table.rows}


def test_ratio_to_joint_is_exact_and_its_interval_resamples_joint(tmp_path: Path) -> None:
    sweep = make_sweep(
        tmp_path,
        {"joint": [(100, 10), (200, 30)], "rgc": [(300, 40), (300, 40)], "epopt-epsilon0.2": [(150, 20)]},
    )
    table = aggregate(load_sweep(sweep), reps=500, seed=1)
    rows = rows_by_key(table)
    assert [(r.level_set, r.label) for r in table.rows] == [
        ("train", "joint"), ("train", "rgc"), ("train", "epopt-epsilon0.2"),
        ("test", "joint"), ("test", "rgc"), ("test", "epopt-epsilon0.2"),
    ]  # fmt: skip
    rgc = rows["train", "rgc"]
    assert (rgc.game, rgc.split, rgc.n_agents, rgc.n_joint) == ("SonicTheHedgehog-Genesis", "toy-split", 2, 2)
    assert rgc.joint_mean_return == 150.0 and rgc.mean_return == 300.0
    assert rgc.mean_ratio == 2.0 and rgc.iqm == 2.0
    # RgC's agents are identical, so all the uncertainty is Joint's: its resampled mean is 100, 150 or 200.
    assert 1.5 <= rgc.ci_low < 2.0 < rgc.ci_high <= 3.0
    assert rgc.ci_low == pytest.approx(1.5) and rgc.ci_high == pytest.approx(3.0)
    assert rows["test", "rgc"].mean_ratio == pytest.approx(2.0)
    assert rows["train", "epopt-epsilon0.2"].mean_ratio == 1.0
    joint = rows["train", "joint"]
    assert joint.mean_ratio == 1.0 and joint.ci_low < 1.0 < joint.ci_high


def test_a_label_equal_to_joint_has_ratio_one_inside_its_interval(tmp_path: Path) -> None:
    agents = [(120, 12), (80, 9), (100, 15), (140, 7)]
    sweep = make_sweep(tmp_path, {"joint": agents, "rgc": list(agents)})
    for row in aggregate(load_sweep(sweep), reps=300).rows:
        assert row.mean_ratio == pytest.approx(1.0)
        assert row.ci_low < 1.0 < row.ci_high
        assert row.iqm_ci_low <= row.iqm <= row.iqm_ci_high


def test_iqm_is_rliables_on_scores_normalised_per_level(tmp_path: Path) -> None:
    planned = [("toy-split", "joint", s) for s in range(2)] + [("toy-split", "rgc", s) for s in range(4)]
    write_sweep(tmp_path, planned)
    joint = [{"A.Act1": 100, "A.Act2": 10}, {"A.Act1": 300, "A.Act2": 30}]
    rgc = [{"A.Act1": v, "A.Act2": w} for v, w in [(100, 10), (200, 60), (400, 20), (800, 80)]]
    for label, agents in (("joint", joint), ("rgc", rgc)):
        for seed, train in enumerate(agents):
            write_run(tmp_path / RUNS / run_name("toy-split", label, seed), curriculum=label, train=train)
    (row,) = [r for r in aggregate(load_sweep(tmp_path), reps=200).rows if r.label == "rgc"]
    normalised = np.array([[a["A.Act1"] / 200, a["A.Act2"] / 20] for a in rgc])
    assert row.iqm == pytest.approx(stats.trim_mean(normalised, 0.25, axis=None))
    assert row.mean_ratio == pytest.approx(np.mean([list(a.values()) for a in rgc]) / 110)
    assert row.iqm_ci_low < row.iqm < row.iqm_ci_high


def test_missing_runs_are_reported_and_the_rest_aggregated(tmp_path: Path) -> None:
    sweep = make_sweep(tmp_path, {"joint": [(100, 10), (100, 10)], "rgc": [(200, 20)]})
    write_sweep(sweep, [("toy-split", "joint", 0), ("toy-split", "joint", 1), ("toy-split", "rgc", 0),
                        ("toy-split", "rgc", 1)])  # fmt: skip
    results = load_sweep(sweep)
    assert [m.name for m in results.missing] == ["toy-split-rgc-s1"]
    rows = rows_by_key(aggregate(results, reps=100))
    assert rows["test", "rgc"].n_agents == 1 and rows["test", "rgc"].mean_ratio == 2.0


def test_intervals_are_seeded_and_leave_numpys_global_generator_alone(tmp_path: Path) -> None:
    sweep = make_sweep(tmp_path, {"joint": [(100, 10), (150, 30), (90, 12)], "rgc": [(200, 20), (120, 25)]})
    results = load_sweep(sweep)
    np.random.seed(123)
    expected_draw = np.random.random()
    np.random.seed(123)
    first = aggregate(results, reps=200, seed=5)
    assert np.random.random() == expected_draw
    assert aggregate(results, reps=200, seed=5) == first
    assert aggregate(results, reps=200, seed=6) != first


def test_without_joint_or_results_nothing_is_normalised(tmp_path: Path) -> None:
    with pytest.raises(NoJointError, match="joint"):
        aggregate(load_sweep(make_sweep(tmp_path / "a", {"rgc": [(1, 1)], "epopt": [(2, 2)]})), reps=10)
    write_sweep(tmp_path / "b", [("toy-split", "joint", 0)])
    with pytest.raises(NoResultsError, match="no run"):
        aggregate(load_sweep(tmp_path / "b"), reps=10)


def test_a_group_without_joint_is_noted_not_fatal(tmp_path: Path) -> None:
    make_sweep(tmp_path, {"joint": [(100, 10)], "rgc": [(200, 20)]}, split="one")
    write_run(
        tmp_path / RUNS / "two-rgc-s0", curriculum="rgc", split="two", train=dict.fromkeys(TRAIN, 5.0)
    )
    plan = json.loads((tmp_path / "sweep.json").read_text())
    plan["runs"].append({"name": "two-rgc-s0", "split": "two", "curriculum": "rgc", "options": {},
                         "label": "rgc", "seed": 0})  # fmt: skip
    (tmp_path / "sweep.json").write_text(json.dumps(plan))
    table = aggregate(load_sweep(tmp_path), reps=50)
    assert {r.split for r in table.rows} == {"one"}
    assert any("two train: no Joint run" in note for note in table.notes)


def test_updates_per_agent_are_shown_and_zero_updates_are_noted(tmp_path: Path) -> None:
    planned = [("toy-split", label, seed) for label in ("joint", "rgc") for seed in range(2)]
    write_sweep(tmp_path, planned)
    updates = {"joint": (4_500, 4_502), "rgc": (0, 0)}
    for split, label, seed in planned:
        write_run(
            tmp_path / RUNS / run_name(split, label, seed),
            curriculum=label,
            seed=seed,
            train=dict.fromkeys(TRAIN, 10.0 + seed),
            updates=updates[label][seed],
        )
    table = aggregate(load_sweep(tmp_path), reps=50)
    rows = rows_by_key(table)
    assert (rows["train", "joint"].updates_min, rows["train", "joint"].updates_max) == (4_500, 4_502)
    assert "| 4,500-4,502 |" in markdown(table.rows) and "| 0 |" in markdown(table.rows)
    assert any("rgc: its agents made 0 gradient updates" in note for note in table.notes)
    assert not any("joint: its agents made 0" in note for note in table.notes)


def test_interval_covers_a_known_ratio() -> None:
    """60 simulated sweeps, true ratio 1.2: a good agent is good on every level (correlated levels)."""
    rng = np.random.default_rng(2024)
    true_ratio, base = 1.2, np.array([1000.0, 2500.0, 1800.0])

    def agents(count: int, factor: float) -> np.ndarray:
        skill = rng.lognormal(0.0, 0.3, size=(count, 1))
        return base * factor * skill * rng.lognormal(0.0, 0.1, size=(count, len(base)))

    covered = 0
    for sim in range(60):
        n_label, n_joint = rng.integers(5, 11, size=2)
        _, low, high = interval(
            ratio_of_means, agents(n_label, true_ratio), agents(n_joint, 1.0), reps=200, seed=sim
        )
        assert low <= high and not math.isnan(low)
        covered += low <= true_ratio <= high
    assert covered >= 51, f"the 95% CI covered the true ratio in only {covered} of 60 simulations"
