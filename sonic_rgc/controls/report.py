"""A task's whole report from the controls store: its figure and tables, then the paper's claims."""

from __future__ import annotations

from pathlib import Path

from sonic_rgc.controls.claims import agent_counts, claims_markdown, task_claims
from sonic_rgc.controls.figures import FIGURES, draw, load_scores
from sonic_rgc.fsutil import atomic_write_text


def claims_path(out_dir: Path, task: str) -> Path:
    """Where a task's claims table goes: ``figureN-claims.md`` beside its figure."""
    return out_dir / f"{FIGURES[task]}-claims.md"


def draw_report(store: Path, task: str, out_dir: Path, *, seed: int = 0) -> list[Path]:
    """Write ``task``'s figure, tables and claims table into ``out_dir``; the paths written."""
    paths = draw(store, task, out_dir, seed=seed)
    scores = load_scores(store, task)
    path = claims_path(out_dir, task)
    atomic_write_text(path, claims_markdown(task_claims(scores, seed=seed), agent_counts(scores)))
    return [*paths, path]
