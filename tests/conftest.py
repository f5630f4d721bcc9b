"""Shared fixtures: the Airstriker-based stable-retro test integration (a real Genesis emulator)."""

from __future__ import annotations

import pytest

from sonic_rgc.envs.airstriker import TestIntegration, build_test_integration


@pytest.fixture(scope="session")
def test_integration(tmp_path_factory: pytest.TempPathFactory) -> TestIntegration:
    """A custom integration (game ``SonicTestGame-Genesis-v0``) built once per session and registered."""
    integration = build_test_integration(tmp_path_factory.mktemp("integrations"))
    integration.register()
    return integration


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (the default, ``-n logical``), start the tests marked slow first: the long
    ones then overlap the short ones instead of running alone at the end. Without workers (``-n 0``)
    the file order stays."""
    if config.pluginmanager.hasplugin("xdist") and config.getoption("numprocesses", None):
        items.sort(key=lambda item: item.get_closest_marker("slow") is None)
