"""A stand-in Sonic integration on the Airstriker ROM stable-retro bundles: the real emulator, no Sonic ROM.

* :func:`build_test_integration` makes, in a folder of your choice, a custom stable-retro
  integration from the Airstriker ROM that stable-retro bundles: a copy of the ROM and its data under
  a test game name, a contest-style scenario (``contest.json`` + ``script.lua``) and several save
  states made by playing from ``Level1``. Integration lookup, scenario, ``load_state`` level
  switching, the wrapper stack and subprocess workers then run on a real Genesis emulator.
* :class:`IntegrationEnvFactory` is a picklable ``(level, seed) -> env`` factory for ``EnvWorkers``
  that registers such a custom integration inside each worker process before building the env.

The tests (the ``test_integration`` fixture) and the environment benchmark build it; the scripted fake
environments of the tests live in ``tests/scripted_envs.py``.
"""

from __future__ import annotations

import gzip
import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import stable_retro
import stable_retro.data as retro_data

from sonic_rgc.envs import EnvOptions, make_env
from sonic_rgc.levels import Level, add_integration_path

SOURCE_GAME = "Airstriker-Genesis-v0"
"""The free homebrew ROM stable-retro bundles."""
TEST_GAME = "SonicTestGame-Genesis-v0"
"""The name the test integration registers the Airstriker ROM under."""
GENESIS_BUTTONS = ("B", "A", "MODE", "START", "UP", "DOWN", "LEFT", "RIGHT", "C", "Y", "X", "Z")

_CONTEST_SCRIPT = """\
-- Contest-style done/reward for the Airstriker stand-in (same hooks as Sonic's contest script):
-- one point per frame survived stands in for progress; the episode ends when a life is lost.
data.prev_lives = 3

function contest_done()
    if data.lives < data.prev_lives then
        return true
    end
    data.prev_lives = data.lives
    return false
end

function contest_reward()
    return 1
end
"""
_CONTEST_SCENARIO = {
    "done": {"script": "lua:contest_done"},
    "reward": {"script": "lua:contest_reward"},
    "scripts": ["script.lua"],
}
REWARD_PER_FRAME = 1.0
"""The test scenario's contest reward for every emulated frame (until a life is lost)."""


@dataclass(frozen=True)
class TestIntegration:
    """A custom integration built by :func:`build_test_integration`."""

    __test__ = False  # a data class, not a pytest test class

    path: Path
    """The custom-integrations folder (holds one sub-folder, named after the game)."""
    game: str
    """The registered game name."""
    states: tuple[str, ...]
    """Its save states, the first being Airstriker's own ``Level1``."""

    @property
    def levels(self) -> tuple[Level, ...]:
        """The integration's levels, in ``states`` order."""
        return tuple(Level(self.game, state) for state in self.states)

    def register(self) -> None:
        """Make the integration known to this process (idempotent)."""
        add_integration_path(self.path)

    def env_builder(self, options: EnvOptions | None = None) -> IntegrationEnvFactory:
        """A picklable factory building the full retro stack on this integration, in any process."""
        return IntegrationEnvFactory(str(self.path), options or EnvOptions())


def build_test_integration(
    folder: str | Path, game: str = TEST_GAME, state_frames: Sequence[int] = (100, 200)
) -> TestIntegration:
    """Build and register the Airstriker-based integration ``game`` under ``folder``.

    One extra state is saved after each of ``state_frames`` frames of play from ``Level1`` (holding
    RIGHT + fire; named ``Level1.FrameN``). In Airstriker the ship is first hit about 300 frames
    into Level1 whatever the agent does, so keep the frames below that: a state saved after the
    first lost life would end every episode at once. Creates an emulator: call it when this
    process has none open; it closes it before returning.
    """
    source = Path(retro_data.get_file_path(SOURCE_GAME, "data.json", retro_data.Integrations.STABLE)).parent
    target = Path(folder).resolve() / game
    target.mkdir(parents=True, exist_ok=True)
    for name in ("rom.md", "rom.sha", "data.json", "scenario.json", "Level1.state"):
        shutil.copyfile(source / name, target / name)
    (target / "metadata.json").write_text(json.dumps({"default_state": "Level1"}))
    (target / "contest.json").write_text(json.dumps(_CONTEST_SCENARIO, indent=2))
    (target / "script.lua").write_text(_CONTEST_SCRIPT)
    states = ["Level1", *_save_states(target, sorted(state_frames))]
    integration = TestIntegration(path=target.parent, game=game, states=tuple(states))
    integration.register()
    return integration


def _save_states(target: Path, frames: list[int]) -> list[str]:
    """Hold RIGHT + fire from Level1 and gzip the emulator state at each of ``frames``."""
    env = stable_retro.make(
        SOURCE_GAME, state="Level1", render_mode=None, use_restricted_actions=stable_retro.Actions.ALL
    )
    names = []
    try:
        env.reset()
        right_fire = np.zeros(len(env.buttons), dtype=np.int8)
        right_fire[[env.buttons.index("RIGHT"), env.buttons.index("B")]] = 1
        for frame in range(1, frames[-1] + 1):
            env.step(right_fire)
            if frame in frames:
                name = f"Level1.Frame{frame}"
                with gzip.open(target / f"{name}.state", "wb") as handle:
                    handle.write(env.em.get_state())
                names.append(name)
    finally:
        env.close()
    return names


@dataclass(frozen=True)
class IntegrationEnvFactory:
    """``(level, seed) -> env`` for ``EnvWorkers``: registers a custom integration, then ``make_env``."""

    integration_path: str
    """Folder of custom integrations to register in the process that builds the env."""
    options: EnvOptions = field(default_factory=EnvOptions)
    """Preprocessing options of the stack."""

    def __call__(self, level: Level, seed: int) -> gym.Env:
        add_integration_path(self.integration_path)
        return make_env(level, backend="retro", seed=seed, options=self.options)
