"""Levels (game + save state) and split files: the curriculum's arms and what is held out.

A :class:`Level` is a plain value. Game names are accepted as the contest's CSV files spell them
(``SonicTheHedgehog-Genesis``) or as stable-retro 1.0.1 does (``SonicTheHedgehog-Genesis-v0``) and
are normalised to the installed stable-retro's name. Split files are CSVs in ``splits/``
(``game,state,set`` with ``set`` in ``train``/``test``); loading validates every row against the
installed integrations, so a typo fails at start-up with a message, not hours into a run. This
module is the one split codec: :func:`split_csv_text` writes what :func:`load_split` reads, and
:func:`read_split_rows` reads a stored run's ``split.csv`` without the integrations (the results
package draws from stores on machines without ROMs; stable-retro is imported only to validate).

A level counts as *completed* when its contest return reaches :data:`COMPLETION_RETURN`.

Atari games (the ``ale`` backend) are levels too: the game is gymnasium's ALE id
(``ALE/Freeway-v5``; ``ALE/Freeway`` gets the ``-v5``) and the state is its *flavour* (Machado et al.
2018): ``default``, ``mode<M>``, ``difficulty<D>`` or ``mode<M>-difficulty<D>``, validated against
the game's own available modes and difficulties (:func:`ale_flavour`).
"""

from __future__ import annotations

import csv
import difflib
import functools
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from sonic_rgc.errors import LevelError

if TYPE_CHECKING:
    from stable_retro.data import Integrations

SPLITS_DIR = Path(__file__).resolve().parent.parent / "splits"
"""The repository's ``splits/`` folder, where bare split names are looked up."""

_VERSION_SUFFIX = re.compile(r"-v\d+$")
SPLIT_COLUMNS = ("game", "state", "set")
"""The header of a split file (and of a run's ``split.csv``)."""
SPLIT_SETS = ("train", "test")
"""The values of a split file's ``set`` column."""
LEVEL_LIST_COLUMNS = ("game", "state")
"""The header of a plain level list (the contest's ``contest-train.csv``)."""

ACT_PROGRESS_REWARD = 9000.0
"""The contest's reward for the progress across a whole act (``script.lua`` of the Sonic
integrations; up to 1,000 more is the time bonus)."""
COMPLETION_RETURN = ACT_PROGRESS_REWARD - 1.0
"""A contest return this high means the act was finished (one point below the act's progress reward
absorbs float rounding of the summed rewards)."""

ALE_PREFIX = "ALE/"
"""Game names of this form are Atari games of ale-py (gymnasium ids ``ALE/<Game>-v5``)."""
ALE_VERSION = "v5"
"""The ALE environment version whose settings the ``ale`` backend builds on (ale-py's ``-v5``)."""
ALE_DEFAULT_FLAVOUR = "default"
"""The flavour of an Atari level that plays the game's default mode and difficulty."""
_ALE_FLAVOUR = re.compile(r"^(?:mode(?P<mode>\d+))?-?(?:difficulty(?P<difficulty>\d+))?$")


def is_ale_game(game: str) -> bool:
    """Whether ``game`` names an Atari game of the ``ale`` backend (``ALE/<Game>-v5``)."""
    return game.strip().startswith(ALE_PREFIX)


def bare_game(game: str) -> str:
    """``game`` without its ``-vN`` version suffix: the contest's spelling, and the key under which
    stored results match levels whatever stable-retro version wrote them."""
    return _VERSION_SUFFIX.sub("", game.strip())


def integrations() -> Integrations:
    """Where games are looked up: stable-retro's bundled integrations plus any added custom paths."""
    import stable_retro.data as retro_data

    return retro_data.Integrations.CUSTOM


def completed(level: Level, game_return: float) -> bool:
    """Whether an episode of ``level`` with this game return finished the act (an Atari game has no
    end to reach, so its episodes never count as completed)."""
    return not is_ale_game(level.game) and game_return >= COMPLETION_RETURN


def add_integration_path(path: str | os.PathLike[str]) -> None:
    """Make the custom integrations in folder ``path`` (one sub-folder per game) known to this process.

    Idempotent. Subprocess workers must call it again themselves (stable-retro keeps the list per
    process).
    """
    import stable_retro.data as retro_data

    folder = str(Path(path).resolve())
    retro_data.Integrations._init()
    if folder not in retro_data.Integrations.CUSTOM_PATHS:
        retro_data.Integrations.add_custom_path(folder)


def _integration_dir(game: str) -> str | None:
    """The folder of ``game``'s integration, or None when no integration of that name is installed."""
    import stable_retro.data as retro_data

    data_file = retro_data.get_file_path(game, "data.json", integrations())
    return os.path.dirname(data_file) if data_file else None


