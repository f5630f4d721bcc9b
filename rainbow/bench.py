"""Learner benchmark: ``python scripts/bench.py rainbow [--iters N]``.

Prints, for the contest network at batch 32: updates/s of the full update (noisy layers, PER
sample, C51 projection, priority update) beside a plain eager PyTorch reference of the same update
without noisy layers and without replay (kept below), the replay's sample + priority-update time and
its share of the update, the achieved GFLOP/s against fp32 and bf16 matrix products (up to 2048^3)
measured in the same run, each performance switch flipped from its default (channels_last on, bf16
autocast off), torch.compile of the networks (``--compile-modes``; ``reduce-overhead`` replays
them as CUDA graphs) and the cpu preset's rate. ``--device cuda`` runs it all on the GPU, the
replay staying on the host as in training.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from torch.utils.flop_counter import FlopCounterMode

from rainbow.agent import RainbowAgent, replay_for, resolve_device
from rainbow.config import RainbowConfig, get_preset
from rainbow.replay import ReplayBuffer

NUM_ACTIONS = 7
BATCH = 32


class PlainDuelingC51(nn.Module):
    """Reference network: the contest architecture with ordinary (non-noisy) dense layers."""

    def __init__(self, num_actions: int = NUM_ACTIONS, atoms: int = 51) -> None:
        super().__init__()
        self.num_actions, self.atoms = num_actions, atoms
        self.convs = nn.Sequential(
            nn.Conv2d(4, 32, 8, 4),
            nn.ReLU(),
            nn.Conv2d(32, 64, 4, 2),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1),
            nn.ReLU(),
        )
        self.hidden = nn.Linear(3136, 512)
        self.value = nn.Linear(512, atoms)
        self.advantage = nn.Linear(512, num_actions * atoms)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = F.relu(self.hidden(self.convs(x.float() / 255.0).flatten(1)))
        v = self.value(h).view(-1, 1, self.atoms)
        a = self.advantage(h).view(-1, self.num_actions, self.atoms)
        return F.log_softmax(v + a - a.mean(1, keepdim=True), dim=-1)


def plain_update_fn(device: str | torch.device = "cpu") -> Callable[[], float]:
    """One double-Q C51 update in plain eager PyTorch on a fixed random batch (no replay)."""
    torch.manual_seed(0)
    online, target = PlainDuelingC51().to(device), PlainDuelingC51().to(device)
    target.load_state_dict(online.state_dict())
    optimizer = torch.optim.Adam(online.parameters(), lr=1e-4, eps=1.5e-4)
    support = torch.linspace(-200, 200, 51, device=device)
    delta = 400 / 50
    obs = torch.randint(0, 256, (BATCH, 4, 84, 84), dtype=torch.uint8).to(device)
    next_obs = torch.randint(0, 256, (BATCH, 4, 84, 84), dtype=torch.uint8).to(device)
    actions = torch.randint(0, NUM_ACTIONS, (BATCH,)).to(device)
    returns, discounts = (torch.randn(BATCH) * 10).to(device), torch.full((BATCH,), 0.99**3, device=device)
    rows = torch.arange(BATCH, device=device)

    def update() -> float:
        log_p = online(obs)[rows, actions]
        with torch.no_grad():
            best = (online(next_obs).exp() * support).sum(-1).argmax(1)
            p_next = target(next_obs).exp()[rows, best]
            tz = (returns[:, None] + discounts[:, None] * support).clamp(-200, 200)
            b = (tz + 200) / delta
            lo, hi = b.floor().long(), b.ceil().long()
            lo[(hi > 0) & (lo == hi)] -= 1
            hi[(lo < 50) & (lo == hi)] += 1
            m = torch.zeros(BATCH * 51, device=device)
            offset = (rows * 51)[:, None]
            m.index_add_(0, (lo + offset).view(-1), (p_next * (hi.float() - b)).view(-1))
            m.index_add_(0, (hi + offset).view(-1), (p_next * (b - lo.float())).view(-1))
        loss = -(m.view(BATCH, 51) * log_p).sum(-1).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        return float(loss.detach())

    return update


@dataclass(frozen=True)
class FilledAgent:
    """An agent and the replay it learns from, ready for timed updates."""

    agent: RainbowAgent
    replay: ReplayBuffer

    def update(self) -> dict[str, float]:
        """One update on a prioritised sample of the replay (what a training loop's update costs)."""
        return self.agent.learn_from(self.replay)


def filled_agent(
    config: RainbowConfig, transitions: int = 4_000, seed: int = 0, device: str | torch.device = "cpu"
) -> FilledAgent:
    """An agent with a replay of ``transitions`` random-frame transitions (episodes of 1,000)."""
    agent = RainbowAgent(
        config.replace(replay_capacity=max(2 * transitions, 1_000)), NUM_ACTIONS, device=device
    )
    replay = replay_for(agent)
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 256, (64, 4, 84, 84), dtype=np.uint8)
    handle = replay.start_episode(frames[0])
    for t in range(transitions):
        done = t % 1_000 == 999
        replay.add(handle, t % NUM_ACTIONS, float(rng.normal()), frames[(t + 1) % 64], done, False)
        if done:
            handle = replay.start_episode(frames[t % 64])
    return FilledAgent(agent, replay)


