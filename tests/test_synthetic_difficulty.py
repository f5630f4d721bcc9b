"""The research difficulty: short acts are the openings of the full acts, completable, and selectable."""

from __future__ import annotations

import pytest

from sonic_rgc.envs import EnvOptions, make_env, make_raw_env
from sonic_rgc.envs.synthetic import load_level
from sonic_rgc.envs.synthetic.calibrate import play
from sonic_rgc.envs.synthetic.difficulty import SHORT_LENGTH_FRACTION, difficulty_knobs
from sonic_rgc.envs.synthetic.generator import GOAL_RUNUP_PX
from sonic_rgc.envs.synthetic.level_spec import GAMES, game_states, resolve_level
from sonic_rgc.envs.synthetic.solver import solve
from sonic_rgc.errors import ConfigError
from sonic_rgc.levels import Level

ALL_LEVELS = [(g, s) for g in GAMES for s in game_states(g)]


@pytest.mark.parametrize(("game", "state"), ALL_LEVELS, ids=[f"{g[:18]}-{s}" for g, s in ALL_LEVELS])
def test_a_short_act_is_the_opening_of_its_full_act(game: str, state: str) -> None:
    full = load_level(game, state, "full").layout
    short = load_level(game, state, "short").layout
    knobs = resolve_level(game, state).zone_spec.knobs
    assert short.goal_x - short.start_x >= SHORT_LENGTH_FRACTION * knobs.length_px
    assert short.goal_x < 0.5 * full.goal_x
    opening = short.goal_x - GOAL_RUNUP_PX  # the short act's last obstacle ends here
    assert short.ground[:opening] == full.ground[:opening]
    assert short.spike_top[:opening] == full.spike_top[:opening]
    assert set(zip(short.enemy_left, short.enemy_y, strict=True)) <= set(
        zip(full.enemy_left, full.enemy_y, strict=True)
    )


@pytest.mark.parametrize("state", game_states(GAMES[0]))
def test_the_solver_completes_every_short_sonic1_act(state: str) -> None:
    layout = load_level(GAMES[0], state, "short").layout
    plan = solve(layout)
    episode = play(layout, lambda t: plan.actions[t], len(plan.actions))
    assert episode.completed and episode.contest_return > 9000


def test_full_is_the_zone_itself_and_unknown_names_are_refused() -> None:
    knobs = resolve_level(GAMES[0], "GreenHillZone.Act1").zone_spec.knobs
    assert difficulty_knobs(knobs, "full") is knobs
    with pytest.raises(ConfigError, match="difficulty must be one of full, short"):
        difficulty_knobs(knobs, "easy")
    with pytest.raises(ConfigError, match="difficulty must be one of full, short, got 'easy'"):
        EnvOptions(difficulty="easy")


def test_the_option_reaches_the_env_and_its_level_switches() -> None:
    level = Level.parse("SonicTheHedgehog-Genesis/GreenHillZone.Act1")
    other = Level.parse("SonicTheHedgehog-Genesis/MarbleZone.Act2")
    env = make_env(level, backend="synthetic", difficulty="short")
    _, info = env.reset(seed=0)
    assert info["screen_x_end"] == load_level(level.game, level.state, "short").layout.goal_x
    _, info = env.reset(options={"level": other})
    assert info["screen_x_end"] == load_level(other.game, other.state, "short").layout.goal_x
    env.close()


def test_the_real_games_have_no_short_difficulty() -> None:
    level = Level.parse("Airstriker-Genesis/Level1")
    with pytest.raises(ConfigError, match="only on the synthetic backend"):
        make_raw_env(level, "retro", "short")
