"""Every choice of the controls track in one place: task grids, limits, episode lengths, criteria.

The paper (Mysore, Platt, Saenko) gives the tasks, the success criteria and the methods, but its
supplementary material with the exact masses, ranges and budgets is not public. The values below
are this harness's choices; each says why. The environments (:mod:`sonic_rgc.controls.envs`) take
their defaults from here, so a reproduction changes a setting here and nowhere else.

Physical units are SI (kg, m, s, N, N m) except where Gym's own constants have no stated unit (the
pendulum's gravity of 10 and unit mass and length are Gym's ``Pendulum-v1`` values).
"""

from __future__ import annotations

import math

# --- Pendulum ---------------------------------------------------------------------------------------

PENDULUM_MASSES: tuple[float, ...] = tuple(float(m) for m in range(1, 13))
"""The test masses 1, 2, ..., 12. Why: the paper trains on the even-numbered masses and tests on all,
names mass 10 as its oracle's, and gives 48 tests per agent, which 12 masses x 4 episodes matches."""

PENDULUM_TRAIN_MASSES: tuple[float, ...] = tuple(m for m in PENDULUM_MASSES if int(m) % 2 == 0)
"""The training masses: the even-numbered ones, 2, 4, ..., 12 (the paper's protocol)."""

PENDULUM_TEST_EPISODES_PER_MASS = 4
"""Episodes per test mass: 12 masses x 4 = the paper's 48 tests per agent."""

PENDULUM_LENGTH = 1.0
"""Gym's pole length (the pole is a uniform rod pivoted at one end)."""

PENDULUM_GRAVITY = 10.0
"""Gym's ``Pendulum-v1`` gravity."""

PENDULUM_MAX_SPEED = 8.0
"""Gym's angular velocity clip (rad/s), kept so the default task is Gym's exactly."""

PENDULUM_MAX_TORQUE = 24.0
"""The torque limit of the track (Gym's is 2 for its mass of 1). The arithmetic, for Gym's dynamics
``theta'' = 3 g / (2 l) sin(theta) + 3 u / (m l^2)`` (a uniform rod, ``theta = 0`` upright):

- gravity's largest angular acceleration is ``3 g / (2 l) = 15`` rad/s^2 for every mass; the torque's
  is ``3 u_max / (m l^2)``. Their ratio is ``rho(m) = 2 u_max / (m g l)``.
- Gym's default (``m = 1``, ``u_max = 2``) has ``rho = 0.4``: the torque cannot lift the rod from
  horizontal, but a policy swings it up by pumping energy (the known solution of ``Pendulum-v1``).
  Holding it within the success band needs ``rho >= sin(15 deg) = 0.26`` (at 15 degrees gravity
  pulls with ``15 sin(15 deg) = 3.9`` rad/s^2), and ``rho = 0.4`` holds it up to ``asin(0.4) = 23.6``
  degrees, so a little disturbance can still be recovered.
- So ``u_max = 0.4 * m_max * g * l / 2 = 0.4 * 12 * 10 * 1 / 2 = 24``: the heaviest mass (12) is
  exactly as hard as Gym's default task, and every lighter mass is easier (``rho(1) = 4.8``: it is
  lifted straight up). Swing-up from hanging needs the rod's energy to rise by ``2 * 15 = 30``
  (per unit inertia), i.e. a speed of 7.75 rad/s at the bottom, under the 8 rad/s clip, so the clip
  does not forbid the swing-up either.

The action is in [-1, 1] and scaled by this limit, so one policy output means the same torque for
every mass (the agent must learn that a heavy pole responds less)."""

PENDULUM_EPISODE_STEPS = 300
"""The paper's 300-step episodes (15 s at Gym's dt of 0.05 s)."""

PENDULUM_SUCCESS_WINDOW = 100
"""Success looks at the last 100 steps of the episode (the paper's criterion)."""

PENDULUM_SUCCESS_DEGREES = 15.0
"""Success: the pole within 15 degrees of upright at every one of those steps (the paper's)."""

# --- Cart-pole ---------------------------------------------------------------------------------------

CARTPOLE_CART_MASSES: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0, 2.5)
"""Cart masses, around Gym's 1.0: half to 2.5 times it. Why: the paper varies both masses over a
grid it does not publish; five values per variable gives a 5 x 5 panel per method (Figure 4) and five
arms per bandit, enough for RgC's two bandits to show preferences, small enough for 15 agents."""

CARTPOLE_POLE_MASSES: tuple[float, ...] = (0.1, 0.3, 0.5, 0.7, 0.9)
"""Pole masses, from Gym's 0.1 up to 9 times it. Why: the paper's agents all drop as the pole mass
grows, so the grid must reach masses where a 10 N force limit makes balancing hard: at 0.9 kg the pole
is up to 1.8 times the cart, where the force's effect on the pole's angular acceleration (divided by
the total mass) is a third of Gym's default."""

