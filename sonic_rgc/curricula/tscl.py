"""Teacher-Student Curriculum Learning (TSCL; Matiisen, Oliver, Cohen, Schulman 2017).

The teacher is a bandit whose arms are the tasks (here the training levels); its estimate Q of an
arm is the student's *learning progress* on that task, and it prefers the largest ``|Q|``: a steep
rise is learning, a steep fall is forgetting, and both call for practice. The student's score on a
task is the return of a training episode on it. The paper's two estimators are offered:

- **Window**: ``Q_i`` is the slope of a least-squares line through the last ``window`` (K) returns of
  level i against their episode index, the position of the episode among all training episodes of
  the run (the paper's time step): ``sum((x - mean x)(y - mean y)) / sum((x - mean x) ** 2)``.
- **Online**: when an episode on level i ends with return r_t and the previous episode on level i
  had r_prev, ``Q_i <- Q_i + alpha * (r_t - r_prev - Q_i)`` (an exponentially weighted mean of the
  return's change per visit).

and two selection rules on ``|Q|``: **epsilon-greedy** (probability ``epsilon`` spread uniformly over
all levels, the rest over the levels of largest ``|Q|``, equal ones sharing it) and **Boltzmann**
(``P(i) ∝ exp(|Q_i| / temperature)``). Defaults as the paper: K = 10, alpha = 0.1, epsilon = 0.1.
Q starts at 0.

**Levels with too few returns**: a slope needs two returns, and so does a change of return. While any
level has fewer than two, the next episode is drawn uniformly among the levels with the fewest
returns (round kind ``"warmup"``), so every level is played once, in random order, then once more; after
that the teacher chooses (round kind ``"teacher"``). The first return on a level only records r_prev.

``temperature`` is in the units of ``|Q|``: return per episode index (Window) or return per visit
(Online). Contest returns run to about 10,000 per level, so Boltzmann selection needs a temperature on
that scale to be anything but greedy. One training episode per round (see
:mod:`sonic_rgc.curricula.episodic`). The paper's Sampling variant (Thompson-like draws from the
last K changes) is not offered.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sonic_rgc.curricula.base import TaskSpace
from sonic_rgc.curricula.episodic import EpisodeCurriculum
from sonic_rgc.errors import (
    CheckpointError,
    ConfigError,
    check_choice,
    check_fraction,
    check_number,
    check_positive_int,
)

Variant = Literal["window", "online"]
VARIANTS: tuple[str, ...] = ("window", "online")
Selection = Literal["epsilon_greedy", "boltzmann"]
SELECTIONS: tuple[str, ...] = ("epsilon_greedy", "boltzmann")

WARMUP = "warmup"
TEACHER = "teacher"
MIN_RETURNS = 2
"""Returns a level needs before the teacher has a learning-progress estimate of it."""


@dataclass(frozen=True)
class TSCLOptions:
    """Options of the Teacher-Student curriculum (formulas and defaults in the module docstring)."""

    variant: Variant = "window"
    """Learning-progress estimate: "window" (slope of the last K returns of the level against their
    episode index) or "online" (Q <- Q + alpha (r_t - r_prev - Q))."""
    window: int = 10
    """K, >= 2: returns per level in the Window variant's linear fit (the paper: 10)."""
    alpha: float = 0.1
    """Step size of the Online variant, in (0, 1] (the paper: 0.1)."""
    selection: Selection = "epsilon_greedy"
    """How the teacher picks from |Q|: "epsilon_greedy" or "boltzmann"."""
    epsilon: float = 0.1
    """Probability, in [0, 1], of a uniformly drawn level under epsilon-greedy selection (the paper: 0.1)."""
    temperature: float = 1.0
    """Boltzmann temperature, > 0, in the units of |Q|: P(level) is proportional to exp(|Q| / temperature)."""

    def __post_init__(self) -> None:
        check_choice("variant", self.variant, VARIANTS)
        check_positive_int("window", self.window)
        if self.window < MIN_RETURNS:
            raise ConfigError(
                f"window must be at least {MIN_RETURNS} (a slope needs that many returns), got {self.window}"
            )
        check_fraction("alpha", self.alpha)
        check_choice("selection", self.selection, SELECTIONS)
        check_fraction("epsilon", self.epsilon, allow_zero=True)
        check_number("temperature", self.temperature, minimum=0.0, inclusive=False)


def window_slope(indices: Sequence[float], returns: Sequence[float]) -> float:
    """Least-squares slope of ``returns`` against ``indices`` (at least two distinct indices)."""
    x = np.asarray(indices, dtype=np.float64)
    y = np.asarray(returns, dtype=np.float64)
    if x.shape != y.shape or x.size < MIN_RETURNS:
        raise ValueError(f"a slope needs two or more (index, return) pairs, got {x.size} and {y.size}")
    dx = x - x.mean()
    spread = float(dx @ dx)
    if spread == 0.0:
        raise ValueError(f"a slope needs distinct indices, got {x.tolist()}")
    return float(dx @ (y - y.mean())) / spread


