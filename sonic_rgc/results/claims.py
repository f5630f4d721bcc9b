"""The paper's Figure 2 claims, each set against what a sweep measured, with a verdict from its 95% CI.

The paper (section 4, Figure 2) claims, on every game and split: RgC is comparable to Joint on the
training levels; on the held-out levels RgC is at least 15% above Joint; and RgC outperforms the
baselines (Joint and EPOpt) on the held-out levels. A verdict reads the interval, never the point
alone: a claim about a ratio holds when the whole CI is on its side of the threshold, fails when the
whole CI is on the other side, and is not resolved when the CI spans the threshold.

"Comparable" is read as non-inferiority within the paper's own 15%: a CI that merely includes 1
says nothing when it is wide (0.2 to 1.2 includes 1 and also a fivefold loss), so the claim holds
only when the whole CI lies above 1 - 15%.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sonic_rgc.results.aggregate import Estimate, interval, ratio_of_means, score_matrix
from sonic_rgc.results.load import JOINT_LABEL, RunResult, SweepResults
from sonic_rgc.seeding import derive_seed

RGC_LABEL = "rgc"
HELD_OUT_GAIN = 1.15
"""The paper's smallest held-out gain of RgC over Joint ("at least a 15% improvement")."""
COMPARABLE_MARGIN = 0.15
"""How far below Joint RgC's training-level ratio may reach and still be "comparable" (the paper's 15%)."""
MIN_AGENTS = 5
"""Fewest agents per side for a verdict: with one agent the bootstrap resamples that agent alone, so
the interval shows the other side's spread only, and with two to four it takes a handful of values."""


@dataclass(frozen=True)
class Claim:
    """One claim on one split: what the paper says, what was measured, and the verdict."""

    game: str
    split: str
    claim: str
    measured: str
    """The ratio and its 95% CI, with the agent counts."""
    verdict: str


def _ratio(point: float, low: float, high: float, n: int, n_base: int) -> str:
    return f"{point:.2f} [{low:.2f}, {high:.2f}] (n = {n} / {n_base})"


def comparable_verdict(low: float, high: float, margin: float = COMPARABLE_MARGIN) -> str:
    """ "Comparable": the CI of the ratio lies above ``1 - margin`` (RgC at most ``margin`` below Joint)."""
    if low > 1.0:
        return "holds, and more: RgC above Joint"
    return at_least_verdict(low, high, 1.0 - margin, "Joint")


def interval_verdict(
    low: float, high: float, threshold: float, *, above: bool = True, strict: bool = False
) -> str:
    """The one verdict rule: a claim that a quantity lies ``above`` (or below) ``threshold`` holds when
    its whole CI lies on that side, does not hold when the whole CI lies on the other side, and is not
    resolved when the CI spans it. A bound may touch the threshold on the claim's side ("at least"),
    unless ``strict`` ("beats", "drops"), where touching counts for the other side."""
    side, other = ("above", "below") if above else ("below", "above")
    lies_on_side = (low > threshold if strict else low >= threshold) if above else (
        high < threshold if strict else high <= threshold
    )
    if lies_on_side:
        return f"holds: the CI lies {side} {threshold:g}"
    lies_beyond = (high <= threshold if strict else high < threshold) if above else (
        low >= threshold if strict else low > threshold
    )
    if lies_beyond:
        return f"does not hold: the CI lies {'at or ' if strict else ''}{other} {threshold:g}"
    return f"not resolved: the CI spans {threshold:g}"


def at_least_verdict(low: float, high: float, threshold: float, other: str) -> str:
    """ "At least ``threshold`` times ``other``": the CI lies at or above it."""
    verdict = interval_verdict(low, high, threshold)
    if verdict.startswith("does not hold"):
        return verdict + (f", and RgC is below {other}" if high < 1.0 else "")
    if verdict.startswith("not resolved") and (low > 1.0 or high < 1.0):
        return verdict + f"; RgC {'above' if low > 1.0 else 'below'} {other}"
    return verdict


