"""The controls track's environments: Gym's dynamics at the defaults, the success and error
definitions, task variables at reset, and Gymnasium's env checker."""

from __future__ import annotations

import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sonic_rgc.controls import settings
from sonic_rgc.controls.envs import (
    TASKS,
    BallPushEnv,
    MassCartPoleEnv,
    MassPendulumEnv,
    ball_error,
    cartpole_success,
    pendulum_success,
)
from sonic_rgc.curricula.base import TaskSpace
from sonic_rgc.curricula.registry import CURRICULA, make_curriculum
from sonic_rgc.errors import ConfigError


def test_pendulum_default_matches_gym_pendulum_bit_for_bit() -> None:
    """Mass 1, torque limit 2 and actions u / 2 give Gym's Pendulum-v1 trajectory exactly (obs, reward),
    including clipped actions and the speed clip (the random torques saturate it)."""
    ours = MassPendulumEnv(max_torque=2.0, max_steps=200)
    theirs = gym.make("Pendulum-v1").unwrapped
    rng = np.random.default_rng(3)
    for seed in (0, 7):
        o1, _ = ours.reset(seed=seed)
        o2, _ = theirs.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        top_speed = 0.0
        for t in range(200):
            u = rng.uniform(-2.5, 2.5, size=1).astype(np.float32)  # some beyond the limit
            if t > 60:
                u = np.array([2.0 if o1[2] >= 0 else -2.0], np.float32)  # pump up to the speed clip
            o1, r1, term1, _, _ = ours.step(u / np.float32(2.0))
            o2, r2, term2, _, _ = theirs.step(u)
            np.testing.assert_array_equal(o1, o2)
            assert r1 == r2 and term1 == term2
            top_speed = max(top_speed, abs(float(o1[2])))
        assert top_speed == 8.0  # the speed clip was reached, so it was compared too


def test_cartpole_default_matches_gym_cartpole_bit_for_bit() -> None:
    """Cart 1.0, pole 0.1 and actions +-1 give Gym's CartPole-v1 trajectory exactly, to its termination."""
    ours = MassCartPoleEnv()
    theirs = gym.make("CartPole-v1").unwrapped
    rng = np.random.default_rng(5)
    lengths = []
    for seed in (0, 1, 2):
        o1, _ = ours.reset(seed=seed)
        o2, _ = theirs.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        for t in range(500):
            discrete = int(rng.integers(2)) if t % 7 else 1
            o1, r1, term1, _, _ = ours.step(np.array([2.0 * discrete - 1.0], np.float32))
            o2, r2, term2, _, _ = theirs.step(discrete)
            np.testing.assert_array_equal(o1, o2)
            assert (r1, term1) == (r2, term2)
            if term1:
                break
        lengths.append(t + 1)
    assert min(lengths) < 500  # random pushes fail, so the termination test was exercised


def test_pendulum_heavier_mass_responds_less_to_torque() -> None:
    """The mass enters the dynamics: the same torque from the same state turns a heavy pole less."""
    speeds = []
    for mass in (1.0, 10.0):
        env = MassPendulumEnv()
        env.reset(seed=0, options={"mass": mass})
        env.state = np.array([np.pi, 0.0])  # hanging, at rest: gravity exerts no torque
        obs, *_ = env.step(np.array([1.0], np.float32))
        speeds.append(obs[2])
    # theta'' = 3 u / (m l^2): 72 and 7.2 rad/s^2, times dt = 0.05
    assert speeds[0] == pytest.approx(3.0 * settings.PENDULUM_MAX_TORQUE / 1.0 * 0.05, rel=1e-6)
    assert speeds[1] == pytest.approx(3.0 * settings.PENDULUM_MAX_TORQUE / 10.0 * 0.05, rel=1e-6)


