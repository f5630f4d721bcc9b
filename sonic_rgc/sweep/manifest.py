"""A stored run's manifest: which files it holds, their sizes and SHA-256, and which run it is.

A results store is committed and restored on other machines, where a run found under the right name
counts as done and is never trained again. A name proves neither that the files are the ones exported
(a truncated ``episodes.csv`` reads as a shorter run) nor that the run is the one a plan asks for (a
split of the same file stem but other levels, another curriculum, budget or seed). So every store
writes, last, one manifest per run: the files with their sizes and hashes (what was exported) and the
run's identity (what it is), and a reader checks both before it trusts the run. The manifests live
outside the runs' folders (``<store>/manifests/<run>.json``), so a stored run keeps the run
directory's layout.

This module is the part both stores share (the Figure 2 sweep's, :mod:`sonic_rgc.sweep.store`, and
the controls track's, :mod:`sonic_rgc.controls.sweep`): reading files without following symbolic
links (a link inside a store could make an export write, or a restore read, outside it), the
manifest's format, checks of what a file without a manifest can still be checked for, and the
removal of temporary files an interrupted export left.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import stat
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from sonic_rgc.errors import PathError, SonicRgcError
from sonic_rgc.fsutil import atomic_write_json, is_partial_write, os_reason

MANIFESTS = "manifests"
"""The store's folder of manifests, beside ``runs/``."""

MANIFEST_FORMAT = 1
"""The manifest's format (``format`` in the file); a reader refuses one it does not know."""

UNCOMPARED = ("commit",)
"""Identity keys recorded for provenance but not compared: the same run may be trained by newer code."""


class DamagedRunError(SonicRgcError):
    """A stored run cannot be trusted (a file missing, truncated, changed, a link, a bad manifest); the
    message says which file and how, in one line. The store does not use such a run: it trains it
    again and exports the new one over it."""


@dataclass(frozen=True)
class FileEntry:
    """One file of a stored run: its path in the run's folder (POSIX), size and SHA-256."""

    path: str
    size: int
    sha256: str


@dataclass(frozen=True)
class Manifest:
    """What a stored run is (``identity``) and holds (``files``, in the order they are restored)."""

    identity: dict[str, Any]
    files: tuple[FileEntry, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": MANIFEST_FORMAT,
            "identity": self.identity,
            "files": [{"path": f.path, "size": f.size, "sha256": f.sha256} for f in self.files],
        }

    @classmethod
    def from_dict(cls, data: Any, where: Path) -> Manifest:
        """The manifest in ``data`` (read from ``where``), or a DamagedRunError saying what is wrong."""
        if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise DamagedRunError(f"{where} is not a manifest of format {MANIFEST_FORMAT} (found {found!r})")
        identity, files = data.get("identity"), data.get("files")
        if not isinstance(identity, dict) or not isinstance(files, list):
            raise DamagedRunError(f"{where} lacks its identity or its file list")
        entries = []
        for item in files:
            try:
                entry = FileEntry(str(item["path"]), int(item["size"]), str(item["sha256"]))
            except (KeyError, TypeError, ValueError):
                raise DamagedRunError(f"{where} has a malformed file entry {str(item)[:80]!r}") from None
            check_relative(entry.path, where)
            entries.append(entry)
        return cls(identity, tuple(entries))

    @classmethod
    def seal(cls, identity: dict[str, Any], files: dict[str, bytes]) -> Manifest:
        """The manifest of ``files`` (path -> content, in restore order) as the run ``identity``."""
        entries = tuple(FileEntry(path, len(data), sha256(data)) for path, data in files.items())
        return cls(identity, entries)


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def check_relative(path: str, where: Path) -> PurePosixPath:
    """``path`` as a relative POSIX path that stays inside its folder, else a DamagedRunError."""
    parts = PurePosixPath(path).parts
    if not parts or path.startswith("/") or "\\" in path or any(p in ("", ".", "..") for p in parts):
        raise DamagedRunError(f"{where} lists {path!r}, which is not a file inside the run's folder")
    return PurePosixPath(path)


def check_no_link(root: Path, relative: PurePosixPath | str, what: str) -> Path:
    """``root / relative``, after checking that neither it nor a folder between it and ``root`` is a
    symbolic link (a PathError naming the link otherwise); ``root`` itself is the user's choice."""
    path = Path(root)
    for part in PurePosixPath(relative).parts:
        path = path / part
        if path.is_symlink():
            raise PathError(
                f"{what}: {path} is a symbolic link (to {os.readlink(path)}); a results store holds only "
                "plain folders and files, so nothing is read or written through it: replace it with the "
                "real folder or file"
            )
    return path


