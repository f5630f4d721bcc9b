"""``scripts/bench.py envs``: emulator, wrapper stack and subprocess workers on the Airstriker test game.

Reports bare emulator frames/s, the same through the full contest stack (agent steps/s x frames per
step) and its overhead per frame, the stack without blind frames (every frame's screen fetched, as
before they existed) for comparison, and agent steps/s of N subprocess workers. The three in-process
paths share one emulator and run in short alternating blocks (``--repeats`` blocks of ``--frames``
frames each, in rotating order), and each figure is the median over its blocks, so that load from
other processes biases all three alike. Figures are given per wall-clock second and per CPU second
of this process: on a machine shared with other work the CPU-time figures are the fairer measure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable

import cv2
import gymnasium as gym
import numpy as np

from sonic_rgc.envs import EnvOptions, make_env
from sonic_rgc.envs.airstriker import build_test_integration
from sonic_rgc.envs.retro import RetroLevelEnv
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.envs.wrappers import StochasticFrameSkip
from sonic_rgc.levels import Level

PATHS = ("bare", "stack", "every frame")
"""The in-process paths: the raw RetroEnv, the contest stack, the stack without blind frames."""


def _find(env: gym.Env, kind: type) -> object:
    while not isinstance(env, kind):
        env = env.env
    return env


def _block_runners(env: gym.Env, frames: int, skip: int) -> dict[str, Callable[[], None]]:
    """One block of ``frames`` emulated frames per path, all on ``env``'s emulator. Every block starts
    from a reset, so each path resets as often per frame (Airstriker loses a life about every 300
    frames, whatever the actions)."""
    raw = _find(env, RetroLevelEnv).unwrapped
    frame_skip = _find(env, StochasticFrameSkip)
    button = np.zeros(len(raw.buttons), dtype=np.int8)
    button[raw.buttons.index("RIGHT")] = 1

    def bare() -> None:
        raw.reset()
        for _ in range(frames):
            if raw.step(button)[2]:
                raw.reset()

    def stack(blind: bool) -> Callable[[], None]:
        def run() -> None:
            frame_skip.blind_frames = blind
            env.reset()
            for step in range(frames // skip):
                _, _, terminated, truncated, _ = env.step(1 if step % 8 else 3)
                if terminated or truncated:
                    env.reset()

        return run

    return {"bare": bare, "stack": stack(True), "every frame": stack(False)}


def side_by_side(
    level: Level, options: EnvOptions, frames: int, repeats: int
) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) frames/s of each path over ``repeats`` alternating blocks."""
    env = make_env(level, backend="retro", seed=0, options=options)
    try:
        runners = _block_runners(env, frames, options.frames_per_step)
        counted = {"bare": frames, "stack": frames // options.frames_per_step * options.frames_per_step}
        counted["every frame"] = counted["stack"]
        rates: dict[str, list[tuple[float, float]]] = {path: [] for path in PATHS}
        for block in range(repeats):
            for k in range(len(PATHS)):
                path = PATHS[(block + k) % len(PATHS)]
                wall, cpu = time.perf_counter(), time.process_time()
                runners[path]()
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                rates[path].append((counted[path] / wall, counted[path] / max(cpu, 1e-9)))
        return {
            path: (statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs))
            for path, runs in rates.items()
        }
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
    parser.add_argument("--frames", type=int, default=800, help="emulated frames per block")
    parser.add_argument("--repeats", type=int, default=15, help="alternating blocks per path; medians kept")
    parser.add_argument("--worker-rounds", type=int, default=1500, help="step calls per worker benchmark")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts to measure")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)  # as in the env workers, where the stack runs in training
    options = EnvOptions()
    with tempfile.TemporaryDirectory() as folder:
        integration = build_test_integration(folder)
        level = integration.levels[0]
        rates = side_by_side(level, options, args.frames, args.repeats)
        skip = options.frames_per_step
        print(f"cpus: {os.cpu_count()}, load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        print(f"median of {args.repeats} alternating blocks of {args.frames} frames per path")
        for clock, column in (("wall", 0), ("cpu", 1)):
            bare, stack, every = (rates[path][column] for path in PATHS)
            overhead = 100 * (bare / stack - 1)
            print(f"bare emulator ({clock}):      {bare:7.0f} frames/s")
            print(
                f"full wrapper stack ({clock}): {stack:7.0f} frames/s = {stack / skip:.0f} steps/s x {skip}"
            )
            print(f"wrapper overhead ({clock}):   {overhead:7.1f} % per frame (target < 10 %)")
            print(
                f"  without blind frames ({clock}): {every:7.0f} frames/s, "
                f"{100 * (bare / every - 1):.1f} % per frame over the bare emulator"
            )
        factory = integration.env_builder(options)
        worker_rates = {
            n: _workers_steps_per_s(factory, integration.levels, n, args.worker_rounds) for n in args.workers
        }
        for n, rate in worker_rates.items():
            print(f"{n} subprocess worker(s): {rate:8.0f} agent steps/s   ({rate * skip:.0f} frames/s)")
        if 1 in worker_rates:
            for n, rate in worker_rates.items():
                if n > 1:
                    speed_up = rate / worker_rates[1]
                    print(f"speed-up of {n} workers over 1: {speed_up:.2f}x   (target for 2: >= 1.7x)")
