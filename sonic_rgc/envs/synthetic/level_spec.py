"""What the synthetic backend makes of a level's name: its zone (theme and knobs), act and layout seed.

The valid states are the Sonic integrations' states that ship with stable-retro (without ROMs), so the
synthetic backend accepts exactly the names the real one does. Names are spelled as
:class:`sonic_rgc.levels.Level` spells them (stable-retro's ``-v0`` names; the contest's bare names
are accepted and normalised).
"""

from __future__ import annotations

import difflib
import hashlib
from dataclasses import dataclass
from functools import cache

from sonic_rgc.envs.synthetic.zones import ZONES, ZoneSpec
from sonic_rgc.errors import LevelError
from sonic_rgc.levels import bare_game, list_states, normalise_game

GAMES = ("SonicTheHedgehog-Genesis-v0", "SonicTheHedgehog2-Genesis-v0")
"""The games the synthetic backend plays, as stable-retro names them."""


@dataclass(frozen=True)
class LevelSpec:
    """A resolved level: the game (stable-retro's name), the state, its zone and act number."""

    game: str
    state: str
    zone_spec: ZoneSpec
    act: int
    """1-based act number (1 for single-act zones such as WingFortressZone)."""

    @property
    def seed(self) -> int:
        """The layout seed: a stable hash of game and state (identical on every machine and Python)."""
        return level_seed(self.game, self.state)


def synthetic_game(game: str) -> str:
    """stable-retro's name of ``game``, or a clear error for games the backend cannot play."""
    name = normalise_game(game)
    if name not in GAMES:
        bare = [bare_game(g) for g in GAMES]
        close = difflib.get_close_matches(bare_game(name), bare, n=2, cutoff=0.5)
        hint = f" Did you mean {' or '.join(close)}?" if close else ""
        raise LevelError(
            f"unknown game {game!r} for the synthetic backend; it plays {', '.join(bare)} "
            f"(with or without -v0).{hint}"
        )
    return name


@cache
def game_states(game: str) -> tuple[str, ...]:
    """The states of the game's stable-retro integration, sorted (``game`` with or without -v0)."""
    return tuple(list_states(synthetic_game(game)))


def resolve_level(game: str, state: str) -> LevelSpec:
    """Check ``state`` against the game's states and return the resolved level, or raise LevelError."""
    name = synthetic_game(game)
    states = game_states(name)
    if state not in states:
        close = difflib.get_close_matches(state, states, n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(close)}?" if close else f" Valid states: {', '.join(states)}."
        raise LevelError(f"unknown level {state!r} for {name}.{hint}")
    zone, _, act = state.partition(".Act")
    spec = ZONES.get((bare_game(name), zone))
    if spec is None:
        raise LevelError(f"level {name}/{state}: zone {zone!r} has no theme in synthetic.zones.ZONES")
    return LevelSpec(name, state, spec, int(act) if act else 1)


def level_seed(game: str, state: str) -> int:
    """A 64-bit seed from sha256 of ``GAME/STATE`` with the game's bare name (the contest's spelling,
    which every layout was generated from; never Python's salted ``hash``)."""
    digest = hashlib.sha256(f"{bare_game(synthetic_game(game))}/{state}".encode()).digest()
    return int.from_bytes(digest[:8], "little")
