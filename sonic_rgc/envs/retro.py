"""The stable-retro backend: a real Genesis emulator, headless, with the contest scenario.

stable-retro allows one emulator per process; switching level within a game is ``load_state`` +
``reset`` on the same emulator. The Sonic integrations ship with stable-retro but the ROMs do not,
so a missing ROM is a user error with instructions, not a traceback.
"""

from __future__ import annotations

import gymnasium as gym
import stable_retro
import stable_retro.data as retro_data

from sonic_rgc.errors import RomNotFoundError
from sonic_rgc.levels import INTEGRATIONS, Level, normalise_game, validate_level

CONTEST_SCENARIO = "contest"
"""The scenario with the contest's reward and done (``contest.json`` + ``script.lua``)."""

IMPORT_COMMAND = "python -m stable_retro.import <folder with your ROMs>"


def rom_available(game: str) -> bool:
    """Whether ``game``'s ROM is imported into stable-retro (so the retro backend can run it)."""
    try:
        retro_data.get_romfile_path(normalise_game(game), INTEGRATIONS)
    except FileNotFoundError:
        return False
    return True


def _require_rom(game: str) -> None:
    if not rom_available(game):
        raise RomNotFoundError(
            f"the ROM of {game} is not imported into stable-retro (its integration and states ship "
            f"with stable-retro, the ROM does not). If you own the game, import it with\n"
            f"    {IMPORT_COMMAND}\n"
            f"which copies every ROM in that folder whose checksum matches a known game. "
            f"Without the ROM, use the synthetic backend (backend='synthetic')."
        )


class RetroLevelEnv(gym.Wrapper):
    """A stable-retro env that loads states from the project's integration paths (incl. custom ones).

    ``load_state(state)`` validates the state and loads it for the next ``reset``; ``buttons`` is the
    console's button list (Genesis: B, A, MODE, START, UP, DOWN, LEFT, RIGHT, C, Y, X, Z).
    """

    def __init__(self, env: stable_retro.RetroEnv, level: Level) -> None:
        super().__init__(env)
        self.game = level.game
        self.buttons: list[str] = list(env.buttons)

    def load_state(self, state: str) -> None:
        validate_level(Level(self.game, state))
        self.env.unwrapped.load_state(state, INTEGRATIONS)


def make_retro_env(level: Level, *, scenario: str | None = None) -> RetroLevelEnv:
    """Create the raw stable-retro env of ``level``: headless, one frame per step, MultiBinary(12).

    ``scenario`` defaults to ``contest`` where the integration has one (the contest reward and done),
    else the game's default ``scenario``. All buttons are passed through unfiltered
    (``Actions.ALL``): the discretizer already restricts the agent to the contest's 7 combinations.
    """
    validate_level(level)
    _require_rom(level.game)
    if scenario is None:
        has_contest = CONTEST_SCENARIO in retro_data.list_scenarios(level.game, INTEGRATIONS)
        scenario = CONTEST_SCENARIO if has_contest else "scenario"
    env = stable_retro.make(
        level.game,
        state=level.state,
        scenario=scenario,
        inttype=INTEGRATIONS,
        use_restricted_actions=stable_retro.Actions.ALL,
        render_mode=None,
    )
    return RetroLevelEnv(env, level)