def normalise_game(game: str) -> str:
    """The installed stable-retro's name for ``game`` (adds ``-v0`` where the integration has it).

    Names of games that are not installed are returned with the ``-v0`` suffix stable-retro 1.0.1
    gives every game, so that equal levels compare equal; :func:`validate_level` rejects them.
    """
    game = game.strip()
    if is_ale_game(game):
        return game if _VERSION_SUFFIX.search(game) else f"{game}-{ALE_VERSION}"
    if _integration_dir(game) is not None or _VERSION_SUFFIX.search(game):
        return game
    return f"{game}-v0"


def list_games() -> list[str]:
    """Every game with an installed integration (with or without its ROM)."""
    import stable_retro.data as retro_data

    games = set()
    for folder in integrations().paths:
        root = os.path.join(retro_data.path(), folder)
        if os.path.isdir(root):
            games.update(name for name in os.listdir(root) if _integration_dir(name) is not None)
    return sorted(games)


def list_states(game: str) -> list[str]:
    """The save states (levels) the installed integration of ``game`` has, sorted."""
    import stable_retro.data as retro_data

    return sorted(set(retro_data.list_states(normalise_game(game), integrations())))


@dataclass(frozen=True, order=True)
class Level:
    """One level: a game and a save state of it, e.g. ``SonicTheHedgehog-Genesis-v0/GreenHillZone.Act1``."""

    game: str
    """stable-retro game name, normalised on construction (``-v0`` added where needed)."""
    state: str
    """Save-state name inside the game's integration (``GreenHillZone.Act1``)."""

    def __post_init__(self) -> None:
        if not self.game.strip() or not self.state.strip():
            raise LevelError(f"a level needs a game and a state, got game={self.game!r} state={self.state!r}")
        object.__setattr__(self, "game", normalise_game(self.game))
        object.__setattr__(self, "state", self.state.strip())

    def __str__(self) -> str:
        return f"{self.game}/{self.state}"

    @classmethod
    def parse(cls, text: str) -> Level:
        """Parse ``GAME/STATE`` (the form ``str(level)`` prints; an Atari game's own ``ALE/`` prefix
        is part of its game, so the state is what follows the last ``/``)."""
        game, sep, state = text.strip().rpartition("/")
        if not sep or not game or not state or ("/" in game and not is_ale_game(game)):
            raise LevelError(f"cannot parse level {text!r}: expected GAME/STATE, e.g. {EXAMPLE_LEVEL}")
        return cls(game, state)


EXAMPLE_LEVEL = "SonicTheHedgehog-Genesis-v0/GreenHillZone.Act1"


def _closest(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=3, cutoff=0.5) or choices[:3]
    return ", ".join(close) if close else "(none)"


@dataclass(frozen=True)
class AleFlavour:
    """An Atari level's game settings: the ROM, and the mode and difficulty (None = the game's default)."""

    rom: str
    """ale-py's ROM id (``freeway``), as gymnasium's registry names it."""
    mode: int | None
    difficulty: int | None


def _ale_ids() -> list[str]:
    import ale_py
    import gymnasium as gym

    gym.register_envs(ale_py)
    return sorted(k for k in gym.registry if is_ale_game(k) and k.endswith(f"-{ALE_VERSION}"))


@functools.cache
def ale_game_settings(game: str) -> tuple[str, tuple[int, ...], tuple[int, ...], int]:
    """(ROM id, available modes, available difficulties, size of the minimal action set) of an Atari
    game; LevelError naming the closest games when ale-py has no game of that name."""
    try:
        ids = _ale_ids()
    except ImportError:
        raise LevelError(
            f"{game} is an Atari game, and ale-py is not installed; run scripts/setup.sh (it installs "
            "ale-py, which ships the ROMs)"
        ) from None
    if game not in ids:
        names = [name.removeprefix(ALE_PREFIX) for name in ids]
        wanted = game.removeprefix(ALE_PREFIX)
        raise LevelError(
            f"unknown Atari game {game!r}: ale-py has no ROM of that name "
            f"(closest: {_closest(wanted, names)}; all {len(ids)}: ALE/<Game>-{ALE_VERSION})"
        )
    import gymnasium as gym
    from ale_py import ALEInterface, LoggerMode, roms

    rom = gym.spec(game).kwargs["game"]
    ALEInterface.setLoggerMode(LoggerMode.Error)
    ale = ALEInterface()
    ale.loadROM(roms.get_rom_path(rom))
    modes = tuple(int(m) for m in ale.getAvailableModes())
    difficulties = tuple(int(d) for d in ale.getAvailableDifficulties())
    return rom, modes, difficulties, len(ale.getMinimalActionSet())


