"""``scripts/sweep.py SWEEP_DIR --splits ... --curricula ... --seeds ...``: train and evaluate a sweep.

Running the same command again continues it: done runs are skipped, interrupted ones resumed, failed
ones retried. The exit status is non-zero when a run failed (listed at the end, errors in status.json).
"""

from __future__ import annotations

import sys

import tyro

from sonic_rgc.cli import guarded
from sonic_rgc.sweep import SweepConfig, check_outcome, run_sweep


def _out_dir_as_positional(argv: list[str]) -> list[str]:
    """Accept ``--out-dir DIR`` / ``--out-dir=DIR`` for the positional sweep directory."""
    for i, arg in enumerate(argv):
        if arg == "--out-dir" and i + 1 < len(argv):
            return [argv[i + 1], *argv[:i], *argv[i + 2 :]]
        if arg.startswith("--out-dir="):
            return [arg.split("=", 1)[1], *argv[:i], *argv[i + 1 :]]
    return argv


def run(argv: list[str]) -> None:
    config = tyro.cli(SweepConfig, args=_out_dir_as_positional(argv), prog="sweep.py")
    outcome = run_sweep(config)
    if not config.dry_run:
        counts = {state: [r.state for r in outcome.results].count(state) for state in ("done", "failed")}
        print(f"[sweep] {counts['done']} done, {counts['failed']} failed -> {outcome.sweep_dir}")
    check_outcome(outcome)


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