CARTPOLE_FORCE_MAG = 10.0
"""Gym's force magnitude (N): action 1 pushes with +10 N as Gym's discrete action 1 does, action -1
with -10 N as Gym's action 0; in between the force is continuous."""

CARTPOLE_EPISODE_STEPS = 500
"""The paper's 500-step episodes (CartPole-v1's limit, 10 s at dt = 0.02 s)."""

CARTPOLE_SUCCESS_STEPS = 490
"""Success: the pole held (the episode not failed) for at least 490 of the 500 steps (the paper's)."""

CARTPOLE_TEST_EPISODES = 15
"""Test episodes per setting, each from a random initial state (the paper's 15 tests)."""

# --- Ball-pushing ------------------------------------------------------------------------------------

BALL_MASSES: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 4.0, 5.0)
"""Ball masses (kg), a tenfold range. Why: the paper varies the ball's mass in a Unity scene it does not
publish and its oracle is the lightest ball's policy; a tenfold range makes the lightest ball twitchy
(14 m/s^2 of acceleration at full torque) and the heaviest sluggish (1.4 m/s^2), while every mass can
still reach any goal in time (see ``BALL_MAX_TORQUE``)."""

BALL_RADIUS = 0.1
"""Ball radius (m), a 20 cm ball."""

BALL_MAX_TORQUE = 1.0
"""Torque limit per horizontal axis (N m). With rolling without slipping (see the env's equations) the
acceleration is ``5 u / (7 m r)``: ``7.1 / m`` m/s^2 at full torque. For the heaviest ball (5 kg),
1.43 m/s^2 against 0.49 m/s^2 of rolling resistance: accelerating at 0.94 and braking at 1.92 m/s^2,
it covers the longest start-to-goal distance (2.83 m, the arena's diagonal) in about 3 s of the 10 s
episode, so every mass can succeed and the heavy ones must plan their braking."""

BALL_ROLLING_RESISTANCE = 0.05
"""Rolling resistance coefficient: a deceleration of ``0.05 g = 0.49`` m/s^2 opposing the motion (a
ball on a carpet-like surface), independent of the mass, so a light ball brakes on its own no faster
than a heavy one and must be braked by the torque."""

BALL_GRAVITY = 9.81
"""Gravity (m/s^2), for the rolling resistance."""

BALL_DT = 0.05
"""Integration step (s), one step per action (20 Hz)."""

BALL_EPISODE_STEPS = 200
"""Episode length: 200 steps, 10 s."""

BALL_ARENA_HALF_WIDTH = 1.0
"""Start and goal positions are drawn uniformly in the square [-1, 1]^2 (m)."""

BALL_WALL_HALF_WIDTH = 1.5
"""Walls enclose the plane at x, y = +-1.5 m, half a metre beyond the square of starts and goals; a ball
that reaches one stops against it (the velocity into the wall is lost, the one along it kept). Why: on an
unbounded plane a policy that pushes at full torque sends the lightest ball about 1,000 m away in an
episode (a Joint DDPG agent did at every test mass after 5k-20k steps, seed 0), where observations and
rewards are hundreds of times any the start distribution gives, and the critic's targets with them.
The walls keep every state within 4.3 m of the goal, like the paper's Unity plane, which ends."""

BALL_MIN_START_DISTANCE = 0.5
"""The goal is drawn again until it lies at least 0.5 m from the start, so no episode starts solved."""

BALL_TEST_EPISODES_PER_MASS = 15
"""Test episodes per mass (the paper reports the error's standard deviation over 15 agents; each agent
is scored by its mean final distance over these episodes)."""

# --- Shared ------------------------------------------------------------------------------------------

DEGREES = math.pi / 180.0
"""Radians per degree."""

TRAIN_GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "pendulum": {"mass": PENDULUM_TRAIN_MASSES},
    "cartpole": {"cart_mass": CARTPOLE_CART_MASSES, "pole_mass": CARTPOLE_POLE_MASSES},
    "ball": {"mass": BALL_MASSES},
}
"""Each task's training grid by task variable, in the env's variable names: a curriculum's
``TaskSpace(TRAIN_GRIDS[task])`` (the cart-pole's two variables give RgC its two bandits), and each
round's tasks go to ``env.reset(options=dict(task))`` unchanged."""

TEST_GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "pendulum": {"mass": PENDULUM_MASSES},
    "cartpole": {"cart_mass": CARTPOLE_CART_MASSES, "pole_mass": CARTPOLE_POLE_MASSES},
    "ball": {"mass": BALL_MASSES},
}
"""Each task's test grid: the pendulum is tested on every mass (odd ones unseen in training); the
cart-pole and the ball on their training grids (the paper's protocol)."""

# --- Training protocol -------------------------------------------------------------------------------

TASKS: tuple[str, ...] = ("pendulum", "cartpole", "ball")
"""The three tasks, in the paper's order (Figures 3, 4 and 5)."""

