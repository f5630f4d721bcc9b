"""Levels and split files: parsing, normalisation and every validation error."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from sonic_rgc.errors import LevelError
from sonic_rgc.levels import (
    ACT_PROGRESS_REWARD,
    COMPLETION_RETURN,
    SPLIT_COLUMNS,
    Level,
    bare_game,
    completed,
    list_splits,
    list_states,
    load_levels,
    load_split,
    read_split_rows,
    split_csv_text,
    validate_level,
)

SONIC1 = "SonicTheHedgehog-Genesis-v0"
SONIC2 = "SonicTheHedgehog2-Genesis-v0"


def test_game_names_are_normalised_with_or_without_suffix() -> None:
    assert Level("SonicTheHedgehog-Genesis", "GreenHillZone.Act1") == Level(SONIC1, "GreenHillZone.Act1")
    assert Level("SonicTheHedgehog-Genesis", "GreenHillZone.Act1").game == SONIC1


def test_level_str_parse_round_trip_hash_order_pickle() -> None:
    level = Level("SonicTheHedgehog-Genesis", "GreenHillZone.Act1")
    assert str(level) == "SonicTheHedgehog-Genesis-v0/GreenHillZone.Act1"
    assert Level.parse(str(level)) == level
    assert Level.parse("SonicTheHedgehog-Genesis/GreenHillZone.Act1") == level
    assert len({level, Level(SONIC1, "GreenHillZone.Act1")}) == 1
    assert sorted([Level(SONIC1, "MarbleZone.Act1"), level]) == [level, Level(SONIC1, "MarbleZone.Act1")]
    assert pickle.loads(pickle.dumps(level)) == level


@pytest.mark.parametrize("text", ["GreenHillZone.Act1", "/GreenHillZone.Act1", "Sonic/", "a/b/c"])
def test_parse_rejects_malformed_text(text: str) -> None:
    with pytest.raises(LevelError, match="GAME/STATE"):
        Level.parse(text)


def test_unknown_level_names_the_closest_valid_ones() -> None:
    with pytest.raises(LevelError, match=r"closest: GreenHillZone\.Act1"):
        validate_level(Level(SONIC1, "GreenHilZone.Act1"))


def test_unknown_game_names_the_closest_games() -> None:
    with pytest.raises(LevelError, match=r"unknown game.*SonicTheHedgehog-Genesis-v0"):
        validate_level(Level("SonicTheHedgehog-Genesys", "GreenHillZone.Act1"))


def test_states_of_the_installed_integrations() -> None:
    assert len(list_states(SONIC1)) == 17
    assert len(list_states("SonicTheHedgehog2-Genesis")) == 18


def test_shipped_splits_load_and_match_the_reference() -> None:
    atari = ["atari100k-freeway", "atari100k-kungfumaster", "atari100k-roadrunner"]
    assert list_splits() == [*atari, "sonic1-split1", "sonic1-split2", "sonic2-split1", "sonic2-split2"]
    for name in atari:  # one game each, its default flavour, nothing held out (the Atari 100k table)
        game = load_split(name)
        assert len(game.train) == 1 and game.train[0].state == "default" and not game.test
    s1 = load_split("sonic1-split1")
    assert (len(s1.train), len(s1.test), s1.games) == (13, 4, (SONIC1,))
    assert Level(SONIC1, "GreenHillZone.Act2") in s1.test
    s2 = load_split("sonic2-split1")
    assert (len(s2.train), len(s2.test), s2.games) == (15, 3, (SONIC2,))
    for name, game in (("sonic1-split2", SONIC1), ("sonic2-split2", SONIC2)):
        split = load_split(name)
        assert len(split.test) == 4
        assert set(split.train) | set(split.test) == {Level(game, s) for s in list_states(game)}
        split1 = load_split(name.replace("split2", "split1"))
        assert not set(split.test) & set(split1.test)
        zones = {level.state.split(".")[0] for level in split.train}
        assert {level.state.split(".")[0] for level in split.test} <= zones


def test_contest_level_lists() -> None:
    train, validation = load_levels("contest-train"), load_levels("contest-validation")
    assert len(train) == 28 and len(validation) == 7
    assert not set(train) & set(validation)
    with pytest.raises(LevelError, match="without a set column"):
        load_split("contest-train")


def test_a_split_can_be_given_by_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.csv"
    path.write_text(f"game,state,set\n{SONIC1},GreenHillZone.Act1,train\n{SONIC1},MarbleZone.Act1,test\n")
    split = load_split(path)
    assert split.name == "mine"
    assert split.train == (Level(SONIC1, "GreenHillZone.Act1"),)
    assert split.test == (Level(SONIC1, "MarbleZone.Act1"),)


def test_unknown_split_name_lists_the_available_ones() -> None:
    with pytest.raises(LevelError, match=r"no split file 'sonic3-split1'.*sonic1-split1"):
        load_split("sonic3-split1")


def _split_error(tmp_path: Path, body: str) -> str:
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(LevelError) as error:
        load_split(path)
    return str(error.value)


def test_malformed_line_reports_file_and_line(tmp_path: Path) -> None:
    message = _split_error(tmp_path, f"game,state,set\n{SONIC1},GreenHillZone.Act1,train\n{SONIC1},oops\n")
    assert "bad.csv:3: malformed line" in message


def test_bad_set_and_bad_header(tmp_path: Path) -> None:
    assert "bad.csv:2: set must be" in _split_error(
        tmp_path, f"game,state,set\n{SONIC1},GreenHillZone.Act1,dev\n"
    )
    assert "expected the header" in _split_error(
        tmp_path, f"game,level,set\n{SONIC1},GreenHillZone.Act1,train\n"
    )


def test_unknown_level_in_a_file_reports_its_line(tmp_path: Path) -> None:
    message = _split_error(
        tmp_path, f"game,state,set\n{SONIC1},GreenHillZone.Act1,train\n{SONIC1},GreenHill,test\n"
    )
    assert "bad.csv:3: unknown level" in message and "GreenHillZone" in message


def test_level_in_both_sets_and_duplicates(tmp_path: Path) -> None:
    header = f"game,state,set\n{SONIC1},GreenHillZone.Act1,train\n"
    both = _split_error(tmp_path, header + "SonicTheHedgehog-Genesis,GreenHillZone.Act1,test\n")
    assert "bad.csv:3" in both and "in both train (line 2) and test" in both
    twice = _split_error(tmp_path, header + f"{SONIC1},GreenHillZone.Act1,train\n")
    assert "bad.csv:3" in twice and "listed twice (first on line 2)" in twice


def test_split_without_training_levels(tmp_path: Path) -> None:
    assert "no training levels" in _split_error(
        tmp_path, f"game,state,set\n{SONIC1},GreenHillZone.Act1,test\n"
    )


def test_files_that_are_no_split_say_what_they_are(tmp_path: Path) -> None:
    binary = tmp_path / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"game\x00state\x00set\n")
    empty = tmp_path / "empty.csv"
    empty.write_text("\n# only a comment\n")
    bom = tmp_path / "bom.csv"  # what spreadsheet programs write: still a split
    bom.write_text(
        "\ufeffgame,state,set\nSonicTheHedgehog-Genesis,GreenHillZone.Act1,train\n", encoding="utf-8"
    )
    cases = [
        (binary, r"binary\.csv is not a text CSV file \(byte 128 is not UTF-8\)"),
        (nul, r"nul\.csv: expected the header game,state,set on its first line, got 'game\\x00state"),
        (empty, r"empty\.csv is empty \(no header, no levels\); a split file starts with the header"),
        (tmp_path, r"is a folder, not a split file; give a CSV file"),
    ]
    for path, message in cases:
        with pytest.raises(LevelError, match=message):
            load_split(path)
    assert [str(level) for level in load_split(bom).train] == [f"{SONIC1}/GreenHillZone.Act1"]


def test_a_split_written_by_the_codec_reads_back_as_the_same_split(tmp_path: Path) -> None:
    split = load_split("sonic1-split1")
    path = tmp_path / "sonic1-split1.csv"
    path.write_text(split_csv_text(split))
    assert load_split(path) == split
    text = split_csv_text(split).splitlines()
    assert text[0] == ",".join(SPLIT_COLUMNS) and text[1].endswith(",train") and text[-1].endswith(",test")
    assert len(text) == 1 + len(split.train) + len(split.test)


def test_split_rows_are_read_for_format_without_loading_stable_retro(tmp_path: Path) -> None:
    path = tmp_path / "stored.csv"
    path.write_text("game,state,set\nNoSuchGame-v0,Nowhere,train\nNoSuchGame-v0,Elsewhere,test\n")
    code = (
        "import sys; from pathlib import Path; from sonic_rgc.levels import read_split_rows; "
        f"rows = read_split_rows(Path({str(path)!r})); "
        "got = [(r.line, r.state, r.set) for r in rows]; "
        "assert got == [(2, 'Nowhere', 'train'), (3, 'Elsewhere', 'test')], got; "
        "assert 'stable_retro' not in sys.modules, 'stable_retro was imported'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    path.write_text("game,state,set\nNoSuchGame-v0,Nowhere,holdout\n")
    with pytest.raises(LevelError, match=r"stored\.csv:2: set must be one of train, test, got 'holdout'"):
        read_split_rows(path)


def test_an_act_counts_as_completed_from_the_one_threshold_and_an_atari_game_never() -> None:
    sonic = Level(SONIC1, "GreenHillZone.Act1")
    assert COMPLETION_RETURN == ACT_PROGRESS_REWARD - 1
    assert completed(sonic, COMPLETION_RETURN) and not completed(sonic, COMPLETION_RETURN - 0.5)
    assert not completed(Level("ALE/Freeway-v5", "default"), 1e9)


def test_bare_game_drops_only_the_version_suffix() -> None:
    assert bare_game(SONIC1) == "SonicTheHedgehog-Genesis"
    assert bare_game("ALE/Freeway-v5") == "ALE/Freeway"
    assert bare_game("SonicTheHedgehog-Genesis") == "SonicTheHedgehog-Genesis"