def paper_claims(
    results: SweepResults, rows: Sequence[Estimate], *, reps: int, seed: int, epopt_label: str | None = None
) -> list[Claim]:
    """The claims per game and split that has RgC runs (RgC against EPOpt where ``epopt_label``'s
    runs, default the first label starting with ``epopt``, are there too)."""
    if epopt_label is None:
        epopt_label = next((label for label in results.labels if label.startswith("epopt")), None)
    by_key = {(r.game, r.split, r.level_set, r.label): r for r in rows}
    claims: list[Claim] = []

    def judged(verdict: str, n: int, n_base: int) -> str:
        return (
            verdict
            if min(n, n_base) >= MIN_AGENTS
            else f"no verdict yet: fewer than {MIN_AGENTS} agents a side"
        )

    for game, split in dict.fromkeys((r.game, r.split) for r in rows):
        train = by_key.get((game, split, "train", RGC_LABEL))
        test = by_key.get((game, split, "test", RGC_LABEL))
        if train is not None:
            claims.append(
                Claim(
                    game, split, "training levels: RgC comparable to Joint",
                    _ratio(train.mean_ratio, train.ci_low, train.ci_high, train.n_agents, train.n_joint),
                    judged(comparable_verdict(train.ci_low, train.ci_high), train.n_agents, train.n_joint),
                )
            )  # fmt: skip
        if test is not None:
            held_out = at_least_verdict(test.ci_low, test.ci_high, HELD_OUT_GAIN, "Joint")
            claims.append(
                Claim(
                    game, split, f"held-out levels: RgC at least {HELD_OUT_GAIN:g}x Joint",
                    _ratio(test.mean_ratio, test.ci_low, test.ci_high, test.n_agents, test.n_joint),
                    judged(held_out, test.n_agents, test.n_joint),
                )
            )  # fmt: skip
        against_epopt = _rgc_over(results, game, split, epopt_label, reps=reps, seed=seed)
        if against_epopt is not None:
            point, low, high, n, n_base = against_epopt
            claims.append(
                Claim(
                    game, split, f"held-out levels: RgC above EPOpt ({epopt_label})",
                    _ratio(point, low, high, n, n_base),
                    judged(at_least_verdict(low, high, 1.0, "EPOpt"), n, n_base),
                )
            )  # fmt: skip
    return claims


def _rgc_over(
    results: SweepResults, game: str, split: str, base: str | None, *, reps: int, seed: int
) -> tuple[float, float, float, int, int] | None:
    """RgC's mean held-out score over ``base``'s, with the bootstrap CI Figure 2 uses (agents of both
    sides resampled independently); None when either side has no held-out results."""
    if base is None or base == JOINT_LABEL:
        return None

    def runs_of(label: str) -> list[RunResult]:
        same = [r for r in results.runs if (r.game, r.split, r.label) == (game, split, label)]
        return [r for r in same if "test" in r.returns]

    rgc, other = runs_of(RGC_LABEL), runs_of(base)
    if not rgc or not other:
        return None
    levels = sorted(other[0].returns["test"])
    rgc = [r for r in rgc if sorted(r.returns["test"]) == levels]
    if not rgc:
        return None
    point, low, high = interval(
        ratio_of_means,
        score_matrix(rgc, "test", levels),
        score_matrix(other, "test", levels),
        reps=reps,
        seed=derive_seed(seed, game, split, RGC_LABEL, base),
    )
    return point, low, high, len(rgc), len(other)


def claims_markdown(claims: Sequence[Claim]) -> str:
    """The claims as a Markdown table (game and split, claim, measured ratio, verdict)."""
    lines = [
        "| game | split | the paper's claim | measured ratio [95% CI] (agents) | verdict |",
        "| --- | --- | --- | ---: | --- |",
    ]
    lines += [f"| {c.game} | {c.split} | {c.claim} | {c.measured} | {c.verdict} |" for c in claims]
    return "\n".join(lines) + "\n"
