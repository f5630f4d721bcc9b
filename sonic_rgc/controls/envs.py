"""The controls track's three tasks as Gymnasium environments whose physics are task variables.

Each environment takes its task (the physical parameters a curriculum varies) at
``reset(seed=..., options={"mass": 4.0})``: a variable left out takes its default, an unknown name or a
value that is not a positive finite number (or lies outside the variable's physical range) is a
:class:`~sonic_rgc.errors.ConfigError` naming the variable. So a training loop sets each episode's task
from a curriculum's ``Round`` directly: ``env.reset(seed=s, options=dict(task))``. The task in force is
``env.task`` and is echoed in every step's ``info["task"]``.

All three act in ``[-1, 1]`` (one box per actuator) so one DDPG actor head (``tanh``) fits them all;
the action is scaled to a torque or force inside. Episodes end by truncation after a fixed number of
steps (the environments count them themselves, no ``TimeLimit`` wrapper needed); the cart-pole also
terminates when the pole falls, as Gym's does. The last step's ``info`` carries the episode's score:
``success`` (pendulum, cart-pole) or ``error`` (ball: the final distance to the goal); the same
definitions are the pure functions :func:`pendulum_success`, :func:`cartpole_success` and
:func:`ball_error`, which the evaluation of a later session and the tests use.

- :class:`MassPendulumEnv`: Gym's ``Pendulum-v1`` (same equations, constants, reset distribution and
  reward) with the mass, length and gravity exposed, 300 steps, torque limit from ``settings``.
- :class:`MassCartPoleEnv`: Gym's ``CartPole-v1`` (Euler, same constants and termination) with cart
  and pole masses exposed and a continuous force ``force_mag * a``.
- :class:`BallPushEnv`: a ball rolling on a plane, pushed to a goal by torques (equations there).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sonic_rgc.controls import settings
from sonic_rgc.errors import ConfigError, check_number, check_positive_int


def _angle_normalize(x: float) -> float:
    """The angle in [-pi, pi), as Gym's pendulum computes it."""
    return ((x + np.pi) % (2 * np.pi)) - np.pi


def pendulum_success(
    angles: Sequence[float] | np.ndarray,
    *,
    window: int = settings.PENDULUM_SUCCESS_WINDOW,
    degrees: float = settings.PENDULUM_SUCCESS_DEGREES,
) -> bool:
    """Whether the pole was within ``degrees`` of upright at every one of the last ``window`` steps.

    ``angles`` are the pole angles after each step of the episode (radians, 0 upright, any multiple of
    2 pi allowed). An episode shorter than the window cannot succeed: the paper's criterion needs the
    pole kept up for its whole last 100 steps, not for whatever remains of a short episode.
    """
    angles = np.asarray(angles, dtype=np.float64)
    if angles.ndim != 1 or len(angles) < window:
        return False
    tail = ((angles[-window:] + np.pi) % (2 * np.pi)) - np.pi
    return bool(np.all(np.abs(tail) <= degrees * settings.DEGREES))


def cartpole_success(steps_held: int, *, min_steps: int = settings.CARTPOLE_SUCCESS_STEPS) -> bool:
    """Whether the pole was held (the episode not failed) for at least ``min_steps`` steps."""
    return int(steps_held) >= min_steps


def ball_error(ball_position: Sequence[float] | np.ndarray, goal: Sequence[float] | np.ndarray) -> float:
    """The ball's distance to the goal (m): the error of an episode when taken at its last step."""
    return float(np.linalg.norm(np.asarray(ball_position, np.float64) - np.asarray(goal, np.float64)))


