"""The output-folder lock: one campaign at a time in a folder.

A campaign holds an advisory lock (``fcntl.flock``) on ``<out>/.lock`` from the moment it
looks at the folder until it has written its last output, and keeps its process id, host
and start time in the file. A second run on the same folder — another ``--resume``, a
``--force``, a plain run — is refused with that pid and start time instead of writing into
the same checkpoint. The kernel releases the lock when its process ends, however it ends,
so a lock file left behind by a run that was killed is stale: the next run takes it over
and, if it goes on, says so in a :class:`FolderLockWarning` (:meth:`FolderLock.report_stale`).
The file is removed when the campaign ends.
"""

from __future__ import annotations

import datetime
import fcntl
import json
import os
import socket
import warnings
from pathlib import Path

from placement.errors import OutputError

LOCK_NAME = ".lock"


class FolderLockWarning(UserWarning):
    """A stale lock file was taken over, or the folder's filesystem cannot lock."""


def _describe(holder: dict | None) -> str:
    if not holder:
        return "pid unknown"
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, started "
            f"{holder.get('started', '?')}")


def _read(fd: int) -> dict | None:
    """The holder recorded in the lock file (None when empty or unreadable)."""
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


class FolderLock:
    """The lock of output folder ``folder`` (which must exist), as a context manager."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.fd: int | None = None
        self.stale: dict | None = None           # the holder of a lock file left behind

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> bool:
        self.release()
        return False

    def acquire(self) -> None:
        """Take the lock, or raise :class:`OutputError` naming the run that holds it."""
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read(fd)
                os.close(fd)
                raise OutputError(f"{self.folder}: in use by another run ({_describe(holder)}): "
                                  f"wait until it ends, or stop it first") from None
            except OSError as exc:        # a filesystem without locks: say so, run unlocked
                os.close(fd)
                warnings.warn(FolderLockWarning(f"{self.folder}: cannot lock the output folder "
                                               f"({exc.strerror}): runs on it are not kept apart"),
                              stacklevel=2)
                return
            if self._same_file(fd):
                break
            os.close(fd)          # removed (and maybe made again) since opened: once more
        self.stale = _read(fd)
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "started": datetime.datetime.now().isoformat(sep=" ", timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode("utf-8"), 0)
        self.fd = fd

    def report_stale(self) -> None:
        """A :class:`FolderLockWarning` if the lock was taken over from a run that had been
        killed (its lock file was left behind)."""
        if self.stale:
            warnings.warn(FolderLockWarning(f"{self.folder}: took over the lock of a run that "
                                            f"is no longer running ({_describe(self.stale)})"),
                          stacklevel=2)

    def _same_file(self, fd: int) -> bool:
        try:
            return os.fstat(fd).st_ino == os.stat(self.path).st_ino
        except FileNotFoundError:
            return False

    def release(self) -> None:
        """Remove the lock file and let the lock go (removed while held, so that no other
        run can lock the old file after a new one was made)."""
        if self.fd is None:
            return
        self.path.unlink(missing_ok=True)
        os.close(self.fd)
        self.fd = None
