"""``scripts/bench.py transport``: moving observations from the env workers to the learner.

Two measurements, each with the pipe transport (observations pickled through the worker's pipe)
and the shared-memory one (written into an array shared with the caller) timed in alternation, so
that load from other processes biases both alike:

* **transport alone**: workers whose env does no work (a constant-time null env with the contest
  stack's observation shape and ``info``), so a lockstep round is all transport and process
  switching; reported as wall microseconds per agent step and as this process's CPU microseconds
  per agent step (the caller is the learner: its share is what training pays).
* **synthetic backend**: agent steps/s of N workers running the full contest stack on the synthetic
  platformer, stepped in lockstep as the trainer does.

With more workers than cores the workers are oversubscribed: the figures then measure time slicing
as much as transport, and the output says so.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from sonic_rgc.envs import EnvFactory, EnvOptions
from sonic_rgc.envs.vector import TRANSPORTS, EnvWorkers
from sonic_rgc.levels import Level, load_split


class NullEnv(gym.Env):
    """An env that does no work: the contest stack's observation shape and ``info``, nothing else.

    Each step's observation is freshly filled (as the frame stack's copy is), so the transport has a
    new array to move every step.
    """

    def __init__(self, level: Level, shape: tuple[int, ...] = (4, 84, 84)) -> None:
        self.level = level
        self.observation_space = gym.spaces.Box(0, 255, shape, dtype=np.uint8)
        self.action_space = gym.spaces.Discrete(7)
        self._obs = np.zeros(shape, np.uint8)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._t = 0
        return self._obs.copy(), {"level": self.level}

    def step(self, action: Any):
        self._t += 1
        self._obs[-1, 0, 0] = self._t % 256
        info = {"x": self._t, "y": 0, "screen_x": self._t, "screen_x_end": 9000, "lives": 3, "rings": 0,
                "score": 0, "zone": 0, "act": 0, "level_end_bonus": 0, "level": self.level,
                "contest_return": float(self._t)}  # fmt: skip
        return self._obs.copy(), 1.0, False, False, info


@dataclass(frozen=True)
class NullEnvFactory:
    """Picklable ``(level, seed) -> NullEnv`` for :class:`EnvWorkers`."""

    def __call__(self, level: Level, seed: int) -> gym.Env:
        return NullEnv(level)


@dataclass(frozen=True)
class Rate:
    """One timed run: agent steps per wall second and caller CPU seconds per agent step."""

    steps_per_s: float
    caller_cpu_s_per_step: float


def lockstep_rate(
    factory: Any, levels: tuple[Level, ...], num_envs: int, rounds: int, transport: str
) -> Rate:
    """Step ``num_envs`` workers in lockstep for ``rounds`` rounds (after a short warm-up)."""
    with EnvWorkers(factory, num_envs=num_envs, seed=0, transport=transport) as workers:
        assignments = {i: levels[i % len(levels)] for i in range(num_envs)}
        workers.reset(assignments)

        def play(count: int) -> None:
            for step in range(count):
                results = workers.step({i: 1 if step % 8 else 3 for i in range(num_envs)})
                ended = {i: assignments[i] for i, result in results.items() if result.done}
                if ended:
                    workers.reset(ended)

        play(max(5, rounds // 10))
        wall, cpu = time.perf_counter(), time.process_time()
        play(rounds)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    steps = num_envs * rounds
    return Rate(steps / wall, cpu / steps)


def compare(
    factory: Any, levels: tuple[Level, ...], num_envs: int, rounds: int, repeats: int
) -> dict[str, Rate]:
    """Best of ``repeats`` alternating runs per transport (best steps/s, least caller CPU)."""
    runs: dict[str, list[Rate]] = {t: [] for t in TRANSPORTS}
    for _ in range(repeats):
        for transport in TRANSPORTS:
            runs[transport].append(lockstep_rate(factory, levels, num_envs, rounds, transport))
    return {
        t: Rate(max(r.steps_per_s for r in rates), min(r.caller_cpu_s_per_step for r in rates))
        for t, rates in runs.items()
    }


def main(argv: list[str] | None = None) -> None:
    """Run the transport benchmark and print its figures."""
    parser = argparse.ArgumentParser(prog="bench.py transport", description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4, 8], help="worker counts")
    parser.add_argument("--null-workers", type=int, nargs="+", default=[1, 8, 16],
                        help="worker counts of the transport-alone measurement")  # fmt: skip
    parser.add_argument("--rounds", type=int, default=400, help="lockstep rounds per synthetic run")
    parser.add_argument("--null-rounds", type=int, default=1000, help="lockstep rounds per null-env run")
    parser.add_argument("--repeats", type=int, default=2, help="alternating runs per transport; best kept")
    args = parser.parse_args(argv)
    cores = os.cpu_count() or 1
    print(f"cpus: {cores}, load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    levels = load_split("sonic1-split1").train

    def oversubscribed(n: int) -> str:
        return f"  (oversubscribed: {n} workers on {cores} cores)" if n > cores else ""

    print("transport alone (null env, 4x84x84 uint8 observations):")
    for n in args.null_workers:
        rates = compare(NullEnvFactory(), levels, n, args.null_rounds, args.repeats)
        pipe, shm = rates["pipe"], rates["shm"]
        print(
            f"  {n:2d} workers: pipe {1e6 / pipe.steps_per_s:6.1f} us/step wall, "
            f"{1e6 * pipe.caller_cpu_s_per_step:5.1f} us/step caller CPU | "
            f"shm {1e6 / shm.steps_per_s:6.1f} us/step wall, {1e6 * shm.caller_cpu_s_per_step:5.1f} us/step "
            f"caller CPU | shm saves {1e6 * (1 / pipe.steps_per_s - 1 / shm.steps_per_s):5.1f} us/step wall"
            f"{oversubscribed(n)}"
        )
    print("synthetic backend, full contest stack (agent steps/s, all workers together):")
    factory = EnvFactory(backend="synthetic", options=EnvOptions())
    for n in args.workers:
        rates = compare(factory, levels, n, args.rounds, args.repeats)
        pipe, shm = rates["pipe"], rates["shm"]
        print(
            f"  {n:2d} workers: pipe {pipe.steps_per_s:7.0f} steps/s | shm {shm.steps_per_s:7.0f} steps/s | "
            f"shm/pipe {shm.steps_per_s / pipe.steps_per_s:.2f}x | caller CPU per step: pipe "
            f"{1e6 * pipe.caller_cpu_s_per_step:.0f} us, shm {1e6 * shm.caller_cpu_s_per_step:.0f} us"
            f"{oversubscribed(n)}"
        )
