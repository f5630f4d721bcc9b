"""The curriculum protocol: task spaces, rounds, outcomes, and the :class:`Curriculum` base class.

A *task* maps each task variable to one of its values: ``{"level": Level(...)}`` for Sonic,
``{"pole_mass": 0.2, "cart_mass": 1.0}`` for a physics task. A :class:`TaskSpace` orders the variables
and, per variable, the values (a bandit's arms), so a setting is also a tuple of indices, one per
variable (a *choice*).

The trainer and a curriculum talk in *rounds*:

1. ``round = curriculum.next_round(progress)`` with ``progress`` the fraction of the training budget
   used so far, in [0, 1]. A :class:`Round` lists the training episodes' tasks and the tasks of the
   greedy evaluation episodes to run before and after training (RgC only; empty otherwise).
2. The trainer runs the pre-evaluation episodes (never stored in replay), then the training
   episodes, then the post-evaluation episodes. A round the curriculum ``filters`` (EPOpt's
   adversarial batches) has its training episodes staged until they have all ended, and
   ``curriculum.select(round, train_returns)`` says which of them enter the replay (the worst ones);
   every other round's training episodes write through to the replay as they are played.
3. ``curriculum.observe(RoundOutcome(...))`` hands back every episode's return and the agent steps
   spent on training and on evaluation; the curriculum updates itself (bandit weights, counters).

A curriculum that learns from the agent's own errors (PLR) names, in ``episode_score``, the kind of
per-episode score it needs (one of :data:`EPISODE_SCORES`). The curriculum package never sees a
network, so the trainer computes that score for every training episode when the episode ends (with
the current networks, batched, without gradients) and hands the scores back in
``RoundOutcome.train_scores``, aligned with ``train_returns``.

``sequential`` says whether step 3 of round t must happen before step 1 of round t + 1 (RgC: the next
choice depends on the last payoff) or whether the trainer may prefetch rounds and overlap them across
workers (Joint, EPOpt: their choices do not depend on outcomes).

``state_dict()`` holds only Python primitives (dict, list, int, float, str, bool, None), so it fits in
a checkpoint loaded with ``torch.load(weights_only=True)`` and in JSON; numpy generators are saved as
their ``bit_generator.state`` (a dict of ints). ``load_state_dict`` restores exactly: the restored
curriculum makes the same next choices as the original. Take checkpoints between rounds; a
sequential curriculum's round that was issued but not observed is kept in its state (see RgC).
"""

from __future__ import annotations

import hashlib
import math
from abc import ABC, abstractmethod
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from sonic_rgc.errors import CheckpointError, ConfigError, check_non_negative_int

Task = Mapping[str, Hashable]
"""One task: a value for every task variable of a :class:`TaskSpace` (a plain ``dict``)."""

Choice = tuple[int, ...]
"""A setting as indices into a :class:`TaskSpace`: one value index per variable, in variable order."""

STATE_VERSION = 1
"""Version of the curricula's ``state_dict`` layout; a checkpoint of another version is refused."""

EPISODE_SCORES: tuple[str, ...] = ("kl", "td_abs")
"""The per-episode learning-potential scores a curriculum may ask the trainer for (``episode_score``),
each the mean over the episode's transitions, computed with the current networks when it ends:

- ``"kl"``: the KL divergence of the projected n-step target distribution against the predicted
  distribution of the action taken, i.e. the Rainbow update's own per-transition priority;
- ``"td_abs"``: the absolute n-step TD error of the expected Q value of the action taken.
"""


