"""make_env's options, backends and the missing-ROM error (no emulator needed)."""

from __future__ import annotations

import pytest

from sonic_rgc.envs import EnvOptions, make_env
from sonic_rgc.envs.retro import rom_available
from sonic_rgc.errors import ConfigError, LevelError, RomNotFoundError
from sonic_rgc.levels import Level

GREEN_HILL = Level("SonicTheHedgehog-Genesis", "GreenHillZone.Act1")


@pytest.mark.skipif(rom_available("SonicTheHedgehog-Genesis"), reason="the Sonic ROM is imported here")
def test_missing_rom_fails_with_the_import_instructions() -> None:
    with pytest.raises(RomNotFoundError) as error:
        make_env(GREEN_HILL, backend="retro")
    message = str(error.value)
    assert "SonicTheHedgehog-Genesis-v0" in message
    assert "python -m stable_retro.import <folder with your ROMs>" in message
    assert "synthetic" in message


def test_rom_available_reports_the_bundled_rom() -> None:
    assert rom_available("Airstriker-Genesis")
    assert rom_available("Airstriker-Genesis-v0")


def test_unknown_level_fails_before_any_emulator() -> None:
    with pytest.raises(LevelError, match=r"no state .GreenHillZone\.Act9.*closest: GreenHillZone\.Act"):
        make_env("SonicTheHedgehog-Genesis/GreenHillZone.Act9", backend="retro")


def test_unknown_backend_and_option() -> None:
    with pytest.raises(ConfigError, match="unknown backend 'nes'"):
        make_env(GREEN_HILL, backend="nes")
    with pytest.raises(ConfigError, match=r"unknown env option.*stickprob"):
        make_env(GREEN_HILL, backend="retro", stickprob=0.1)


@pytest.mark.parametrize(
    ("field", "value"),
    [("sticky_prob", 1.5), ("reward_scale", 0.0), ("frames_per_step", 0), ("time_limit_steps", 0)],
)
def test_options_are_validated(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        EnvOptions(**{field: value})
