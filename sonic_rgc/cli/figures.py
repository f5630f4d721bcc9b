"""``figure2 SWEEP_DIR``: table, Figure 2 and learning curves; ``figure6 RUN_DIR``: a curriculum heat-map."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import tyro

from sonic_rgc.cli import guarded
from sonic_rgc.fsutil import atomic_write_text, ensure_dir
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
from sonic_rgc.results.claims import claims_markdown, paper_claims
from sonic_rgc.results.learning import (
    curves_figure,
    group_joint_runs,
    read_random_play,
    report_markdown,
    split_report,
)
from sonic_rgc.results.per_level import per_level_markdown, per_level_rows, write_per_level_csv
from sonic_rgc.results.power import agents_needed, power_markdown, power_rows
from sonic_rgc.results.random_play import random_markdown, random_ratios, random_rows, read_random_dir
from sonic_rgc.results.scoreless import scoreless_markdown, scoreless_rows
from sonic_rgc.results.tables import missing_markdown
from sonic_rgc.rundir import FIGURE_FORMATS, EvalDir, RunDir


@dataclass
class Figure2Args:
    """Aggregate a sweep: mean return relative to Joint with 95% bootstrap CIs, table and figures."""

    sweep_dir: Annotated[Path, tyro.conf.Positional]
    """The sweep directory (with sweep.json), or a folder of run directories."""
    out_dir: Path | None = None
    """Where figure2.csv/.md, figure2.png/.pdf, learning_curves.png/.pdf, per_level.csv/.md and claims.md
    go (default SWEEP_DIR/figures)."""
    random_dir: Path | None = None
    """Random-play evaluations, one per split: RANDOM_DIR/<split>/levels.csv (evaluate.py RUN --levels all
    --policy random --out-dir RANDOM_DIR/<split>); they add random play to the table, the figure and
    the per-level tables."""
    reps: int = DEFAULT_REPS
    """Bootstrap replications per confidence interval."""
    seed: int = 0
    """Seed of the bootstrap resampling (same seed, same intervals)."""
    first_seeds: int | None = None
    """Draw from the runs of the sweep's first N seeds only (in its plan's order, which is the order
    it runs them), so a figure drawn mid-sweep compares the same agents in every cell; the notes say
    which seeds and finished runs were left out. Default: every seed."""
    power_agents: list[int] = field(default_factory=list)
    """Agent counts per curriculum to try in a power table (power.md: for every split, level set and
    curriculum, the agents' spread and the power to resolve --power-effect at each count, stopping at
    80%), e.g. ``5 10 20 40 80 160 320``; none (the default) writes no power table."""
    power_effect: float = 1.15
    """The ratio between curricula the power table asks to resolve (the paper's 15%)."""


@dataclass
class LearningArgs:
    """The CPU-scale benchmark's report: Joint's learning curves, generalization gap and power analysis."""

    sweep_dir: Annotated[Path, tyro.conf.Positional]
    """A sweep directory or results store of Joint runs with learning-curve points."""
    random_dir: Path | None = None
    """Random-play evaluations, one per split: RANDOM_DIR/<split>/levels.csv (evaluate.py --policy random
    --levels all); without it the random-play columns are left out."""
    out_dir: Path | None = None
    """Where report.md and learning_curves.png/.pdf go (default SWEEP_DIR/figures)."""
    windows: int = 5
    """Equal parts of the budget for the curves (match the sweep's --curve-points)."""
    effect: float = 1.15
    """The ratio between curricula the power analysis asks to resolve."""
    agents: list[int] = field(default_factory=lambda: [5, 10, 15, 20, 30, 40, 60])
    """Agent counts per curriculum the power analysis tries, in order (it stops at 80% power)."""
    reps: int = DEFAULT_REPS
    """Bootstrap replications per confidence interval."""
    seed: int = 0
    """Seed of the bootstrap resampling and of the simulated experiments."""


@dataclass
class Figure6Args:
    """Draw one run's curriculum sampling probabilities per level over training (Figure 6)."""

    run_dir: Annotated[Path, tyro.conf.Positional]
    """A run directory train.py wrote (its curriculum.csv is read)."""
    out: Path | None = None
    """Output path without suffix (.png and .pdf are written; default RUN_DIR/figures/figure6)."""


def _write_text(path: Path, text: str) -> Path:
    atomic_write_text(path, text)
    return path


def run_figure2(args: Figure2Args) -> list[Path]:
    """Write the table and figures of a sweep; print the table and the runs whose results are missing."""
    out_dir = args.out_dir if args.out_dir is not None else args.sweep_dir / "figures"
    results = load_sweep(args.sweep_dir, first_seeds=args.first_seeds)
    table = aggregate(results, reps=args.reps, seed=args.seed)
    notes = [*table.notes, *([results.seed_selection.note()] if results.seed_selection else [])]
    splits = [run.split for run in results.runs]
    random = read_random_dir(args.random_dir, splits) if args.random_dir is not None else None
    random_table = random_rows(table.rows, random) if random is not None else []
    levels = per_level_rows(results, random)
    claims = paper_claims(results, table.rows, reps=args.reps, seed=args.seed)
    scoreless = scoreless_rows(results, args.random_dir)
    sections = [
        *([("Random play on the same levels", random_markdown(random_table))] if random_table else []),
        *(
            [("Final evaluation episodes that earn nothing", scoreless_markdown(scoreless))]
            if scoreless
            else []
        ),
    ]
    ensure_dir(out_dir, "--out-dir")  # one line, not a traceback from deep inside the first write
    written = [
        write_csv(table.rows, out_dir / "figure2.csv"),
        write_markdown(table.rows, out_dir / "figure2.md", results.missing, notes, sections),
        *figure2(table.rows, out_dir / "figure2", results.labels, random_ratios(random_table)),
        write_per_level_csv(levels, out_dir / "per_level.csv"),
        _write_text(out_dir / "per_level.md", per_level_markdown(levels)),
    ]
    if claims:
        written.append(_write_text(out_dir / "claims.md", claims_markdown(claims)))
    if args.power_agents:
        rows = power_rows(results, candidates=args.power_agents, effect=args.power_effect, seed=args.seed)
        written.append(_write_text(out_dir / "power.md", power_markdown(rows, args.power_effect)))
    random_means = {(r.game, r.split, r.level_set): r.mean_return for r in random_table}
    curves = learning_curves(
        results, out_dir / "learning_curves", reps=args.reps, seed=args.seed, random=random_means
    )
    print(markdown(table.rows), end="")
    for title, body in sections:
        print(f"\n{title}:\n{body}", end="")
    if claims:
        print("\nthe paper's claims:\n" + claims_markdown(claims), end="")
    if results.missing:
        print(f"\nruns with missing results ({len(results.missing)}):")
        print(missing_markdown(results.missing), end="")
    else:
        print("\nno missing runs")
    for note in notes:
        print(f"note: {note}")
    if curves is None:
        print("note: no learning-curve points (eval/step_<N>-test) in this sweep; learning curves skipped")
    else:
        written += curves
    print("wrote: " + ", ".join(str(p) for p in written))
    return written


def run_learning(args: LearningArgs) -> list[Path]:
    """Write the benchmark's tables and curves; print the tables."""
    out_dir = args.out_dir if args.out_dir is not None else args.sweep_dir / "figures"
    groups = group_joint_runs(load_sweep(args.sweep_dir))
    reports, needed = [], {}
    for split, runs in groups.items():
        random_dir = args.random_dir / split if args.random_dir is not None else None
        random = read_random_play(EvalDir(random_dir).levels_csv) if random_dir is not None else None
        report = split_report(runs, args.windows, random, reps=args.reps, seed=args.seed)
        reports.append(report)
        if report.agents >= 2:  # a spread needs two agents; the table says so for fewer
            needed[split] = agents_needed(
                report.test_scores, effect=args.effect, candidates=args.agents, seed=args.seed
            )
    ensure_dir(out_dir, "--out-dir")
    text = report_markdown(reports, needed)
    report_path = out_dir / "report.md"
    atomic_write_text(report_path, text)
    written = [report_path, *curves_figure(reports, out_dir / "learning_curves")]
    print(text, end="")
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


def main_learning(argv: list[str] | None = None) -> None:
    """Entry point of scripts/learning.py."""
    argv = sys.argv[1:] if argv is None else argv
    guarded(lambda: run_learning(tyro.cli(LearningArgs, args=argv, prog="learning.py")))


def main_figure6(argv: list[str] | None = None) -> None:
    """Console entry point ``sonic-rgc-figure6`` (and scripts/figure6.py)."""
    argv = sys.argv[1:] if argv is None else argv
    guarded(lambda: run_figure6(tyro.cli(Figure6Args, args=argv, prog="figure6.py")))


if __name__ == "__main__":
    main()
