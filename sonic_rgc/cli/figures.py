"""``figure2 SWEEP_DIR``: table, Figure 2 and learning curves; ``figure6 RUN_DIR``: a curriculum heat-map."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from sonic_rgc.cli import guarded
from sonic_rgc.fsutil import ensure_dir
from sonic_rgc.results import (
    DEFAULT_REPS,
    aggregate,
    figure2,
    figure6,
    learning_curves,
    load_sweep,
    markdown,
    write_csv,
    write_markdown,
)
from sonic_rgc.results.tables import missing_markdown
from sonic_rgc.rundir import FIGURE_FORMATS, RunDir


@dataclass
class Figure2Args:
    """Aggregate a sweep: mean return relative to Joint with 95% bootstrap CIs, table and figures."""

    sweep_dir: Annotated[Path, tyro.conf.Positional]
    """The sweep directory (with sweep.json), or a folder of run directories."""
    out_dir: Path | None = None
    """Where figure2.csv/.md, figure2.png/.pdf and learning_curves.png/.pdf go (default SWEEP_DIR/figures)."""
    reps: int = DEFAULT_REPS
    """Bootstrap replications per confidence interval."""
    seed: int = 0
    """Seed of the bootstrap resampling (same seed, same intervals)."""


@dataclass
class Figure6Args:
    """Draw one run's curriculum sampling probabilities per level over training (Figure 6)."""

    run_dir: Annotated[Path, tyro.conf.Positional]
    """A run directory train.py wrote (its curriculum.csv is read)."""
    out: Path | None = None
    """Output path without suffix (.png and .pdf are written; default RUN_DIR/figures/figure6)."""


def run_figure2(args: Figure2Args) -> list[Path]:
    """Write the table and figures of a sweep; print the table and the runs whose results are missing."""
    out_dir = args.out_dir if args.out_dir is not None else args.sweep_dir / "figures"
    results = load_sweep(args.sweep_dir)
    table = aggregate(results, reps=args.reps, seed=args.seed)
    ensure_dir(out_dir, "--out-dir")  # one line, not a traceback from deep inside the first write
    written = [
        write_csv(table.rows, out_dir / "figure2.csv"),
        write_markdown(table.rows, out_dir / "figure2.md", results.missing, table.notes),
        *figure2(table.rows, out_dir / "figure2", results.labels),
    ]
    curves = learning_curves(results, out_dir / "learning_curves", reps=args.reps, seed=args.seed)
    print(markdown(table.rows), end="")
    if results.missing:
        print(f"\nruns with missing results ({len(results.missing)}):")
        print(missing_markdown(results.missing), end="")
    else:
        print("\nno missing runs")
    for note in table.notes:
        print(f"note: {note}")
    if curves is None:
        print("note: no learning-curve points (eval/step_<N>-test) in this sweep; learning curves skipped")
    else:
        written += curves
    print("wrote: " + ", ".join(str(p) for p in written))
    return written


def run_figure6(args: Figure6Args) -> list[Path]:
    """Write one run's Figure 6 heat-map."""
    stem = args.out if args.out is not None else RunDir(args.run_dir).figure6
    if stem.suffix.removeprefix(".") in FIGURE_FORMATS:
        stem = stem.with_suffix("")
    ensure_dir(stem.parent, "the folder of --out")
    written = figure6(args.run_dir, stem)
    print("wrote: " + ", ".join(str(p) for p in written))
    return written


def run(argv: list[str]) -> list[Path]:
    """``figure2 ...`` or ``figure6 ...``."""
    args = tyro.extras.subcommand_cli_from_dict(
        {"figure2": Figure2Args, "figure6": Figure6Args}, args=argv, prog="python -m sonic_rgc.cli.figures"
    )
    return run_figure2(args) if isinstance(args, Figure2Args) else run_figure6(args)


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``python -m sonic_rgc.cli.figures {figure2,figure6} ...``."""
    guarded(lambda: run(sys.argv[1:] if argv is None else argv))


def main_figure2(argv: list[str] | None = None) -> None:
    """Console entry point ``sonic-rgc-figure2`` (and scripts/figure2.py)."""
    argv = sys.argv[1:] if argv is None else argv
    guarded(lambda: run_figure2(tyro.cli(Figure2Args, args=argv, prog="figure2.py")))


def main_figure6(argv: list[str] | None = None) -> None:
    """Console entry point ``sonic-rgc-figure6`` (and scripts/figure6.py)."""
    argv = sys.argv[1:] if argv is None else argv
    guarded(lambda: run_figure6(tyro.cli(Figure6Args, args=argv, prog="figure6.py")))


if __name__ == "__main__":
    main()
