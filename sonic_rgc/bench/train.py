"""``scripts/bench.py train``: end-to-end training throughput against the learner-bound rate.

For each preset (``cpu`` and ``contest`` by default), in one run: Joint training on the synthetic
backend with the real workers, agent and replay, timed over the steps after learning has started;
then, on the replay that run filled, the learner alone (``agent.learn_from(replay)`` back to back). The
learner-bound rate is the agent steps per second the updates alone allow at the preset's replay ratio
(``update_period_steps / seconds per update``); the target is an end-to-end rate of at least 85% of
it (acting, emulation, replay inserts and logging overlapped or cheap). Beside them, the env-bound
rate: the same workers stepped in lockstep with no agent at all. The lower of the learner-bound and
env-bound rates is where the run is bound. ``--device cuda`` puts the networks on the GPU (the
replay stays on the host); ``--num-envs 8 16`` measures each worker count in turn.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import time

import torch

from rainbow.agent import RainbowAgent, replay_for, resolve_device
from rainbow.config import get_preset
from sonic_rgc.bench.transport import lockstep_rate
from sonic_rgc.curricula.registry import make_curriculum
from sonic_rgc.envs import NUM_ACTIONS, EnvFactory, EnvOptions
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.levels import load_split
from sonic_rgc.train.config import learner_threads
from sonic_rgc.train.learner import RainbowLearner
from sonic_rgc.train.loop import Counters, LoopHooks, TrainingLoop, evaluation_seed
from sonic_rgc.train.trainer import level_task_space


@dataclasses.dataclass
class Throughput:
    """One preset's figures at one worker count (agent steps/s unless named otherwise)."""

    preset: str
    num_envs: int
    end_to_end_steps_per_s: float
    learner_updates_per_s: float
    learner_bound_steps_per_s: float
    env_bound_steps_per_s: float

    @property
    def ratio(self) -> float:
        """End to end over the learner-bound rate (the target is 0.85 or more)."""
        return self.end_to_end_steps_per_s / self.learner_bound_steps_per_s

    @property
    def bound(self) -> str:
        """Which side limits the run: the learner or the env workers."""
        return "learner" if self.learner_bound_steps_per_s <= self.env_bound_steps_per_s else "env workers"


def measure(
    preset: str,
    *,
    warmup_steps: int,
    timed_steps: int,
    num_envs: int,
    learner_updates: int,
    device: str = "auto",
    overrides: dict[str, object] | None = None,
) -> Throughput:
    """Time ``timed_steps`` of training after ``warmup_steps``, then the learner alone, then the
    workers alone; ``overrides`` are RainbowConfig fields (e.g. ``amp_bf16``)."""
    config = get_preset(preset).replace(learning_starts_transitions=warmup_steps, replay_capacity=50_000)
    config = config.replace(**(overrides or {}))
    split = load_split("sonic1-split1")
    agent = RainbowAgent(config, NUM_ACTIONS, device=device, seed=0)
    replay = replay_for(agent)
    curriculum = make_curriculum("joint", level_task_space(split), seed=0)
    marks: dict[str, float] = {}
    counters = Counters()

    def on_iteration(train_steps: int, metrics: list[dict[str, float]]) -> None:
        if "start" not in marks and counters.train_steps >= warmup_steps:
            marks["start"], marks["start_steps"] = time.perf_counter(), counters.train_steps

    hooks = LoopHooks(on_episode=lambda e: None, on_iteration=on_iteration,
                      checkpoint_due=lambda: False, save_checkpoint=lambda: None)  # fmt: skip
    factory = EnvFactory(backend="synthetic", options=EnvOptions())
    with EnvWorkers(factory, num_envs, seed=0) as workers:
        loop = TrainingLoop(
            learner=RainbowLearner(agent, replay),
            curriculum=curriculum,
            workers=workers,
            counters=counters,
            total_steps=warmup_steps + timed_steps,
            charge_eval_steps=False,
            level_of=lambda task: task["level"],
            evaluation_seed=functools.partial(evaluation_seed, 0),
            hooks=hooks,
        )
        loop.run_to_budget()
        elapsed = time.perf_counter() - marks["start"]
    end_to_end = (counters.train_steps - marks["start_steps"]) / elapsed
    agent.learn_from(replay)
    start = time.perf_counter()
    for _ in range(learner_updates):
        agent.learn_from(replay)
    per_update = (time.perf_counter() - start) / learner_updates
    env_rounds = max(50, timed_steps // num_envs)
    env_bound = lockstep_rate(factory, split.train, num_envs, env_rounds, "shm").steps_per_s
    return Throughput(
        preset, num_envs, end_to_end, 1 / per_update, config.update_period_steps / per_update, env_bound
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="bench.py train", description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "contest"])
    parser.add_argument("--warmup-steps", type=int, default=1_000)
    parser.add_argument("--timed-steps", type=int, default=2_000)
    parser.add_argument("--learner-updates", type=int, default=50)
    parser.add_argument("--num-envs", type=int, nargs="+", default=[2], help="worker counts, each in turn")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = half the cores)")
    parser.add_argument("--device", default="auto", help="cpu, cuda or auto (CUDA when present)")
    parser.add_argument("--amp-bf16", action=argparse.BooleanOptionalAction, default=None,
                        help="bf16 autocast on or off (RainbowConfig.amp_bf16; default: the preset's)")
    parser.add_argument("--channels-last", action=argparse.BooleanOptionalAction, default=None,
                        help="channels-last convolutions on or off (RainbowConfig.channels_last; "
                        "default: the preset's)")  # fmt: skip
    args = parser.parse_args(argv)
    torch.set_num_threads(learner_threads(args.threads))
    device = resolve_device(args.device)
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    flags = {"amp_bf16": args.amp_bf16, "channels_last": args.channels_last}
    overrides = {name: on for name, on in flags.items() if on is not None}
    switches = ", ".join(f"{name}={on}" for name, on in overrides.items()) or "the presets' defaults"
    print(f"torch {torch.__version__} on {where} ({switches}), {torch.get_num_threads()} threads")
    for preset in args.presets:
        timed = (
            args.timed_steps
            if get_preset(preset).update_period_steps > 1
            else max(200, args.timed_steps // 4)
        )
        for num_envs in args.num_envs:
            result = measure(preset, warmup_steps=args.warmup_steps, timed_steps=timed, num_envs=num_envs,
                             learner_updates=args.learner_updates, device=str(device),
                             overrides=overrides)  # fmt: skip
            print(
                f"{preset:<8} {num_envs:2d} workers: end to end "
                f"{result.end_to_end_steps_per_s:7.1f} steps/s | learner alone "
                f"{result.learner_updates_per_s:6.1f} updates/s = "
                f"{result.learner_bound_steps_per_s:7.1f} steps/s at this replay ratio | workers alone "
                f"{result.env_bound_steps_per_s:7.1f} steps/s | bound: {result.bound} | "
                f"ratio {result.ratio:.2f} (target >= 0.85)"
            )
