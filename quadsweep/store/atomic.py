"""Every file the store writes goes through here: written to a temporary name in the same
directory and renamed over the target, so a reader never sees half a file; an exclusive
lock for the writers that must not meet; and a full disk as one error that says where and
how much (:class:`DiskFull`), whichever write met it.

A write that fails leaves no temporary file behind, and the target as it was: what a
reader or a resume finds is always a whole file, old or new.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


class DiskFull(OSError):
    """A write failed for lack of space. Not bad input and not a bug: the sweep stops, with
    one line naming the filesystem and what it needs, and the same command resumes it once
    there is room."""

    bad_input = True  # the CLI's one line, without a traceback (quadsweep.cli.errors)
    exit_code = 4

    def __init__(self, path: Path, needed: int | None, what: str = "a file"):
        self.path, self.needed, self.what = Path(path), needed, what
        super().__init__(errno.ENOSPC, self.describe())

    def describe(self) -> str:
        where = _existing(self.path)
        mount = _mount_point(where)
        free = shutil.disk_usage(where).free
        need = f"about {_size(self.needed)} more" if self.needed else "more"
        return (
            f"no space left on the filesystem of {where} (mounted at {mount}): {_size(free)} free, "
            f"{need} needed to write {self.what}; free some space, then run the same command again to resume"
        )

    def __str__(self) -> str:
        return self.describe()

    def __reduce__(self):  # across Ray's process boundary
        return (DiskFull, (self.path, self.needed, self.what))

    def message(self) -> str:
        """What crosses from a worker to the driver: the path, the size, what was written."""
        return json.dumps({"path": str(self.path), "needed": self.needed, "what": self.what})

    @classmethod
    def from_message(cls, text: str) -> DiskFull:
        data = json.loads(text)
        return cls(Path(data["path"]), data["needed"], data["what"])


def _existing(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _mount_point(path: Path) -> Path:
    path = path.resolve()
    while not os.path.ismount(path) and path != path.parent:
        path = path.parent
    return path


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def is_no_space(exc: BaseException) -> bool:
    """An OSError for lack of space, or a library's error that says so (DuckDB's does)."""
    if isinstance(exc, OSError) and exc.errno in NO_SPACE:
        return True
    return "no space left on device" in str(exc).lower()


@contextmanager
def no_space_is(path: Path, needed: int | None = None, what: str = "a file") -> Iterator[None]:
    """Inside the block, a failure for lack of space becomes :class:`DiskFull` about ``path``."""
    try:
        yield
    except DiskFull:
        raise
    except Exception as exc:
        if is_no_space(exc):
            raise DiskFull(path, needed, what) from exc
        raise


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


@contextmanager
def replacing(path: Path, needed: int | None = None, what: str = "a file", tmp: Path | None = None):
    """Yield a temporary path beside ``path``; rename it over ``path`` when the block ends.
    On any failure the temporary file goes and ``path`` is left as it was."""
    path = Path(path)
    tmp = tmp or _tmp(path)
    try:
        with no_space_is(path, needed, what):
            path.parent.mkdir(parents=True, exist_ok=True)
            yield tmp
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_parquet(table: pa.Table, path: Path) -> None:
    with replacing(path, table.nbytes, f"{Path(path).name}") as tmp:
        pq.write_table(table, tmp)


def write_text(path: Path, text: str) -> None:
    with replacing(path, len(text.encode()), f"{Path(path).name}") as tmp:
        tmp.write_text(text)


def write_bytes(path: Path, data: bytes) -> None:
    with replacing(path, len(data), f"{Path(path).name}") as tmp:
        tmp.write_bytes(data)


@contextmanager
def exclusive_lock(path: Path):
    """Hold an exclusive ``flock`` on ``path`` (created if missing), across processes; the
    kernel drops it when its holder dies."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
