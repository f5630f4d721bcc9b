"""Option checks shared by the curricula: each raises a ConfigError that names the option."""

from __future__ import annotations

import math

import numpy as np

from sonic_rgc.errors import ConfigError


def _is_number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def check_fraction(name: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` as a float in (0, 1] (or [0, 1] with ``allow_zero``), else a ConfigError naming it."""
    interval = "[0, 1]" if allow_zero else "(0, 1]"
    if not _is_number(value) or not math.isfinite(value):
        raise ConfigError(f"{name}: must be a number in {interval}, got {value!r}")
    low_ok = value >= 0.0 if allow_zero else value > 0.0
    if not (low_ok and value <= 1.0):
        raise ConfigError(f"{name}: must be in {interval}, got {value}")
    return float(value)


def check_positive_int(name: str, value: int) -> int:
    """``value`` as an int >= 1, else a ConfigError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"{name}: must be an integer >= 1, got {value!r}")
    return int(value)


def check_seed(seed: int) -> int:
    """``seed`` as an int >= 0, else a ConfigError."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed: must be a non-negative integer, got {seed!r}")
    return int(seed)


def check_number(name: str, value: float, *, minimum: float, inclusive: bool) -> float:
    """``value`` as a finite float >= ``minimum`` (> if not ``inclusive``), else a ConfigError naming it."""
    bound = f">= {minimum}" if inclusive else f"> {minimum}"
    if not _is_number(value) or not math.isfinite(value):
        raise ConfigError(f"{name}: must be a finite number {bound}, got {value!r}")
    if not (value >= minimum if inclusive else value > minimum):
        raise ConfigError(f"{name}: must be {bound}, got {value}")
    return float(value)