def read_plain(root: Path, relative: str, what: str) -> bytes:
    """The bytes of the regular file ``root / relative``, never through a symbolic link; a
    DamagedRunError when it is missing, a link, or not a file."""
    try:
        path = check_no_link(root, relative, what)
    except PathError as exc:
        raise DamagedRunError(str(exc)) from None
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except FileNotFoundError:
        raise DamagedRunError(f"{what}: {relative} is missing") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise DamagedRunError(f"{what}: {relative} is a symbolic link") from None
        raise DamagedRunError(f"{what}: cannot read {relative}: {os_reason(exc)}") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise DamagedRunError(f"{what}: {relative} is not a plain file")
        return fh.read()


def read_manifest(path: Path) -> Manifest | None:
    """The manifest at ``path``, None when there is none, a DamagedRunError when it cannot be trusted."""
    if not path.exists() and not path.is_symlink():
        return None
    data = read_plain(path.parent, path.name, "manifest")
    try:
        return Manifest.from_dict(json.loads(data.decode("utf-8")), path)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DamagedRunError(f"{path} is corrupt ({str(exc).splitlines()[0][:120]})") from None


def write_manifest(path: Path, manifest: Manifest) -> None:
    atomic_write_json(path, manifest.to_dict())


def read_verified(folder: Path, manifest: Manifest, what: str) -> dict[str, bytes]:
    """Every file the manifest lists, read from ``folder`` and checked against its size and hash."""
    files: dict[str, bytes] = {}
    for entry in manifest.files:
        data = read_plain(folder, entry.path, what)
        if len(data) != entry.size:
            raise DamagedRunError(
                f"{what}: {entry.path} has {len(data):,} bytes, its manifest says {entry.size:,}"
            )
        if sha256(data) != entry.sha256:
            raise DamagedRunError(f"{what}: {entry.path} differs from its manifest (SHA-256 mismatch)")
        files[entry.path] = data
    return files


def identity_difference(stored: dict[str, Any], planned: dict[str, Any]) -> str | None:
    """How a stored run's identity differs from the planned one, as a phrase, or None when it is the
    same run (the UNCOMPARED keys aside)."""
    for key in planned:
        if key not in UNCOMPARED and stored.get(key) != planned[key]:
            return f"its {key} is {_shown(stored.get(key))}, the plan's {_shown(planned[key])}"
    return None


def _shown(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, str) else value
    return text if len(text) <= 80 else text[:77] + "..."


def check_json(relative: str, data: bytes, what: str) -> Any:
    """The parsed JSON of a stored file, or a DamagedRunError (a truncated JSON file does not parse)."""
    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DamagedRunError(
            f"{what}: {relative} does not parse ({str(exc).splitlines()[0][:100]})"
        ) from None


def check_csv(
    relative: str,
    data: bytes,
    what: str,
    columns: tuple[str, ...] | None = None,
    *,
    older_headers: tuple[tuple[str, ...], ...] = (),
) -> list[list[str]]:
    """The rows of a stored CSV file after its header, or a DamagedRunError: not text, no header (or
    not ``columns``, nor one of the ``older_headers`` earlier versions wrote), a row of another width,
    or a last line cut short (every writer ends a row with a newline, so a file cut mid-row ends
    without one)."""
    try:
        text = data.decode("utf-8")
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise DamagedRunError(f"{what}: {relative} is not a readable CSV file ({exc})") from None
    if not rows or not text.endswith("\n"):
        raise DamagedRunError(
            f"{what}: {relative} is {'empty' if not rows else 'cut short (its last line has no end)'}"
        )
    header, body = rows[0], rows[1:]
    if columns is not None and tuple(header) != columns and tuple(header) not in older_headers:
        raise DamagedRunError(
            f"{what}: {relative} has the header {','.join(header)[:80]!r}, not {','.join(columns)!r}"
        )
    for number, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise DamagedRunError(
                f"{what}: {relative} line {number} has {len(row)} fields, its header {len(header)}"
            )
    return body


def find_links(root: Path) -> list[Path]:
    """Symbolic links anywhere under ``root`` (not followed)."""
    links = []
    for folder, dirs, files in os.walk(root):
        for name in [*dirs, *files]:
            if os.path.islink(os.path.join(folder, name)):
                links.append(Path(folder, name))
    return sorted(links)


def refuse_links(root: Path, what: str) -> None:
    """A PathError naming the first symbolic link under ``root``, if there is one."""
    links = find_links(root)
    if links:
        check_no_link(root, links[0].relative_to(root).as_posix(), what)


def remove_partial_writes(root: Path) -> list[Path]:
    """Remove the temporary files that interrupted atomic writes left anywhere under ``root`` (the
    caller holds the store's lock, so no writer is using them); the paths removed."""
    removed = []
    for folder, _, files in os.walk(root):
        for name in files:
            path = Path(folder, name)
            if is_partial_write(name) and not path.is_symlink():
                path.unlink(missing_ok=True)
                removed.append(path)
    return sorted(removed)
