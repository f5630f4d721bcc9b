"""Prioritized n-step replay that stores every frame once and rebuilds frame stacks at sample time.

Layout. The buffer is a ring of ``capacity`` frame slots, written in order. Each slot holds one
84x84 frame: the first frame of an episode (its first observation is that frame repeated, as
FrameStack builds it at reset; a first observation with distinct frames takes one slot per frame) or
the newest frame of a transition's next observation. A slot links to the previous and next frame of
its episode, so stacks are rebuilt by following ``prev`` links (the first frame links to itself,
hence repeats) and n-step windows by following ``next`` links: episodes of parallel environments may
interleave in the ring without any frame of one leaking into another's stacks or returns. The
transition taken from the observation whose newest frame is slot ``o`` is stored at ``o``.

Life of a transition. It becomes sampleable (enters the sum tree at the current maximum priority)
once its n-step window is complete: n later transitions written, or its episode ended, so no
transition at the end of an episode is lost. It leaves the tree when its slot, or any frame of its
observation stack, is overwritten (tracked with per-slot write counters, ``epoch``).

Episodes. ``start_episode`` returns a handle; ``add`` writes each transition as it happens, and
``discard`` closes an episode that will not end (its transitions whose n-step windows are still
incomplete are dropped). The replay has no notion of keeping an episode aside: a caller that decides
after an episode whether to learn from it buffers the episode itself and writes it afterwards.

Rewards are stored multiplied by ``reward_scale``, the units the C51 support is given in.

Capacity counts frame slots: transitions plus one final frame per episode (plus one per extra
distinct first frame), so ``capacity`` slots hold slightly fewer than ``capacity`` transitions.
"""

from __future__ import annotations

import collections
import itertools
from dataclasses import dataclass, field

import numpy as np
import torch

from rainbow.config import RainbowConfig
from rainbow.errors import RainbowError
from rainbow.sumtree import SumTree


@dataclass
class ReplayBatch:
    """One sampled batch (numpy arrays, batch size B)."""

    obs: np.ndarray
    """[B, stack, H, W] uint8 observation stacks."""
    actions: np.ndarray
    """[B] int64 actions taken."""
    returns: np.ndarray
    """[B] float32 discounted n-step returns (truncated at the episode's end)."""
    discounts: np.ndarray
    """[B] float32 bootstrap discounts: gamma ** m after m steps, 0 at a terminal."""
    next_obs: np.ndarray
    """[B, stack, H, W] uint8 observation stacks m steps later (the bootstrap state)."""
    weights: np.ndarray
    """[B] float32 importance-sampling weights, normalised by the batch maximum (1 when uniform)."""
    indices: np.ndarray
    """[B] int64 slot indices, for update_priorities."""


@dataclass
class _Episode:
    """An open episode: its write position and the transitions whose n-step windows are open."""

    obs_slot: int = -1
    recent_epochs: collections.deque[int] = field(default_factory=collections.deque)
    pending: collections.deque[tuple[int, int]] = field(default_factory=collections.deque)


_PER_SLOT_DTYPES = {
    "actions": np.int32,
    "rewards": np.float32,
    "terminated": np.bool_,
    "truncated": np.bool_,
    "prev": np.int32,
    "next": np.int32,
    "epoch": np.int64,
    "oldest_epoch": np.int64,
    "sampleable": np.bool_,
}


