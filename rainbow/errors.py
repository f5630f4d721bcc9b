"""Errors of the Rainbow package that a caller can cause (bad config values, wrong shapes), and the
checks that raise them for option values.

The checks have the shape of the harness's own (``sonic_rgc.errors``; this package imports nothing of
it): each takes the option's name, returns the value converted to its type, and raises a
:class:`RainbowError` that reads ``NAME must be ..., got VALUE``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TypeVar

_T = TypeVar("_T")


class RainbowError(ValueError):
    """A bad configuration value or input; the message names the offending option or shape."""


def _require(ok: bool, name: str, requirement: str, value: object) -> None:
    if not ok:
        raise RainbowError(f"{name} must be {requirement}, got {value!r}")


def _integer(value: object) -> bool:
    """Python ints only, not booleans: a config is saved as JSON, which takes no NumPy integer."""
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def check_positive_int(name: str, value: int) -> int:
    """``value`` as an int >= 1, else a RainbowError naming ``name``."""
    _require(_integer(value) and value >= 1, name, "a positive integer", value)
    return int(value)


def check_non_negative_int(name: str, value: int) -> int:
    """``value`` as an int >= 0, else a RainbowError naming ``name``."""
    _require(_integer(value) and value >= 0, name, "a non-negative integer", value)
    return int(value)


def check_number(name: str, value: float, *, minimum: float, inclusive: bool) -> float:
    """``value`` as a finite float >= ``minimum`` (> if not ``inclusive``), else a RainbowError naming it."""
    above = _finite(value) and (value >= minimum if inclusive else value > minimum)
    _require(above, name, f"a finite number {'>=' if inclusive else '>'} {minimum}", value)
    return float(value)


def check_fraction(name: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` as a float in (0, 1] (or [0, 1] with ``allow_zero``), else a RainbowError naming it."""
    inside = _finite(value) and (value >= 0.0 if allow_zero else value > 0.0) and value <= 1.0
    _require(inside, name, "in [0, 1]" if allow_zero else "in (0, 1]", value)
    return float(value)


def check_choice(name: str, value: _T, choices: Sequence[_T]) -> _T:
    """``value`` if it is one of ``choices``, else a RainbowError naming ``name`` and listing them."""
    _require(value in choices, name, f"one of {', '.join(map(str, choices))}", value)
    return value