class TaskEnv(gym.Env):
    """A Gymnasium env whose task variables are set at each ``reset`` through ``options``.

    Subclasses list ``TASK_VARIABLES``: name -> (the physical range ``(low, high)`` a value must lie
    in, exclusive of a low of 0). Defaults come from the constructor, so the env built with no
    arguments is Gym's own task where there is one.
    """

    TASK_VARIABLES: ClassVar[Mapping[str, tuple[float, float]]]

    def __init__(self, defaults: Mapping[str, float], max_steps: int):
        self._defaults = {name: self._check_value(name, value) for name, value in defaults.items()}
        self.max_steps = check_positive_int("max_steps", max_steps)
        self.task: dict[str, float] = dict(self._defaults)
        self._steps = 0

    @property
    def default_task(self) -> dict[str, float]:
        """The task a ``reset`` without options plays."""
        return dict(self._defaults)

    def _check_value(self, name: str, value: Any) -> float:
        low, high = self.TASK_VARIABLES[name]
        value = check_number(name, value, minimum=low, inclusive=low > 0)
        if value > high:
            raise ConfigError(f"{name} must be <= {high} (the env's physical range), got {value}")
        return value

    def _set_task(self, options: Mapping[str, Any] | None) -> None:
        """The task from ``options`` over the defaults; checked before anything changes."""
        if options is None:
            options = {}
        if not isinstance(options, Mapping):
            raise ConfigError(f"reset options must be a mapping of task variables, got {options!r}")
        unknown = sorted(set(options) - set(self.TASK_VARIABLES))
        if unknown:
            raise ConfigError(
                f"{type(self).__name__}: unknown task variable {unknown[0]!r}; "
                f"the task variables are {sorted(self.TASK_VARIABLES)}"
            )
        task = dict(self._defaults)
        for name, value in options.items():
            task[name] = self._check_value(name, value)
        self.task = task
        self._steps = 0

    def _info(self) -> dict[str, Any]:
        return {"task": dict(self.task)}


