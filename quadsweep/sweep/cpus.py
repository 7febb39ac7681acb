"""Binding a process's threads to CPUs: a trial of the embedded runtime on CPUs of its own,
and the dry run's rate timed on one CPU as such a trial runs.

A one-CPU trial still has more threads than its one: JAX's CPU client sizes its pools from
the CPUs the process may use, and torch's and XLA's workers spin for a while before they
sleep. Unbound, those threads run on the other cores beside the trial's own and bill it
there, and they take those cores from the trial next to it. Bound before JAX starts, a
trial bills less CPU and less wall time, and trains the same parameters bit for bit
(``bench/cpu_binding.py``; docs/bill.md, "Trials on CPUs of their own").

Which CPUs are whose is kept in lock files of the machine's temp dir, one per CPU, held with
``flock`` for as long as a trial runs: every sweep on the machine (of the same user) sees
the same claims, and a process that dies gives its CPUs back with its file descriptors. A
claim given back removes its file (and the temp dir's lock dir once it is empty), so a
sweep leaves nothing in the temp dir. A trial that finds too few free CPUs runs unbound, as
before. On a cluster the sweep binds nothing: its nodes' CPUs are shared in ways one node's
lock files do not know (containers with their own temp dirs, quotas without CPU sets). Where
the OS cannot bind (macOS, Windows), nothing is bound."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None

CAN_BIND = hasattr(os, "sched_setaffinity") and fcntl is not None


LOCK_DIR_VARIABLE = "QUADSWEEP_CPU_LOCKS"


def lock_dir() -> Path:
    """Where the machine's CPU claims are kept: ``$QUADSWEEP_CPU_LOCKS`` (say, a dir that the
    containers of one host all mount), else one dir of the temp dir per user (another user's
    files are not ours to lock)."""
    named = os.environ.get(LOCK_DIR_VARIABLE)
    return Path(named) if named else Path(tempfile.gettempdir()) / f"quadsweep-cpus-{os.getuid()}"


def bind_threads(cpus: set[int]) -> None:
    """Every thread of this process bound to ``cpus``; threads started later inherit it."""
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            os.sched_setaffinity(int(tid), cpus)


@contextlib.contextmanager
def on_one_cpu() -> Iterator[None]:
    """Every thread of this process on one of its CPUs while the block runs, and back to what
    it had after: a rate measured so is the rate of a bound trial (``bench/rate_binding.py``).
    Claims nothing: the dry run measures for a moment, in its own process."""
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    allowed = os.sched_getaffinity(0)
    bind_threads({min(allowed)})
    try:
        yield
    finally:
        bind_threads(allowed)


def _lock_path(directory: Path, cpu: int) -> Path:
    return directory / f"cpu{cpu}.lock"


def _claim(cpu: int, directory: Path) -> int | None:
    """A file descriptor holding ``cpu``'s lock, or None when another process holds it."""
    path = _lock_path(directory, cpu)
    for _ in range(8):  # the last holder may unlink the file between our open and our lock
        directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        except FileNotFoundError:  # the dir was removed meanwhile
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return None
        try:
            current = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            return fd
        os.close(fd)  # we locked a file its holder had unlinked: the claim is the new file's
    return None


def _release(cpu: int, fd: int, directory: Path, remove_dir: bool) -> None:
    """Give ``cpu`` back and leave nothing behind: the file goes while we still hold it (a
    process that locks the old file after us sees it gone, and claims afresh), then the
    lock, then the dir if it is the temp dir's and empty."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(_lock_path(directory, cpu))
    os.close(fd)
    if remove_dir:
        with contextlib.suppress(OSError):  # another claim's file is there, or the dir is gone
            directory.rmdir()


@contextlib.contextmanager
def claimed_cpus(count: int, directory: Path | None = None) -> Iterator[frozenset[int]]:
    """``count`` CPUs of this process's set that no other trial on the machine holds, every
    thread bound to them while the block runs, and all given back after. Yields the CPUs
    bound, or an empty set (nothing bound) when fewer than ``count`` are free or the OS
    cannot bind."""
    if not CAN_BIND:
        yield frozenset()
        return
    remove_dir = directory is None and LOCK_DIR_VARIABLE not in os.environ  # the temp dir's own
    directory = directory or lock_dir()
    allowed = os.sched_getaffinity(0)
    held: dict[int, int] = {}
    try:
        for cpu in sorted(allowed):
            if len(held) == count:
                break
            if (fd := _claim(cpu, directory)) is not None:
                held[cpu] = fd
        if len(held) < count:
            for cpu, fd in held.items():
                _release(cpu, fd, directory, remove_dir)
            held.clear()
            yield frozenset()
            return
        bind_threads(set(held))
        try:
            yield frozenset(held)
        finally:
            bind_threads(allowed)
    finally:
        for cpu, fd in held.items():
            _release(cpu, fd, directory, remove_dir)