def test_pendulum_success_definition() -> None:
    up = np.zeros(300)
    assert pendulum_success(up)
    assert pendulum_success(up + 4 * np.pi)  # whole turns do not matter
    edge = np.full(300, 15.0 * math.pi / 180 - 1e-9)
    assert pendulum_success(edge) and pendulum_success(-edge)
    late_slip = up.copy()
    late_slip[299] = 16.0 * math.pi / 180
    assert not pendulum_success(late_slip)
    early_fall = up.copy()
    early_fall[:200] = np.pi  # hanging for the first 200 steps does not matter
    assert pendulum_success(early_fall)
    early_fall[200] = np.pi  # the first step of the window does
    assert not pendulum_success(early_fall)
    assert not pendulum_success(np.zeros(99))  # shorter than the window


def test_pendulum_episode_reports_success_on_its_last_step() -> None:
    """A scripted hold at the top (mass 1: the 24 N m limit holds it easily) succeeds; a pole left
    hanging does not; the flag comes with the 300th step only."""
    env = MassPendulumEnv()
    env.reset(seed=0, options={"mass": 2.0})
    env.state = np.array([0.1, 0.0])
    infos = []
    for _ in range(300):
        th, thdot = env.state
        u = np.clip(-(10.0 * th + 2.0 * thdot) * 2.0 / settings.PENDULUM_MAX_TORQUE, -1, 1)
        _, _, _, truncated, info = env.step(np.array([u], np.float32))
        infos.append(info)
    assert truncated and infos[-1]["success"] is True and "success" not in infos[-2]
    assert all(i["upright"] for i in infos) and infos[-1]["task"]["mass"] == 2.0
    env.reset(seed=0, options={"mass": 2.0})
    env.state = np.array([np.pi, 0.0])
    for _ in range(300):
        *_, truncated, info = env.step(np.zeros(1, np.float32))
    assert truncated and info["success"] is False


def test_pendulum_torque_limit_swings_up_the_heaviest_mass() -> None:
    """The docstring's claim, checked: an energy-pumping controller swings the heaviest training mass
    (12) up from hanging and holds it, within the 300 steps, under the track's torque limit."""
    env = MassPendulumEnv()
    mass = max(settings.PENDULUM_MASSES)
    env.reset(seed=0, options={"mass": mass})
    env.state = np.array([np.pi, 0.0])
    ratio = 3.0 * settings.PENDULUM_MAX_TORQUE / mass  # torque's angular acceleration at a = 1
    k = 1.5 * settings.PENDULUM_GRAVITY  # 3 g / (2 l)
    for _ in range(300):
        th, thdot = env.state
        th = (th + np.pi) % (2 * np.pi) - np.pi
        energy = 0.5 * thdot**2 + k * (math.cos(th) - 1.0)  # 0 at rest upright
        if abs(th) < 0.5:
            a = -(2.0 * k * th + 2.0 * k**0.5 * thdot) / ratio  # balance: cancel gravity, then PD
        else:
            a = (np.sign(thdot) or 1.0) if energy < 0 else -np.sign(thdot)  # pump the energy towards 0
        *_, truncated, info = env.step(np.array([np.clip(a, -1, 1)], np.float32))
    assert truncated and info["success"] is True


def test_cartpole_success_and_steps_held() -> None:
    assert cartpole_success(490) and cartpole_success(500) and not cartpole_success(489)
    env = MassCartPoleEnv()
    env.reset(seed=0)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.ones(1, np.float32))  # push right: it falls
        steps += 1
    assert terminated and not truncated and info["steps_held"] == steps - 1 and info["success"] is False
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.ones(1, np.float32))
    # A PD controller on the pole holds it for the whole episode: success, by truncation.
    env.reset(seed=1, options={"cart_mass": 2.0, "pole_mass": 0.5})
    for _ in range(500):
        x, x_dot, th, th_dot = env.state
        a = np.clip(3.0 * th + 0.5 * th_dot + 0.05 * x + 0.1 * x_dot, -1, 1) * 1.0
        _, _, terminated, truncated, info = env.step(np.array([a], np.float32))
        assert not terminated
    assert truncated and info["steps_held"] == 500 and info["success"] is True


