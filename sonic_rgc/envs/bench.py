"""``scripts/bench.py envs``: emulator, wrapper stack and subprocess workers on the Airstriker test game.

Reports bare emulator frames/s, the same through the full contest stack (agent steps/s x frames per
step) and its overhead per frame, the stack without blind frames (every frame's screen fetched, as
before they existed) for comparison, and agent steps/s of N subprocess workers. Each in-process figure
is the best of ``--repeats`` interleaved runs, so that load from other processes biases both alike,
and is given per wall-clock second and per CPU second of this process: on a machine shared with
other work the CPU-time figures are the fair measure of the wrappers' cost.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import cv2
import numpy as np

from sonic_rgc.envs import EnvOptions, make_env
from sonic_rgc.envs.retro import make_retro_env
from sonic_rgc.envs.testing import build_test_integration
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.envs.wrappers import StochasticFrameSkip
from sonic_rgc.levels import Level


class _Clock:
    """Wall-clock and process CPU time elapsed since construction."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def rates(self, count: float) -> tuple[float, float]:
        """``count`` per wall second and per CPU second."""
        return count / (time.perf_counter() - self.wall), count / (time.process_time() - self.cpu)


def _bare_frames_per_s(level: Level, frames: int) -> tuple[float, float]:
    """Frames/s of the raw stable-retro env (contest scenario, one fixed button array)."""
    env = make_retro_env(level).unwrapped
    try:
        action = np.zeros(len(env.buttons), dtype=np.int8)
        action[env.buttons.index("RIGHT")] = 1
        env.reset()
        clock = _Clock()
        for _ in range(frames):
            if env.step(action)[2]:
                env.reset()
        return clock.rates(frames)
    finally:
        env.close()


def _stack_frames_per_s(
    level: Level, steps: int, options: EnvOptions, *, blind_frames: bool = True
) -> tuple[float, float]:
    """Emulated frames/s through ``make_env``'s full stack (agent steps/s x frames per step);
    ``blind_frames=False`` measures the reference path that fetches every frame's screen."""
    env = make_env(level, backend="retro", seed=0, options=options)
    try:
        frame_skip = env
        while not isinstance(frame_skip, StochasticFrameSkip):
            frame_skip = frame_skip.env
        frame_skip.blind_frames = blind_frames
        env.reset()
        clock = _Clock()
        for step in range(steps):
            _, _, terminated, truncated, _ = env.step(1 if step % 8 else 3)
            if terminated or truncated:
                env.reset()
        return clock.rates(steps * options.frames_per_step)
    finally:
        env.close()


def _workers_steps_per_s(factory, levels: tuple[Level, ...], num_envs: int, rounds: int) -> float:
    """Agent steps/s summed over ``num_envs`` workers, each stepped every round."""
    with EnvWorkers(factory, num_envs=num_envs, seed=0) as workers:
        workers.reset({i: levels[i % len(levels)] for i in range(num_envs)})
        start = time.perf_counter()
        for step in range(rounds):
            results = workers.step({i: 1 if step % 8 else 3 for i in range(num_envs)})
            ended = {i: levels[i % len(levels)] for i, r in results.items() if r.done}
            if ended:
                workers.reset(ended)
        return num_envs * rounds / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    """Run the environment benchmark and print its figures."""
    parser = argparse.ArgumentParser(prog="bench.py envs", description=__doc__)
    parser.add_argument("--frames", type=int, default=6000, help="emulated frames per in-process run")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs; the best is reported")
    parser.add_argument("--worker-rounds", type=int, default=1500, help="step calls per worker benchmark")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts to measure")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)  # as in the env workers, where the stack runs in training
    options = EnvOptions()
    with tempfile.TemporaryDirectory() as folder:
        integration = build_test_integration(folder)
        level = integration.levels[0]
        bare, stack, every_frame = [], [], []
        steps = args.frames // options.frames_per_step
        for _ in range(args.repeats):
            bare.append(_bare_frames_per_s(level, args.frames))
            stack.append(_stack_frames_per_s(level, steps, options))
            every_frame.append(_stack_frames_per_s(level, steps, options, blind_frames=False))
        skip = options.frames_per_step
        print(f"cpus: {os.cpu_count()}, load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        for clock, column in (("wall", 0), ("cpu", 1)):
            best_bare, best_stack = max(r[column] for r in bare), max(r[column] for r in stack)
            best_every = max(r[column] for r in every_frame)
            overhead = 100 * (best_bare / best_stack - 1)
            print(f"bare emulator ({clock}):      {best_bare:7.0f} frames/s")
            rate = best_stack / skip
            print(f"full wrapper stack ({clock}): {best_stack:7.0f} frames/s = {rate:.0f} steps/s x {skip}")
            print(f"wrapper overhead ({clock}):   {overhead:7.1f} % per frame (target < 10 %)")
            print(
                f"  without blind frames ({clock}): {best_every:7.0f} frames/s, "
                f"{100 * (best_bare / best_every - 1):.1f} % per frame over the bare emulator"
            )
        factory = integration.env_factory(options)
        rates = {
            n: _workers_steps_per_s(factory, integration.levels, n, args.worker_rounds) for n in args.workers
        }
        for n, rate in rates.items():
            print(f"{n} subprocess worker(s): {rate:8.0f} agent steps/s   ({rate * skip:.0f} frames/s)")
        if 1 in rates:
            for n, rate in rates.items():
                if n > 1:
                    print(f"speed-up of {n} workers over 1: {rate / rates[1]:.2f}x   (target for 2: >= 1.7x)")
