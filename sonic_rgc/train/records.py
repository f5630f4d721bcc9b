"""Append-only CSV records of a run (episodes, curriculum probabilities) that survive a SIGKILL.

Rows are flushed as they are written. A checkpoint stores each file's byte size; resuming truncates
the file back to that size, so rows written after the checkpoint (which the resumed run will
write again) and any half-written last line disappear.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


class CsvRecord:
    """One CSV file with a fixed header, appended to row by row."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._fh = open(self.path, "a", encoding="utf-8", newline="")  # noqa: SIM115 (kept open)
        if new:
            self._fh.write(self._format(self.columns))
            self._fh.flush()

    def _format(self, values: Sequence[Any]) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        return buf.getvalue()

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row (missing columns are left empty) and flush it to the OS."""
        self._fh.write(self._format([_cell(row.get(c, "")) for c in self.columns]))
        self._fh.flush()

    def size_bytes(self) -> int:
        """Bytes written so far (what a checkpoint records)."""
        self._fh.flush()
        return self._fh.tell()

    def sync(self) -> None:
        """Force the rows to disk (called before a checkpoint is published)."""
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    @staticmethod
    def truncate(path: Path, size_bytes: int) -> None:
        """Cut ``path`` back to ``size_bytes`` (the size a checkpoint recorded)."""
        if path.exists() and path.stat().st_size > size_bytes:
            with open(path, "r+b") as fh:
                fh.truncate(size_bytes)


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def read_csv(path: Path) -> list[dict[str, str]]:
    """All rows of a record file as dictionaries of strings."""
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))