def ale_flavour(level: Level) -> AleFlavour:
    """The ROM, mode and difficulty of an Atari level; LevelError naming the valid ones otherwise."""
    rom, modes, difficulties, _ = ale_game_settings(level.game)
    match = None if level.state == ALE_DEFAULT_FLAVOUR else _ALE_FLAVOUR.match(level.state)
    if level.state != ALE_DEFAULT_FLAVOUR and (match is None or not any(match.groupdict().values())):
        raise LevelError(
            f"unknown flavour {level.state!r} of {level.game}: write {ALE_DEFAULT_FLAVOUR}, mode<M>, "
            f"difficulty<D> or mode<M>-difficulty<D> (modes {_listed(modes)}, difficulties "
            f"{_listed(difficulties)})"
        )
    values = match.groupdict() if match else {}
    mode = None if values.get("mode") is None else int(values["mode"])
    difficulty = None if values.get("difficulty") is None else int(values["difficulty"])
    if mode is not None and mode not in modes:
        raise LevelError(f"{level}: {level.game} has no mode {mode}; its modes are {_listed(modes)}")
    if difficulty is not None and difficulty not in difficulties:
        raise LevelError(
            f"{level}: {level.game} has no difficulty {difficulty}; its difficulties are "
            f"{_listed(difficulties)}"
        )
    return AleFlavour(rom, mode, difficulty)


def _listed(values: tuple[int, ...]) -> str:
    return ", ".join(str(v) for v in values)


def validate_level(level: Level) -> None:
    """Raise LevelError unless the installed integrations (or ale-py) have ``level``'s game and state."""
    if is_ale_game(level.game):
        ale_flavour(level)
        return
    if _integration_dir(level.game) is None:
        raise LevelError(
            f"unknown game {level.game!r}: stable-retro has no integration of that name "
            f"(closest: {_closest(level.game, list_games())})"
        )
    states = list_states(level.game)
    if level.state not in states:
        raise LevelError(
            f"unknown level {level}: {level.game} has no state {level.state!r} "
            f"(closest: {_closest(level.state, states)})"
        )


@dataclass(frozen=True)
class Split:
    """A named pair of disjoint level sets: what the agent trains on and what it is evaluated on."""

    name: str
    """The split's name (its file's stem, e.g. ``sonic1-split1``)."""
    train: tuple[Level, ...]
    """Training levels, in file order."""
    test: tuple[Level, ...] = field(default=())
    """Held-out test levels, in file order."""

    @property
    def games(self) -> tuple[str, ...]:
        """The games the split's levels come from, sorted."""
        return tuple(sorted({level.game for level in self.train + self.test}))


def list_splits() -> list[str]:
    """Names of the split files (``game,state,set``) in the repository's ``splits/`` folder."""
    return sorted(path.stem for path in SPLITS_DIR.glob("*.csv") if "set" in read_split_header(path))


def list_level_files() -> list[str]:
    """Names of every CSV in ``splits/``: the split files and the contest's plain level lists."""
    return sorted(path.stem for path in SPLITS_DIR.glob("*.csv"))


def _csv_lines(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, stripped cells) of the non-empty, non-comment rows of ``path``.

    A file that cannot be read or is not UTF-8 text (a binary file given by mistake) is a LevelError
    naming it, not a traceback from the csv module.
    """
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            lines = list(enumerate(csv.reader(handle), start=1))
    except UnicodeDecodeError as exc:
        raise LevelError(
            f"{path} is not a text CSV file (byte {exc.start} is not UTF-8); a split file is a CSV "
            "with the header game,state,set"
        ) from None
    except csv.Error as exc:
        raise LevelError(f"{path} is not a readable CSV file ({exc}); a split file is a text CSV") from None
    except OSError as exc:
        raise LevelError(f"cannot read split file {path}: {exc.strerror or exc}") from None
    return [(n, [cell.strip() for cell in row]) for n, row in lines if row and not row[0].startswith("#")]


def read_split_header(name_or_path: str | os.PathLike[str]) -> list[str]:
    """The header of a split file or level list (a name in ``splits/`` or a path; [] when empty)."""
    content = _csv_lines(_resolve(name_or_path))
    return content[0][1] if content else []


def _resolve(name_or_path: str | os.PathLike[str]) -> Path:
    text = os.fspath(name_or_path)
    looks_like_path = text.endswith(".csv") or os.sep in text or (os.altsep and os.altsep in text)
    path = Path(text) if looks_like_path else SPLITS_DIR / f"{text}.csv"
    if path.is_dir():
        raise LevelError(
            f"{path} is a folder, not a split file; give a CSV file (game,state,set) or a split name "
            f"from {SPLITS_DIR}: {', '.join(list_splits()) or '(none)'}"
        )
    if not path.is_file():
        raise LevelError(
            f"no split file {text!r} (looked for {path}); available in {SPLITS_DIR}: "
            f"{', '.join(list_level_files()) or '(none)'}; or pass the path of a CSV file"
        )
    return path


class SplitRow(NamedTuple):
    """One level row of a split file or level list, as written (not yet checked against stable-retro)."""

    line: int
    """The row's line number in its file (1 is the header)."""
    game: str
    state: str
    set: str
    """``train`` or ``test`` (``train`` for every row of a plain level list)."""


