"""``scripts/sweep.py SWEEP_DIR --splits ... --curricula ... --seeds ...``: train and evaluate a sweep.

Running the same command again continues it: done runs are skipped, interrupted ones resumed, failed
ones retried. The exit status is non-zero when a run failed (listed at the end, errors in status.json).
SIGINT (Ctrl-C) or SIGTERM stops the sweep within seconds: no run starts, the running ones stop (and
show ``interrupted`` in status.json), and the exit status is 130 or 143.
"""

from __future__ import annotations

import sys

import tyro

from sonic_rgc.cli import guarded
from sonic_rgc.sweep import SweepConfig, check_outcome, run_sweep
from sonic_rgc.sweep.runner import stop_on_signals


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
    with stop_on_signals() as stop:
        outcome = run_sweep(config, stop)
    if not config.dry_run:
        states = [r.state for r in outcome.results]
        stopped = f", {states.count('interrupted')} interrupted" if stop.requested else ""
        done, failed = states.count("done"), states.count("failed")
        print(f"[sweep] {done} done, {failed} failed{stopped} -> {outcome.sweep_dir}")
    if stop.requested:
        waiting = len(outcome.plan.runs) - len(outcome.results)
        print(
            f"stopped by {stop.signal_name}: {len(outcome.interrupted)} interrupted, {waiting} not started "
            f"(see {outcome.sweep_dir / 'status.json'}); run the same command again to resume",
            file=sys.stderr,
        )
        raise SystemExit(stop.exit_status)
    check_outcome(outcome)


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
