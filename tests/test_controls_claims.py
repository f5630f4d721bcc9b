"""The controls claims tables: the paper's claims judged by Figure 2's whole-interval rule."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from sonic_rgc.controls import settings
from sonic_rgc.controls.claims import agent_counts, claims_markdown, task_claims
from sonic_rgc.controls.figures import TaskScores
from sonic_rgc.results.claims import interval_verdict


def task_scores(task: str, per_method: dict[str, np.ndarray]) -> TaskScores:
    grid = [tuple(s) for s in itertools.product(*settings.TEST_GRIDS[task].values())]
    return TaskScores(
        task=task,
        variables=tuple(settings.TEST_GRIDS[task]),
        settings=tuple(grid),
        scores=per_method,
        seeds={m: [f"seed{i:02d}" for i in range(len(v))] for m, v in per_method.items()},
        unfinished={},
        metric="error" if task == "ball" else "success",
        root=Path("store"),
    )


def by_claim(claims: list, start: str) -> object:
    return next(c for c in claims if c.claim.startswith(start))


@pytest.mark.parametrize(
    ("low", "high", "above", "verdict"),
    [
        (0.6, 0.9, True, "holds: the CI lies above 0.5"),
        (0.1, 0.4, True, "does not hold: the CI lies below 0.5"),
        (0.4, 0.6, True, "not resolved: the CI spans 0.5"),
        (0.1, 0.4, False, "holds: the CI lies below 0.5"),
        (0.6, 0.9, False, "does not hold: the CI lies above 0.5"),
        (0.5, 0.9, True, "holds: the CI lies above 0.5"),  # a bound may touch the threshold
    ],
)
def test_one_rule_reads_the_whole_interval(low: float, high: float, above: bool, verdict: str) -> None:
    assert interval_verdict(low, high, 0.5, above=above) == verdict


def test_a_setting_claim_is_judged_by_every_settings_interval_not_by_point_estimates() -> None:
    rng = np.random.default_rng(0)
    agents, cells = 15, 25
    # every agent balances on 60% of the episodes everywhere, give or take: CIs around 0.6
    steady = np.clip(0.6 + rng.normal(0, 0.02, size=(agents, cells)), 0, 1)
    # bimodal agents (all or nothing) with a mean of about 0.5: every CI spans 0.5
    bimodal = np.repeat((np.arange(agents) % 2 == 0).astype(float)[:, None], cells, axis=1)
    failing = np.full((agents, cells), 0.6)
    failing[:, 3] = 0.1  # one setting wholly below 0.5
    scores = task_scores("cartpole", {"joint": failing, "epopt": steady, "rgc": bimodal})
    claims = task_claims(scores, reps=500)
    rgc = by_claim(claims, "RgC keeps a success rate above 50%")
    assert rgc.verdict == "not resolved: 25 settings' CIs span 0.5"
    assert "point estimates at 0.5 or more on 25 of 25" in rgc.measured  # the count is named as points
    joint = by_claim(claims, "... which Joint does not")
    assert joint.verdict == "holds: on 1 setting the CI lies below 0.5"
    epopt = by_claim(claims, "... which EPOpt-0.2 does not")
    assert epopt.verdict == "does not hold: every setting's CI lies above 0.5"


def test_differences_and_drops_get_the_verdict_of_their_interval() -> None:
    masses = len(settings.TEST_GRIDS["pendulum"]["mass"])
    falling = np.tile(np.linspace(1.0, 0.4, masses), (10, 1))
    flat = np.full((10, masses), 0.9)
    claims = task_claims(task_scores("pendulum", {"joint": falling, "rgc": flat, "oracle": flat}), reps=500)
    assert by_claim(claims, "Joint drops as the test mass grows").verdict == "holds: the CI lies below 0"
    assert by_claim(claims, "RgC drops").verdict == "does not hold: the CI lies at or above 0"  # [0, 0]
    assert by_claim(claims, "RgC comes within 1% of the oracle").verdict == "holds: the CI lies above -0.01"
    beats = by_claim(claims, "(implied) RgC beats Joint")
    assert beats.measured.startswith("RgC - Joint = +0.") and beats.verdict == "holds: the CI lies above 0"
    assert by_claim(claims, "RgC does not dip").verdict == "holds: the CI lies above -0.15"
    assert not any(c.claim.startswith("EPOpt beats Joint") for c in claims)  # no EPOpt agents


def test_the_ball_compares_errors_with_the_oracle_as_ratios_and_few_agents_get_no_verdict() -> None:
    cells = len(settings.TEST_GRIDS["ball"]["mass"])
    rng = np.random.default_rng(1)
    oracle = 0.1 + rng.uniform(0, 0.01, size=(6, cells))
    scores = {"joint": oracle * 3, "rgc": oracle * 1.2, "oracle": oracle}
    claims = task_claims(task_scores("ball", scores), reps=500)
    assert by_claim(claims, "RgC's error is within 2x").verdict == "holds: the CI lies below 2"
    assert by_claim(claims, "Joint's error is about 3x").verdict == "holds: the CI lies above 2"
    assert by_claim(claims, "(implied) RgC beats Joint").verdict == "holds: the CI lies below 0"
    few = task_claims(task_scores("ball", {m: v[:3] for m, v in scores.items()}), reps=500)
    assert all(c.verdict == "no verdict yet: fewer than 5 agents a side" for c in few)
    text = claims_markdown(claims, agent_counts(task_scores("ball", scores)))
    assert "agents: Joint 6, RgC 6, Oracle 6" in text and text.count("\n| ") == 4
