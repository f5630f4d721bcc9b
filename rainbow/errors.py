"""Errors of the Rainbow package that a caller can cause (bad config values, wrong shapes)."""


class RainbowError(ValueError):
    """A bad configuration value or input; the message names the offending option or shape."""