class TaskSpace:
    """Ordered task variables, each with an ordered tuple of distinct, hashable values (the arms)."""

    def __init__(self, variables: Mapping[str, Sequence[Hashable]]):
        if not isinstance(variables, Mapping) or not variables:
            raise ConfigError(
                "task space: no task variables given; give at least one variable with at least one "
                "value, e.g. {'level': [level_a, level_b]}"
            )
        names: list[str] = []
        values: list[tuple[Hashable, ...]] = []
        for name, raw_values in variables.items():
            if not isinstance(name, str) or not name:
                raise ConfigError(f"task space: variable names must be non-empty strings, got {name!r}")
            if isinstance(raw_values, (str, bytes)) or not isinstance(raw_values, Sequence):
                raise ConfigError(
                    f"task space: variable {name!r} needs a sequence of values, "
                    f"got {type(raw_values).__name__}"
                )
            vals = tuple(raw_values)
            if not vals:
                raise ConfigError(f"task space: variable {name!r} has no values; give it at least one")
            try:
                distinct = len(set(vals))
            except TypeError as exc:
                raise ConfigError(f"task space: the values of variable {name!r} must be hashable") from exc
            if distinct != len(vals):
                raise ConfigError(f"task space: variable {name!r} lists a value more than once: {vals!r}")
            names.append(name)
            values.append(vals)
        self._names = tuple(names)
        self._values = tuple(values)
        self._index = tuple({v: i for i, v in enumerate(vals)} for vals in values)

    @property
    def names(self) -> tuple[str, ...]:
        """The task variables, in order."""
        return self._names

    @property
    def sizes(self) -> tuple[int, ...]:
        """How many values each variable has (the number of arms of its bandit)."""
        return tuple(len(v) for v in self._values)

    @property
    def num_tasks(self) -> int:
        """How many distinct tasks the space holds (the product of the sizes)."""
        return math.prod(self.sizes)

    def values(self, name: str) -> tuple[Hashable, ...]:
        """The ordered values of variable ``name``."""
        return self._values[self._position(name)]

    def task(self, choice: Sequence[int]) -> dict[str, Hashable]:
        """The task at ``choice`` (one value index per variable)."""
        choice = self._check_choice(choice)
        return {name: vals[i] for name, vals, i in zip(self._names, self._values, choice, strict=True)}

    def index(self, task: Task) -> Choice:
        """The choice of ``task``: the inverse of :meth:`task`."""
        if set(task) != set(self._names):
            raise ValueError(f"task {dict(task)!r} must set exactly the variables {list(self._names)}")
        try:
            return tuple(lookup[task[name]] for name, lookup in zip(self._names, self._index, strict=True))
        except KeyError as exc:
            raise ValueError(f"task {dict(task)!r} has a value outside the task space: {exc}") from None

    def choice_at(self, flat: int) -> Choice:
        """The choice at position ``flat`` of all tasks in row-major order (the last variable fastest),
        so a curriculum can treat every task as one arm (PLR, TSCL) over ``range(num_tasks)``."""
        flat = int(flat)
        if not 0 <= flat < self.num_tasks:
            raise ValueError(f"task number {flat} is outside 0..{self.num_tasks - 1}")
        return tuple(int(i) for i in np.unravel_index(flat, self.sizes))

    def flat_index(self, choice: Sequence[int]) -> int:
        """The position of ``choice`` among all tasks: the inverse of :meth:`choice_at`."""
        return int(np.ravel_multi_index(self._check_choice(choice), self.sizes))

    def marginals(self, joint: np.ndarray) -> dict[str, np.ndarray]:
        """Each variable's marginal distribution of a distribution over all tasks (flat order, as
        :meth:`choice_at`): what ``Curriculum.probabilities`` reports for a per-task curriculum."""
        joint = np.asarray(joint, dtype=np.float64)
        if joint.shape != (self.num_tasks,):
            raise ValueError(f"expected {self.num_tasks} task probabilities, got shape {joint.shape}")
        table = joint.reshape(self.sizes)
        axes = range(len(self._names))
        return {name: table.sum(axis=tuple(a for a in axes if a != k)) for k, name in enumerate(self._names)}

    def uniform_choice(self, rng: np.random.Generator) -> Choice:
        """A setting drawn uniformly over all tasks (each variable's index independently uniform)."""
        return tuple(int(rng.integers(n)) for n in self.sizes)

    def uniform_task(self, rng: np.random.Generator) -> dict[str, Hashable]:
        """A task drawn uniformly over all tasks."""
        return self.task(self.uniform_choice(rng))

    def uniform_probabilities(self) -> dict[str, np.ndarray]:
        """The uniform distribution over each variable's values (what Joint and EPOpt sample from)."""
        return {name: np.full(n, 1.0 / n) for name, n in zip(self._names, self.sizes, strict=True)}

    def fingerprint(self) -> str:
        """A short digest of the variables and values, to refuse a checkpoint of another task space."""
        text = repr(tuple(zip(self._names, self._values, strict=True)))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def describe(self) -> dict[str, Any]:
        """Primitives that identify this space (names, sizes, fingerprint), as saved in a state dict."""
        return {"names": list(self._names), "sizes": list(self.sizes), "fingerprint": self.fingerprint()}

    def _position(self, name: str) -> int:
        try:
            return self._names.index(name)
        except ValueError:
            raise KeyError(f"no task variable {name!r}; the variables are {list(self._names)}") from None

    def _check_choice(self, choice: Sequence[int]) -> Choice:
        choice = tuple(int(i) for i in choice)
        sizes = self.sizes
        if len(choice) != len(sizes) or any(not 0 <= i < n for i, n in zip(choice, sizes, strict=True)):
            raise ValueError(f"choice {choice} does not fit the task space of sizes {sizes}")
        return choice

    def __repr__(self) -> str:
        return f"TaskSpace({dict(zip(self._names, self._values, strict=True))!r})"


