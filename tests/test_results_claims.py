"""The paper's Figure 2 claims: verdicts read the whole 95% CI, and RgC is set against EPOpt too."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sonic_rgc.results import SweepResults, aggregate, load_sweep
from sonic_rgc.results.claims import at_least_verdict, claims_markdown, comparable_verdict, paper_claims
from tests.fabricated_runs import write_scored_sweep


@pytest.mark.parametrize(
    ("low", "high", "verdict"),
    [
        (0.9, 1.2, "holds: the CI lies above 0.85"),
        (0.85, 0.95, "holds: the CI lies above 0.85"),
        (1.1, 1.4, "holds, and more: RgC above Joint"),
        (0.5, 0.8, "does not hold: the CI lies below 0.85, and RgC is below Joint"),
        (0.19, 1.22, "not resolved: the CI spans 0.85"),
        (0.7, 0.95, "not resolved: the CI spans 0.85; RgC below Joint"),
    ],
)
def test_comparable_means_the_whole_ci_lies_above_85_percent_of_joint(
    low: float, high: float, verdict: str
) -> None:
    assert comparable_verdict(low, high) == verdict


@pytest.mark.parametrize(
    ("low", "high", "verdict"),
    [
        (1.2, 1.9, "holds: the CI lies above 1.15"),
        (1.15, 1.3, "holds: the CI lies above 1.15"),
        (0.9, 1.1, "does not hold: the CI lies below 1.15"),
        (0.5, 0.9, "does not hold: the CI lies below 1.15, and RgC is below Joint"),
        (1.05, 1.5, "not resolved: the CI spans 1.15; RgC above Joint"),
        (0.9, 1.5, "not resolved: the CI spans 1.15"),
    ],
)
def test_at_least_holds_only_when_the_whole_ci_clears_the_threshold(
    low: float, high: float, verdict: str
) -> None:
    assert at_least_verdict(low, high, 1.15, "Joint") == verdict


def claims_sweep(root: Path, test_factors: dict[str, float]) -> Path:
    rng = np.random.default_rng(1)
    return write_scored_sweep(
        root,
        [("toy-split", label, seed) for label in test_factors for seed in range(6)],
        lambda split, label, seed: (
            {"A.Act1": float(100 * rng.lognormal(0, 0.05)), "A.Act2": 100.0},
            {"B.Act1": float(100 * test_factors[label] * rng.lognormal(0, 0.05))},
        ),
    )


def test_the_claims_of_a_sweep_where_rgc_doubles_joint_and_epopt_on_held_out_levels(tmp_path: Path) -> None:
    results = load_sweep(claims_sweep(tmp_path, {"joint": 1.0, "epopt-epsilon0.2": 1.0, "rgc": 2.0}))
    rows = aggregate(results, reps=300).rows
    claims = paper_claims(results, rows, reps=300, seed=0)
    assert [c.claim for c in claims] == [
        "training levels: RgC comparable to Joint",
        "held-out levels: RgC at least 1.15x Joint",
        "held-out levels: RgC above EPOpt (epopt-epsilon0.2)",
    ]
    assert claims[0].verdict == "holds: the CI lies above 0.85"
    assert claims[1].verdict == "holds: the CI lies above 1.15"
    assert claims[2].verdict == "holds: the CI lies above 1"
    point = float(claims[1].measured.split()[0])
    assert 1.8 < point < 2.2 and claims[1].measured.endswith("(n = 6 / 6)")
    text = claims_markdown(claims)
    assert text.count("\n") == 2 + 3 and "| toy-split | held-out levels: RgC above EPOpt" in text


def test_too_few_agents_get_no_verdict(tmp_path: Path) -> None:
    results = load_sweep(claims_sweep(tmp_path, {"joint": 1.0, "rgc": 2.0}))
    few = SweepResults(results.root, tuple(r for r in results.runs if r.label == "joint" or r.seed < 4),
                       results.missing, results.labels, results.from_sweep)  # fmt: skip
    claims = paper_claims(few, aggregate(few, reps=200).rows, reps=200, seed=0)
    assert {c.verdict for c in claims} == {"no verdict yet: fewer than 5 agents a side"}
    assert claims[1].measured.endswith("(n = 4 / 6)")


def test_no_claims_without_rgc_and_none_against_epopt_without_it(tmp_path: Path) -> None:
    results = load_sweep(claims_sweep(tmp_path / "a", {"joint": 1.0, "epopt-epsilon0.2": 1.0}))
    assert paper_claims(results, aggregate(results, reps=50).rows, reps=50, seed=0) == []
    results = load_sweep(claims_sweep(tmp_path / "b", {"joint": 1.0, "rgc": 0.5}))
    claims = paper_claims(results, aggregate(results, reps=300).rows, reps=300, seed=0)
    assert len(claims) == 2
    assert claims[1].verdict == "does not hold: the CI lies below 1.15, and RgC is below Joint"
