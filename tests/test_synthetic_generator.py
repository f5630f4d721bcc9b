"""Level names, zone table and generator: stable seeds, distinct themes, knobs within Sonic's reach."""

from __future__ import annotations

from dataclasses import replace

import pytest

from sonic_rgc.envs.synthetic.generator import generate_layout
from sonic_rgc.envs.synthetic.layout import PIT, Layout
from sonic_rgc.envs.synthetic.level_spec import GAMES, game_states, level_seed, resolve_level
from sonic_rgc.envs.synthetic.zones import (
    MAX_PIT_WIDTH_PX,
    MAX_WALL_HEIGHT_PX,
    ZONES,
    GeneratorKnobs,
)
from sonic_rgc.errors import ConfigError

ALL_LEVELS = [(g, s) for g in GAMES for s in game_states(g)]


def test_level_seed_is_a_stable_hash_of_the_name() -> None:
    assert level_seed("SonicTheHedgehog-Genesis-v0", "GreenHillZone.Act1") == 5052107617540619303
    assert level_seed("SonicTheHedgehog-Genesis", "GreenHillZone.Act1") == 5052107617540619303
    assert level_seed("SonicTheHedgehog-Genesis", "GreenHillZone.Act2") != 5052107617540619303


def test_every_state_has_a_zone_and_every_zone_its_own_theme() -> None:
    zones = {resolve_level(g, s).zone_spec.zone for g, s in ALL_LEVELS}
    assert zones == {zone for _, zone in ZONES}
    themes = [spec.theme for spec in ZONES.values()]
    assert len(set(themes)) == len(themes) == 15


def test_same_name_same_layout() -> None:
    name = resolve_level(GAMES[1], "OilOceanZone.Act2")
    a = generate_layout(name.zone_spec.knobs, name.seed)
    b = generate_layout(name.zone_spec.knobs, name.seed)
    assert a == b


@pytest.mark.parametrize(("game", "state"), ALL_LEVELS)
def test_obstacles_stay_within_jump_reach(game: str, state: str) -> None:
    name = resolve_level(game, state)
    layout = generate_layout(name.zone_spec.knobs, name.seed)
    ground = layout.ground
    pit_run = 0
    for x in range(1, layout.width):
        pit_run = pit_run + 1 if ground[x] >= PIT else 0
        assert pit_run <= MAX_PIT_WIDTH_PX
        if ground[x] < PIT and ground[x - 1] < PIT:
            assert ground[x - 1] - ground[x] <= MAX_WALL_HEIGHT_PX
    assert layout.start_x < layout.goal_x < layout.width - 320
    assert len(layout.enemy_left) > 0 and len(layout.ring_x) > 0


def test_held_out_acts_are_not_copies_of_training_acts() -> None:
    for (game, zone), spec in ZONES.items():
        layouts = [generate_layout(spec.knobs, level_seed(game, s)) for s in game_states(game)
                   if s.startswith(zone)]  # fmt: skip
        signatures = {(tuple(lay.enemy_left), lay.width) for lay in layouts}
        assert len(signatures) == len(layouts)


def test_knobs_outside_sonics_reach_are_rejected() -> None:
    with pytest.raises(ConfigError, match="wall_height_px"):
        GeneratorKnobs(wall_height_px=(32, MAX_WALL_HEIGHT_PX + 1))
    with pytest.raises(ConfigError, match="pit_width_px"):
        GeneratorKnobs(pit_width_px=(48, MAX_PIT_WIDTH_PX + 1))
    with pytest.raises(ConfigError, match="water"):
        GeneratorKnobs(obstacle_weights={"basin": 1.0})
    with pytest.raises(ConfigError, match="unknown obstacle"):
        GeneratorKnobs(obstacle_weights={"loop": 1.0})


def _hazard_starts(layout: Layout, lo: int, hi: int) -> int:
    """Pits, spike beds and enemies that begin in [lo, hi) px from the start."""
    xs = [x for x in range(1, layout.width) if layout.ground[x] == PIT and layout.ground[x - 1] != PIT]
    xs += [x for x in range(1, layout.width) if layout.spike_top[x] < PIT <= layout.spike_top[x - 1]]
    xs += list(layout.enemy_left)
    return sum(lo <= x - layout.start_x < hi for x in xs)


def test_hazards_phase_in_over_the_first_stretch_of_an_act() -> None:
    knobs = ZONES[("SonicTheHedgehog-Genesis", "GreenHillZone")].knobs
    ramp = knobs.hazard_ramp_px
    with_ramp = [generate_layout(knobs, seed) for seed in range(30)]
    without = [generate_layout(replace(knobs, hazard_ramp_px=0), seed) for seed in range(30)]
    early_with = sum(_hazard_starts(layout, 0, ramp // 2) for layout in with_ramp)
    late_with = sum(_hazard_starts(layout, ramp, ramp + ramp // 2) for layout in with_ramp)
    early_without = sum(_hazard_starts(layout, 0, ramp // 2) for layout in without)
    # Kept with probability d / ramp: about a quarter of the hazards survive in the first half.
    assert early_with < 0.5 * early_without
    assert early_with < 0.5 * late_with
    assert early_without > 0.6 * late_with
    with pytest.raises(ConfigError, match="hazard_ramp_px"):
        replace(knobs, hazard_ramp_px=-1)
