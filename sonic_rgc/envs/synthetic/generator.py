"""The procedural level generator: a zone's knobs and an act's seed in, a :class:`Layout` out.

A level is a run of flat (gently hilly) stretches, each followed by one obstacle drawn from the zone's
obstacle mix. The knobs' bounds (zones.py) keep every obstacle within Sonic's reach, so each level is
completable; the solver proves it level by level in the tests.

Randomness comes only from ``random.Random.random()``, the one stream Python promises to keep across
versions, so a level name gives the same level everywhere.
"""

from __future__ import annotations

import math
import random

from sonic_rgc.envs.synthetic.layout import PIT, Layout
from sonic_rgc.envs.synthetic.zones import MIN_RUNUP_PX, GeneratorKnobs

START_FLAT_PX = 160
START_X = 64
GOAL_RUNUP_PX = 160
AFTER_GOAL_PX = 400
SPIKE_HEIGHT_PX = 16
SLOPE_SPAN_PX = 8  # the slope at x is measured between x - span and x + span
MAX_SLOPE_STEP_PX = 24  # a larger difference over the span is a step, not a slope
HAZARDS = frozenset({"pit", "spikes", "enemy", "basin"})  # obstacles that can cost a life


class StableRng:
    """Uniform draws built on ``random.Random.random`` alone (stable across Python versions)."""

    def __init__(self, seed: int) -> None:
        self._random = random.Random(seed)

    def uniform(self, lo: float, hi: float) -> float:
        return lo + (hi - lo) * self._random.random()

    def integer(self, lo: int, hi: int) -> int:
        """An integer in [lo, hi], both included."""
        return lo + min(int((hi - lo + 1) * self._random.random()), hi - lo)

    def chance(self, p: float) -> bool:
        return self._random.random() < p

    def weighted(self, weights: dict[str, float]) -> str:
        names = sorted(k for k, w in weights.items() if w > 0)
        total = sum(weights[k] for k in names)
        u = self._random.random() * total
        for name in names:
            u -= weights[name]
            if u < 0:
                return name
        return names[-1]


class _Builder:
    """Appends columns left to right, tracking the current ground height."""

    def __init__(self, knobs: GeneratorKnobs, rng: StableRng) -> None:
        self.k = knobs
        self.rng = rng
        self.ground: list[int] = []
        self.spikes: list[int] = []
        self.rings: list[tuple[int, int]] = []
        self.enemies: list[tuple[int, int, int, float, float]] = []
        self.h = (knobs.ground_y_px[0] + 2 * knobs.ground_y_px[1]) // 3

    @property
    def x(self) -> int:
        return len(self.ground)

    def flat(self, length: int, hilly: bool = False) -> None:
        amplitude = self.k.roughness_px if hilly else 0.0
        period = self.rng.integer(*self.k.hill_period_px)
        waves = max(1, round(length / period))
        lo, hi = self.k.ground_y_px
        sign = -1.0 if self.h - amplitude >= lo else 1.0
        if sign > 0 and self.h + amplitude > hi:
            amplitude = 0.0
        start = self.x
        for i in range(length):
            bump = amplitude * (1 - math.cos(2 * math.pi * waves * i / length)) / 2
            self.ground.append(round(self.h + sign * bump))
            self.spikes.append(PIT)
        if length >= 96 and self.rng.chance(self.k.ring_row_prob):
            first = start + self.rng.integer(16, length - 80)
            for j in range(self.rng.integer(3, 6)):
                rx = min(first + 20 * j, self.x - 1)
                self.rings.append((rx, self.ground[rx] - 24))

    def runup(self) -> None:
        short = self.rng.chance(self.k.combo_prob)
        self.flat(MIN_RUNUP_PX if short else self.rng.integer(*self.k.runup_px), hilly=not short)

    def slope_to(self, target: int, rise_per_px: float) -> None:
        length = max(1, round(abs(target - self.h) / rise_per_px))
        for i in range(1, length + 1):
            self.ground.append(round(self.h + (target - self.h) * i / length))
            self.spikes.append(PIT)
        self.h = target

    def wall(self) -> None:
        up = self.rng.integer(*self.k.wall_height_px)
        if self.h - up < self.k.ground_y_px[0]:
            self.drop()
        else:
            self.h -= up

    def drop(self) -> None:
        down = self.rng.integer(*self.k.drop_height_px)
        if self.h + down > self.k.ground_y_px[1]:
            self.wall()
        else:
            self.h += down

    def pit(self) -> None:
        width = self.rng.integer(*self.k.pit_width_px)
        start = self.x
        self.ground.extend([PIT] * width)
        self.spikes.extend([PIT] * width)
        for j in range(1, 5):
            t = j / 5
            self.rings.append((start + round(width * t), self.h - 32 - round(48 * 4 * t * (1 - t))))
        lo, hi = self.k.ground_y_px
        self.h = max(lo, min(hi, self.h + self.rng.integer(*self.k.pit_landing_px)))
        self.flat(24)

    def spike_bed(self) -> None:
        width = self.rng.integer(*self.k.spike_width_px)
        self.ground.extend([self.h] * width)
        self.spikes.extend([self.h - SPIKE_HEIGHT_PX] * width)
        self.flat(24)

    def enemy(self) -> None:
        patrol = self.rng.integer(*self.k.enemy_patrol_px)
        left = self.x + 32
        count = 2 if self.rng.chance(self.k.enemy_pair_prob) else 1
        speed = self.rng.uniform(*self.k.enemy_speed)
        phase = self.rng.uniform(0, 2 * patrol)
        for i in range(count):
            self.enemies.append((left, left + patrol, self.h, speed, (phase + i * patrol) % (2 * patrol)))
        self.flat(patrol + 64)

    def ramp(self) -> None:
        rise = self.rng.integer(*self.k.ramp_rise_px)
        if self.h - rise < self.k.ground_y_px[0]:
            self.drop()
            return
        self.slope_to(self.h - rise, self.k.ramp_slope)
        self.flat(32)

    def basin(self) -> None:
        water = self.k.water_y_px
        assert water is not None  # GeneratorKnobs rejects basins without water
        floor = min(self.k.ground_y_px[1], water + self.rng.integer(*self.k.basin_depth_px))
        if floor <= self.h:
            self.drop()
            return
        self.slope_to(floor, 0.5)
        length = self.rng.integer(*self.k.basin_length_px)
        if self.rng.chance(self.k.basin_enemy_prob):
            self.enemies.append((self.x + 32, self.x + length - 32, floor, self.k.enemy_speed[0], 0.0))
        self.flat(length)
        up = self.rng.integer(min(32, floor - water), min(64, floor - self.k.ground_y_px[0]))
        self.h = floor - up


