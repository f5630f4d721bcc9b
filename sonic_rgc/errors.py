"""The project's exception types: errors a user can cause, with messages that say what to do.

The CLI catches :class:`SonicRgcError` (and ``rainbow.RainbowError``), prints the message without a
traceback and exits non-zero.

Option values are checked in one style everywhere in the harness: the ``check_*`` helpers below take
the option's name as the user writes it (``epsilon`` in a curriculum spec, ``--total-steps`` on the
command line), return the value converted to its type, and raise a :class:`ConfigError` that reads
``NAME must be ..., got VALUE``. A rule between two options (``--curve-points`` within
``--total-steps``) is an ``if`` at its place with a message of the same form.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TypeVar

_T = TypeVar("_T")


class SonicRgcError(Exception):
    """Base class for user-facing errors of the harness (bad split, unknown level, missing ROM...)."""


class ConfigError(SonicRgcError, ValueError):
    """An option or config value is out of range; the message names the option."""


class LevelError(SonicRgcError, ValueError):
    """An unknown game or level, or a malformed or inconsistent split file."""


class RomNotFoundError(SonicRgcError, FileNotFoundError):
    """The game's ROM is not imported into stable-retro; the message says how to import it."""


class CheckpointError(SonicRgcError):
    """A checkpoint is missing, corrupt or from another kind of run."""


class EnvFault(SonicRgcError):
    """An environment raised inside ``reset`` or ``step``: a bug or a broken game, not a crash that a
    restart would cure, so the run stops with the level, the worker and the environment's message."""


class PathError(SonicRgcError):
    """A path the user gave cannot be read, created or used as asked (a file where a folder is expected,
    a folder that cannot be created, undecodable bytes...); the message names the path and the problem."""


class LockedError(SonicRgcError):
    """A run or sweep directory is held by another live process (two writers would corrupt its files);
    the message names the holder's PID."""


def _is_integer(value: object) -> bool:
    """Python and NumPy integers, not booleans (``True`` is an ``int`` but no one means it as 1)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_finite_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _noted(note: str) -> str:
    return f" ({note})" if note else ""


def check_positive_int(name: str, value: int, note: str = "") -> int:
    """``value`` as an int >= 1, else a ConfigError naming ``name`` (``note`` says what a value means)."""
    if not _is_integer(value) or value < 1:
        raise ConfigError(f"{name} must be a positive integer{_noted(note)}, got {value!r}")
    return int(value)


def check_non_negative_int(name: str, value: int, note: str = "") -> int:
    """``value`` as an int >= 0, else a ConfigError naming ``name`` (``note``: e.g. what 0 means)."""
    if not _is_integer(value) or value < 0:
        raise ConfigError(f"{name} must be a non-negative integer{_noted(note)}, got {value!r}")
    return int(value)


def check_number(name: str, value: float, *, minimum: float, inclusive: bool) -> float:
    """``value`` as a finite float >= ``minimum`` (> if not ``inclusive``), else a ConfigError naming it."""
    bound = f">= {minimum}" if inclusive else f"> {minimum}"
    if not _is_finite_number(value):
        raise ConfigError(f"{name} must be a finite number {bound}, got {value!r}")
    if not (value >= minimum if inclusive else value > minimum):
        raise ConfigError(f"{name} must be {bound}, got {value}")
    return float(value)


def check_fraction(name: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` as a float in (0, 1] (or [0, 1] with ``allow_zero``), else a ConfigError naming it."""
    interval = "[0, 1]" if allow_zero else "(0, 1]"
    if not _is_finite_number(value):
        raise ConfigError(f"{name} must be a number in {interval}, got {value!r}")
    if not ((value >= 0.0 if allow_zero else value > 0.0) and value <= 1.0):
        raise ConfigError(f"{name} must be in {interval}, got {value}")
    return float(value)


def check_choice(name: str, value: _T, choices: Sequence[_T]) -> _T:
    """``value`` if it is one of ``choices``, else a ConfigError naming ``name`` and listing them."""
    if value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(map(str, choices))}, got {value!r}")
    return value
