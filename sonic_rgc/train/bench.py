"""``scripts/bench.py train``: end-to-end training throughput against the learner-bound rate.

For each preset (``cpu`` and ``contest`` by default), in one run: Joint training on the synthetic
backend with the real workers, agent and replay, timed over the steps after learning has started;
then, on the replay that run filled, the learner alone (``agent.learn()`` back to back). The
learner-bound rate is the agent steps per second the updates alone allow at the preset's replay ratio
(``update_period_steps / seconds per update``); the target is an end-to-end rate of at least 85% of
it (acting, emulation, replay inserts and logging overlapped or cheap).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import torch

from rainbow.agent import RainbowAgent
from rainbow.config import get_preset
from sonic_rgc.curricula.registry import make_curriculum
from sonic_rgc.envs import EnvFactory, EnvOptions
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.levels import load_split
from sonic_rgc.train.config import learner_threads
from sonic_rgc.train.loop import Counters, LoopHooks, TrainingLoop
from sonic_rgc.train.trainer import NUM_ACTIONS, level_task_space


@dataclasses.dataclass
class Throughput:
    preset: str
    end_to_end_steps_per_s: float
    learner_updates_per_s: float
    learner_bound_steps_per_s: float

    @property
    def ratio(self) -> float:
        return self.end_to_end_steps_per_s / self.learner_bound_steps_per_s


def measure(
    preset: str, *, warmup_steps: int, timed_steps: int, num_envs: int, learner_updates: int
) -> Throughput:
    """Time ``timed_steps`` of training after ``warmup_steps``, then the learner alone."""
    config = get_preset(preset).replace(learning_starts_steps=warmup_steps, replay_capacity=50_000)
    split = load_split("sonic1-split1")
    agent = RainbowAgent(config, NUM_ACTIONS, device="auto", seed=0)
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
            agent=agent,
            curriculum=curriculum,
            workers=workers,
            counters=counters,
            total_steps=warmup_steps + timed_steps,
            charge_eval_steps=False,
            level_of=lambda task: task["level"],
            hooks=hooks,
        )
        loop.run()
        elapsed = time.perf_counter() - marks["start"]
    end_to_end = (counters.train_steps - marks["start_steps"]) / elapsed
    agent.learn()
    start = time.perf_counter()
    for _ in range(learner_updates):
        agent.learn()
    per_update = (time.perf_counter() - start) / learner_updates
    return Throughput(preset, end_to_end, 1 / per_update, config.update_period_steps / per_update)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="bench.py train", description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "contest"])
    parser.add_argument("--warmup-steps", type=int, default=1_000)
    parser.add_argument("--timed-steps", type=int, default=2_000)
    parser.add_argument("--learner-updates", type=int, default=50)
    parser.add_argument("--num-envs", type=int, default=2)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = half the cores)")
    args = parser.parse_args(argv)
    torch.set_num_threads(learner_threads(args.threads))
    device = "cuda" if torch.cuda.is_available() else "cpu"
    print(
        f"torch {torch.__version__} on {device}, {torch.get_num_threads()} threads, {args.num_envs} workers"
    )
    for preset in args.presets:
        timed = (
            args.timed_steps
            if get_preset(preset).update_period_steps > 1
            else max(200, args.timed_steps // 4)
        )
        result = measure(preset, warmup_steps=args.warmup_steps, timed_steps=timed, num_envs=args.num_envs,
                         learner_updates=args.learner_updates)  # fmt: skip
        print(
            f"{preset:<8} end to end {result.end_to_end_steps_per_s:7.1f} steps/s | learner alone "
            f"{result.learner_updates_per_s:6.1f} updates/s = {result.learner_bound_steps_per_s:7.1f} "
            f"steps/s at this replay ratio | ratio {result.ratio:.2f} (target >= 0.85)"
        )
