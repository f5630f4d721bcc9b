"""Errors of the results code: a folder that holds no results, a sweep that cannot be normalised, files
that are there but damaged."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from sonic_rgc.errors import SonicRgcError


class ResultsError(SonicRgcError):
    """Results cannot be read or aggregated; the message says what is wrong and what to do."""


class NotASweepError(ResultsError):
    """The folder is neither a sweep directory nor a folder of run directories (or not a run)."""


class NoJointError(ResultsError):
    """No group of runs has Joint runs, so nothing can be normalised (Joint = 1.0)."""


class NoResultsError(ResultsError):
    """The sweep's runs have no evaluation results yet."""


class DamagedFilesError(ResultsError):
    """Files of some runs are there but cannot be read: cut short, not text, not the harness's format,
    a JSON of the wrong kind, a score that is not a finite number.

    Every damaged file is named, one line each, and the command stops: a run that cannot be read is
    listed, never skipped, since a table drawn without it would pass for one drawn from every run.
    """

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = tuple(problems)
        if len(self.problems) == 1:
            message = self.problems[0]
        else:
            message = "\n".join(
                [f"{len(self.problems)} damaged files (restore them, or re-run what writes them):"]
                + [f"  {problem}" for problem in self.problems]
            )
        super().__init__(message)


def damaged(path: Path, what: str) -> DamagedFilesError:
    """The error of one damaged file: ``PATH <what is wrong>; <what to do>`` (``what`` reads on from the
    path: ``is not text ...``, ``, line 3: ...``)."""
    return DamagedFilesError([f"{path}{what}" if what.startswith(",") else f"{path} {what}"])