def _next_obstacle(knobs: GeneratorKnobs, rng: StableRng, distance_px: int) -> str:
    """Draw the next obstacle kind; near the start a hazard becomes a wall or a drop.

    A hazard drawn at ``distance_px`` from the start is kept with probability
    ``distance_px / hazard_ramp_px``, so acts open gently (as Sonic's do) and an agent that has learnt
    to run and jump makes progress before it must learn to dodge.
    """
    kind = rng.weighted(knobs.obstacle_weights)
    near_start = distance_px < knobs.hazard_ramp_px
    if kind in HAZARDS and near_start and not rng.chance(distance_px / knobs.hazard_ramp_px):
        kind = "wall" if rng.chance(0.5) else "drop"
    return kind


def _slopes(ground: list[int]) -> list[float]:
    slopes = [0.0] * len(ground)
    for x in range(SLOPE_SPAN_PX, len(ground) - SLOPE_SPAN_PX):
        a, b = ground[x - SLOPE_SPAN_PX], ground[x + SLOPE_SPAN_PX]
        dy = b - a
        if a < PIT and b < PIT and dy and abs(dy) <= MAX_SLOPE_STEP_PX:
            slopes[x] = dy / math.hypot(dy, 2 * SLOPE_SPAN_PX)
    return slopes


def generate_layout(knobs: GeneratorKnobs, seed: int) -> Layout:
    """Build the level of one act: ``knobs`` from its zone, ``seed`` from its name."""
    rng = StableRng(seed)
    b = _Builder(knobs, rng)
    b.flat(START_FLAT_PX)
    builders = {
        "wall": b.wall,
        "drop": b.drop,
        "pit": b.pit,
        "spikes": b.spike_bed,
        "enemy": b.enemy,
        "ramp": b.ramp,
        "basin": b.basin,
    }
    while b.x < START_X + knobs.length_px - GOAL_RUNUP_PX:
        b.runup()
        builders[_next_obstacle(knobs, rng, b.x - START_X)]()
    b.flat(GOAL_RUNUP_PX)
    goal_x = b.x
    b.flat(AFTER_GOAL_PX)
    rings = sorted(b.rings)
    enemies = sorted(b.enemies)
    return Layout(
        width=b.x,
        ground=b.ground,
        slope=_slopes(b.ground),
        spike_top=b.spikes,
        ring_x=[r[0] for r in rings],
        ring_y=[r[1] for r in rings],
        enemy_left=[e[0] for e in enemies],
        enemy_right=[e[1] for e in enemies],
        enemy_y=[e[2] for e in enemies],
        enemy_speed=[e[3] for e in enemies],
        enemy_phase=[e[4] for e in enemies],
        start_x=START_X,
        goal_x=goal_x,
        water_y=knobs.water_y_px if knobs.water_y_px is not None else PIT,
        max_patrol_px=max((e[1] - e[0] for e in enemies), default=0),
    )
