"""Rainbow DQN: a standalone package (knows nothing of Sonic, levels or curricula).

The public names load lazily (PEP 562), so ``import rainbow.errors`` or ``rainbow.config`` does not
import torch: command-line tools that only need the error type or the presets start in a fraction of
a second instead of the ~4 s torch takes.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "PRESETS": "rainbow.config",
    "RainbowConfig": "rainbow.config",
    "get_preset": "rainbow.config",
    "RainbowError": "rainbow.errors",
    "RainbowAgent": "rainbow.agent",
    "Update": "rainbow.agent",
    "replay_for": "rainbow.agent",
    "resolve_device": "rainbow.agent",
    "NoisyLinear": "rainbow.networks",
    "RainbowNetwork": "rainbow.networks",
    "categorical_projection": "rainbow.projection",
    "ReplayBatch": "rainbow.replay",
    "ReplayBuffer": "rainbow.replay",
    "SumTree": "rainbow.sumtree",
    "UpdateSchedule": "rainbow.schedule",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'rainbow' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
