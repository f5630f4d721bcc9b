"""Named difficulties of the synthetic game: one rule that changes every zone's generator knobs.

``full`` is the game at the real acts' scale (goals 6,500-9,500 px from the start), the default.
``short`` is the research difficulty for CPU budgets: each act is cut to ``SHORT_LENGTH_FRACTION`` of
its zone's length while the 2,500 px phase-in of lethal hazards keeps its length, so most of a short
act lies inside the phase-in (fewer pits, spikes and enemies per pixel). The generator draws an act's
obstacles in order from the act's own seed and the phase-in depends only on the distance from the
start, so a short act is the opening of its full act: every zone keeps its look and obstacle mix and
every act its distinct layout, and held-out acts still test generalization to unseen layouts.
"""

from __future__ import annotations

import dataclasses

from sonic_rgc.envs.synthetic.zones import GeneratorKnobs
from sonic_rgc.errors import check_choice

DIFFICULTIES = ("full", "short")
"""The difficulty names ``EnvOptions.difficulty`` accepts."""

SHORT_LENGTH_FRACTION = 0.3
"""Fraction of the zone's act length kept by ``short`` (goals 2,100-2,900 px from the start)."""


def difficulty_knobs(knobs: GeneratorKnobs, difficulty: str) -> GeneratorKnobs:
    """A zone's knobs under ``difficulty``; ConfigError naming the valid difficulties otherwise."""
    check_choice("difficulty", difficulty, DIFFICULTIES)
    if difficulty == "short":
        return dataclasses.replace(knobs, length_px=round(knobs.length_px * SHORT_LENGTH_FRACTION))
    return knobs