def read_split_rows(path: Path, columns: tuple[str, ...] = SPLIT_COLUMNS) -> list[SplitRow]:
    """The rows of a split file (or, with ``LEVEL_LIST_COLUMNS``, a level list), checked for format
    only: the header, the number of non-empty cells, the set. LevelError naming the file and line
    otherwise. Needs no integration installed, so stored runs' splits read anywhere."""
    content = _csv_lines(path)
    if not content or tuple(content[0][1]) != columns:
        line, got = (content[0][0], ",".join(content[0][1])) if content else (1, "an empty file")
        raise LevelError(f"{path}:{line}: expected the header {','.join(columns)}, got {got}")
    rows: list[SplitRow] = []
    for number, cells in content[1:]:
        where = f"{path}:{number}"
        if len(cells) != len(columns) or not all(cells):
            raise LevelError(
                f"{where}: malformed line {','.join(cells)!r}: expected {len(columns)} non-empty values "
                f"({','.join(columns)})"
            )
        which = cells[2] if len(columns) == len(SPLIT_COLUMNS) else SPLIT_SETS[0]
        if which not in SPLIT_SETS:
            raise LevelError(f"{where}: set must be one of {', '.join(SPLIT_SETS)}, got {which!r}")
        rows.append(SplitRow(number, cells[0], cells[1], which))
    return rows


def _read_levels(path: Path, columns: tuple[str, ...]) -> list[tuple[Level, str]]:
    """(level, set) of every row of ``path``, validated against the integrations, without duplicates."""
    levels: list[tuple[Level, str]] = []
    seen: dict[Level, tuple[int, str]] = {}
    for row in read_split_rows(path, columns):
        where = f"{path}:{row.line}"
        level = Level(row.game, row.state)
        try:
            validate_level(level)
        except LevelError as error:
            raise LevelError(f"{where}: {error}") from None
        if level in seen:
            first_line, first_set = seen[level]
            if first_set == row.set:
                raise LevelError(f"{where}: {level} is listed twice (first on line {first_line})")
            raise LevelError(f"{where}: {level} is in both {first_set} (line {first_line}) and {row.set}")
        seen[level] = (row.line, row.set)
        levels.append((level, row.set))
    return levels


def split_csv_text(split: Split) -> str:
    """``split`` as a split file: the header, then one ``game,state,set`` line per level (training
    levels first), as a run's ``split.csv`` holds it and :func:`load_split` reads it back."""
    rows = [(lvl, "train") for lvl in split.train] + [(lvl, "test") for lvl in split.test]
    lines = [",".join(SPLIT_COLUMNS), *(f"{lvl.game},{lvl.state},{which}" for lvl, which in rows)]
    return "\n".join(lines) + "\n"


def load_split(name_or_path: str | os.PathLike[str]) -> Split:
    """Load and validate a split: a bare name (``sonic1-split1``) from ``splits/``, or a CSV path."""
    path = _resolve(name_or_path)
    header = read_split_header(path)
    if not header:
        raise LevelError(
            f"{path} is empty (no header, no levels); a split file starts with the header "
            "game,state,set and lists one level per line, e.g. "
            "SonicTheHedgehog-Genesis,GreenHillZone.Act1,train"
        )
    if "set" not in header and header[:2] != ["game", "state"]:
        raise LevelError(
            f"{path}: expected the header game,state,set on its first line, got {','.join(header)[:80]!r}; "
            "a split file is a text CSV of game,state,set rows"
        )
    if "set" not in header:
        raise LevelError(
            f"{path} lists levels without a set column (game,state); a split needs game,state,set "
            f"with set in train/test (load_levels reads plain level lists); "
            f"splits: {', '.join(list_splits())}"
        )
    rows = _read_levels(path, SPLIT_COLUMNS)
    train = tuple(level for level, which in rows if which == "train")
    test = tuple(level for level, which in rows if which == "test")
    if not train:
        raise LevelError(f"{path}: the split has no training levels (no row with set=train)")
    return Split(name=path.stem, train=train, test=test)


def load_levels(name_or_path: str | os.PathLike[str]) -> tuple[Level, ...]:
    """Load and validate a plain level list (``game,state``), e.g. the contest's ``contest-train``."""
    path = _resolve(name_or_path)
    return tuple(level for level, _ in _read_levels(path, LEVEL_LIST_COLUMNS))
