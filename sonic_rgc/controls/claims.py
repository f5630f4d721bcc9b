"""The paper's claims on Figures 3-5, each set against the controls store, judged by Figure 2's rule.

One verdict rule for every results page (``sonic_rgc.results.claims.interval_verdict``): a claim
holds when the whole 95% CI lies on its side of the threshold, fails when the whole CI lies on the
other side, and is not resolved when the CI spans it. A claim about every setting ("above 50% on
every setting") holds when every setting's CI lies above, fails when some setting's CI lies wholly
below, and is otherwise not resolved; counts of point estimates are shown beside it, labelled as such.

Where the paper's words need a number the rule reads them as Figure 2 reads "comparable": within
the paper's own 15%, here 0.15 of success rate (:data:`GENERALISE_MARGIN`); "about 3x the
oracle's" is read as "more than 2x", the bound the paper puts on RgC.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sonic_rgc.controls.figures import Difference, SummaryRow, TaskScores, differences, label, summarise
from sonic_rgc.results.claims import MIN_AGENTS, interval_verdict
from sonic_rgc.results.figures import mean_band
from sonic_rgc.seeding import derived_rng

REPS = 10_000
"""Bootstrap resamples per interval (as the figures' tables)."""
HALF = 0.5
"""The cart-pole's success threshold ("keeps a success rate above 50%")."""
GENERALISE_MARGIN = 0.15
"""How far (in success rate) below its training masses' an agent's success at an unseen lighter mass
may reach and still "generalise", and RgC's at mass 11 below its mass 1 and still "not dip" (the
paper's 15%, as Figure 2's "comparable")."""


@dataclass(frozen=True)
class ControlsClaim:
    """One claim of the paper on one task: its words, what the store measured, and the verdict."""

    claim: str
    measured: str
    verdict: str


def _ci(point: float, low: float, high: float, *, ratio: bool = False, digits: int = 3) -> str:
    if ratio:
        return f"x{point:.2f} [x{low:.2f}, x{high:.2f}]"
    return f"{point:+.{digits}f} [{low:+.{digits}f}, {high:+.{digits}f}]"


def _judged(verdict: str, *agents: int) -> str:
    return verdict if min(agents) >= MIN_AGENTS else f"no verdict yet: fewer than {MIN_AGENTS} agents a side"


def _setting_text(scores: TaskScores, setting: Sequence[float]) -> str:
    return ", ".join(f"{v.split('_')[0]} {x:g}" for v, x in zip(scores.variables, setting, strict=True))


def _compare(
    found: dict[tuple[str, str], Difference],
    scores: TaskScores,
    method: str,
    baseline: str,
    claim: str,
    threshold: float,
    *,
    above: bool,
    strict: bool = False,
) -> ControlsClaim | None:
    d = found.get((method, baseline))
    if d is None:
        return None
    sign = "/" if d.ratio else "-"
    interval = _ci(d.difference, d.ci_low, d.ci_high, ratio=d.ratio)
    verdict = interval_verdict(d.ci_low, d.ci_high, threshold, above=above, strict=strict)
    agents = len(scores.scores[method]), len(scores.scores[baseline])
    measured = f"{label(method)} {sign} {label(baseline)} = {interval}"
    return ControlsClaim(claim, measured, _judged(verdict, *agents))


def _paired_change(
    scores: TaskScores,
    method: str,
    to: Sequence[int],
    since: Sequence[int],
    *,
    seed: int,
    reps: int,
    tag: str,
) -> tuple[float, float, float]:
    """Per agent: its mean over the settings ``to`` minus its mean over ``since``; the mean over agents
    with a 95% bootstrap CI (agents resampled; the two means of one agent stay paired)."""
    matrix = scores.scores[method]
    change = matrix[:, list(to)].mean(axis=1) - matrix[:, list(since)].mean(axis=1)
    return mean_band(change, reps, derived_rng(seed, "controls-claim", scores.task, method, tag))


def _every_setting(rows: Sequence[SummaryRow], scores: TaskScores, method: str) -> tuple[str, str]:
    """What "above 50% on every setting" measures for ``method``, and its verdict."""
    cells = [r for r in rows if r.method == method and r.setting is not None]
    above = sum(r.ci_low >= HALF for r in cells)
    below = sum(r.ci_high < HALF for r in cells)
    worst = min(cells, key=lambda r: r.mean)
    points = sum(r.mean >= HALF for r in cells)
    measured = (
        f"worst setting {worst.mean:.2f} [{worst.ci_low:.2f}, {worst.ci_high:.2f}] "
        f"({_setting_text(scores, worst.setting or ())}); CI above 0.5 on {above} of {len(cells)} settings, "
        f"wholly below on {below}; point estimates at 0.5 or more on {points} of {len(cells)}"
    )
    if above == len(cells):
        verdict = "holds: every setting's CI lies above 0.5"
    elif below:
        verdict = f"does not hold: on {below} setting{'s' if below > 1 else ''} the CI lies below 0.5"
    else:
        verdict = f"not resolved: {len(cells) - above} settings' CIs span 0.5"
    return measured, _judged(verdict, worst.agents)


def _falls_below_somewhere(rows: Sequence[SummaryRow], scores: TaskScores, method: str) -> ControlsClaim:
    """ "... which neither baseline does": the baseline falls below 50% on some setting."""
    measured, every = _every_setting(rows, scores, method)
    if every.startswith("holds"):
        verdict = "does not hold: every setting's CI lies above 0.5"
    elif every.startswith("does not hold"):
        verdict = every.replace("does not hold", "holds", 1)
    else:
        verdict = every
    claim = f"... which {label(method)} does not (below 50% on some setting)"
    return ControlsClaim(claim, f"{label(method)}: {measured}", verdict)


def pendulum_claims(
    scores: TaskScores, found: dict[tuple[str, str], Difference], *, seed: int, reps: int
) -> list[ControlsClaim]:
    masses = [s[0] for s in scores.settings]
    trained = [j for j, m in enumerate(masses) if int(m) % 2 == 0]
    lighter = [j for j, m in enumerate(masses) if m < min(masses[k] for k in trained)]
    claims = []
    for method in scores.methods:
        n = len(scores.scores[method])
        if lighter:
            mass = f"{masses[lighter[0]]:g}"
            change = _paired_change(scores, method, lighter, trained, seed=seed, reps=reps, tag="lighter")
            claims.append(
                ControlsClaim(
                    f"{label(method)} generalises to lower masses (read: its success at the unseen mass "
                    f"{mass} at most {GENERALISE_MARGIN:g} below its mean over the training masses)",
                    f"success at mass {mass} minus over the training masses: {_ci(*change)}",
                    _judged(interval_verdict(change[1], change[2], -GENERALISE_MARGIN), n),
                )
            )
    for method in scores.methods:
        if method == "oracle":
            continue
        point, low, high = _paired_change(scores, method, [-1], [0], seed=seed, reps=reps, tag="heavier")
        claims.append(
            ControlsClaim(
                f"{label(method)} drops as the test mass grows",
                f"success at mass {masses[-1]:g} minus at mass {masses[0]:g}: {_ci(point, low, high)}",
                _judged(
                    interval_verdict(low, high, 0.0, above=False, strict=True), len(scores.scores[method])
                ),
            )
        )
    if "rgc" in scores.scores and len(masses) > 2:
        point, low, high = _paired_change(scores, "rgc", [-2], [0], seed=seed, reps=reps, tag="dip")
        claims.append(
            ControlsClaim(
                f"RgC does not dip until the highest mass (read: its success at mass {masses[-2]:g} at most "
                f"{GENERALISE_MARGIN:g} below its success at mass {masses[0]:g})",
                f"RgC's success at mass {masses[-2]:g} minus at mass {masses[0]:g}: {_ci(point, low, high)}",
                _judged(interval_verdict(low, high, -GENERALISE_MARGIN), len(scores.scores["rgc"])),
            )
        )
    claims += [
        _compare(found, scores, "rgc", "oracle", "RgC comes within 1% of the oracle", -0.01, above=True),
        _compare(found, scores, "epopt", "joint", "EPOpt beats Joint", 0.0, above=True, strict=True),
        _compare(found, scores, "rgc", "joint", "(implied) RgC beats Joint", 0.0, above=True, strict=True),
    ]
    return [c for c in claims if c is not None]


def cartpole_claims(
    scores: TaskScores,
    rows: Sequence[SummaryRow],
    found: dict[tuple[str, str], Difference],
    *,
    seed: int,
    reps: int,
) -> list[ControlsClaim]:
    poles = [s[1] for s in scores.settings]
    light = [j for j, p in enumerate(poles) if p == min(poles)]
    heavy = [j for j, p in enumerate(poles) if p == max(poles)]
    claims = []
    for method in scores.methods:
        point, low, high = _paired_change(scores, method, heavy, light, seed=seed, reps=reps, tag="pole")
        claims.append(
            ControlsClaim(
                f"{label(method)} drops as the pole mass grows",
                f"success at pole {max(poles):g} minus at pole {min(poles):g} (mean over the cart masses): "
                f"{_ci(point, low, high)}",
                _judged(
                    interval_verdict(low, high, 0.0, above=False, strict=True), len(scores.scores[method])
                ),
            )
        )
    if "rgc" in scores.scores:
        measured, verdict = _every_setting(rows, scores, "rgc")
        claims.append(
            ControlsClaim("RgC keeps a success rate above 50% on every setting", f"RgC: {measured}", verdict)
        )
        claims += [_falls_below_somewhere(rows, scores, m) for m in ("joint", "epopt") if m in scores.scores]
    claims += [
        _compare(found, scores, "rgc", "oracle", "RgC comes within 4% of the oracle", -0.04, above=True),
        _compare(found, scores, "rgc", "joint", "(implied) RgC beats Joint", 0.0, above=True, strict=True),
    ]
    return [c for c in claims if c is not None]


def ball_claims(scores: TaskScores, found: dict[tuple[str, str], Difference]) -> list[ControlsClaim]:
    claims = [
        _compare(found, scores, "rgc", "oracle", "RgC's error is within 2x the oracle's", 2.0, above=False),
        _compare(
            found,
            scores,
            "joint",
            "oracle",
            "Joint's error is about 3x the oracle's (read: more than 2x)",
            2.0,
            above=True,
            strict=True,
        ),
        _compare(
            found,
            scores,
            "rgc",
            "joint",
            "(implied) RgC beats Joint (a smaller error)",
            0.0,
            above=False,
            strict=True,
        ),
    ]
    return [c for c in claims if c is not None]


def task_claims(scores: TaskScores, *, seed: int = 0, reps: int = REPS) -> list[ControlsClaim]:
    """The paper's claims on ``scores.task`` with what the store measured and the verdicts."""
    found = {(d.method, d.baseline): d for d in differences(scores, seed=seed, reps=reps)}
    if scores.task == "pendulum":
        return pendulum_claims(scores, found, seed=seed, reps=reps)
    if scores.task == "cartpole":
        return cartpole_claims(scores, summarise(scores, seed=seed, reps=reps), found, seed=seed, reps=reps)
    return ball_claims(scores, found)


def claims_markdown(claims: Sequence[ControlsClaim], agents: dict[str, int]) -> str:
    """The claims as a Markdown table, with the agents per method in the header."""
    counts = ", ".join(f"{label(m)} {n}" for m, n in agents.items())
    lines = [
        f"| The paper's claim | Measured here (agents: {counts}; 95% CIs) | Verdict (whole-interval rule) |",
        "| --- | --- | --- |",
    ]
    lines += [f"| {c.claim} | {c.measured} | {c.verdict} |" for c in claims]
    return "\n".join(lines) + "\n"


def agent_counts(scores: TaskScores) -> dict[str, int]:
    """Finished agents per method, in drawing order."""
    return {m: int(np.shape(matrix)[0]) for m, matrix in scores.scores.items()}
