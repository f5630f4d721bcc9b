"""File-system helpers: atomic writes, directory locks, and user-path errors that say what is wrong.

Every writer goes to a temporary file in the destination's folder, fsyncs it, and renames it over the
destination (``os.replace`` is atomic on POSIX and Windows), then fsyncs the folder so the rename
survives a crash. A process killed mid-write leaves its temporary file (``.<name>.<random>.tmp``) behind;
:func:`partial_writes` finds those so the next writer, holding the folder's lock, can remove them.

:class:`DirLock` is an OS file lock (``flock``) on ``<folder>/.sonic-rgc.lock``: the kernel releases it
when its process exits, however it exits (SIGKILL included), so a crash never leaves a folder locked,
unlike a marker file.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from sonic_rgc.errors import LockedError, PathError

TMP_SUFFIX = ".tmp"
"""Suffix of the temporary files of :func:`atomic_open` (their names also start with a dot)."""

LOCK_FILE = ".sonic-rgc.lock"
"""The file :class:`DirLock` locks inside the folder it guards (it holds the holder's PID)."""

_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)
"""The errors of a full disk (or a spent quota)."""


class DiskFullError(PathError):
    """An atomic write ran out of disk space. Nothing was replaced (the write goes to a temporary file,
    removed again), so the message names the file and says to free space, then ``advice``."""

    def __init__(self, path: Path, reason: str, advice: str = "run the command again") -> None:
        self.path, self.reason = path, reason
        super().__init__(
            f"no space left on the device to write {path} ({reason}); the write was abandoned and nothing "
            f"was replaced: free some space, then {advice}"
        )


def _no_space(exc: BaseException) -> OSError | None:
    """The full-disk OSError behind ``exc``, if any: a writer such as ``torch.save`` reports it as its
    own error, and closing the file then fails again, so it can sit anywhere in the chain."""
    seen: set[int] = set()
    pending: list[BaseException | None] = [exc]
    while pending:
        current = pending.pop()
        if current is None or id(current) in seen:
            continue
        seen.add(id(current))
        if isinstance(current, OSError) and current.errno in _NO_SPACE:
            return current
        pending += [current.__cause__, current.__context__]
    return None


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; on success rename it to ``path``.

    If the body raises, the temporary file is removed and ``path`` is left as it was; a full disk is
    a :class:`DiskFullError` naming ``path`` (one line, where it used to be a chain of tracebacks).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files; mode must be 'w' or 'wb', not {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=TMP_SUFFIX, dir=target.parent)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": ""})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp_name, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp_name, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        full = _no_space(exc)
        if full is not None:
            raise DiskFullError(target, os_reason(full)) from None
        raise
    _fsync_dir(target.parent)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    """Persist a rename in ``folder`` (a no-op where directories cannot be opened, e.g. Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w") as fh:
        fh.write(text)


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=str) + "\n")


def atomic_write_with(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> None:
    """Call ``write(binary_file)`` and publish the result at ``path`` atomically (e.g. torch.save)."""
    with atomic_open(path, "wb") as fh:
        write(fh)


def is_partial_write(name: str) -> bool:
    """Whether a file name is that of an :func:`atomic_open` temporary file (``.<name>.<random>.tmp``)."""
    return name.startswith(".") and name.endswith(TMP_SUFFIX)


def partial_writes(folder: str | os.PathLike[str]) -> list[Path]:
    """Temporary files that :func:`atomic_open` left in ``folder`` when its process died mid-write."""
    root = Path(folder)
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if is_partial_write(p.name) and p.is_file())


def os_reason(exc: OSError) -> str:
    """The human part of an OSError (``Permission denied``), without Python's repr noise."""
    return exc.strerror or str(exc) or type(exc).__name__


def _blocking_file(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` (or ``path`` itself) that is not a folder, if any."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return None if candidate.is_dir() else candidate
    return None


def ensure_dir(path: str | os.PathLike[str], what: str) -> Path:
    """Create folder ``path`` (and its parents) if needed; a :class:`PathError` naming ``what`` if it cannot
    be one (a file is in the way, no permission, a read-only or virtual file system such as /proc)."""
    folder = Path(path)
    blocking = _blocking_file(folder)
    if blocking == folder:
        raise PathError(f"{what} {folder} exists and is not a folder (a file?); give a folder path")
    if blocking is not None:
        raise PathError(f"cannot create {what} {folder}: {blocking} exists and is not a folder (a file?)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PathError(f"cannot create {what} {folder}: {os_reason(exc)}; choose another folder") from None
    return folder


class DirLock:
    """An exclusive lock on a folder, held from :meth:`acquire` until :meth:`release` or process exit.

    It is an ``flock`` on ``<folder>/.sonic-rgc.lock`` (not inherited by subprocesses: the descriptor is
    close-on-exec). A second process asking for it gets a :class:`LockedError` naming the holder's PID,
    read from the file, which the holder rewrites when it takes the lock. Use as a context manager.
    """

    def __init__(self, folder: str | os.PathLike[str], what: str) -> None:
        self.folder = Path(folder)
        self.what = what
        self.path = self.folder / LOCK_FILE
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> DirLock:
        """Take the lock (the folder must exist), or raise LockedError at once if a live process has it."""
        if self._fd is not None:
            return self
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise PathError(f"cannot lock {self.what} {self.folder}: {os_reason(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise PathError(f"cannot lock {self.what} {self.folder}: {os_reason(exc)}") from None
            holder = self._holder()
            who = f"process {holder}" if holder else "another process"
            stop = f"kill {holder}" if holder else "stop it"
            raise LockedError(
                f"{self.what} {self.folder} is in use by {who} (it holds {self.path}); wait for it to "
                f"finish or stop it ({stop}), then run the command again"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def _holder(self) -> int | None:
        """The PID in the lock file; the holder writes it just after locking, so wait briefly for it."""
        for _ in range(20):
            try:
                text = self.path.read_text(encoding="ascii", errors="replace").strip()
            except OSError:
                return None
            if text.isdigit():
                return int(text)
            time.sleep(0.05)
        return None

    def release(self) -> None:
        """Let the lock go (closing the descriptor releases the flock; the file stays, harmlessly)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DirLock:
        return self.acquire()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()