def test_cartpole_masses_change_the_dynamics() -> None:
    accelerations = []
    for cart, pole in ((1.0, 0.1), (2.5, 0.1), (1.0, 0.9)):
        env = MassCartPoleEnv()
        env.reset(seed=0, options={"cart_mass": cart, "pole_mass": pole})
        env.state = np.zeros(4)
        env.step(np.ones(1, np.float32))
        env.step(np.zeros(1, np.float32))
        accelerations.append(env.state[1] / 0.02)
    assert accelerations[0] > accelerations[1] and accelerations[0] > accelerations[2]


def test_ball_error_is_final_distance_and_dynamics_follow_the_equations() -> None:
    env = BallPushEnv()
    obs, info = env.reset(seed=4, options={"mass": 2.0})
    assert np.all(env.velocity == 0) and info["distance"] >= settings.BALL_MIN_START_DISTANCE
    np.testing.assert_allclose(obs[4:], env.goal - env.position, rtol=1e-6)
    p0 = env.position.copy()
    env.step(np.array([1.0, 0.0], np.float32))
    dv = 0.05 * 5 * 1.0 / (7 * 2.0 * 0.1) - 0.05 * 0.05 * 9.81  # torque, then rolling resistance
    np.testing.assert_allclose(env.velocity, [dv, 0.0], rtol=1e-12)
    np.testing.assert_allclose(env.position, p0 + 0.05 * np.array([dv, 0.0]), rtol=1e-12)
    for _ in range(50):  # resistance stops the ball and never reverses it
        env.step(np.zeros(2, np.float32))
    assert np.all(env.velocity == 0.0)
    # A scripted proportional-derivative pusher brings each mass to the goal; the error is the distance.
    for mass in (min(settings.BALL_MASSES), max(settings.BALL_MASSES)):
        env.reset(seed=9, options={"mass": mass})
        for _ in range(settings.BALL_EPISODE_STEPS):
            gain = mass * 7 * 0.1 / 5  # cancel the mass: a = desired acceleration * m r 7/5
            accel = 25.0 * (env.goal - env.position) - 10.0 * env.velocity
            *_, truncated, info = env.step((np.clip(gain * accel, -1, 1)).astype(np.float32))
        assert truncated and info["error"] == ball_error(env.position, env.goal) and info["error"] < 0.05
    # A ball pushed at full torque stops against the walls (no further, no rebound) and slides along.
    env.reset(seed=9, options={"mass": min(settings.BALL_MASSES)})
    for _ in range(settings.BALL_EPISODE_STEPS):
        env.step(np.array([1.0, 0.3], np.float32))
    wall = settings.BALL_WALL_HALF_WIDTH
    np.testing.assert_array_equal(env.position, [wall, wall])
    np.testing.assert_array_equal(env.velocity, [0.0, 0.0])
    # Doing nothing leaves the start distance as the error.
    _, info0 = env.reset(seed=9)
    for _ in range(settings.BALL_EPISODE_STEPS):
        *_, info = env.step(np.zeros(2, np.float32))
    assert info["error"] == pytest.approx(info0["distance"])


@pytest.mark.parametrize("make", [MassPendulumEnv, MassCartPoleEnv, BallPushEnv])
def test_env_checker_passes(make: type) -> None:
    check_env(make(), skip_render_check=True)


@pytest.mark.parametrize("make", [MassPendulumEnv, MassCartPoleEnv, BallPushEnv])
def test_seeded_resets_repeat_and_task_resets_to_default(make: type) -> None:
    env = make()
    name = next(iter(env.TASK_VARIABLES))
    a, info = env.reset(seed=11, options={name: 3.0})
    assert info["task"][name] == 3.0 and env.task[name] == 3.0
    b, info = env.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    assert info["task"] == env.default_task  # a variable left out takes its default again


