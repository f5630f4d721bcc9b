"""The synthetic backend as a raw stable-retro env: spaces, contest reward, determinism, errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sonic_rgc.envs.synthetic import SyntheticSonicEnv, load_level
from sonic_rgc.envs.synthetic.calibrate import play
from sonic_rgc.envs.synthetic.contest_actions import ACTION_ARRAYS, FRAME_SKIP, RIGHT, B
from sonic_rgc.envs.synthetic.solver import solve
from sonic_rgc.envs.synthetic.zones import ZONES
from sonic_rgc.errors import LevelError

S1 = "SonicTheHedgehog-Genesis"
S2 = "SonicTheHedgehog2-Genesis"
INFO_KEYS = {
    "x",
    "y",
    "screen_x",
    "screen_x_end",
    "lives",
    "rings",
    "score",
    "zone",
    "act",
    "level_end_bonus",
}


def _run(env: SyntheticSonicEnv, actions: list[int]) -> tuple[list[np.ndarray], list[float], dict]:
    frames, rewards, info = [], [], {}
    for a in actions:
        for _ in range(FRAME_SKIP):
            obs, r, terminated, _, info = env.step(ACTION_ARRAYS[a])
            frames.append(obs)
            rewards.append(r)
            if terminated:
                return frames, rewards, info
    return frames, rewards, info


def test_check_env_passes() -> None:
    check_env(SyntheticSonicEnv(S1, "GreenHillZone.Act1"), skip_render_check=True)


def test_spaces_buttons_and_info_keys() -> None:
    env = SyntheticSonicEnv(S2 + "-v0", "WingFortressZone")
    obs, info = env.reset(seed=1)
    assert env.buttons == ["B", "A", "MODE", "START", "UP", "DOWN", "LEFT", "RIGHT", "C", "Y", "X", "Z"]
    assert env.action_space.n == 12
    assert obs.shape == (224, 320, 3) and obs.dtype == np.uint8
    assert set(info) >= INFO_KEYS
    assert info["zone"] == ZONES[(S2, "WingFortressZone")].zone_id and info["act"] == 0


def test_same_level_seed_and_actions_give_identical_frames_and_rewards() -> None:
    actions = [int(a) for a in np.random.default_rng(3).integers(0, 7, 200)]
    runs = []
    for _ in range(2):
        env = SyntheticSonicEnv(S1, "MarbleZone.Act1")
        env.reset(seed=7)
        runs.append(_run(env, actions))
    (f1, r1, i1), (f2, r2, i2) = runs
    assert len(f1) == len(f2) and i1 == i2
    assert r1 == r2
    assert all(np.array_equal(a, b) for a, b in zip(f1, f2, strict=True))


def test_completed_level_returns_9000_plus_time_bonus_and_ends() -> None:
    env = SyntheticSonicEnv(S1, "GreenHillZone.Act1")
    env.reset(seed=0)
    plan = solve(env.level.layout)
    frames, rewards, info = _run(env, plan.actions)
    frame_count = env.player.frame
    expected = 9000 + (1 - frame_count / 18000) * 1000
    assert env.player.won and info["level_end_bonus"] > 0
    assert sum(rewards) == pytest.approx(expected, abs=1e-6)
    assert len(frames) == frame_count  # terminated on the frame the goal was reached
    assert play(
        env.level.layout, lambda t: plan.actions[t], len(plan.actions)
    ).contest_return == pytest.approx(sum(rewards))


def test_losing_a_life_ends_the_episode() -> None:
    env = SyntheticSonicEnv(S2, "MetropolisZone.Act1")
    _, info0 = env.reset(seed=0)
    frames, rewards, info = _run(env, ([RIGHT] * 9 + [B]) * 500)  # runs and jumps into a hazard
    assert info["lives"] == info0["lives"] - 1
    assert len(frames) < 8000 and not env.player.won
    assert 0 < sum(rewards) < 9000


def test_hold_right_beats_no_level_of_a_sample() -> None:
    for game, state in [(S1, "GreenHillZone.Act2"), (S1, "LabyrinthZone.Act1"), (S2, "HillTopZone.Act2")]:
        layout = load_level(game, state).layout
        assert not play(layout, lambda _t: RIGHT).completed


def test_observations_do_not_alias_internal_buffers() -> None:
    env = SyntheticSonicEnv(S1, "SpringYardZone.Act1", render_mode="rgb_array")
    obs0, _ = env.reset(seed=0)
    obs1, *_ = env.step(ACTION_ARRAYS[RIGHT])
    obs2, *_ = env.step(ACTION_ARRAYS[RIGHT])
    for a, b in itertools.combinations([obs0, obs1, obs2, env.render(), env.level.image], 2):
        assert not np.shares_memory(a, b)
    before = env.render().copy()
    obs2[:] = 0
    obs0[:] = 0
    assert np.array_equal(env.render(), before)


def test_acts_of_a_zone_differ_in_layout() -> None:
    a = load_level(S1, "GreenHillZone.Act1").layout
    b = load_level(S1, "GreenHillZone.Act2").layout
    n = min(a.width, b.width)
    differing = np.mean(np.array(a.ground[:n]) != np.array(b.ground[:n]))
    assert differing > 0.5
    assert a.enemy_left != b.enemy_left


def _color_histogram(image: np.ndarray) -> np.ndarray:
    q = (image[:, :2000] // 32).reshape(-1, 3).astype(np.int64)
    hist = np.bincount(q[:, 0] * 64 + q[:, 1] * 8 + q[:, 2], minlength=512).astype(float)
    return hist / hist.sum()


def test_zones_differ_in_colour_statistics_more_than_acts_of_a_zone() -> None:
    zones = [(S1, "GreenHillZone"), (S1, "MarbleZone"), (S1, "LabyrinthZone"), (S2, "EmeraldHillZone"),
             (S2, "CasinoNightZone"), (S2, "HillTopZone")]  # fmt: skip
    hists = {z: _color_histogram(load_level(z[0], z[1] + ".Act1").image) for z in zones}
    same_zone = _color_histogram(load_level(S1, "GreenHillZone.Act2").image)
    within = 0.5 * np.abs(hists[(S1, "GreenHillZone")] - same_zone).sum()
    for z1, z2 in itertools.combinations(zones, 2):
        between = 0.5 * np.abs(hists[z1] - hists[z2]).sum()
        assert between > 0.3 and between > 2 * within, (z1, z2, between, within)


def test_unknown_names_raise_level_error_with_suggestions() -> None:
    env = SyntheticSonicEnv(S1, "GreenHillZone.Act1")
    with pytest.raises(LevelError, match=r"GreenHillZone\.Act3"):
        env.load_state("GreenHilZone.Act3")
    with pytest.raises(LevelError, match="SonicTheHedgehog2-Genesis"):
        SyntheticSonicEnv("SonicTheHedgehog2-Genesiss", "HillTopZone.Act1")
    with pytest.raises(LevelError, match="unknown level"):
        SyntheticSonicEnv(S2, "GreenHillZone.Act1")


def test_load_state_switches_level_at_next_reset() -> None:
    env = SyntheticSonicEnv(S1, "GreenHillZone.Act1")
    first, _ = env.reset(seed=0)
    env.load_state("StarLightZone.Act2")
    assert env.level.name.state == "GreenHillZone.Act1"
    second, info = env.reset(seed=0)
    assert env.level.name.state == "StarLightZone.Act2" and info["act"] == 1
    assert not np.array_equal(first, second)
