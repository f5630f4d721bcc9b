"""Command-line entry points behind ``scripts/`` and the console scripts.

Every command runs through :func:`guarded`, so an error a user can cause is printed as one line,
without a traceback, and the process exits with status 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

from rainbow.errors import RainbowError
from sonic_rgc.errors import SonicRgcError

T = TypeVar("T")

USER_ERRORS: tuple[type[BaseException], ...] = (SonicRgcError, RainbowError)
"""Exception types whose message is meant for the user (no traceback is shown for these)."""


def guarded(main: Callable[[], T]) -> T:
    """Run ``main()``; on a user error print ``error: <message>`` to stderr and exit with status 2."""
    try:
        return main()
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
