"""Rainbow DQN: a standalone package (knows nothing of Sonic, levels or curricula)."""

from rainbow.errors import RainbowError

__all__ = ["RainbowError"]
