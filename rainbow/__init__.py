"""Rainbow DQN: a standalone package (knows nothing of Sonic, levels or curricula)."""

from rainbow.agent import RainbowAgent, resolve_device
from rainbow.config import PRESETS, RainbowConfig, get_preset
from rainbow.errors import RainbowError
from rainbow.networks import NoisyLinear, RainbowNetwork
from rainbow.projection import categorical_projection
from rainbow.replay import ReplayBatch, ReplayBuffer
from rainbow.sumtree import SumTree

__all__ = [
    "PRESETS",
    "NoisyLinear",
    "RainbowAgent",
    "RainbowConfig",
    "RainbowError",
    "RainbowNetwork",
    "ReplayBatch",
    "ReplayBuffer",
    "SumTree",
    "categorical_projection",
    "get_preset",
    "resolve_device",
]