@dataclass(frozen=True)
class Round:
    """What the trainer runs next: training episodes and greedy evaluation episodes, by task."""

    round_id: int
    """Position of this round in the curriculum's sequence, from 0; echoed by :class:`RoundOutcome`."""
    train_tasks: tuple[Task, ...]
    """One task per training episode of this round."""
    pre_eval_tasks: tuple[Task, ...] = ()
    """Greedy evaluation episodes to run before training; their transitions never enter the replay."""
    post_eval_tasks: tuple[Task, ...] = ()
    """Greedy evaluation episodes to run after training; their transitions never enter the replay."""
    kind: str = ""
    """What kind of round this is, for logs and for the curriculum's own ``select``: ``"uniform"``
    (Joint), ``"warmup"`` / ``"adversarial"`` (EPOpt), ``"bandit"`` (RgC), ``"explore"`` / ``"replay"``
    (PLR: an unseen level, or a seen one drawn by score and staleness), ``"warmup"`` / ``"teacher"``
    (TSCL: a level with too few returns for a learning-progress estimate, or the teacher's choice)."""

    def __post_init__(self) -> None:
        if not self.train_tasks:
            raise ValueError(f"round {self.round_id}: a round needs at least one training episode")


@dataclass(frozen=True)
class RoundOutcome:
    """What happened in a round: every episode's return and the agent steps spent."""

    round_id: int
    """The ``round_id`` of the :class:`Round` this outcome reports."""
    train_returns: tuple[float, ...]
    """Return of each training episode, aligned with ``Round.train_tasks`` (kept or not by select)."""
    pre_eval_returns: tuple[float, ...] = ()
    """Return of each pre-training evaluation episode, aligned with ``Round.pre_eval_tasks``."""
    post_eval_returns: tuple[float, ...] = ()
    """Return of each post-training evaluation episode, aligned with ``Round.post_eval_tasks``."""
    train_steps: int = 0
    """Agent steps spent on the training episodes."""
    eval_steps: int = 0
    """Agent steps spent on the evaluation episodes (RgC's extra cost, counted apart)."""
    learning_started: bool = True
    """Whether the learner was already updating when the round began. Before that, training on a
    task changes nothing, so a round's before/after difference measures nothing (RgC pays no one)."""
    train_scores: tuple[float, ...] = ()
    """One learning-potential score per training episode, aligned with ``train_returns``, of the kind
    the curriculum's ``episode_score`` names; empty when the curriculum asks for none."""

    def __post_init__(self) -> None:
        for field in ("train_returns", "pre_eval_returns", "post_eval_returns", "train_scores"):
            values = getattr(self, field)
            if not all(isinstance(r, (int, float, np.number)) and math.isfinite(r) for r in values):
                raise ValueError(f"round {self.round_id}: {field} must be finite numbers, got {values!r}")
        if self.train_scores and len(self.train_scores) != len(self.train_returns):
            raise ValueError(
                f"round {self.round_id}: {len(self.train_scores)} train_scores for "
                f"{len(self.train_returns)} train_returns; give one score per training episode (or none)"
            )
        for field in ("train_steps", "eval_steps"):
            steps = getattr(self, field)
            if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
                raise ValueError(f"round {self.round_id}: {field} must be a non-negative int, got {steps!r}")


def generator_state(rng: np.random.Generator) -> dict[str, Any]:
    """The generator's exact state as primitives (``bit_generator.state``: a dict of str and int)."""
    return rng.bit_generator.state


def generator_from_state(state: Mapping[str, Any]) -> np.random.Generator:
    """A PCG64 generator restored from :func:`generator_state`; refuses other bit generators."""
    if not isinstance(state, Mapping) or state.get("bit_generator") != "PCG64":
        raise CheckpointError(f"curriculum state: expected a PCG64 generator state, got {state!r:.200}")
    rng = np.random.Generator(np.random.PCG64())
    try:
        rng.bit_generator.state = dict(state)
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(f"curriculum state: unreadable generator state ({exc})") from exc
    return rng


