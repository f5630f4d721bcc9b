"""``scripts/bench.py synthetic``: synthetic frames/s next to the bare stable-retro emulator's.

Both run on the same CPU core (pinned), one after the other: the emulator (the bundled
``Airstriker-Genesis-v0``, one fixed action) in a subprocess, since stable-retro allows one emulator
per process, then ``SyntheticSonicEnv`` in this process with random contest actions held for 4 frames
(resetting when an episode ends), counting frames whose observations are fresh arrays.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time

from sonic_rgc.envs.synthetic import physics
from sonic_rgc.envs.synthetic.contest_actions import ACTION_ARRAYS, ACTION_BITS, FRAME_SKIP
from sonic_rgc.envs.synthetic.env import SyntheticSonicEnv, load_level

_EMULATOR_SCRIPT = """
import json, os, sys, time
os.sched_setaffinity(0, {int(sys.argv[2])})
import numpy as np, stable_retro
env = stable_retro.make("Airstriker-Genesis-v0", render_mode=None)
env.reset(seed=0)
action = np.zeros(env.action_space.shape, np.int8); action[0] = 1
frames = int(sys.argv[1])
start = time.perf_counter()
for _ in range(frames):
    _, _, terminated, truncated, _ = env.step(action)
    if terminated or truncated:
        env.reset()
print(json.dumps({"frames_per_s": frames / (time.perf_counter() - start)}))
"""


def emulator_frames_per_s(frames: int, core: int) -> float:
    """Frames/s of the bare Airstriker emulator in a fresh subprocess pinned to ``core``."""
    out = subprocess.run(
        [sys.executable, "-c", _EMULATOR_SCRIPT, str(frames), str(core)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])["frames_per_s"]


def synthetic_frames_per_s(game: str, state: str, frames: int, render: bool = True) -> float:
    """Frames/s of the synthetic env (``render=False``: the physics alone, as the solver runs it)."""
    rng = random.Random(0)
    if not render:
        layout = load_level(game, state).layout
        st = physics.new_player(layout)
        start = time.perf_counter()
        for i in range(frames):
            if i % FRAME_SKIP == 0:
                bits = ACTION_BITS[rng.randrange(len(ACTION_BITS))]
            physics.step(layout, st, bits)
            if st.dead or st.won:
                st = physics.new_player(layout)
        return frames / (time.perf_counter() - start)
    env = SyntheticSonicEnv(game, state)
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(frames):
        if i % FRAME_SKIP == 0:
            action = ACTION_ARRAYS[rng.randrange(len(ACTION_ARRAYS))]
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return frames / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    """Print emulator and synthetic frames/s on one core and their ratio."""
    parser = argparse.ArgumentParser(description="synthetic platformer frames/s vs the bare emulator")
    parser.add_argument("--emulator-frames", type=int, default=10_000, help="frames of Airstriker")
    parser.add_argument("--synthetic-frames", type=int, default=100_000, help="frames of the synthetic env")
    parser.add_argument("--game", default="SonicTheHedgehog-Genesis")
    parser.add_argument("--state", default="GreenHillZone.Act1")
    parser.add_argument("--core", type=int, default=min(os.sched_getaffinity(0)), help="CPU core for both")
    args = parser.parse_args(argv)
    emulator = emulator_frames_per_s(args.emulator_frames, args.core)
    os.sched_setaffinity(0, {args.core})
    load_level(args.game, args.state)  # generate and pre-render outside the timing
    synthetic = synthetic_frames_per_s(args.game, args.state, args.synthetic_frames)
    physics_only = synthetic_frames_per_s(args.game, args.state, args.synthetic_frames, render=False)
    print(f"core {args.core}")
    print(f"emulator  (Airstriker-Genesis-v0, bare, fixed action):    {emulator:10.0f} frames/s")
    print(f"synthetic ({args.game}/{args.state}, with frames): {synthetic:10.0f} frames/s")
    print(f"synthetic physics only (no frames, solver's path):  {physics_only:10.0f} frames/s")
    print(f"ratio synthetic / emulator: {synthetic / emulator:.1f}x (target >= 4x)")
