"""Errors of the results code: a folder that holds no results, a sweep that cannot be normalised."""

from __future__ import annotations

from sonic_rgc.errors import SonicRgcError


class ResultsError(SonicRgcError):
    """Results cannot be read or aggregated; the message says what is wrong and what to do."""


class NotASweepError(ResultsError):
    """The folder is neither a sweep directory nor a folder of run directories (or not a run)."""


class NoJointError(ResultsError):
    """No group of runs has Joint runs, so nothing can be normalised (Joint = 1.0)."""


class NoResultsError(ResultsError):
    """The sweep's runs have no evaluation results yet."""