class Curriculum(ABC):
    """Base class of the curricula: round numbering, progress checks, step counters, state dicts.

    Subclasses set ``name`` (the registry name), ``sequential`` and ``options_type``, and implement
    :meth:`_make_round`, :meth:`probabilities`, :meth:`_learn` and, where they keep state of their
    own, :meth:`_extra_state` and :meth:`_load_extra_state`.
    """

    name: ClassVar[str]
    """The registry name, also saved in the state to refuse a checkpoint of another curriculum."""
    sequential: ClassVar[bool]
    """True: observe round t before asking for round t + 1. False: rounds may be prefetched."""
    options_type: ClassVar[type]
    """The options dataclass of this curriculum."""

    def __init__(self, task_space: TaskSpace, seed: int, options: Any = None):
        if not isinstance(task_space, TaskSpace):
            raise ConfigError(f"task_space: expected a TaskSpace, got {type(task_space).__name__}")
        options = self.options_type() if options is None else options
        if not isinstance(options, self.options_type):
            raise ConfigError(
                f"{self.name} options: expected {self.options_type.__name__}, got {type(options).__name__}"
            )
        self.task_space = task_space
        self.options = options
        self.seed = check_non_negative_int("seed", seed)
        self._rng = np.random.default_rng(self.seed)
        self._next_round_id = 0
        self._rounds_observed = 0
        self._train_episodes = 0
        self._eval_episodes = 0
        self._train_steps = 0
        self._eval_steps = 0

    def next_round(self, progress: float) -> Round:
        """The next round to run; ``progress`` is the fraction of the training budget used, in [0, 1]."""
        if isinstance(progress, bool) or not isinstance(progress, (int, float, np.floating)):
            raise ValueError(f"progress must be a number in [0, 1], got {progress!r}")
        if not 0.0 <= progress <= 1.0:
            raise ValueError(f"progress must be in [0, 1] (fraction of the training budget), got {progress}")
        round_ = self._make_round(self._next_round_id, float(progress))
        self._next_round_id += 1
        return round_

    @property
    def episode_score(self) -> str | None:
        """The per-episode score the trainer must compute for this curriculum (one of
        :data:`EPISODE_SCORES`) and pass in ``RoundOutcome.train_scores``; None: no score needed."""
        return None

    def filters(self, round: Round) -> bool:
        """Whether :meth:`select` may drop some of this round's training episodes (EPOpt's adversarial
        batches). The trainer stages such a round's episodes until the round's training stage ends;
        every other round's episodes write through to the replay as they are played, so the learner
        sees fresh data at once."""
        return False

    def select(self, round: Round, train_returns: Sequence[float]) -> list[bool]:
        """Which of the round's training episodes enter the replay (all, unless a curriculum filters)."""
        self._check_returns(round, train_returns)
        return [True] * len(round.train_tasks)

    def observe(self, outcome: RoundOutcome) -> None:
        """Take a finished round's outcome: count its episodes and steps, then learn from it."""
        if not isinstance(outcome, RoundOutcome):
            raise TypeError(f"observe needs a RoundOutcome, got {type(outcome).__name__}")
        if not 0 <= outcome.round_id < self._next_round_id:
            raise ValueError(
                f"outcome of round {outcome.round_id}, but only rounds 0 to {self._next_round_id - 1} "
                "were issued"
            )
        score = self.episode_score
        if score is not None and outcome.train_returns and not outcome.train_scores:
            raise ValueError(
                f"round {outcome.round_id}: the {self.name} curriculum learns from a {score!r} score per "
                "training episode, and this outcome has none: the trainer must supply "
                f"RoundOutcome.train_scores (one {score!r} score per training episode, see "
                "Curriculum.episode_score)"
            )
        self._learn(outcome)
        self._rounds_observed += 1
        self._train_episodes += len(outcome.train_returns)
        self._eval_episodes += len(outcome.pre_eval_returns) + len(outcome.post_eval_returns)
        self._train_steps += int(outcome.train_steps)
        self._eval_steps += int(outcome.eval_steps)

    @abstractmethod
    def probabilities(self) -> dict[str, np.ndarray]:
        """The current sampling probabilities of each variable's values (for logs and heat-maps)."""

    @property
    def train_steps(self) -> int:
        """Agent steps spent on training episodes over all observed rounds."""
        return self._train_steps

    @property
    def eval_steps(self) -> int:
        """Agent steps spent on evaluation episodes over all observed rounds (counted apart)."""
        return self._eval_steps

    def metrics(self) -> dict[str, float]:
        """Scalars for the logs: rounds, episodes and steps so far (subclasses add their own)."""
        return {
            "rounds": float(self._rounds_observed),
            "train_episodes": float(self._train_episodes),
            "eval_episodes": float(self._eval_episodes),
            "train_steps": float(self._train_steps),
            "eval_steps": float(self._eval_steps),
        }

    def state_dict(self) -> dict[str, Any]:
        """The whole state as Python primitives (JSON- and ``weights_only``-safe)."""
        return {
            "kind": self.name,
            "version": STATE_VERSION,
            "task_space": self.task_space.describe(),
            "options": asdict(self.options),
            "seed": self.seed,
            "rng": generator_state(self._rng),
            "next_round_id": self._next_round_id,
            "rounds_observed": self._rounds_observed,
            "train_episodes": self._train_episodes,
            "eval_episodes": self._eval_episodes,
            "train_steps": self._train_steps,
            "eval_steps": self._eval_steps,
            "extra": self._extra_state(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`state_dict` exactly; refuses one of another curriculum, space or options."""
        if not isinstance(state, Mapping):
            raise CheckpointError(f"curriculum state must be a dict, got {type(state).__name__}")
        if state.get("kind") != self.name:
            raise CheckpointError(
                f"curriculum state is for {state.get('kind')!r}, not {self.name!r}: resume with the "
                "curriculum the run was started with"
            )
        if state.get("version") != STATE_VERSION:
            raise CheckpointError(
                f"curriculum state version {state.get('version')!r} is not {STATE_VERSION}; it was "
                "written by another version of sonic-rgc"
            )
        if state.get("task_space") != self.task_space.describe():
            raise CheckpointError(
                f"curriculum state is for the task space {state.get('task_space')!r}, not "
                f"{self.task_space.describe()!r}: resume with the same split"
            )
        saved_options = state.get("options")
        if saved_options != asdict(self.options):
            raise CheckpointError(
                f"curriculum state was written with options {saved_options!r}, not {asdict(self.options)!r}: "
                "resume with the same curriculum options"
            )
        try:
            counters = {
                key: int(state[key])
                for key in (
                    "seed",
                    "next_round_id",
                    "rounds_observed",
                    "train_episodes",
                    "eval_episodes",
                    "train_steps",
                    "eval_steps",
                )
            }
            rng = generator_from_state(state["rng"])
            extra = state["extra"]
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"curriculum state is incomplete or malformed ({exc!r})") from exc
        self._load_extra_state(extra)
        self.seed = counters["seed"]
        self._rng = rng
        self._next_round_id = counters["next_round_id"]
        self._rounds_observed = counters["rounds_observed"]
        self._train_episodes = counters["train_episodes"]
        self._eval_episodes = counters["eval_episodes"]
        self._train_steps = counters["train_steps"]
        self._eval_steps = counters["eval_steps"]

    @abstractmethod
    def _make_round(self, round_id: int, progress: float) -> Round:
        """Build round ``round_id`` (progress already checked)."""

    @abstractmethod
    def _learn(self, outcome: RoundOutcome) -> None:
        """Update from an outcome (after base checks, before the counters are advanced)."""

    def _extra_state(self) -> dict[str, Any]:
        """The subclass's own state, as primitives."""
        return {}

    def _load_extra_state(self, extra: Any) -> None:
        """Restore :meth:`_extra_state`; raise CheckpointError if it is malformed."""
        if extra != {}:
            raise CheckpointError(f"{self.name} curriculum state has unexpected extra fields {extra!r:.200}")

    @staticmethod
    def _check_returns(round: Round, train_returns: Sequence[float]) -> None:
        if len(train_returns) != len(round.train_tasks):
            raise ValueError(
                f"round {round.round_id}: {len(train_returns)} training returns for "
                f"{len(round.train_tasks)} training episodes"
            )
        if not all(math.isfinite(float(r)) for r in train_returns):
            raise ValueError(
                f"round {round.round_id}: training returns must be finite, got {train_returns!r}"
            )