class ReplayBuffer:
    """Proportional prioritized (or uniform) n-step replay over single stored frames."""

    @staticmethod
    def min_capacity(stack: int, n_step: int) -> int:
        """The fewest slots a replay of ``stack`` frames and ``n_step`` returns can hold: room for two
        windows of a stack's history and an n-step lookahead."""
        return 2 * (stack + n_step)

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, int, int] = (4, 84, 84),
        *,
        n_step: int = 3,
        gamma: float = 0.99,
        prioritized: bool = True,
        alpha: float = 0.5,
        beta: float = 0.4,
        beta_final: float | None = None,
        beta_anneal_steps: int = 0,
        priority_epsilon: float = 0.1,
        bootstrap_on_truncation: bool = True,
        reward_scale: float = 1.0,
        seed: int = 0,
    ) -> None:
        obs_shape = tuple(int(d) for d in obs_shape)
        if len(obs_shape) != 3 or min(obs_shape) <= 0:
            raise RainbowError(f"obs_shape must be (stack, height, width), got {obs_shape}")
        if n_step <= 0:
            raise RainbowError(f"n_step must be positive, got {n_step}")
        minimum = self.min_capacity(obs_shape[0], n_step)
        if capacity < minimum:
            raise RainbowError(
                f"replay capacity must be at least {minimum} slots for stack {obs_shape[0]} and "
                f"n_step {n_step}, got {capacity}"
            )
        self.capacity = int(capacity)
        self.obs_shape = obs_shape
        self.stack = obs_shape[0]
        self.n_step = n_step
        self.gamma = gamma
        self.prioritized = prioritized
        self.alpha = alpha
        self.beta = beta
        self.beta_final = beta if beta_final is None else beta_final
        self.beta_anneal_steps = beta_anneal_steps
        self.priority_epsilon = priority_epsilon
        self.bootstrap_on_truncation = bootstrap_on_truncation
        self.reward_scale = float(reward_scale)
        self.rng = np.random.default_rng(seed)
        self.frames = np.zeros((self.capacity, *obs_shape[1:]), dtype=np.uint8)
        self.slots = {name: np.zeros(self.capacity, dtype=dt) for name, dt in _PER_SLOT_DTYPES.items()}
        self.slots["epoch"][:] = -1
        self.tree = SumTree(self.capacity)
        self.writes = 0
        self.max_priority = 1.0
        self.num_sampleable = 0
        self._episodes: dict[int, _Episode] = {}
        self._handles = itertools.count()

    @classmethod
    def from_config(
        cls,
        config: RainbowConfig,
        obs_shape: tuple[int, int, int] = (4, 84, 84),
        seed: int = 0,
        *,
        capacity: int | None = None,
        prioritized: bool | None = None,
    ) -> ReplayBuffer:
        """The replay a RainbowConfig describes (its n-step returns, bootstraps and reward scale), at
        the config's capacity and prioritisation unless ``capacity`` or ``prioritized`` say otherwise."""
        return cls(
            config.replay_capacity if capacity is None else capacity,
            obs_shape,
            n_step=config.n_step,
            gamma=config.gamma,
            prioritized=config.prioritized if prioritized is None else prioritized,
            alpha=config.priority_alpha,
            beta=config.priority_beta,
            beta_final=config.priority_beta_final,
            beta_anneal_steps=config.priority_beta_anneal_steps,
            priority_epsilon=config.priority_epsilon,
            bootstrap_on_truncation=config.bootstrap_on_truncation,
            reward_scale=config.reward_scale,
            seed=seed,
        )

    # --- memory --------------------------------------------------------------------------------
    @staticmethod
    def planned_nbytes(capacity: int, obs_shape: tuple[int, int, int] = (4, 84, 84)) -> int:
        """Bytes the buffer's arrays take at this capacity (frames, per-slot fields, sum tree), computed
        without allocating any of them, so a capacity too large for the machine can be refused."""
        frame_bytes = capacity * int(np.prod(obs_shape[1:]))
        slot_bytes = capacity * sum(np.dtype(dt).itemsize for dt in _PER_SLOT_DTYPES.values())
        depth = max(1, int(np.ceil(np.log2(capacity))))  # the sum tree's, as SumTree computes it
        tree_bytes = 2 * (1 << depth) * np.dtype(np.float64).itemsize
        return frame_bytes + slot_bytes + tree_bytes

    @property
    def nbytes(self) -> int:
        """Bytes held by the buffer's arrays."""
        return self.frames.nbytes + sum(a.nbytes for a in self.slots.values()) + self.tree.nodes.nbytes

    def __len__(self) -> int:
        """Number of sampleable transitions."""
        return self.num_sampleable

    # --- episodes ------------------------------------------------------------------------------
    def _check_obs(self, obs: np.ndarray, what: str) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.shape != self.obs_shape or obs.dtype != np.uint8:
            raise RainbowError(
                f"{what} must be uint8 of shape {self.obs_shape}, got {obs.dtype} of shape {obs.shape}"
            )
        return obs

    def _episode(self, handle: int) -> _Episode:
        try:
            return self._episodes[handle]
        except KeyError:
            raise RainbowError(f"no open replay episode with handle {handle}") from None

    def start_episode(self, first_obs: np.ndarray) -> int:
        """Open an episode at its first observation (written at once); returns the handle for add."""
        first_obs = self._check_obs(first_obs, "first observation")
        handle = next(self._handles)
        episode = _Episode(recent_epochs=collections.deque(maxlen=self.stack))
        self._write_first(episode, first_obs)
        self._episodes[handle] = episode
        return handle

    def add(
        self,
        handle: int,
        action: int,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """Write one transition of an open episode (only next_obs's newest frame is stored); the
        episode closes itself when it ends."""
        frame = self._check_obs(next_obs, "next observation")[-1]
        self.add_frame(handle, action, reward, frame, terminated, truncated)

    def add_frame(
        self,
        handle: int,
        action: int,
        reward: float,
        next_frame: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """As :meth:`add`, given only the newest frame [H, W] of the next observation."""
        episode = self._episode(handle)
        next_frame = np.asarray(next_frame)
        if next_frame.shape != self.obs_shape[1:] or next_frame.dtype != np.uint8:
            raise RainbowError(
                f"next frame must be uint8 of shape {self.obs_shape[1:]}, "
                f"got {next_frame.dtype} of shape {next_frame.shape}"
            )
        scaled = float(reward) * self.reward_scale
        self._write_step(episode, int(action), scaled, next_frame, bool(terminated), bool(truncated))
        if terminated or truncated:
            del self._episodes[handle]

    def discard(self, handle: int) -> None:
        """Close an episode that will not end here: what it wrote stays; its transitions whose n-step
        windows are still incomplete are dropped."""
        self._episode(handle)
        del self._episodes[handle]

    @property
    def open_episodes(self) -> int:
        """Number of open episodes."""
        return len(self._episodes)

    # --- writing -------------------------------------------------------------------------------
    def _write_frame(self, episode: _Episode, frame: np.ndarray, prev: int | None) -> int:
        s = self.slots
        slot = self.writes % self.capacity
        if s["epoch"][slot] >= 0:
            self._evict(slot)
        self.frames[slot] = frame
        s["prev"][slot] = slot if prev is None else prev
        s["next"][slot] = -1
        s["epoch"][slot] = self.writes
        s["sampleable"][slot] = False
        episode.recent_epochs.append(self.writes)
        s["oldest_epoch"][slot] = episode.recent_epochs[0]
        if prev is not None:
            s["next"][prev] = slot
        self.writes += 1
        return slot

    def _evict(self, slot: int) -> None:
        """Slot is about to be overwritten: drop its transition and those whose stacks include it."""
        s = self.slots
        doomed = [slot]
        follower = int(s["next"][slot])
        for _ in range(self.stack - 1):
            if follower < 0:
                break
            doomed.append(follower)
            follower = int(s["next"][follower])
        doomed_arr = np.asarray(doomed, dtype=np.int64)
        doomed_arr = doomed_arr[s["sampleable"][doomed_arr]]
        if doomed_arr.size:
            s["sampleable"][doomed_arr] = False
            self.num_sampleable -= int(doomed_arr.size)
            self.tree.update(doomed_arr, np.zeros(doomed_arr.size))

    def _write_first(self, episode: _Episode, first_obs: np.ndarray) -> None:
        if np.all(first_obs == first_obs[-1]):
            episode.obs_slot = self._write_frame(episode, first_obs[-1], None)
            return
        prev = None
        for frame in first_obs:
            prev = self._write_frame(episode, frame, prev)
        episode.obs_slot = prev

    def _write_step(
        self,
        episode: _Episode,
        action: int,
        reward: float,
        frame: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        s = self.slots
        obs_slot = episode.obs_slot
        s["actions"][obs_slot] = action
        s["rewards"][obs_slot] = reward
        s["terminated"][obs_slot] = terminated
        s["truncated"][obs_slot] = truncated
        episode.pending.append((obs_slot, int(s["epoch"][obs_slot])))
        episode.obs_slot = self._write_frame(episode, frame, obs_slot)
        if terminated or truncated:
            ready = list(episode.pending)
            episode.pending.clear()
        elif len(episode.pending) == self.n_step:
            ready = [episode.pending.popleft()]
        else:
            return
        self._make_sampleable(ready)

    def _make_sampleable(self, ready: list[tuple[int, int]]) -> None:
        s = self.slots
        alive_after = self.writes - self.capacity
        slots = [
            slot
            for slot, epoch in ready
            if s["epoch"][slot] == epoch and s["oldest_epoch"][slot] >= alive_after
        ]
        if not slots:
            return
        idx = np.asarray(slots, dtype=np.int64)
        s["sampleable"][idx] = True
        self.num_sampleable += idx.size
        self.tree.update(idx, np.full(idx.size, self.max_priority if self.prioritized else 1.0))

    # --- sampling ------------------------------------------------------------------------------
    def beta_at(self, step: int) -> float:
        """Importance exponent beta after ``step`` agent steps (linear annealing, then constant)."""
        if self.beta_anneal_steps <= 0:
            return self.beta
        fraction = min(1.0, max(0, step) / self.beta_anneal_steps)
        return self.beta + fraction * (self.beta_final - self.beta)

    def _stacks(self, newest: np.ndarray) -> np.ndarray:
        idx = np.empty((newest.size, self.stack), dtype=np.int64)
        idx[:, -1] = newest
        prev = self.slots["prev"]
        for j in range(self.stack - 2, -1, -1):
            idx[:, j] = prev[idx[:, j + 1]]
        return self.frames[idx]

    def sample(self, batch_size: int, step: int = 0) -> ReplayBatch:
        """A batch drawn proportionally to priority (stratified over the total), or uniformly."""
        if batch_size <= 0:
            raise RainbowError(f"batch_size must be positive, got {batch_size}")
        if self.num_sampleable == 0:
            raise RainbowError("the replay holds no sampleable transition yet; add episodes first")
        total = self.tree.total
        masses = (np.arange(batch_size) + self.rng.random(batch_size)) * (total / batch_size)
        indices = self.tree.find(np.minimum(masses, total))
        if self.prioritized:
            probs = self.tree.get(indices) / total
            weights = (self.num_sampleable * probs) ** (-self.beta_at(step))
            weights = (weights / weights.max()).astype(np.float32)
        else:
            weights = np.ones(batch_size, dtype=np.float32)
        return self._batch(indices, weights)

    def sampleable_indices(self) -> np.ndarray:
        """[N] int64 slots of every sampleable transition, in slot order."""
        return np.flatnonzero(self.slots["sampleable"]).astype(np.int64)

    def transitions(self, indices: np.ndarray) -> ReplayBatch:
        """The given sampleable transitions as a batch with unit weights: for reading them in a chosen
        order (e.g. to score an episode), not for learning."""
        indices = np.asarray(indices, dtype=np.int64)
        if indices.size and not self.slots["sampleable"][indices].all():
            raise RainbowError("transitions: some indices are not sampleable transitions")
        return self._batch(indices, np.ones(indices.size, dtype=np.float32))

    def _batch(self, indices: np.ndarray, weights: np.ndarray) -> ReplayBatch:
        returns, discounts, bootstrap = self._n_step(indices)
        return ReplayBatch(
            obs=self._stacks(indices),
            actions=self.slots["actions"][indices].astype(np.int64),
            returns=returns,
            discounts=discounts,
            next_obs=self._stacks(bootstrap),
            weights=weights,
            indices=indices,
        )

    def _n_step(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.slots
        returns = np.zeros(indices.size, dtype=np.float64)
        steps = np.zeros(indices.size, dtype=np.int64)
        terminal = np.zeros(indices.size, dtype=bool)
        running = np.ones(indices.size, dtype=bool)
        cur = indices.copy()
        bootstrap = indices.copy()
        for k in range(self.n_step):
            returns += np.where(running, self.gamma**k * s["rewards"][cur], 0.0)
            ends = (
                s["terminated"][cur]
                if self.bootstrap_on_truncation
                else s["terminated"][cur] | s["truncated"][cur]
            )
            stops = s["terminated"][cur] | s["truncated"][cur]
            terminal |= running & ends
            bootstrap = np.where(running, s["next"][cur], bootstrap)
            steps += running
            running &= ~stops
            cur = np.where(running, s["next"][cur], cur)
        discounts = np.where(terminal, 0.0, self.gamma**steps)
        return returns.astype(np.float32), discounts.astype(np.float32), bootstrap.astype(np.int64)

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set priorities from per-transition losses: (loss + epsilon) ** alpha (no-op when uniform)."""
        if not self.prioritized:
            return
        indices = np.asarray(indices, dtype=np.int64)
        losses = np.asarray(priorities, dtype=np.float64)
        if indices.shape != losses.shape:
            raise RainbowError(f"got {indices.shape} indices but {losses.shape} priorities")
        keep = self.slots["sampleable"][indices]
        values = (np.abs(losses[keep]) + self.priority_epsilon) ** self.alpha
        if values.size:
            self.tree.update(indices[keep], values)
            self.max_priority = max(self.max_priority, float(values.max()))

    # --- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The stored transitions as torch tensors and Python scalars (``torch.load(weights_only=True)``
        reads it). Open episodes are not included: finish or discard them first."""
        used = min(self.writes, self.capacity)
        return {
            "capacity": self.capacity,
            "obs_shape": list(self.obs_shape),
            "writes": self.writes,
            "max_priority": self.max_priority,
            "num_sampleable": self.num_sampleable,
            "rng": self.rng.bit_generator.state,
            "frames": torch.from_numpy(self.frames[:used].copy()),
            "slots": {name: torch.from_numpy(a[:used].copy()) for name, a in self.slots.items()},
            "priorities": torch.from_numpy(self.tree.get(np.arange(used)).copy()),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore from state_dict(); the capacity and observation shape must match."""
        if state["capacity"] != self.capacity or tuple(state["obs_shape"]) != self.obs_shape:
            raise RainbowError(
                f"replay checkpoint has capacity {state['capacity']} and obs_shape "
                f"{tuple(state['obs_shape'])}, "
                f"this replay {self.capacity} and {self.obs_shape}; build the replay with the same config"
            )
        used = state["frames"].shape[0]
        self.frames[:used] = state["frames"].numpy()
        for name, array in self.slots.items():
            array[:used] = state["slots"][name].numpy()
            array[used:] = -1 if name == "epoch" else 0
        self.tree = SumTree(self.capacity)
        self.tree.update(np.arange(used), state["priorities"].numpy())
        self.writes = state["writes"]
        self.max_priority = state["max_priority"]
        self.num_sampleable = state["num_sampleable"]
        self.rng.bit_generator.state = state["rng"]
        self._episodes.clear()
