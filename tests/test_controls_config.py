"""The controls config's vocabulary comes from the harness's own: its methods are the curricula."""

from __future__ import annotations

from sonic_rgc.controls.config import METHODS
from sonic_rgc.curricula.registry import CURRICULA


def test_the_methods_are_the_registered_curricula_and_the_oracle() -> None:
    assert (*CURRICULA, "oracle") == METHODS
