"""``scripts/bench.py``: the project's benchmarks, one sub-command per component.

Each sub-command is a module of :mod:`sonic_rgc.bench` (the learner's is :mod:`rainbow.bench`) and
exposes ``main(argv)``; this module only dispatches, so that ``python scripts/bench.py rainbow --help``
shows that benchmark's own options.
"""

from __future__ import annotations

import importlib
import sys

from sonic_rgc.cli import guarded

SUITES = {
    "rainbow": ("rainbow.bench", "learner: full update vs plain eager reference, replay, GFLOP/s"),
    "envs": ("sonic_rgc.bench.envs", "emulator, wrapper stack and subprocess workers (Airstriker)"),
    "transport": ("sonic_rgc.bench.transport", "worker-to-learner observations: pipes vs shared memory"),
    "synthetic": ("sonic_rgc.bench.synthetic", "synthetic platformer frames/s vs the emulator"),
    "train": ("sonic_rgc.bench.train", "end-to-end training steps/s vs the learner-bound rate"),
    "gpu": ("sonic_rgc.bench.gpu", "all of the above as one budgeted run for a GPU machine"),
    "ddpg": ("sonic_rgc.bench.ddpg", "controls track: DDPG update (batch 64) vs plain eager reference"),
}


def _usage() -> str:
    lines = ["usage: bench.py SUITE [options]", "", "suites:"]
    lines += [f"  {name:<10} {help_}" for name, (_, help_) in SUITES.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark suite named by the first argument with the remaining arguments."""
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help") or args[0] not in SUITES:
        print(_usage(), file=sys.stderr if args and args[0] not in ("-h", "--help") else sys.stdout)
        raise SystemExit(0 if args and args[0] in ("-h", "--help") else 2)
    module = importlib.import_module(SUITES[args[0]][0])
    guarded(lambda: module.main(args[1:]))


if __name__ == "__main__":
    main()
