"""Shared fixtures: the Airstriker-based stable-retro test integration (a real Genesis emulator)."""

from __future__ import annotations

import pytest

from sonic_rgc.envs.testing import TestIntegration, build_test_integration


@pytest.fixture(scope="session")
def test_integration(tmp_path_factory: pytest.TempPathFactory) -> TestIntegration:
    """A custom integration (game ``SonicTestGame-Genesis-v0``) built once per session and registered."""
    integration = build_test_integration(tmp_path_factory.mktemp("integrations"))
    integration.register()
    return integration
