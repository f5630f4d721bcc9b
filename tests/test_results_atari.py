"""The Atari 100k table from a results store: scores over seeds, normalisation, verdicts, damaged runs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sonic_rgc.envs.ale import play_baseline
from sonic_rgc.levels import Level
from sonic_rgc.results.atari import (
    BASELINES_CSV,
    PUBLISHED,
    baselines_csv,
    game_rows,
    load_store,
    read_baselines,
    table_markdown,
    write_report,
)
from sonic_rgc.rundir import EPISODE_COLUMNS, EVAL_LEVEL_COLUMNS, RUNS, RunDir, run_name

REPO = Path(__file__).resolve().parents[1]


def write_run(store: Path, game: str, seed: int, score: float, *, episodes: int = 10) -> RunDir:
    """A finished one-game run as the sweep exports it (config, metadata, episodes, final evaluation)."""
    run = RunDir(store / RUNS / run_name(f"atari100k-{game.lower()}", "joint", seed))
    run.root.mkdir(parents=True)
    run.config.write_text(json.dumps({"seed": seed, "split": f"atari100k-{game.lower()}"}))
    run.metadata.write_text(json.dumps({"learning": {"updates": 98_401}}))
    lines = [",".join(EPISODE_COLUMNS)]
    for i, step in enumerate(range(5_000, 100_001, 5_000)):
        level, score_now = f"ALE/{game}-v5/default", score * step / 1e5
        row = [step, 0, step * 0.04, "train", "uniform", level, score_now, 900, i, 0, 1]
        lines.append(",".join(map(str, row)))
    run.episodes.write_text("\n".join(lines) + "\n")
    levels = run.final_evaluation("train").levels_csv
    levels.parent.mkdir(parents=True)
    row = [f"ALE/{game}-v5/default", "train", episodes, score, 0, score, score, 0.0, 900]
    levels.write_text(",".join(EVAL_LEVEL_COLUMNS) + "\n" + ",".join(map(str, row)) + "\n")
    run.final_evaluation("train").levels_json.write_text("{}")
    run.done_marker.write_text("100000\n")
    return run


def test_the_table_reports_the_mean_over_seeds_beside_the_published_scores(tmp_path):
    for seed, score in enumerate([9_000.0, 10_000.0, 11_000.0]):
        write_run(tmp_path, "RoadRunner", seed, score)
    for seed, score in enumerate([0.0, 1.0, 2.0]):
        write_run(tmp_path, "Freeway", seed, score)
    (tmp_path / BASELINES_CSV).write_text(
        baselines_csv([("Freeway", "random", [0.0, 0.0]), ("Freeway", "constant", [21.0, 22.0])])
    )
    runs, problems = load_store(tmp_path)
    assert problems == [] and len(runs) == 6
    rows = game_rows(runs, read_baselines(tmp_path / BASELINES_CSV), reps=500)
    road, free = rows
    assert road.game == "RoadRunner" and road.mean == pytest.approx(10_000.0)
    assert road.low < 10_000.0 < road.high and road.seeds == (0, 1, 2)
    expected = (10_000.0 - 11.5) / (7_845.0 - 11.5)
    assert road.normalised(road.mean) == pytest.approx(expected)
    assert road.verdict == "reaches"  # the whole interval above half of DER's 9,600
    assert free.verdict == "falls short"  # wholly below 24
    text = table_markdown(rows, runs, problems)
    assert "| RoadRunner | 3 | 10,000.0 [" in text and "| 9,600.0 | 1.04 |" in text
    assert "| 21.5 |" in text  # always-UP beside Freeway
    assert "mean over 10 whole games" in text


def test_a_damaged_or_unfinished_run_is_listed_not_dropped(tmp_path):
    write_run(tmp_path, "KungFuMaster", 0, 5_000.0)
    broken = write_run(tmp_path, "KungFuMaster", 1, 6_000.0)
    broken.final_evaluation("train").levels_csv.write_text("level,set\nALE/KungFuMaster-v5/default,train\n")
    unfinished = write_run(tmp_path, "KungFuMaster", 2, 7_000.0)
    unfinished.done_marker.unlink()
    nan = write_run(tmp_path, "KungFuMaster", 3, float("nan"))
    runs, problems = load_store(tmp_path)
    assert [r.seed for r in runs] == [0]
    assert len(problems) == 3
    assert any("lacks the column" in p for p in problems)
    assert any("training did not finish" in p for p in problems)
    assert any(nan.root.name in p and "not a finite score" in p for p in problems)
    text = table_markdown(game_rows(runs, {}), runs, problems)
    assert "Runs not in the table:" in text and text.count("\n- atari100k-kungfumaster") == 3


def test_draw_writes_the_table_and_curves_and_fails_in_one_line_on_an_empty_store(tmp_path):
    for seed in range(2):
        write_run(tmp_path / "store", "Freeway", seed, 25.0 + seed)
    paths = write_report(tmp_path / "store", tmp_path / "out", reps=200)
    assert sorted(p.name for p in paths) == sorted(
        ["table.md", "table.csv", "learning_curves.png", "learning_curves.pdf"]
    )
    assert "Freeway,0 1,25.50" in (tmp_path / "out" / "table.csv").read_text()
    (tmp_path / "empty" / RUNS).mkdir(parents=True)
    cli = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "atari100k.py"), "draw", str(tmp_path / "empty")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert cli.returncode == 2 and cli.stderr.count("\n") == 1 and "no finished run" in cli.stderr


def test_baselines_play_whole_games_under_the_protocol():
    freeway = Level("ALE/Freeway-v5", "default")
    up = play_baseline(freeway, "constant", episodes=1, seed=0, action=1)
    assert 18 <= up[0] <= 25  # always UP crosses about 21 times in a game (2 min 16 s)
    assert play_baseline(freeway, "random", episodes=1, seed=0) == [0.0]
    assert set(PUBLISHED) == {"RoadRunner", "Freeway", "KungFuMaster"}
    assert np.isclose(PUBLISHED["KungFuMaster"].der, 14_346.1)


def test_first_actions_writes_each_untrained_agents_action_shares(tmp_path):
    """The probe behind the Freeway finding: the untrained der agent's share of each action, per game
    and agent seed, on the real ROMs; shares sum to 1 and the command says which action dominated."""
    cli = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "atari100k.py"), "first-actions", str(tmp_path),
         "--agents", "2", "--steps", "40"],
        capture_output=True, text=True, cwd=REPO, timeout=300,
    )  # fmt: skip
    assert cli.returncode == 0, cli.stderr
    with open(tmp_path / "first_actions.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    games = {row["game"] for row in rows}
    assert games == set(PUBLISHED)
    for game in games:
        for seed in ("0", "1"):
            shares = [float(r["share"]) for r in rows if r["game"] == game and r["agent_seed"] == seed]
            assert np.isclose(sum(shares), 1.0, atol=1e-3)
    assert "Freeway        agent seed 0: action" in cli.stdout
    bad = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "atari100k.py"), "first-actions", str(tmp_path),
         "--agents", "0"],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )  # fmt: skip
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