@pytest.mark.parametrize(
    ("make", "options", "pattern"),
    [
        (MassPendulumEnv, {"mass": 0.0}, "mass must be > 0"),
        (MassPendulumEnv, {"mass": -1}, "mass must be > 0"),
        (MassPendulumEnv, {"mass": float("nan")}, "mass must be a finite number"),
        (MassPendulumEnv, {"mass": "heavy"}, "mass must be a finite number"),
        (MassPendulumEnv, {"mass": True}, "mass must be a finite number"),
        (MassPendulumEnv, {"mass": 1e9}, "mass must be <= 1000"),
        (MassPendulumEnv, {"masss": 2.0}, "unknown task variable 'masss'"),
        (MassCartPoleEnv, {"pole_mass": 0.0}, "pole_mass must be > 0"),
        (MassCartPoleEnv, {"cart_mass": float("inf")}, "cart_mass must be a finite number"),
        (MassCartPoleEnv, {"mass": 1.0}, "unknown task variable 'mass'"),
        (BallPushEnv, {"mass": -2.0}, "mass must be > 0"),
        (BallPushEnv, ["mass"], "must be a mapping"),
    ],
)
def test_bad_task_settings_are_config_errors_naming_the_variable(
    make: type, options: object, pattern: str
) -> None:
    env = make()
    env.reset(seed=0, options={})
    before = dict(env.task)
    with pytest.raises(ConfigError, match=pattern):
        env.reset(seed=0, options=options)
    assert env.task == before  # nothing changed


def test_bad_constructor_settings_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="max_torque"):
        MassPendulumEnv(max_torque=0.0)
    with pytest.raises(ConfigError, match="max_steps"):
        MassCartPoleEnv(max_steps=0)
    with pytest.raises(ConfigError, match="mass must be > 0"):
        BallPushEnv(mass=0.0)


def test_settings_grids() -> None:
    """The pendulum trains on the even masses and tests on all (12 x 4 = the paper's 48 tests)."""
    assert settings.PENDULUM_TRAIN_MASSES == (2.0, 4.0, 6.0, 8.0, 10.0, 12.0)
    assert len(settings.PENDULUM_MASSES) * settings.PENDULUM_TEST_EPISODES_PER_MASS == 48
    rho = 2 * settings.PENDULUM_MAX_TORQUE / (max(settings.PENDULUM_MASSES) * settings.PENDULUM_GRAVITY)
    assert rho == pytest.approx(2 * 2.0 / (1.0 * 10.0))  # Gym's default ratio, at the heaviest mass


@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.parametrize("curriculum", sorted(CURRICULA))
def test_every_curriculum_round_drives_the_envs_through_reset_options(task: str, curriculum: str) -> None:
    """The APIs fit: a curriculum over the task's training grid hands out rounds whose tasks (training
    and RgC's evaluations) reset the env as they are; the env then plays exactly that task."""
    space = TaskSpace(settings.TRAIN_GRIDS[task])
    made = make_curriculum(curriculum, space, seed=0)
    round_ = made.next_round(0.0)
    env = TASKS[task]()
    for spec in (*round_.pre_eval_tasks, *round_.train_tasks, *round_.post_eval_tasks):
        _, info = env.reset(seed=0, options=dict(spec))
        played = {name: info["task"][name] for name in space.names}
        assert played == dict(spec) and len(space.index(played)) == len(space.names)  # on the grid
        *_, info = env.step(env.action_space.sample())
        assert {name: info["task"][name] for name in space.names} == dict(spec)
    assert (
        set(settings.TEST_GRIDS[task])
        == set(settings.TRAIN_GRIDS[task])
        == set(env.TASK_VARIABLES) - ({"length", "gravity"} if task == "pendulum" else set())
    )


def test_envs_load_no_torch() -> None:
    """Env workers and the evaluation of a later loop can build the tasks without loading torch."""
    code = "import sys, sonic_rgc.controls.envs; assert 'torch' not in sys.modules, 'torch was imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
