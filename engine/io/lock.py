"""One writer per run file: ``RUN.h5.lock`` beside it, held for the writer's whole life.

A SWMR writer gives up HDF5's own file lock (readers must be able to open the file), so
two writers, or a resume of a live run, would corrupt each other's file. `RunLock` takes
an exclusive ``flock`` on ``<file>.lock`` and writes the holder's host, PID and start time
into it. ``flock`` is released by the kernel when the holder dies, even by SIGKILL, so a
lock file that can be locked is *stale*: its holder is gone, the next writer takes it over
and says so (`RunLock.stale`). A lock that cannot be taken names the live process.
Readers (``inspect``, ``plot``, `open_run`) never take the lock.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
import warnings
from pathlib import Path

from ..errors import Note, RunFileError


def lock_path(path: str | Path) -> Path:
    """The lock file of run file ``path``: ``<path>.lock``."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


def holder(path: str | Path) -> dict | None:
    """Who holds (or last held) the lock of ``path``: host, pid, started, command; None
    when there is no lock file or it is unreadable."""
    try:
        return parse_holder(lock_path(path).read_bytes())
    except OSError:
        return None


def parse_holder(raw: bytes) -> dict | None:
    """A lock file's contents as we write them (a JSON object), else None: a lock file may
    hold anything (another tool's, a damaged one), and only its lock counts."""
    try:
        info = json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        return None
    return info if isinstance(info, dict) else None


def describe(info: dict | None) -> str:
    """'PID 123 on host since 2026-12-15 11:30:00' (or 'an unknown process')."""
    if not info:
        return "an unknown process"
    try:
        since = " since " + time.strftime("%Y-%m-%d %H:%M:%S",
                                          time.localtime(float(info.get("started", 0))))
    except (TypeError, ValueError, OverflowError, OSError):
        since = ""
    return f"PID {info.get('pid')!s:.20} on {info.get('host')!s:.64}{since}"


def busy(path: str | Path, advice: str) -> RunFileError:
    """The error for ``path`` being written by a live process (named from its lock file)."""
    return RunFileError(f"{path}: being written by {describe(holder(path))}; {advice}")


def is_live(path: str | Path) -> bool:
    """True while a process holds the lock of ``path`` (a writer is running)."""
    lp = lock_path(path)
    try:
        fd = os.open(lp, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


class RunLock:
    """The exclusive writer lock of one run file (``acquire`` … ``release``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.file = lock_path(self.path)
        self._fd: int | None = None
        self.stale: str | None = None  #: set by `acquire` when it took over a stale lock

    def acquire(self) -> RunLock:
        """Take the lock, or raise `RunFileError` naming the live writer."""
        while True:
            try:
                fd = os.open(self.file, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise RunFileError(f"{self.path}: cannot create its lock file {self.file} "
                                   f"({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise busy(self.path, f"lock {self.file}; wait for that run to end or stop "
                           "it first") from None
            try:  # a holder that released and unlinked meanwhile: lock the new file
                same = os.fstat(fd).st_ino == os.stat(self.file).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        old = os.read(fd, 4096)
        if old.strip():
            info = parse_holder(old)
            self.stale = (f"{self.file}: stale lock of {describe(info)} (that process is gone, "
                          "killed or crashed); taken over")
            warnings.warn(self.stale, Note, stacklevel=2)
        mine = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(mine).encode(), 0)
        os.fsync(fd)
        self._fd = fd
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self._fd is None:
            return
        try:
            self.file.unlink()
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None
