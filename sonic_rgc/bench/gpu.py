"""``scripts/bench.py gpu`` (and ``scripts/gpu_bench.sh``): every benchmark a GPU machine should run.

One prepared sequence, so that a short loan of a GPU machine yields all the figures the README's
cost section needs: the learner (``rainbow``: contest update vs the plain reference, the
bf16/channels_last switches and torch.compile, CUDA graphs included), end-to-end training with 8 and
16 synthetic workers (``train``: learner-bound vs env-bound, so where the bound is), the same with
bf16 autocast, the worker-to-learner transport at 8 and 16 workers (``transport``) and the emulator
stack (``envs``). Each stage runs in its own process under a timeout carved from one overall budget
(8 minutes by default), so a stage that hangs or fails (a compile backend missing, say) costs only its
share and the others still report. Everything printed also goes to ``gpu_bench.txt`` and a summary of
the stages to ``gpu_bench.json`` in ``--out`` (default: ``$OUT`` when set).

``--size tiny`` shrinks every stage to seconds; with ``--device cpu`` it is the test of this script.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TextIO

SIZES = ("full", "tiny")


@dataclass(frozen=True)
class Stage:
    """One benchmark run: ``bench.py`` arguments and its share of the budget."""

    name: str
    args: tuple[str, ...]
    timeout_s: float


@dataclass
class StageResult:
    """How a stage ended: ``ok``, ``failed`` (non-zero exit) or ``timed out``."""

    name: str
    command: list[str]
    status: str
    returncode: int | None
    seconds: float


def stages(device: str, size: str, cores: int) -> list[Stage]:
    """The benchmark sequence for ``device`` at ``size`` (``full``: at most 8 minutes in all)."""
    if size == "tiny":
        train = f"--device {device} --presets cpu --warmup-steps 150 --timed-steps 60 --learner-updates 2"
        plan = [
            ("rainbow", f"rainbow --device {device} --iters 2 --threads 1", 240),
            ("train", f"train {train} --num-envs 1 2 --threads 1", 240),
            ("train-bf16", f"train {train} --num-envs 2 --threads 1 --amp-bf16", 120),
            (
                "transport",
                "transport --workers 1 2 --null-workers 2 --rounds 20 --null-rounds 50 --repeats 1",
                120,
            ),
            ("envs", "envs --frames 200 --repeats 1 --worker-rounds 20 --workers 1 2", 120),
        ]
    else:
        threads = 2 if device != "cpu" else max(1, cores // 2)
        train = (
            f"--device {device} --presets contest --warmup-steps 2000 --timed-steps 4000 --threads {threads}"
        )
        plan = [
            ("rainbow", f"rainbow --device {device} --iters 50 --threads {threads}", 190),
            ("train", f"train {train} --num-envs 8 16 --learner-updates 200", 120),
            (
                "train-bf16",
                f"train {train} --num-envs 16 --learner-updates 200 --amp-bf16 --channels-last",
                55,
            ),
            ("transport", "transport --workers 1 8 16 --null-workers 8 16 --repeats 2", 75),
            ("envs", "envs --repeats 10 --workers 1 8 16 --worker-rounds 500", 40),
        ]
    return [Stage(name, tuple(args.split()), timeout_s) for name, args, timeout_s in plan]


class _Tee:
    """Writes to stdout and, when given, a report file."""

    def __init__(self, report: TextIO | None) -> None:
        self.report = report

    def write(self, text: str) -> None:
        sys.stdout.write(text)
        sys.stdout.flush()
        if self.report is not None:
            self.report.write(text)
            self.report.flush()


def run_stage(stage: Stage, timeout_s: float, tee: _Tee) -> StageResult:
    """Run one stage as ``python -m sonic_rgc.cli.bench ...``, streaming its output; kill it (and
    its workers, in its process group) when its time is up."""
    command = [sys.executable, "-m", "sonic_rgc.cli.bench", *stage.args]
    tee.write(f"\n=== {stage.name}: bench.py {' '.join(stage.args)} (timeout {timeout_s:.0f} s)\n")
    start = time.monotonic()
    proc = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    expired = threading.Event()

    def expire() -> None:
        expired.set()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)

    timer = threading.Timer(timeout_s, expire)
    timer.start()
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if "DeprecationWarning" in line or line.startswith("  import retro"):
                continue
            tee.write(line)
        returncode = proc.wait()
    finally:
        timer.cancel()
    seconds = time.monotonic() - start
    status = "timed out" if expired.is_set() else ("ok" if returncode == 0 else "failed")
    tee.write(f"=== {stage.name}: {status} after {seconds:.0f} s\n")
    return StageResult(stage.name, command, status, returncode, seconds)


def _describe_machine(device: str, tee: _Tee) -> None:
    import torch

    tee.write(f"python {platform.python_version()}, torch {torch.__version__}, {os.cpu_count()} cpus, "
              f"requested device {device}, CUDA available: {torch.cuda.is_available()}\n")  # fmt: skip
    if torch.cuda.is_available():
        for index in range(torch.cuda.device_count()):
            props = torch.cuda.get_device_properties(index)
            tee.write(f"  cuda:{index} {props.name}, {props.total_memory / 2**30:.0f} GiB\n")


def main(argv: list[str] | None = None) -> None:
    """Run every stage within the budget; exit non-zero if any stage failed or timed out."""
    parser = argparse.ArgumentParser(prog="bench.py gpu", description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda", help="cuda (the point of it), or cpu to test the script")
    parser.add_argument("--size", choices=SIZES, default="full", help="tiny: seconds per stage, for tests")
    parser.add_argument("--budget-s", type=float, default=480.0, help="wall-clock budget of all stages")
    parser.add_argument("--out", default=os.environ.get("OUT") or None, help="folder for the report files")
    parser.add_argument("--only", nargs="+", default=None, help="run only these stages (by name)")
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    plan = stages(args.device, args.size, os.cpu_count() or 1)
    if args.only:
        unknown = sorted(set(args.only) - {stage.name for stage in plan})
        if unknown:
            raise SystemExit(
                f"unknown stage(s) {', '.join(unknown)}; stages: {', '.join(s.name for s in plan)}"
            )
        plan = [stage for stage in plan if stage.name in args.only]
    report = (out / "gpu_bench.txt").open("w") if out is not None else None
    tee = _Tee(report)
    deadline = time.monotonic() + args.budget_s
    results: list[StageResult] = []
    try:
        _describe_machine(args.device, tee)
        for stage in plan:
            remaining = deadline - time.monotonic()
            if remaining < 5:
                tee.write(f"\n=== {stage.name}: skipped, the budget of {args.budget_s:.0f} s is spent\n")
                results.append(StageResult(stage.name, [], "skipped", None, 0.0))
                continue
            results.append(run_stage(stage, min(stage.timeout_s, remaining), tee))
        tee.write(
            "\nstages: " + ", ".join(f"{r.name} {r.status} ({r.seconds:.0f} s)" for r in results) + "\n"
        )
    finally:
        if report is not None:
            report.close()
    if out is not None:
        summary = {"device": args.device, "size": args.size, "budget_s": args.budget_s,
                   "stages": [asdict(r) for r in results]}  # fmt: skip
        (out / "gpu_bench.json").write_text(json.dumps(summary, indent=2))
    if any(r.status != "ok" for r in results):
        raise SystemExit(1)
