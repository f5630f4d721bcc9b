"""The project's exception types: errors a user can cause, with messages that say what to do.

The CLI catches :class:`SonicRgcError` (and ``rainbow.RainbowError``), prints the message without a
traceback and exits non-zero.
"""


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
