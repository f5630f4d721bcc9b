"""Level names: which (game, state) pairs exist, their zone and act, and their stable layout seed.

The valid states are the Sonic integrations' states that ship with stable-retro (without ROMs), so the
synthetic backend accepts exactly the names the real one does.
"""

from __future__ import annotations

import difflib
import hashlib
from dataclasses import dataclass
from functools import cache

from sonic_rgc.envs.synthetic.zones import ZONES, ZoneSpec
from sonic_rgc.errors import LevelError

GAMES = ("SonicTheHedgehog-Genesis", "SonicTheHedgehog2-Genesis")
_VERSION_SUFFIX = "-v0"


@dataclass(frozen=True)
class LevelName:
    """A resolved level: the canonical game name (no -v0), the state, its zone spec and act number."""

    game: str
    state: str
    spec: ZoneSpec
    act: int  # 1-based act number (1 for single-act zones such as WingFortressZone)

    @property
    def seed(self) -> int:
        """The layout seed: a stable hash of game and state (identical on every machine and Python)."""
        return level_seed(self.game, self.state)


def canonical_game(game: str) -> str:
    """The game name without the ``-v0`` suffix; a clear error for games the backend cannot play."""
    name = game.removesuffix(_VERSION_SUFFIX)
    if name not in GAMES:
        close = difflib.get_close_matches(name, GAMES, n=2, cutoff=0.5)
        hint = f" Did you mean {' or '.join(close)}?" if close else ""
        raise LevelError(
            f"unknown game {game!r} for the synthetic backend; it plays {', '.join(GAMES)} "
            f"(with or without {_VERSION_SUFFIX}).{hint}"
        )
    return name


@cache
def game_states(game: str) -> tuple[str, ...]:
    """The states of the game's stable-retro integration, sorted (``game`` with or without -v0)."""
    import stable_retro.data

    name = canonical_game(game)
    return tuple(sorted(stable_retro.data.list_states(name + _VERSION_SUFFIX)))


def resolve_level(game: str, state: str) -> LevelName:
    """Check ``state`` against the game's states and return the resolved level, or raise LevelError."""
    name = canonical_game(game)
    states = game_states(name)
    if state not in states:
        close = difflib.get_close_matches(state, states, n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(close)}?" if close else f" Valid states: {', '.join(states)}."
        raise LevelError(f"unknown level {state!r} for {name}.{hint}")
    zone, _, act = state.partition(".Act")
    spec = ZONES.get((name, zone))
    if spec is None:
        raise LevelError(f"level {name}/{state}: zone {zone!r} has no theme in synthetic.zones.ZONES")
    return LevelName(name, state, spec, int(act) if act else 1)


def level_seed(game: str, state: str) -> int:
    """A 64-bit seed from sha256 of ``game/state`` (never Python's salted ``hash``)."""
    digest = hashlib.sha256(f"{canonical_game(game)}/{state}".encode()).digest()
    return int.from_bytes(digest[:8], "little")