class MassPendulumEnv(TaskEnv):
    """Gym's ``Pendulum-v1`` with the mass (and length, gravity) as task variables; 300 steps.

    The equations, constants (dt 0.05 s, speed clip 8 rad/s), reset distribution (angle uniform in
    [-pi, pi], speed in [-1, 1]), observation ``(cos, sin, speed)`` and reward (``-(angle^2 + 0.1
    speed^2 + 0.001 u^2)`` with ``u`` the torque) are Gym's, so with ``mass = 1, max_torque = 2`` and
    actions ``u / 2`` the trajectory is Gym's to the bit. The track's torque limit is
    :data:`settings.PENDULUM_MAX_TORQUE` (24, its arithmetic there); the action ``a`` in [-1, 1] is
    the torque ``max_torque * a``. ``info["upright"]`` says whether the pole is within the success band
    after the step; the episode's last step adds ``info["success"]`` (:func:`pendulum_success`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    TASK_VARIABLES: ClassVar[Mapping[str, tuple[float, float]]] = {
        "mass": (0.0, 1000.0),
        "length": (0.0, 100.0),
        "gravity": (0.0, 100.0),
    }
    dt = 0.05

    def __init__(
        self,
        *,
        mass: float = 1.0,
        length: float = settings.PENDULUM_LENGTH,
        gravity: float = settings.PENDULUM_GRAVITY,
        max_torque: float = settings.PENDULUM_MAX_TORQUE,
        max_steps: int = settings.PENDULUM_EPISODE_STEPS,
    ):
        super().__init__({"mass": mass, "length": length, "gravity": gravity}, max_steps)
        self.max_torque = check_number("max_torque", max_torque, minimum=0.0, inclusive=False)
        self.max_speed = settings.PENDULUM_MAX_SPEED
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        high = np.array([1.0, 1.0, self.max_speed], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.state = np.zeros(2)
        self._angles: list[float] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._set_task(options)
        super().reset(seed=seed)
        high = np.array([np.pi, 1.0])
        self.state = self.np_random.uniform(low=-high, high=high)
        self._angles = []
        return self._obs(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        th, thdot = self.state
        g, m, length = self.task["gravity"], self.task["mass"], self.task["length"]
        dt = self.dt
        # The torque as Gym forms it (a float32 scalar); max_torque * a is exact for a power of two.
        u = np.clip(np.asarray(action, dtype=np.float32) * np.float32(self.max_torque), -self.max_torque,
                    self.max_torque)[0]  # fmt: skip
        costs = _angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * (u**2)
        newthdot = thdot + (3 * g / (2 * length) * np.sin(th) + 3.0 / (m * length**2) * u) * dt
        newthdot = np.clip(newthdot, -self.max_speed, self.max_speed)
        newth = th + newthdot * dt
        self.state = np.array([newth, newthdot])
        self._steps += 1
        self._angles.append(float(newth))
        info = self._info()
        band = settings.PENDULUM_SUCCESS_DEGREES * settings.DEGREES
        info["upright"] = bool(abs(_angle_normalize(float(newth))) <= band)
        truncated = self._steps >= self.max_steps
        if truncated:
            info["success"] = pendulum_success(self._angles)
        return self._obs(), float(-costs), False, truncated, info

    def _obs(self) -> np.ndarray:
        theta, thetadot = self.state
        return np.array([np.cos(theta), np.sin(theta), thetadot], dtype=np.float32)


class MassCartPoleEnv(TaskEnv):
    """Gym's ``CartPole-v1`` with a continuous force and the cart and pole masses as task variables.

    The equations (Euler integration, dt 0.02 s), constants (gravity 9.8, half pole length 0.5, force
    10 N), thresholds (12 degrees, 2.4 m), reset distribution (each state uniform in [-0.05, 0.05]),
    observation and reward (+1 per step, the failing step included) are Gym's; the action ``a`` in
    [-1, 1] is the force ``force_mag * a``, so ``a = +1`` is Gym's action 1 and ``a = -1`` its action 0
    and the trajectories agree to the bit. An episode terminates when the pole falls or the cart
    leaves the track, and is truncated after 500 steps. ``info["steps_held"]`` counts the steps
    survived; the episode's last step adds ``info["success"]`` (:func:`cartpole_success`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    TASK_VARIABLES: ClassVar[Mapping[str, tuple[float, float]]] = {
        "cart_mass": (0.0, 1000.0),
        "pole_mass": (0.0, 1000.0),
    }
    gravity = 9.8
    length = 0.5
    tau = 0.02
    theta_threshold_radians = 12 * 2 * math.pi / 360
    x_threshold = 2.4

    def __init__(
        self,
        *,
        cart_mass: float = 1.0,
        pole_mass: float = 0.1,
        force_mag: float = settings.CARTPOLE_FORCE_MAG,
        max_steps: int = settings.CARTPOLE_EPISODE_STEPS,
    ):
        super().__init__({"cart_mass": cart_mass, "pole_mass": pole_mass}, max_steps)
        self.force_mag = check_number("force_mag", force_mag, minimum=0.0, inclusive=False)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        high = np.array([self.x_threshold * 2, np.inf, self.theta_threshold_radians * 2, np.inf],
                        dtype=np.float32)  # fmt: skip
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.state = np.zeros(4)
        self._failed = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._set_task(options)
        super().reset(seed=seed)
        self.state = self.np_random.uniform(low=-0.05, high=0.05, size=(4,))
        self._failed = False
        return np.array(self.state, dtype=np.float32), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._failed:
            raise RuntimeError("MassCartPoleEnv.step after the episode terminated; call reset first")
        x, x_dot, theta, theta_dot = self.state
        masscart, masspole = self.task["cart_mass"], self.task["pole_mass"]
        total_mass = masspole + masscart
        polemass_length = masspole * self.length
        force = self.force_mag * float(np.clip(np.asarray(action, dtype=np.float32)[0], -1.0, 1.0))
        costheta, sintheta = np.cos(theta), np.sin(theta)
        temp = (force + polemass_length * np.square(theta_dot) * sintheta) / total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - masspole * np.square(costheta) / total_mass)
        )
        xacc = temp - polemass_length * thetaacc * costheta / total_mass
        x = x + self.tau * x_dot
        x_dot = x_dot + self.tau * xacc
        theta = theta + self.tau * theta_dot
        theta_dot = theta_dot + self.tau * thetaacc
        self.state = np.array((x, x_dot, theta, theta_dot), dtype=np.float64)
        terminated = bool(
            x < -self.x_threshold
            or x > self.x_threshold
            or theta < -self.theta_threshold_radians
            or theta > self.theta_threshold_radians
        )
        self._steps += 1
        self._failed = terminated
        # Steps held: the steps after which the pole was still up (the failing one is not held).
        held = self._steps - 1 if terminated else self._steps
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info()
        info["steps_held"] = held
        if terminated or truncated:
            info["success"] = cartpole_success(held)
        return np.array(self.state, dtype=np.float32), 1.0, terminated, truncated, info


