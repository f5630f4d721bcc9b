"""The Reward-guided Curriculum (RgC; paper section 2, Algorithm 1).

Each bandit step is one round: the Exp3.S multi-bandit picks one value per task variable (for Sonic,
the training level); the trainer evaluates the greedy policy on K evaluation episodes, trains on K
episodes of the chosen task, and evaluates again on the same K evaluation tasks. The raw payoff is
the paired learning progress ``mean(post_k - pre_k)``; equation (4) scales it into [-1, 1] and
equations (3) and (2) update the bandits. The next choice depends on this payoff, so RgC is
``sequential``.

A round that began before the learner started updating pays the bandit nothing
(``RoundOutcome.learning_started``): its training stage made no update, or only the very first ones,
so its before/after difference measures the replay filling up, not the level. The trainer pairs the
k-th pre- and post-evaluation episodes with common random numbers (same level, env seed and noise),
so a round without an update has a paired difference of exactly 0; paying such rounds would only
fill the percentiles of equation (4) with zeros. Evaluation episodes cost environment steps that
Joint and EPOpt do not spend; the base class counts them apart (``eval_steps``).

Default choices, and why:

- ``eval_scope = "chosen"``: evaluate on the chosen task, as Algorithm 1 reads (its K evaluated
  initializations are the ones it trains on). The payoff then measures what training on that arm
  did to that arm, a low-variance signal whose credit goes to the arm that was pulled. The text also
  speaks of mean reward over the task distribution: ``"distribution"`` evaluates on K tasks drawn
  uniformly from the whole training space (the same K before and after, so the difference is still
  paired), which credits transfer to other levels but, with small K, mostly measures which levels
  were drawn.
- ``episodes_per_round = 2``: the paper gives no K for Sonic. Each round costs 3K episodes, and the
  bandit needs many rounds (a 2M-step Sonic run holds only a few hundred training episodes), so K is
  kept small; 2 rather than 1 averages out some of the sticky-action noise of a single greedy episode.
- ``epsilon = 0.05, beta = 0`` as Graves et al. (2017). ``eta = 0.05``: Graves et al.'s 1e-3 suits
  their tens of thousands of bandit steps, far more than a Sonic run's few hundred; the paper's eta = 1
  lets one lucky payoff on a rarely drawn arm (importance weight N / epsilon) take over the sampling
  for a long time. On a synthetic non-stationary problem like the one in tests/test_curricula_rgc.py
  but with 13 arms (Sonic 1's training levels), 600 steps, the best arm switching at step 300,
  payoff gap 0.8 and noise 0.5, eta = 0.05 gave the best arm more than half the probability after a
  median of about 100 steps on each side of the switch and held it in all 12 seeds tried; eta = 0.1
  lost it in a quarter of the seeds (one lucky draw of a bad arm) and eta = 0.02 took about 2.5
  times as long.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sonic_rgc.curricula.base import (
    Choice,
    Curriculum,
    Round,
    RoundOutcome,
    TaskSpace,
    generator_from_state,
    generator_state,
)
from sonic_rgc.curricula.exp3s import MultiExp3S, PayoffScaler
from sonic_rgc.errors import CheckpointError, check_choice, check_fraction, check_number, check_positive_int
from sonic_rgc.seeding import derive_seed, derived_rng

EvalScope = Literal["chosen", "distribution"]
EVAL_SCOPES: tuple[str, ...] = ("chosen", "distribution")

_BANDIT_STREAM = 0x42414E
_EVAL_STREAM = 0x455641
_SCALER_STREAM = 0x534341


@dataclass(frozen=True)
class RgCOptions:
    """Options of the Reward-guided Curriculum (defaults explained in the module docstring)."""

    episodes_per_round: int = 2
    """K: training episodes per bandit step on the chosen task, and evaluation episodes before and
    after training (>= 1)."""
    eval_scope: EvalScope = "chosen"
    """Tasks of the evaluation episodes: "chosen" (the bandit's choice, as Algorithm 1) or
    "distribution" (K tasks drawn uniformly from the training space, the same before and after)."""
    epsilon: float = 0.05
    """Exp3.S exploration, in (0, 1]: every value keeps at least epsilon / N_m probability, and no
    value gets more than 1 - epsilon + epsilon / N_m (equation 1)."""
    beta: float = 0.0
    """Exp3.S bias added to every arm's importance-sampled payoff (equation 3), >= 0."""
    eta: float = 0.05
    """Step size multiplying the importance-sampled payoff in equation (2), > 0 (the paper: 1)."""
    reservoir_size: int | None = None
    """Raw payoffs kept for the percentiles of equation (4): None keeps all of them (a run has a few
    hundred to a few thousand bandit steps); an int >= 1 keeps a uniform random reservoir of that size."""

    def __post_init__(self) -> None:
        check_positive_int("episodes_per_round", self.episodes_per_round)
        check_choice("eval_scope", self.eval_scope, EVAL_SCOPES)
        check_fraction("epsilon", self.epsilon)
        check_number("beta", self.beta, minimum=0.0, inclusive=True)
        check_number("eta", self.eta, minimum=0.0, inclusive=False)
        if self.reservoir_size is not None:
            check_positive_int("reservoir_size", self.reservoir_size)


class RewardGuidedCurriculum(Curriculum):
    """RgC: an Exp3.S bandit per task variable, paid by the paired pre/post evaluation gain."""

    name = "rgc"
    sequential = True
    options_type = RgCOptions

    def __init__(self, task_space: TaskSpace, seed: int, options: RgCOptions | None = None):
        super().__init__(task_space, seed, options)
        opts = self.options
        self.bandit = self._new_bandit()
        self.scaler = PayoffScaler(opts.reservoir_size, seed=derive_seed(self.seed, _SCALER_STREAM))
        self._eval_rng = derived_rng(self.seed, _EVAL_STREAM)
        self._pending: tuple[int, Choice, tuple[Choice, ...]] | None = None
        self._last_raw_payoff = float("nan")
        self._last_scaled_payoff = float("nan")
        self._unpaid_rounds = 0
        """Rounds observed before learning started: they paid the bandit nothing."""

    def probabilities(self) -> dict[str, np.ndarray]:
        """Equation (1) of each variable's bandit."""
        return dict(zip(self.task_space.names, self.bandit.probabilities(), strict=True))

    def pending_round(self) -> Round | None:
        """The round issued but not yet observed (e.g. after restoring a mid-round checkpoint)."""
        if self._pending is None:
            return None
        return self._build_round(*self._pending)

    def metrics(self) -> dict[str, float]:
        """The base counters, the last raw and scaled payoffs, and the bandit step count."""
        return {
            **super().metrics(),
            "raw_payoff": self._last_raw_payoff,
            "scaled_payoff": self._last_scaled_payoff,
            "bandit_updates": float(self.bandit.updates),
            "unpaid_rounds": float(self._unpaid_rounds),
        }

    def _make_round(self, round_id: int, progress: float) -> Round:
        if self._pending is not None:
            raise RuntimeError(
                f"RgC is sequential: observe round {self._pending[0]} before asking for the next one"
            )
        choice = self.bandit.sample()
        k = self.options.episodes_per_round
        if self.options.eval_scope == "chosen":
            eval_choices = (choice,) * k
        else:
            eval_choices = tuple(self.task_space.uniform_choice(self._eval_rng) for _ in range(k))
        self._pending = (round_id, choice, eval_choices)
        return self._build_round(round_id, choice, eval_choices)

    def _build_round(self, round_id: int, choice: Choice, eval_choices: tuple[Choice, ...]) -> Round:
        task = self.task_space.task(choice)
        eval_tasks = tuple(self.task_space.task(c) for c in eval_choices)
        k = self.options.episodes_per_round
        return Round(
            round_id=round_id,
            train_tasks=tuple(dict(task) for _ in range(k)),
            pre_eval_tasks=eval_tasks,
            post_eval_tasks=tuple(dict(t) for t in eval_tasks),
            kind="bandit",
        )

    def _learn(self, outcome: RoundOutcome) -> None:
        if self._pending is None or outcome.round_id != self._pending[0]:
            expected = None if self._pending is None else self._pending[0]
            raise ValueError(f"RgC expected the outcome of round {expected}, got round {outcome.round_id}")
        k = self.options.episodes_per_round
        lengths = (len(outcome.train_returns), len(outcome.pre_eval_returns), len(outcome.post_eval_returns))
        if lengths != (k, k, k):
            raise ValueError(
                f"round {outcome.round_id}: expected {k} training, {k} pre- and {k} post-evaluation "
                f"returns, got {lengths}"
            )
        choice = self._pending[1]
        self._pending = None
        if not outcome.learning_started:
            self._unpaid_rounds += 1
            return
        pre = np.asarray(outcome.pre_eval_returns, dtype=np.float64)
        post = np.asarray(outcome.post_eval_returns, dtype=np.float64)
        raw = float(np.mean(post - pre))
        scaled = self.scaler.scale(raw)
        self.bandit.update(choice, scaled)
        self._last_raw_payoff = raw
        self._last_scaled_payoff = scaled

    def _extra_state(self) -> dict[str, Any]:
        pending = None
        if self._pending is not None:
            round_id, choice, eval_choices = self._pending
            pending = {
                "round_id": round_id,
                "choice": list(choice),
                "eval_choices": [list(c) for c in eval_choices],
            }
        return {
            "bandit": self.bandit.state_dict(),
            "scaler": self.scaler.state_dict(),
            "eval_rng": generator_state(self._eval_rng),
            "pending": pending,
            "last_raw_payoff": _nan_to_none(self._last_raw_payoff),
            "last_scaled_payoff": _nan_to_none(self._last_scaled_payoff),
            "unpaid_rounds": self._unpaid_rounds,
        }

    def _load_extra_state(self, extra: Any) -> None:
        try:
            raw_pending = extra["pending"]
            pending = None
            if raw_pending is not None:
                pending = (
                    int(raw_pending["round_id"]),
                    tuple(int(i) for i in raw_pending["choice"]),
                    tuple(tuple(int(i) for i in c) for c in raw_pending["eval_choices"]),
                )
            eval_rng = generator_from_state(extra["eval_rng"])
            last_raw = _none_to_nan(extra["last_raw_payoff"])
            last_scaled = _none_to_nan(extra["last_scaled_payoff"])
            unpaid_rounds = int(extra["unpaid_rounds"])
            bandit_state, scaler_state = extra["bandit"], extra["scaler"]
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"rgc curriculum state is incomplete or malformed ({exc!r})") from exc
        bandit = self._new_bandit()
        bandit.load_state_dict(bandit_state)
        scaler = PayoffScaler(self.options.reservoir_size, seed=self.scaler.seed)
        scaler.load_state_dict(scaler_state)
        self.bandit, self.scaler = bandit, scaler
        self._eval_rng = eval_rng
        self._pending = pending
        self._last_raw_payoff = last_raw
        self._last_scaled_payoff = last_scaled
        self._unpaid_rounds = unpaid_rounds

    def _new_bandit(self) -> MultiExp3S:
        opts = self.options
        return MultiExp3S(
            self.task_space.sizes,
            epsilon=opts.epsilon,
            beta=opts.beta,
            eta=opts.eta,
            seed=derive_seed(self.seed, _BANDIT_STREAM),
        )


def _nan_to_none(value: float) -> float | None:
    return None if np.isnan(value) else value


def _none_to_nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)
