"""Prioritized Level Replay (PLR; Jiang, Grefenstette, Rocktäschel 2021), for a Rainbow learner.

PLR replays the levels on which the agent's errors were largest when it last played them: their
learning potential is highest. The maths follows the paper and its reference implementation
(facebookresearch/level-replay, ``level_replay/level_sampler.py``):

- **Score update**, when a training episode on level i ends with score s:
  ``S_i <- (1 - alpha) * S_i + alpha * s`` (``alpha = 1``: the latest score). Scores start at 0, so
  with ``alpha < 1`` a level's first score is ``alpha * s``, as in the reference.
- **Score distribution** over the seen levels, ``P_S(i) ∝ h(S_i) ** (1 / temperature)``:
  ``rank`` (the paper's default) ``h = 1 / rank(S_i)``, the rank in descending order of score among
  all levels (unseen ones hold score 0 and take part, as in the reference, then get weight 0);
  ``power`` ``h = S_i`` (a negative score counts as 0: no learning potential).
  With ``staleness_coef`` 0, ``power`` adds ``POWER_EPSILON`` (1e-3) to every score, as the
  reference does, so a level whose score is 0 can still be replayed (with staleness mixed in, its
  staleness weight keeps it alive instead).
  **Ties** get distinct consecutive ranks, the level later in the split's order first: what the
  reference's ``np.flip(scores.argsort())`` gives when the sort keeps equal scores in index order.
  numpy's default ``argsort`` does not promise that (on a CPU with AVX2 or AVX-512 numpy 2 sorts with
  a SIMD quicksort that is not stable, even on a handful of elements), so the reference's order of
  ties depends on the machine; here the rule is fixed, by a stable lexicographic sort, for any size.
- **Staleness**: every sampled episode adds 1 to every level's staleness and resets the chosen
  level's to 0, so a level's staleness is ``c - C_i``, the episodes sampled since it was last chosen;
  ``P_C(i) ∝ c - C_i`` over the seen levels; the replay distribution is
  ``P_replay = (1 - staleness_coef) * P_S + staleness_coef * P_C``.
- **Replay or explore**: an unseen level (never scored) is drawn uniformly from the unseen ones; a
  seen one from ``P_replay``. Replaying needs at least ``min_seen_fraction`` of the levels seen; then
  the ``fixed`` schedule replays with probability ``replay_prob`` while unseen levels remain, and
  ``proportionate`` with probability (fraction seen). Once every level is seen, both always replay.
  The defaults (``min_seen_fraction = 1``) try every training level once first, in random order, then
  replay by score and staleness: the training levels are few, and the schedules differ only while
  levels remain unseen.

Where the reference has no answer, these rules apply: if the seen levels' score weights are all 0
(e.g. ``power`` with every score 0 and staleness mixed in) or their staleness all 0 (one seen level,
just played), ``P_S`` or ``P_C`` is uniform over the seen levels (the reference would divide by zero
or give unseen levels staleness weight). Weights are computed in log space, so small temperatures do
not underflow.
The reference's mixing of max and mean scores (``max_score_coef``) and its partial-episode scores are
left out: the trainer scores whole episodes.

**The score** comes from the trainer (``episode_score``, see :mod:`sonic_rgc.curricula.base`): PLR's
own ``value_l1`` is the mean absolute GAE of an actor-critic; for Rainbow the default ``"kl"`` is the
update's own per-transition error (the KL of the projected n-step target against the predicted
distribution of the action taken) averaged over the episode, and ``"td_abs"`` the mean absolute
n-step TD error of the expected Q. One training episode per round (see
:mod:`sonic_rgc.curricula.episodic`), so the next level always sees the last episode's score.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sonic_rgc.curricula.base import EPISODE_SCORES, TaskSpace
from sonic_rgc.curricula.episodic import EpisodeCurriculum
from sonic_rgc.errors import CheckpointError, check_choice, check_fraction, check_number

ScoreKind = Literal["kl", "td_abs"]
ScoreTransform = Literal["rank", "power"]
SCORE_TRANSFORMS: tuple[str, ...] = ("rank", "power")
ReplaySchedule = Literal["fixed", "proportionate"]
REPLAY_SCHEDULES: tuple[str, ...] = ("fixed", "proportionate")

EXPLORE = "explore"
REPLAY = "replay"


@dataclass(frozen=True)
class PLROptions:
    """Options of Prioritized Level Replay (formulas and defaults in the module docstring)."""

    score: ScoreKind = "kl"
    """Per-episode learning potential the trainer computes: "kl" (mean KL of the projected n-step
    target against the predicted distribution, the Rainbow priority) or "td_abs" (mean absolute n-step
    TD error of the expected Q)."""
    score_transform: ScoreTransform = "rank"
    """h(S) of the score distribution: "rank" (1 / rank of the score, the paper's) or "power" (S)."""
    temperature: float = 0.1
    """beta, > 0: P_S is proportional to h(S) ** (1 / beta); smaller is greedier (the paper: 0.1)."""
    staleness_coef: float = 0.1
    """rho, in [0, 1]: weight of the staleness distribution in P = (1 - rho) P_S + rho P_C."""
    alpha: float = 1.0
    """Score smoothing, in (0, 1]: S <- (1 - alpha) S + alpha * score when an episode ends (1: latest)."""
    replay_schedule: ReplaySchedule = "fixed"
    """While unseen levels remain and enough are seen: "fixed" replays with probability replay_prob,
    "proportionate" with probability (fraction of levels seen)."""
    min_seen_fraction: float = 1.0
    """Fraction of the levels, in (0, 1], that must have been played before any is replayed (the
    reference's rho); 1 tries every level once first."""
    replay_prob: float = 0.5
    """Replay probability of the "fixed" schedule while unseen levels remain, in [0, 1] (the
    reference's 1 - nu); unused with min_seen_fraction = 1."""

    def __post_init__(self) -> None:
        check_choice("score", self.score, EPISODE_SCORES)
        check_choice("score_transform", self.score_transform, SCORE_TRANSFORMS)
        check_number("temperature", self.temperature, minimum=0.0, inclusive=False)
        check_fraction("staleness_coef", self.staleness_coef, allow_zero=True)
        check_fraction("alpha", self.alpha)
        check_choice("replay_schedule", self.replay_schedule, REPLAY_SCHEDULES)
        check_fraction("min_seen_fraction", self.min_seen_fraction)
        check_fraction("replay_prob", self.replay_prob, allow_zero=True)


def ranks(scores: np.ndarray) -> np.ndarray:
    """1-based ranks of ``scores`` in descending order; ties get distinct ranks, later index first."""
    scores = np.asarray(scores, dtype=np.float64)
    n = scores.size
    order = np.lexsort((-np.arange(n), -scores))
    result = np.empty(n, dtype=np.int64)
    result[order] = np.arange(1, n + 1)
    return result


def _normalised(log_weights: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """exp(log_weights) over the seen entries, normalised; uniform over them if all are 0."""
    logs = np.where(seen, log_weights, -np.inf)
    top = logs.max()
    if not np.isfinite(top):
        return seen / seen.sum()
    weights = np.exp(logs - top)
    return weights / weights.sum()


POWER_EPSILON = 1e-3
"""Added to every score by the ``power`` transform when staleness is off (the reference's ``eps``)."""


def score_distribution(
    scores: np.ndarray, seen: np.ndarray, transform: str, temperature: float, *, staleness_coef: float = 0.1
) -> np.ndarray:
    """P_S: ``h(S_i) ** (1 / temperature)`` over the seen levels, normalised (0 for unseen ones)."""
    scores = np.asarray(scores, dtype=np.float64)
    seen = np.asarray(seen, dtype=bool)
    if not seen.any():
        raise ValueError("P_S needs at least one seen level")
    if transform == "rank":
        log_h = -np.log(ranks(scores).astype(np.float64))
    elif transform == "power":
        epsilon = POWER_EPSILON if staleness_coef == 0 else 0.0
        with np.errstate(divide="ignore"):
            log_h = np.log(np.maximum(scores, 0.0) + epsilon)
    else:
        raise ValueError(f"unknown score transform {transform!r}; expected one of {list(SCORE_TRANSFORMS)}")
    return _normalised(log_h / temperature, seen)


def staleness_distribution(staleness: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """P_C: staleness (episodes since last chosen) over the seen levels, normalised (0 for unseen)."""
    seen = np.asarray(seen, dtype=bool)
    if not seen.any():
        raise ValueError("P_C needs at least one seen level")
    weights = np.where(seen, np.asarray(staleness, dtype=np.float64), 0.0)
    total = weights.sum()
    return weights / total if total > 0 else seen / seen.sum()


def replay_probability(
    num_seen: int, num_levels: int, schedule: str, min_seen_fraction: float, replay_prob: float
) -> float:
    """Probability that the next episode replays a seen level rather than tries an unseen one."""
    if num_seen == 0:
        return 0.0
    if num_seen == num_levels:
        return 1.0
    seen_fraction = num_seen / num_levels
    if seen_fraction < min_seen_fraction:
        return 0.0
    return replay_prob if schedule == "fixed" else seen_fraction


class PrioritizedLevelReplay(EpisodeCurriculum):
    """PLR: replay levels by rank of their last learning-potential score, mixed with staleness."""

    name = "plr"
    options_type = PLROptions

    def __init__(self, task_space: TaskSpace, seed: int, options: PLROptions | None = None):
        super().__init__(task_space, seed, options)
        n = self.num_arms
        self.scores = np.zeros(n)
        self.seen = np.zeros(n, dtype=bool)
        self.staleness = np.zeros(n, dtype=np.int64)
        self._last_score = float("nan")

    @property
    def episode_score(self) -> str:
        """PLR's score kind (the ``score`` option): the trainer computes it for every training episode."""
        return self.options.score

    def replay_probability(self) -> float:
        """Probability that the next episode is a replay (see :func:`replay_probability`)."""
        opts = self.options
        return replay_probability(
            int(self.seen.sum()),
            self.num_arms,
            opts.replay_schedule,
            opts.min_seen_fraction,
            opts.replay_prob,
        )

    def replay_distribution(self) -> np.ndarray:
        """``(1 - rho) P_S + rho P_C`` over the seen levels (all zeros while none is seen)."""
        if not self.seen.any():
            return np.zeros(self.num_arms)
        opts = self.options
        p_score = score_distribution(
            self.scores, self.seen, opts.score_transform, opts.temperature, staleness_coef=opts.staleness_coef
        )
        p_stale = staleness_distribution(self.staleness, self.seen)
        return (1.0 - opts.staleness_coef) * p_score + opts.staleness_coef * p_stale

    def metrics(self) -> dict[str, float]:
        """The base counters, the replay probability, the fraction of levels seen, and scores."""
        seen_scores = self.scores[self.seen]
        return {
            **super().metrics(),
            "replay_probability": self.replay_probability(),
            "seen_fraction": float(self.seen.mean()),
            "last_score": self._last_score,
            "mean_score": float(seen_scores.mean()) if seen_scores.size else float("nan"),
            "max_probability": float(self.arm_probabilities().max()),
        }

    def _arm_probabilities(self) -> np.ndarray:
        q = self.replay_probability()
        unseen = ~self.seen
        explore = unseen / unseen.sum() if unseen.any() else np.zeros(self.num_arms)
        replay = self.replay_distribution() if q > 0.0 else np.zeros(self.num_arms)
        p = q * replay + (1.0 - q) * explore
        return p / p.sum()

    def _choose(self) -> tuple[int, str]:
        arm = int(self._rng.choice(self.num_arms, p=self._arm_probabilities()))
        kind = REPLAY if self.seen[arm] else EXPLORE
        self.staleness += 1
        self.staleness[arm] = 0
        return arm, kind

    def _learn_episode(self, arm: int, train_return: float, score: float | None, episode_index: int) -> None:
        assert score is not None  # the base class refuses an outcome without scores
        a = self.options.alpha
        self.scores[arm] = (1.0 - a) * self.scores[arm] + a * score
        self.seen[arm] = True
        self._last_score = score

    def _arm_state(self) -> dict[str, Any]:
        return {
            "scores": [float(s) for s in self.scores],
            "seen": [bool(s) for s in self.seen],
            "staleness": [int(s) for s in self.staleness],
            "last_score": None if np.isnan(self._last_score) else self._last_score,
        }

    def _load_arm_state(self, state: Any) -> None:
        scores = self._list_of(state, "scores", float)
        seen = self._list_of(state, "seen", bool)
        staleness = self._list_of(state, "staleness", int)
        try:
            last = state["last_score"]
            last_score = float("nan") if last is None else float(last)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"plr curriculum state: unreadable 'last_score' ({exc!r})") from exc
        self.scores = np.asarray(scores, dtype=np.float64)
        self.seen = np.asarray(seen, dtype=bool)
        self.staleness = np.asarray(staleness, dtype=np.int64)
        self._last_score = last_score