class BallPushEnv(TaskEnv):
    """A ball rolling on a plane, pushed to a goal by torques; the ball's mass is the task variable.

    The model (a solid sphere of mass ``m`` and radius ``r`` rolling without slipping, each horizontal
    axis independent): a torque ``tau`` about the ball's horizontal axis and the ground's friction
    force ``f`` at the contact give ``m dv/dt = f`` and ``I domega/dt = tau - r f`` with ``I = 2/5 m
    r^2`` and ``v = omega r``, so ``dv/dt = tau / (r (m + I / r^2)) = 5 tau / (7 m r)``. Rolling
    resistance decelerates the ball by ``c_rr g`` against its velocity and cannot reverse it
    (Coulomb-like: it only stops the ball). One step of ``dt`` (semi-implicit Euler)::

        v' = v + dt * 5 tau / (7 m r)            tau = max_torque * a, a in [-1, 1]^2
        v  = v' * max(0, 1 - dt c_rr g / |v'|)   (rolling resistance, never past a stop)
        p  = p + dt v
        p_i, v_i = +-w, 0  where |p_i| > w       (walls at +-w: an inelastic stop, per axis)

    The ball starts at rest uniformly in the arena square, the goal uniformly in it at least
    ``settings.BALL_MIN_START_DISTANCE`` away. Observation: ball position, velocity and the goal
    relative to the ball, ``(px, py, vx, vy, gx - px, gy - py)``. Reward: minus the distance to the
    goal after the step (dense, so the critic has a signal from the first step). The episode is
    truncated after ``max_steps``; its last step adds ``info["error"]``: the final distance to the
    goal (:func:`ball_error`), the paper's measure. Every step's ``info["distance"]`` is the same
    distance then.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    TASK_VARIABLES: ClassVar[Mapping[str, tuple[float, float]]] = {"mass": (0.0, 1000.0)}

    def __init__(
        self,
        *,
        mass: float = 1.0,
        radius: float = settings.BALL_RADIUS,
        max_torque: float = settings.BALL_MAX_TORQUE,
        rolling_resistance: float = settings.BALL_ROLLING_RESISTANCE,
        dt: float = settings.BALL_DT,
        max_steps: int = settings.BALL_EPISODE_STEPS,
    ):
        super().__init__({"mass": mass}, max_steps)
        self.radius = check_number("radius", radius, minimum=0.0, inclusive=False)
        self.max_torque = check_number("max_torque", max_torque, minimum=0.0, inclusive=False)
        self.rolling_resistance = check_number("rolling_resistance", rolling_resistance, minimum=0.0,
                                               inclusive=True)  # fmt: skip
        self.dt = check_number("dt", dt, minimum=0.0, inclusive=False)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.position = np.zeros(2)
        self.velocity = np.zeros(2)
        self.goal = np.zeros(2)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._set_task(options)
        super().reset(seed=seed)
        half = settings.BALL_ARENA_HALF_WIDTH
        self.position = self.np_random.uniform(-half, half, size=2)
        self.velocity = np.zeros(2)
        self.goal = self.np_random.uniform(-half, half, size=2)
        while ball_error(self.position, self.goal) < settings.BALL_MIN_START_DISTANCE:
            self.goal = self.np_random.uniform(-half, half, size=2)
        info = self._info()
        info["distance"] = ball_error(self.position, self.goal)
        return self._obs(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        torque = self.max_torque * a
        mass = self.task["mass"]
        v = self.velocity + self.dt * 5.0 * torque / (7.0 * mass * self.radius)
        speed = float(np.linalg.norm(v))
        drop = self.dt * self.rolling_resistance * settings.BALL_GRAVITY
        v = v * max(0.0, 1.0 - drop / speed) if speed > 0.0 else v
        position = self.position + self.dt * v
        wall = settings.BALL_WALL_HALF_WIDTH
        hit = np.abs(position) > wall
        self.position = np.clip(position, -wall, wall)
        self.velocity = np.where(hit, 0.0, v)
        self._steps += 1
        distance = ball_error(self.position, self.goal)
        truncated = self._steps >= self.max_steps
        info = self._info()
        info["distance"] = distance
        if truncated:
            info["error"] = distance
        return self._obs(), -distance, False, truncated, info

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.position, self.velocity, self.goal - self.position]).astype(np.float32)


TASKS: dict[str, type[TaskEnv]] = {
    "pendulum": MassPendulumEnv,
    "cartpole": MassCartPoleEnv,
    "ball": BallPushEnv,
}
"""The track's tasks by name, for a loop or CLI that builds them from a word."""


def make_env(task: str) -> TaskEnv:
    """The environment of ``task`` with the track's settings (a ConfigError names the tasks)."""
    try:
        return TASKS[task]()
    except KeyError:
        raise ConfigError(f"unknown controls task {task!r}; choose one of {', '.join(TASKS)}") from None
