"""The stable-retro backend: a real Genesis emulator, headless, with the contest scenario.

stable-retro allows one emulator per process; switching level within a game is ``load_state`` +
``reset`` on the same emulator. The Sonic integrations ship with stable-retro but the ROMs do not,
so a missing ROM is a user error with instructions, not a traceback.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import stable_retro
import stable_retro.data as retro_data

from sonic_rgc.errors import RomNotFoundError
from sonic_rgc.levels import Level, integrations, normalise_game, validate_level

CONTEST_SCENARIO = "contest"
"""The scenario with the contest's reward and done (``contest.json`` + ``script.lua``)."""

IMPORT_COMMAND = "python -m stable_retro.import <folder with your ROMs>"


def rom_available(game: str) -> bool:
    """Whether ``game``'s ROM is imported into stable-retro (so the retro backend can run it)."""
    try:
        retro_data.get_romfile_path(normalise_game(game), integrations())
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

    Besides ``step``, it offers *blind* frames for the frame skip (``step_blind`` + ``observe``, see
    :class:`~sonic_rgc.envs.wrappers.StochasticFrameSkip`): a frame skip throws away the screens of
    all but the last frame of an agent step, and fetching a 224x320x3 screen, looking up every
    ``info`` variable and re-encoding the button array in Python are what ``RetroEnv.step`` adds to
    the emulation itself.
    """

    def __init__(self, env: stable_retro.RetroEnv, level: Level) -> None:
        super().__init__(env)
        self.game = level.game
        self.buttons: list[str] = list(env.buttons)
        self._retro: stable_retro.RetroEnv = env.unwrapped
        self._masks: dict[tuple[str, tuple[int, ...], bytes], np.ndarray] = {}
        self._fallback: tuple[np.ndarray, dict[str, Any]] | None = None

    def load_state(self, state: str) -> None:
        validate_level(Level(self.game, state))
        self.env.unwrapped.load_state(state, integrations())

    @property
    def can_step_blind(self) -> bool:
        """Whether ``step_blind`` skips the screen (the RetroEnv directly below, one player, no movie
        recording, no window); otherwise it falls back to a full ``step``, so it is always correct
        to call."""
        raw = self._retro
        return self.env is raw and raw.players == 1 and raw.movie is None and raw.render_mode != "human"

    def _mask(self, action: Any) -> np.ndarray:
        """The button mask ``RetroEnv.step`` would set for ``action``, computed once per distinct
        action by stable-retro's own ``action_to_array`` (a pure function of the action)."""
        array = np.asarray(action)
        key = (array.dtype.str, array.shape, array.tobytes())
        mask = self._masks.get(key)
        if mask is None:
            mask = self._masks[key] = self._retro.action_to_array(action)[0]
        return mask

    def step_blind(self, action: Any) -> tuple[float, bool, bool]:
        """Emulate one frame like ``step`` does, but return only ``(reward, terminated, truncated)``.

        The screen and ``info`` of that frame are not fetched; :meth:`observe` fetches them, equal to
        what ``step`` would have returned, for the frame the agent sees.
        """
        raw = self._retro
        if not self.can_step_blind:
            obs, reward, terminated, truncated, info = self.env.step(action)
            self._fallback = (obs, info)
            return reward, terminated, truncated
        if raw.img is None and raw.ram is None:
            raise RuntimeError("Please call env.reset() before env.step()")
        self._fallback = None
        raw.em.set_button_mask(self._mask(action), 0)
        raw.em.step()
        raw.data.update_ram()
        return raw.data.current_reward(), bool(raw.data.is_done()), False

    def observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation and ``info`` of the last frame emulated by :meth:`step_blind`."""
        if self._fallback is not None:
            return self._fallback
        return self._retro._update_obs(), dict(self._retro.data.lookup_all())


def make_retro_env(level: Level, *, scenario: str | None = None) -> RetroLevelEnv:
    """Create the raw stable-retro env of ``level``: headless, one frame per step, MultiBinary(12).

    ``scenario`` defaults to ``contest`` where the integration has one (the contest reward and done),
    else the game's default ``scenario``. All buttons are passed through unfiltered
    (``Actions.ALL``): the discretizer already restricts the agent to the contest's 7 combinations.
    """
    validate_level(level)
    _require_rom(level.game)
    if scenario is None:
        has_contest = CONTEST_SCENARIO in retro_data.list_scenarios(level.game, integrations())
        scenario = CONTEST_SCENARIO if has_contest else "scenario"
    env = stable_retro.make(
        level.game,
        state=level.state,
        scenario=scenario,
        inttype=integrations(),
        use_restricted_actions=stable_retro.Actions.ALL,
        render_mode=None,
    )
    return RetroLevelEnv(env, level)