ORACLE_TASKS: dict[str, dict[str, float]] = {
    "pendulum": {"mass": 10.0},
    "cartpole": {"cart_mass": CARTPOLE_CART_MASSES[-1], "pole_mass": CARTPOLE_POLE_MASSES[-1]},
    "ball": {"mass": BALL_MASSES[0]},
}
"""The oracle's single training setting per task: the paper's oracle is the best of a grid of
single-setting policies, and it names the winners (the pendulum's mass 10, the cart-pole's highest
cart and pole masses, the ball's lowest mass). Why these and not a new grid search: a grid of
single-setting agents costs one agent set per setting (25 for the cart-pole), more than the whole
budget of the track; the paper's winners are trained instead, and the figures label them so."""

TRAIN_STEPS: dict[str, int] = {"pendulum": 40_000, "cartpole": 40_000, "ball": 20_000}
"""Training budget per agent, in agent steps (one DDPG update per step once learning starts). Why:
15 agents x 4 methods x 3 tasks at these budgets fit about the track's 4 hours on 2 cores (the
measured cost per agent is in docs/results/controls/README.md). On the pendulum, a Joint agent's
success over the 12 test masses rose from 0 at 5k steps to 0.58-0.75 at 35k-40k (one seed, seed 0).
The ball, under its ``DDPG_CHANGES``, learns within 20k: a Joint probe (seed 0) reached a mean final
distance of 0.12 m at 7.6k steps and 0.06-0.07 m at 19k-23k."""

DDPG_CHANGES: dict[str, dict[str, float]] = {
    "pendulum": {},
    "cartpole": {"tau": 0.01, "actor_lr": 1e-3, "actor_preactivation_penalty": 0.1},
    "ball": {"tau": 0.01, "actor_lr": 1e-3, "critic_weight_decay": 0.0},
}
"""Each task's departures from Lillicrap et al.'s DDPG hyperparameters (``DDPGConfig``'s defaults),
the same for every method of the task. The pendulum keeps the original's. Only Joint probes chose the
others; no other method ran on a task before its changes were fixed.

Why the ball departs: with the original's, a Joint probe (seed 0) left the ball 2.1-2.4 m from its
goal from 5k to 30k steps. Doing nothing leaves it 1.21 m away on average. Learning began only at
35k-40k steps (1.91 m, then 0.81 m). The hyperparameters of later DDPG implementations (tau 0.01,
actor learning rate 1e-3, no critic weight decay) took the same probe to 0.12 m by 7.6k steps.
Running the original's to convergence would need several times the track's budget.

Why the cart-pole departs: with the original's, the actor's output saturated at +-1 in every state
within 2k-5k steps (mean ``|z|`` before the tanh 7-10) and never came back: the greedy policy held
the pole 11-12 steps from 5k to 35k steps (Joint, seed 0). The reward (+1 per step) does not depend
on the action, so the young critic's action gradient is noise, which Adam turns into full-size steps
(``DDPGConfig.actor_preactivation_penalty``). A pre-tanh penalty of 0.1 alone kept ``|z|`` under 1.5
and the policy held the pole 153 steps on average at 30k (seed 0), learning, but slowly (Q 21 of
a possible 100). Adding the ball's three changes learned faster but unstably: successes of 1.00 at
20k-40k came and went (seeds 0-2 at 40k: 1.00, 0, 0) while the critic's mean Q rose to 160-190, above
the 100 that +1 per step at gamma 0.99 allows, and the failures were the cart leaving the track with
the pole up. Keeping the original's critic weight decay instead (tau 0.01, actor learning rate 1e-3,
the penalty) did better at 40k (seeds 0-2: 0, 0.96, 0.90; at 30k: 0.06, 0.92, 0.64), its Q still
rising to 110-155, so the cart-pole takes that. Success was measured on 2 episodes per test setting,
the whole 5 x 5 grid, greedy."""

LEARNING_STARTS_TRANSITIONS = 1_000
"""Updates start once the replay holds this many transitions, for every method (the equal-learning
rule of the Sonic loop): before, a batch of 64 would be drawn from a handful of episodes."""

UPDATE_PERIOD_STEPS = 1
"""One DDPG update per training step once learning has started (the original's schedule)."""

EPOPT_BATCH_EPISODES = 10
"""EPOpt's N: episodes per batch. Why: a 40k-step pendulum budget holds 133 episodes, half of them
after the warm-up; N = 10 gives 6 adversarial batches of which the worst ceil(0.2 N) = 2 episodes are
learned from (N = 20, the Sonic default, would give 3)."""

RGC_EPISODES_PER_ROUND = 1
"""RgC's K: one training episode per bandit step, evaluated once before and once after on the chosen
setting (paired: same initial state). Why: the budget holds 80-130 pendulum and ball episodes; K = 1
gives the bandits that many steps, K = 2 half as many. Chosen before any RgC run, not tuned on it."""

TEST_SEED = 20_260_101
"""Base seed of the test episodes' initial states, the same for every agent and method, so methods
are compared on identical test episodes (common random numbers); independent of the agents' seeds."""
