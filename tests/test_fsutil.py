"""Atomic writes (whole files or nothing, with the permissions a plain open() would give), directory
locks that a killed process cannot leave behind, and folder creation errors that name the path."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from sonic_rgc.errors import LockedError, PathError
from sonic_rgc.fsutil import LOCK_FILE, DirLock, atomic_open, atomic_write_json, ensure_dir, partial_writes

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}
HOLD_LOCK = """
import sys, time
from sonic_rgc.fsutil import DirLock
lock = DirLock(sys.argv[1], "run directory").acquire()
print("locked", flush=True)
time.sleep(60)
"""


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "results.json"
    atomic_write_json(target, {"a": 1})
    with pytest.raises(RuntimeError), atomic_open(target, "w") as fh:
        fh.write("half")
        raise RuntimeError("killed mid-write")
    assert target.read_text().replace(" ", "").replace("\n", "") == '{"a":1}'
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def test_written_files_follow_the_umask_not_mkstemps_0600(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        atomic_write_json(tmp_path / "shared.json", {"a": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "shared.json").stat().st_mode) == 0o644


def test_a_held_directory_lock_is_refused_with_the_holders_pid_until_released(tmp_path: Path) -> None:
    first = DirLock(tmp_path, "sweep directory").acquire()
    with pytest.raises(LockedError, match=rf"sweep directory {tmp_path} is in use by process {os.getpid()}"):
        DirLock(tmp_path, "sweep directory").acquire()  # flock conflicts even within one process
    first.release()
    with DirLock(tmp_path, "sweep directory") as again:
        assert again.held
    assert not again.held


def test_the_kernel_releases_the_lock_of_a_killed_process(tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(tmp_path)], stdout=subprocess.PIPE, text=True, env=ENV
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        with pytest.raises(LockedError, match=rf"in use by process {holder.pid} "):
            DirLock(tmp_path, "run directory").acquire()
    finally:
        holder.send_signal(signal.SIGKILL)  # no cleanup code runs: only the kernel can release it
        holder.wait()
    with DirLock(tmp_path, "run directory"):
        assert (tmp_path / LOCK_FILE).read_text().strip() == str(os.getpid())


def test_ensure_dir_says_what_is_in_the_way(tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("x")
    with pytest.raises(PathError, match=r"sweep directory .*a-file exists and is not a folder"):
        ensure_dir(tmp_path / "a-file", "sweep directory")
    with pytest.raises(PathError, match=r"cannot create --out-dir .*a-file/sub: .*a-file exists and is not"):
        ensure_dir(tmp_path / "a-file" / "sub", "--out-dir")
    with pytest.raises(PathError, match=r"cannot create --out-dir /proc/sonic-rgc-test"):
        ensure_dir("/proc/sonic-rgc-test", "--out-dir")
    assert ensure_dir(tmp_path / "new" / "deep", "--out-dir").is_dir()


def test_partial_writes_are_the_temporary_files_a_killed_writer_leaves(tmp_path: Path) -> None:
    atomic_write_json(tmp_path / "done.json", {"a": 1})
    with pytest.raises(KeyboardInterrupt), atomic_open(tmp_path / "ckpt.pt", "wb") as fh:
        fh.write(b"half")
        (leftover,) = tmp_path.glob(".ckpt.pt.*.tmp")  # what a SIGKILL here would leave behind
        raise KeyboardInterrupt
    assert partial_writes(tmp_path) == []  # an exception cleans up after itself...
    leftover.write_bytes(b"half")  # ...a kill does not
    (tmp_path / "notes.tmp").write_text("not ours: no leading dot")
    assert partial_writes(tmp_path) == [leftover]
