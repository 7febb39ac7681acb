"""One owner per out dir: a running sweep holds an exclusive ``flock`` on ``<out>/.sweep.lock``
for its lifetime, with its host and pid written inside.

The kernel drops the lock when the process dies, however it dies (``kill -9`` included), so
a stale file never blocks the next run; a second sweep on a live out dir is refused at once.
``flock`` needs a filesystem that honours it across the machines that share the out dir
(local disks, and NFSv4 or Lustre on most clusters).
"""

from __future__ import annotations

import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from quadsweep.errors import InputError
from quadsweep.store.outdir import OutDir


class OutDirBusy(InputError):
    """Another live sweep owns the out dir (bad input: one line, no traceback)."""


@contextmanager
def own_out_dir(out: Path) -> Iterator[None]:
    """Hold the out dir for this process; :class:`OutDirBusy` naming the owner otherwise."""
    out.mkdir(parents=True, exist_ok=True)
    path = OutDir(out).owner_lock
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutDirBusy(
                f"{out}: a sweep is already running on this out dir ({_read(path) or 'owner unknown'}); "
                "wait for it, or stop it, before running another"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"host {socket.gethostname()} pid {os.getpid()}".encode())
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def live_owner(out: Path) -> str | None:
    """``host H pid P`` of the live sweep owning ``out``, or None when no sweep holds it."""
    path = OutDir(out).owner_lock
    if not path.exists():
        return None
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read(path) or "owner unknown"
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _read(path: Path) -> str:
    try:
        return path.read_text().strip()
    except OSError:
        return ""