def seconds_per_call(fn: Callable[[], object], iters: int, warmup: int = 2) -> float:
    """Median wall time of ``fn`` over ``iters`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(iters):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def interleaved_seconds(fns: list[Callable[[], object]], iters: int, warmup: int = 2) -> list[float]:
    """Median wall time of each function, timed in alternation so that all see the same machine load."""
    for _ in range(warmup):
        for fn in fns:
            fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(iters):
        for fn, record in zip(fns, times, strict=True):
            start = time.perf_counter()
            fn()
            record.append(time.perf_counter() - start)
    return [float(np.median(t)) for t in times]


MATMUL_SIZES = (256, 512, 1024, 2048)


def matmul_gflops(
    dtype: torch.dtype,
    sizes: tuple[int, ...] = MATMUL_SIZES,
    grow_below_s: float = 0.05,
    iters: int = 5,
    device: str | torch.device = "cpu",
) -> tuple[float, int]:
    """Achieved GFLOP/s of a square matrix product in ``dtype`` (waiting for the GPU's result), and
    the side it was measured at.

    The side grows through ``sizes`` while one product takes under ``grow_below_s``: a GPU or a CPU
    with native bf16 kernels reaches the largest size, but a CPU that emulates bf16 (about 1 GFLOP/s
    on this project's 2-core machines, a minute per 2048^3 product) stops where a product is still
    cheap instead of spending minutes on the probe.
    """
    for size in sizes:
        a, b = torch.randn(size, size).to(device, dtype), torch.randn(size, size).to(device, dtype)

        def product(a: torch.Tensor = a, b: torch.Tensor = b) -> None:
            a @ b
            synchronize(device)

        if size == sizes[-1] or seconds_per_call(product, iters=1, warmup=1) >= grow_below_s:
            return 2 * size**3 / seconds_per_call(product, iters, warmup=0) / 1e9, size
    raise ValueError("matmul_gflops needs at least one size")


def synchronize(device: str | torch.device) -> None:
    """Wait for the GPU's queued kernels (a no-op on the CPU), so that wall times cover the work."""
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


def compiled_agent(config: RainbowConfig, mode: str, device: str | torch.device) -> FilledAgent:
    """A filled agent whose online and target networks are compiled in place with ``torch.compile``
    (``mode``: ``default``, ``reduce-overhead`` (CUDA graphs), ``max-autotune``, ...)."""
    filled = filled_agent(config, device=device)
    for net in (filled.agent.online, filled.agent.target):
        net.compile(mode=None if mode == "default" else mode)
    return filled


def flops_of(fn: Callable[[], object]) -> int:
    """Floating-point operations of one call, counted by torch's FlopCounterMode."""
    counter = FlopCounterMode(display=False)
    with counter:
        fn()
    return counter.get_total_flops()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="bench.py rainbow", description=__doc__.splitlines()[0])
    parser.add_argument("--iters", type=int, default=20, help="timed calls per measurement (median)")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads(), help="torch threads")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or auto (CUDA when present)")
    parser.add_argument(
        "--compile-modes", nargs="*", default=None,
        help="torch.compile modes to time against eager (default: default and reduce-overhead on "
        "CUDA, none on the CPU, where inductor's C++ build takes minutes)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    compile_modes = args.compile_modes
    if compile_modes is None:
        compile_modes = ["default", "reduce-overhead"] if device.type == "cuda" else []
    contest = get_preset("contest")
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    print(
        f"torch {torch.__version__} on {where}, {args.threads} threads, batch {BATCH}, "
        f"median of {args.iters} calls"
    )

    fp32_peak, fp32_size = matmul_gflops(torch.float32, device=device)
    bf16_peak, bf16_size = matmul_gflops(torch.bfloat16, device=device)
    print(
        f"matmul: fp32 {fp32_peak:.0f} GFLOP/s at {fp32_size}^3, "
        f"bf16 {bf16_peak:.0f} GFLOP/s at {bf16_size}^3"
    )

    plain = plain_update_fn(device)
    filled = filled_agent(contest, device=device)
    plain_s, learn_s = interleaved_seconds([plain, filled.update], args.iters)
    plain_flops, learn_flops = flops_of(plain), flops_of(filled.update)
    print(
        f"plain eager reference (no noisy, no replay): {1 / plain_s:6.1f} updates/s "
        f"({plain_s * 1e3:.1f} ms), "
        f"{plain_flops / 1e9:.2f} GFLOP/update, {plain_flops / plain_s / 1e9:.0f} GFLOP/s"
    )
    print(
        f"full update (contest, defaults):             {1 / learn_s:6.1f} updates/s "
        f"({learn_s * 1e3:.1f} ms), "
        f"{learn_flops / 1e9:.2f} GFLOP/update, {learn_flops / learn_s / 1e9:.0f} GFLOP/s "
        f"({learn_flops / learn_s / 1e9 / fp32_peak:.0%} of fp32 matmul), "
        f"{plain_s / learn_s:.2f}x the reference"
    )

    losses = np.random.default_rng(0).random(BATCH)

    def replay_work() -> None:
        batch = filled.replay.sample(BATCH)
        filled.replay.update_priorities(batch.indices, losses)

    replay_s = seconds_per_call(replay_work, 5 * args.iters)
    print(
        f"replay sample(32) + update_priorities: {replay_s * 1e3:.2f} ms "
        f"({replay_s / learn_s:.1%} of the update)"
    )

    channels_last, bf16 = contest.channels_last, contest.amp_bf16
    switches = {
        f"channels_last {'off' if channels_last else 'on'}": {"channels_last": not channels_last},
        f"bf16 autocast {'off' if bf16 else 'on'}": {"amp_bf16": not bf16},
        "both": {"channels_last": not channels_last, "amp_bf16": not bf16},
    }
    variants = [
        filled_agent(contest.replace(**changes), device=device).update for changes in switches.values()
    ]
    timings = interleaved_seconds([filled.update, *variants], args.iters)
    for name, variant_s in zip(switches, timings[1:], strict=True):
        print(
            f"  switch {name:<17} {1 / variant_s:6.1f} updates/s ({variant_s * 1e3:.1f} ms), "
            f"{timings[0] / variant_s:.2f}x the default update timed alongside"
        )

    for mode in compile_modes:
        try:
            compiled = compiled_agent(contest, mode, device)
            start = time.perf_counter()
            compiled.update()
            first_s = time.perf_counter() - start
            eager_s, compiled_s = interleaved_seconds([filled.update, compiled.update], args.iters, warmup=3)
        except Exception as error:  # a backend that cannot compile here is a finding, not a crash
            print(f"  torch.compile {mode:<15} failed: {type(error).__name__}: {str(error).splitlines()[0]}")
            continue
        print(
            f"  torch.compile {mode:<15} {1 / compiled_s:6.1f} updates/s ({compiled_s * 1e3:.1f} ms), "
            f"{eager_s / compiled_s:.2f}x eager timed alongside; first call (compiling) {first_s:.1f} s"
        )

    cpu_agent = filled_agent(get_preset("cpu"), device=device)
    cpu_s = seconds_per_call(cpu_agent.update, args.iters)
    cpu_flops = flops_of(cpu_agent.update)
    per_step = cpu_s / get_preset("cpu").update_period_steps
    print(
        f"cpu preset update: {1 / cpu_s:.1f} updates/s ({cpu_s * 1e3:.1f} ms, "
        f"{cpu_flops / 1e9:.2f} GFLOP); "
        f"learning costs {per_step * 1e3:.1f} ms per agent step (one update every "
        f"{get_preset('cpu').update_period_steps} steps)"
    )