def online_update(q: float, alpha: float, train_return: float, previous_return: float) -> float:
    """The Online variant's step: ``Q + alpha * (r_t - r_prev - Q)``."""
    return q + alpha * (train_return - previous_return - q)


def epsilon_greedy_probabilities(abs_q: np.ndarray, epsilon: float) -> np.ndarray:
    """``epsilon / N`` everywhere, plus ``1 - epsilon`` shared by the entries equal to the maximum."""
    abs_q = np.asarray(abs_q, dtype=np.float64)
    best = abs_q == abs_q.max()
    return epsilon / abs_q.size + (1.0 - epsilon) * best / best.sum()


def boltzmann_probabilities(abs_q: np.ndarray, temperature: float) -> np.ndarray:
    """``exp(|Q| / temperature)``, normalised (computed without overflow)."""
    logits = np.asarray(abs_q, dtype=np.float64) / temperature
    weights = np.exp(logits - logits.max())
    return weights / weights.sum()


class TeacherStudentCurriculum(EpisodeCurriculum):
    """TSCL: a bandit over levels preferring the largest absolute learning progress."""

    name = "tscl"
    options_type = TSCLOptions

    def __init__(self, task_space: TaskSpace, seed: int, options: TSCLOptions | None = None):
        super().__init__(task_space, seed, options)
        n = self.num_arms
        self.q = np.zeros(n)
        self.counts = np.zeros(n, dtype=np.int64)
        """Training returns seen per level (all of them, not only the window's)."""
        self.history: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        """Per level, the last K (episode index, return) pairs (Window) or the last one (Online)."""
        self._last_return = float("nan")
        self._last_q = float("nan")

    def teacher_probabilities(self) -> np.ndarray:
        """The selection rule applied to |Q| of all levels (what the teacher does after the warm-up)."""
        opts = self.options
        abs_q = np.abs(self.q)
        if opts.selection == "epsilon_greedy":
            return epsilon_greedy_probabilities(abs_q, opts.epsilon)
        return boltzmann_probabilities(abs_q, opts.temperature)

    def in_warmup(self) -> bool:
        """True while some level has fewer than two returns (it is then drawn first)."""
        return bool(self.counts.min() < MIN_RETURNS)

    def metrics(self) -> dict[str, float]:
        """The base counters, the last return and its level's new Q, max |Q|, and the warm-up state."""
        return {
            **super().metrics(),
            "last_return": self._last_return,
            "last_q": self._last_q,
            "max_abs_q": float(np.abs(self.q).max()),
            "ready_fraction": float((self.counts >= MIN_RETURNS).mean()),
            "max_probability": float(self.arm_probabilities().max()),
        }

    def _arm_probabilities(self) -> np.ndarray:
        if self.in_warmup():
            least = self.counts == self.counts.min()
            return least / least.sum()
        return self.teacher_probabilities()

    def _choose(self) -> tuple[int, str]:
        kind = WARMUP if self.in_warmup() else TEACHER
        return int(self._rng.choice(self.num_arms, p=self._arm_probabilities())), kind

    def _learn_episode(self, arm: int, train_return: float, score: float | None, episode_index: int) -> None:
        opts = self.options
        history = self.history[arm]
        if opts.variant == "window":
            history.append((episode_index, train_return))
            del history[: -opts.window]
            if len(history) >= MIN_RETURNS:
                self.q[arm] = window_slope([x for x, _ in history], [y for _, y in history])
        else:
            if history:
                self.q[arm] = online_update(float(self.q[arm]), opts.alpha, train_return, history[-1][1])
            history[:] = [(episode_index, train_return)]
        self.counts[arm] += 1
        self._last_return = train_return
        self._last_q = float(self.q[arm])

    def _arm_state(self) -> dict[str, Any]:
        return {
            "q": [float(v) for v in self.q],
            "counts": [int(c) for c in self.counts],
            "history": [[[int(x), float(y)] for x, y in h] for h in self.history],
            "last_return": _nan_to_none(self._last_return),
            "last_q": _nan_to_none(self._last_q),
        }

    def _load_arm_state(self, state: Any) -> None:
        q = self._list_of(state, "q", float)
        counts = self._list_of(state, "counts", int)
        raw_history = self._list_of(state, "history", list)
        try:
            history = [[(int(x), float(y)) for x, y in h] for h in raw_history]
            last_return = _none_to_nan(state["last_return"])
            last_q = _none_to_nan(state["last_q"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"tscl curriculum state is incomplete or malformed ({exc!r})") from exc
        limit = self.options.window if self.options.variant == "window" else 1
        if any(len(h) > limit for h in history):
            raise CheckpointError(f"tscl curriculum state: a level's history is longer than {limit}")
        self.q = np.asarray(q, dtype=np.float64)
        self.counts = np.asarray(counts, dtype=np.int64)
        self.history = history
        self._last_return = last_return
        self._last_q = last_q


def _nan_to_none(value: float) -> float | None:
    return None if np.isnan(value) else value


def _none_to_nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)
