"""Step observations through shared memory arrive exactly as through the pipe, and nothing leaks."""

from __future__ import annotations

from dataclasses import dataclass
from multiprocessing import shared_memory

import gymnasium as gym
import numpy as np
import pytest

from sonic_rgc.bench.transport import NullEnv
from sonic_rgc.envs import EnvFactory, EnvOptions
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.errors import SonicRgcError
from sonic_rgc.levels import Level, load_split
from tests.scripted_envs import ScriptedEnvFactory

LEVELS = load_split("sonic1-split1").train


@dataclass(frozen=True)
class ShapePerGameFactory:
    """Null envs whose observation shape depends on the game (so a game switch resizes the array)."""

    def __call__(self, level: Level, seed: int) -> gym.Env:
        return NullEnv(level, shape=(2, 6, 6) if "Hedgehog2" in level.game else (3, 5, 7))


def _play(factory: object, transport: str, rounds: int) -> list[tuple]:
    """Lockstep play of 2 workers; every step's (worker, obs bytes, reward, flags, info)."""
    trajectory = []
    with EnvWorkers(factory, num_envs=2, seed=0, transport=transport) as workers:
        assignments = {0: LEVELS[0], 1: LEVELS[1]}
        workers.reset(assignments)
        kept = []
        for step in range(rounds):
            results = workers.step({0: step % 7, 1: (3 * step) % 7})
            for index, result in sorted(results.items()):
                kept.append((result.obs, result.obs.copy()))
                trajectory.append((index, result.obs.tobytes(), result.reward, result.terminated,
                                   result.truncated, result.info))  # fmt: skip
            ended = {i: assignments[i] for i, r in results.items() if r.done}
            if ended:
                workers.reset(ended)
        # every observation handed out is the caller's own: later steps did not overwrite it
        assert all(np.array_equal(obs, snapshot) for obs, snapshot in kept)
    return trajectory


@pytest.mark.slow
def test_shared_memory_and_pipe_deliver_the_same_steps() -> None:
    factory = EnvFactory(backend="synthetic", options=EnvOptions(time_limit_steps=25))
    shm, pipe = _play(factory, "shm", 60), _play(factory, "pipe", 60)
    assert shm == pipe
    assert sum(step[4] for step in shm) >= 4  # episodes ended and workers were reset in between
    assert len({step[1] for step in shm}) > 30  # the observations changed from step to step


def test_scripted_stack_through_shared_memory_matches_the_pipe() -> None:
    factory = ScriptedEnvFactory(rewards=(1.0, 2.0, -1.0), terminate_at_frame=37)
    assert _play(factory, "shm", 30) == _play(factory, "pipe", 30)


def test_the_shared_arrays_are_used_restarted_workers_reattach_and_close_unlinks() -> None:
    workers = EnvWorkers(ShapePerGameFactory(), num_envs=2, seed=0)
    try:
        sonic1 = Level("SonicTheHedgehog-Genesis-v0", "GreenHillZone.Act1")
        sonic2 = Level("SonicTheHedgehog2-Genesis-v0", "EmeraldHillZone.Act1")
        workers.reset({0: sonic1, 1: sonic1})
        first = workers.step({0: 0, 1: 0})
        assert first[0].obs.shape == (3, 5, 7) and first[0].obs[-1, 0, 0] == 1
        names = [workers._shared[i].spec[0] for i in range(2)]
        # the worker writes into the array the caller created
        assert np.array_equal(workers._shared[0].read(), first[0].obs)

        workers._procs[0].kill()
        assert workers.step({0: 0, 1: 0})[0].failed
        workers.reset({0: sonic1})
        again = workers.step({0: 0, 1: 0})
        assert again[0].obs[-1, 0, 0] == 1 and again[1].obs[-1, 0, 0] == 3
        assert workers._shared[0].spec[0] == names[0]  # the new process mapped the same array

        workers.reset({1: sonic2})  # another game: a new env with other shapes, a new array
        resized = workers.step({0: 0, 1: 0})
        assert resized[1].obs.shape == (2, 6, 6) and resized[1].obs[-1, 0, 0] == 1
        assert workers._shared[1].spec[0] != names[1]
        with pytest.raises(FileNotFoundError):
            shared_memory.SharedMemory(name=names[1])  # the old one was unlinked at once
        names.append(workers._shared[1].spec[0])
    finally:
        workers.close()
    for name in names:
        with pytest.raises(FileNotFoundError):
            shared_memory.SharedMemory(name=name)


def test_unknown_transport_is_refused() -> None:
    with pytest.raises(SonicRgcError, match="transport"):
        EnvWorkers(ShapePerGameFactory(), num_envs=1, seed=0, transport="carrier-pigeon")
