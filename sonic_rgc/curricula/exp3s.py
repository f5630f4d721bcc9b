"""The Exp3.S multi-bandit of RgC (paper section 2, equations (1) to (4)), in log space.

One bandit per task variable m, with ``sizes[m]`` arms and log-weights w_m (all 0 at the start):

- (1) ``pi_m(i) = (1 - epsilon) * softmax(w_m)_i + epsilon / N_m``.
- (3) after the joint choice a_t with scaled payoff r_t, bandit m's importance-sampled payoff of arm i
  is ``rhat_i = (r_t * 1[a_m,t = i] + beta) / (pi_m(i) * prod_{m' != m} pi_m'(a_m',t))``: the other
  bandits are held at their chosen arms.
- (2) ``x_k = w_m,k + eta * rhat_k``;
  ``w_m,i <- log[(1 - alpha_t) exp(x_i) + alpha_t / (N_m - 1) * sum_{j != i} exp(x_j)]``
  with ``alpha_t = 1 / t``, t = 1 at the first update. ``eta = 1`` is the paper's equation; Graves et
  al. (2017) scale the payoff by a step size (they used 1e-3). At t = 1, alpha = 1: each weight
  becomes a pure mix of the others' (implemented literally). A bandit with one arm has nothing to mix.
- (4) :class:`PayoffScaler`: raw payoffs mapped to [-1, 1] by their running 20th and 80th percentiles.

Numerics. (1) and (2) are blind to adding a constant to all of a bandit's weights (softmax is
shift-invariant and (2) is a log of a linear combination of exponentials), so after every update the
weights are shifted so that the largest is 0: the probabilities and every later update are exactly
those of the literal weights, and the stored weights stay bounded (for t >= 2 every weight lies in
[-log(t (N_m - 1)), 0] after the shift). Everything is computed with log-sum-exp. Since pi_m(i) >=
epsilon / N_m, an importance-sampled payoff is at most (1 + beta) * prod_m N_m / epsilon; the
constructor refuses settings where eta times that bound would not be finite in float64, so no
sequence of payoffs in [-1, 1] can overflow or produce NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sonic_rgc.curricula.base import generator_from_state, generator_state
from sonic_rgc.errors import (
    CheckpointError,
    ConfigError,
    check_fraction,
    check_non_negative_int,
    check_number,
    check_positive_int,
)

MAX_PENDING_SAMPLES = 1024
"""Samples awaiting their update that :class:`MultiExp3S` remembers; beyond this the oldest are
forgotten (their update then uses the current probabilities)."""

_MAX_LOG_INCREMENT = 700.0
"""Largest allowed log of eta * (1 + beta) * prod_m N_m / epsilon: exp(700) ~ 1e304 is finite."""


class MultiExp3S:
    """One Exp3.S bandit per task variable; a joint choice is one arm per bandit.

    ``sample()`` records the probabilities it drew from; ``update(choice, payoff)`` uses the
    probabilities recorded for the oldest not yet updated sample of that same ``choice``. A
    ``choice`` that :meth:`sample` did not produce (or whose record was dropped, see
    ``MAX_PENDING_SAMPLES``) is updated with the current probabilities, as if it had just been drawn.
    """

    def __init__(
        self,
        sizes: Sequence[int],
        epsilon: float = 0.05,
        beta: float = 0.0,
        eta: float = 0.05,
        seed: int = 0,
    ):
        sizes = tuple(sizes)
        if not sizes:
            raise ConfigError("sizes: give at least one bandit (one per task variable)")
        self.sizes = tuple(check_positive_int("sizes (arms per bandit)", n) for n in sizes)
        self.epsilon = check_fraction("epsilon", epsilon)
        self.beta = check_number("beta", beta, minimum=0.0, inclusive=True)
        self.eta = check_number("eta", eta, minimum=0.0, inclusive=False)
        log_bound = math.log(self.eta * (1.0 + self.beta))
        log_bound += sum(math.log(n / self.epsilon) for n in self.sizes)
        if log_bound > _MAX_LOG_INCREMENT:
            raise ConfigError(
                f"epsilon: {self.epsilon} is too small for bandits of sizes {self.sizes} (eta {self.eta}, "
                f"beta {self.beta}): an importance-sampled payoff could overflow; raise epsilon"
            )
        self.seed = check_non_negative_int("seed", seed)
        self._rng = np.random.default_rng(self.seed)
        self._log_weights = [np.zeros(n) for n in self.sizes]
        self._log_probs = self._compute_log_probs()
        self._updates = 0
        self._pending: list[tuple[tuple[int, ...], list[np.ndarray]]] = []

    @property
    def updates(self) -> int:
        """How many updates have been applied (the t of alpha_t = 1/t is this plus one at the next)."""
        return self._updates

    def weights(self) -> list[np.ndarray]:
        """Each bandit's log-weights, shifted so the largest is 0 (see the module docstring)."""
        return [w.copy() for w in self._log_weights]

    def log_probabilities(self) -> list[np.ndarray]:
        """The log of equation (1) per bandit."""
        return [lp.copy() for lp in self._log_probs]

    def probabilities(self) -> list[np.ndarray]:
        """Equation (1) per bandit: ``(1 - epsilon) softmax(w_m) + epsilon / N_m``."""
        return [np.exp(lp) for lp in self.log_probabilities()]

    def sample(self) -> tuple[int, ...]:
        """Draw one arm per bandit from equation (1), remembering the probabilities used."""
        log_probs = self._log_probs
        choice = tuple(self._draw(np.exp(lp)) for lp in log_probs)
        self._pending.append((choice, log_probs))
        if len(self._pending) > MAX_PENDING_SAMPLES:
            del self._pending[0]
        return choice

    def update(self, choice: Sequence[int], payoff: float) -> None:
        """Apply equations (3) and (2) for ``choice`` with the scaled payoff ``payoff`` in [-1, 1]."""
        choice = tuple(int(i) for i in choice)
        if len(choice) != len(self.sizes) or any(
            not 0 <= a < n for a, n in zip(choice, self.sizes, strict=True)
        ):
            raise ValueError(f"choice {choice} does not fit bandits of sizes {self.sizes}")
        if isinstance(payoff, bool) or not isinstance(payoff, (int, float, np.floating)):
            raise ValueError(f"payoff must be a number in [-1, 1], got {payoff!r}")
        if not -1.0 <= payoff <= 1.0:
            raise ValueError(f"payoff must be scaled into [-1, 1] (PayoffScaler), got {payoff}")
        log_probs = self._pop_pending(choice)
        log_chosen = [float(lp[a]) for lp, a in zip(log_probs, choice, strict=True)]
        log_joint_chosen = math.fsum(log_chosen)
        t = self._updates + 1
        alpha = 1.0 / t
        new_weights = []
        for m, (w, lp, a) in enumerate(zip(self._log_weights, log_probs, choice, strict=True)):
            log_others = log_joint_chosen - log_chosen[m]
            numerator = np.full(w.shape, self.beta)
            numerator[a] += float(payoff)
            rhat = numerator * np.exp(-(lp + log_others))
            x = w + self.eta * rhat
            new_weights.append(self._mix(x, alpha))
        self._log_weights = new_weights
        self._log_probs = self._compute_log_probs()
        self._updates = t

    def state_dict(self) -> dict[str, Any]:
        """Settings, weights, update count, pending samples and RNG, as Python primitives."""
        return {
            "sizes": list(self.sizes),
            "epsilon": self.epsilon,
            "beta": self.beta,
            "eta": self.eta,
            "seed": self.seed,
            "updates": self._updates,
            "log_weights": [w.tolist() for w in self._log_weights],
            "pending": [[list(c), [lp.tolist() for lp in lps]] for c, lps in self._pending],
            "rng": generator_state(self._rng),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` exactly; refuses a state of other sizes or settings."""
        try:
            settings = (list(state["sizes"]), state["epsilon"], state["beta"], state["eta"])
            if settings != (list(self.sizes), self.epsilon, self.beta, self.eta):
                raise CheckpointError(
                    f"bandit state has sizes/epsilon/beta/eta {settings}, not "
                    f"{(list(self.sizes), self.epsilon, self.beta, self.eta)}"
                )
            weights = [np.asarray(w, dtype=np.float64) for w in state["log_weights"]]
            pending = [
                (tuple(int(i) for i in c), [np.asarray(lp, dtype=np.float64) for lp in lps])
                for c, lps in state["pending"]
            ]
            updates = int(state["updates"])
            seed = int(state["seed"])
            rng = generator_from_state(state["rng"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"bandit state is incomplete or malformed ({exc!r})") from exc
        if [w.shape for w in weights] != [(n,) for n in self.sizes] or not all(
            np.isfinite(w).all() for w in weights
        ):
            raise CheckpointError(f"bandit state: log-weights do not match sizes {self.sizes}")
        self._log_weights = weights
        self._log_probs = self._compute_log_probs()
        self._pending = pending
        self._updates = updates
        self.seed = seed
        self._rng = rng

    def _compute_log_probs(self) -> list[np.ndarray]:
        return [self._log_policy(w) for w in self._log_weights]

    def _log_policy(self, w: np.ndarray) -> np.ndarray:
        n = w.size
        log_softmax = w - _logsumexp(w)
        log_uniform = math.log(self.epsilon / n)
        if self.epsilon == 1.0:
            return np.full(n, log_uniform)
        return np.logaddexp(math.log1p(-self.epsilon) + log_softmax, log_uniform)

    def _draw(self, probs: np.ndarray) -> int:
        cumulative = np.cumsum(probs)
        u = self._rng.random() * cumulative[-1]
        return int(min(np.searchsorted(cumulative, u, side="right"), probs.size - 1))

    def _pop_pending(self, choice: tuple[int, ...]) -> list[np.ndarray]:
        for k, (pending_choice, log_probs) in enumerate(self._pending):
            if pending_choice == choice:
                del self._pending[k]
                return log_probs
        return self._log_probs

    @staticmethod
    def _mix(x: np.ndarray, alpha: float) -> np.ndarray:
        """Equation (2) in log space, then shifted so that the largest weight is 0."""
        n = x.size
        if n == 1:
            return np.zeros(1)
        # log sum_{j != i} exp(x_j) for every i, relative to the largest x_k. For i != k the sum keeps
        # exp(0) = 1, so subtracting exp(x_i - x_k) from the total cannot cancel; for k itself the
        # others are summed directly.
        k = int(np.argmax(x))
        top = float(x[k])
        rel = np.exp(x - top)
        with np.errstate(divide="ignore", invalid="ignore"):
            log_others = top + np.log(rel.sum() - rel)
        log_others[k] = _logsumexp(np.delete(x, k))
        log_mix_others = math.log(alpha / (n - 1)) + log_others
        # At t = 1 (alpha = 1) the (1 - alpha) term vanishes: each weight is a pure mix of the others.
        mixed = log_mix_others if alpha == 1.0 else np.logaddexp(math.log1p(-alpha) + x, log_mix_others)
        return mixed - mixed.max()


def _logsumexp(x: np.ndarray) -> float:
    top = float(x.max())
    return top + math.log(float(np.exp(x - top).sum()))


class PayoffScaler:
    """Equation (4): map a raw payoff to [-1, 1] by the 20th and 80th percentiles of those seen so far.

    ``scale(raw)`` first adds ``raw`` to the history, then takes the percentiles (numpy's default,
    linear interpolation) over the history, which therefore always includes the current payoff:
    -1 below the 20th percentile, +1 above the 80th, linear in between. When the two percentiles are
    equal the result is -1 below that value, +1 above it and 0 at it (so the first payoff maps to 0).

    With ``reservoir_size`` k, the history is a uniform random sample of k of the payoffs seen
    (Vitter's algorithm R, driven by a generator seeded with ``seed``): the n-th payoff replaces a
    random slot with probability k / n. If the current payoff is not admitted, the percentiles are
    taken over the reservoir plus the current payoff, so it is still included.
    """

    def __init__(self, reservoir_size: int | None = None, seed: int = 0):
        if reservoir_size is not None:
            reservoir_size = check_positive_int("reservoir_size", reservoir_size)
        self.reservoir_size = reservoir_size
        self.seed = check_non_negative_int("seed", seed)
        self._rng = np.random.default_rng(self.seed)
        self._history: list[float] = []
        self._seen = 0

    @property
    def seen(self) -> int:
        """How many raw payoffs have been scaled."""
        return self._seen

    def history(self) -> list[float]:
        """The raw payoffs the percentiles are taken over (all of them, or the reservoir)."""
        return list(self._history)

    def scale(self, raw: float) -> float:
        """Equation (4) for ``raw``, after adding it to the history."""
        if isinstance(raw, bool) or not isinstance(raw, (int, float, np.floating)) or not math.isfinite(raw):
            raise ValueError(f"raw payoff must be a finite number, got {raw!r}")
        raw = float(raw)
        sample = self._admit(raw)
        low, high = np.percentile(np.asarray(sample), [20.0, 80.0])
        if raw < low:
            return -1.0
        if raw > high:
            return 1.0
        if high == low:
            return 0.0
        return float(np.clip(2.0 * (raw - low) / (high - low) - 1.0, -1.0, 1.0))

    def state_dict(self) -> dict[str, Any]:
        """Reservoir size, history, count seen and RNG, as Python primitives."""
        return {
            "reservoir_size": self.reservoir_size,
            "seed": self.seed,
            "seen": self._seen,
            "history": list(self._history),
            "rng": generator_state(self._rng),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` exactly; refuses a state with another reservoir size."""
        try:
            if state["reservoir_size"] != self.reservoir_size:
                raise CheckpointError(
                    f"payoff scaler state has reservoir_size {state['reservoir_size']!r}, "
                    f"not {self.reservoir_size!r}"
                )
            history = [float(r) for r in state["history"]]
            seen = int(state["seen"])
            seed = int(state["seed"])
            rng = generator_from_state(state["rng"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"payoff scaler state is incomplete or malformed ({exc!r})") from exc
        self._history = history
        self._seen = seen
        self.seed = seed
        self._rng = rng

    def _admit(self, raw: float) -> list[float]:
        self._seen += 1
        k = self.reservoir_size
        if k is None or len(self._history) < k:
            self._history.append(raw)
            return self._history
        slot = int(self._rng.integers(self._seen))
        if slot < k:
            self._history[slot] = raw
            return self._history
        return [*self._history, raw]
