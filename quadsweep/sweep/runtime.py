"""The Ray runtime a sweep runs on, and its lifecycle: an embedded local runtime by default
(its token, its temp dir inside the out dir within the socket-path budget, folded away
after), or an existing cluster; the watchdog that ends the sweep in one line when the
runtime dies; and Ray's own disk-full noise said once. The driver loop is
:mod:`quadsweep.sweep.orchestrate`.
"""

from __future__ import annotations

import _thread
import errno
import hashlib
import logging
import os
import secrets
import shutil
import stat
import tempfile
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from quadsweep.store.outdir import OutDir

QUIET_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_AIR_NEW_OUTPUT": "0",
    "RAY_CHDIR_TO_TRIAL_DIR": "0",
    "TUNE_DISABLE_AUTO_CALLBACK_LOGGERS": "1",
}
# Ray's Unix sockets live at <temp dir>/session_<date>_<time>_<usec>_<pid>/sockets/<name> and
# must fit in 107 bytes; the longest name is plasma_store, the longest pid has 7 digits.
_SOCKET_SUFFIX = len("/session_2026-12-14_10-45-48_796820_4194304/sockets/plasma_store")
_SOCKET_ROOM = 107 - _SOCKET_SUFFIX


def auth_token(out: Path) -> Path:
    """The embedded cluster's token, under the out dir: authentication stays on, and the
    user's home directory is not touched."""
    token = OutDir(out).ray_token
    if not token.exists():
        token.parent.mkdir(parents=True, exist_ok=True)
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
    return token


def temp_dir(out: Path) -> Path:
    """Ray's temp dir (sessions, logs) at ``<out>/.ray``; when that path is too long for
    Ray's Unix sockets, a short dir under the system temp dir (named after the out dir),
    linked from there for the run and folded back by :func:`fold_temp_dir` after it."""
    temp = OutDir(out).ray_temp
    if len(str(temp)) <= _SOCKET_ROOM:
        return temp
    short = Path(tempfile.gettempdir()) / f"qs-{hashlib.sha1(str(out).encode()).hexdigest()[:8]}"
    short.mkdir(exist_ok=True)
    if temp.is_dir() and not temp.is_symlink():  # sessions folded back by an earlier run
        temp.rename(OutDir(out).ray_temp_archive(time.strftime("%Y%m%d-%H%M%S")))
    if not temp.is_symlink():
        temp.symlink_to(short, target_is_directory=True)
    return short


def _not_regular(directory: str, names: list[str]) -> list[str]:
    """What a fold leaves behind: Ray's Unix sockets and pipes, which cannot be copied (and
    mean nothing once the runtime has stopped)."""
    ignored = []
    for name in names:
        try:
            mode = os.lstat(os.path.join(directory, name)).st_mode
        except FileNotFoundError:  # gone since it was listed
            ignored.append(name)
            continue
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode) or stat.S_ISLNK(mode)):
            ignored.append(name)
    return ignored


def fold_temp_dir(out: Path) -> None:
    """After the runtime stopped: move a short temp dir's sessions (Ray's logs) under
    ``<out>/.ray`` and remove the short dir, so nothing stays in the system temp dir. A run
    that died without this leaves it for the next run on the same out dir to fold; so does
    one whose out dir has no room for them (logs are not results)."""
    link = OutDir(out).ray_temp
    if not link.is_symlink():
        return
    short = link.resolve()
    try:
        if short.is_dir():
            shutil.copytree(
                short, OutDir(out).ray_temp_archive("folding"), ignore=_not_regular, dirs_exist_ok=True
            )
    except OSError:
        shutil.rmtree(OutDir(out).ray_temp_archive("folding"), ignore_errors=True)
        return
    link.unlink()
    OutDir(out).ray_temp_archive("folding").rename(link)
    shutil.rmtree(short, ignore_errors=True)


EXIT_RUNTIME_DIED = 3
_ESSENTIAL = ("gcs_server", "raylet")  # the embedded runtime cannot go on without these


class RuntimeWatchdog(threading.Thread):
    """Notices a dead Ray runtime, which would otherwise leave Tune waiting forever.

    Embedded runtime: the GCS or raylet process that ``ray.init`` started has exited. A
    cluster: the GCS no longer answers, or no node is alive. Then it says so in one line and
    interrupts the driver (which saves what it can and exits non-zero, so that a re-run
    resumes); if the driver has not finished ``grace_s`` later, it ends the embedded
    runtime's processes (ours) and exits with :data:`EXIT_RUNTIME_DIED`. Once the driver
    shuts the runtime down itself (``shutting_down``), processes that exit are its doing:
    nothing is said or interrupted, and only a shutdown that hangs is ended."""

    def __init__(self, echo: Callable[[str], None], out: Path, embedded: bool, period_s=2.0, grace_s=20.0):
        super().__init__(name="quadsweep-runtime-watchdog", daemon=True)
        self.echo, self.out, self.embedded = echo, out, embedded
        self.period_s, self.grace_s = period_s, grace_s
        self.finished = threading.Event()
        self.shutting_down = threading.Event()  # set before Ray's shutdown ends the processes

    def stop(self) -> None:
        self.finished.set()

    def _processes(self):
        import ray

        node = ray._private.worker._global_node
        return {} if node is None else node.all_processes

    def dead(self) -> str | None:
        import ray

        if self.embedded:
            for kind in _ESSENTIAL:
                for info in self._processes().get(kind, []):
                    if info.process.poll() is not None:
                        return f"its {kind} process exited"
            return None
        try:
            if not any(n.get("Alive") for n in ray.nodes()):
                return "no node of the cluster is alive"
        except Exception as exc:  # the GCS is gone: any error of the client says so
            return f"the cluster's GCS does not answer ({type(exc).__name__})"
        return None

    def run(self) -> None:
        while not self.finished.wait(self.period_s):
            why = self.dead()
            if why is None:
                continue
            if not self.shutting_down.is_set():  # a runtime that dies under a live sweep
                self.echo(
                    f"error: the Ray runtime died ({why}); the results so far are safe in {self.out}: "
                    "run the same command again to resume"
                )
                _thread.interrupt_main()
            # Ray's own shutdown ends the processes too: then the driver is not interrupted,
            # but a shutdown that hangs on them is still ended after the grace period.
            if self.finished.wait(self.grace_s):
                return
            if self.embedded:
                for infos in self._processes().values():
                    for info in infos:
                        if info.process.poll() is None:
                            info.process.kill()
            os._exit(EXIT_RUNTIME_DIED)


class _DiskFullSaidOnce(logging.Filter):
    """Drops Ray's own report of a full disk (its experiment state failing to sync, with a
    traceback): the sweep ends on one line of its own for it (:class:`DiskFull`)."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        while exc is not None:
            if isinstance(exc, OSError) and (exc.errno == errno.ENOSPC or "No space left" in str(exc)):
                return False
            exc = exc.__cause__ or exc.__context__
        return True


def _quiet_disk_full() -> None:
    for handler in logging.getLogger("ray").handlers + logging.getLogger().handlers:
        if not any(isinstance(f, _DiskFullSaidOnce) for f in handler.filters):
            handler.addFilter(_DiskFullSaidOnce())


@contextmanager
def ray_runtime(out: Path, num_cpus: int, address: str | None, echo: Callable[[str], None] = print):
    """Ray for the sweep, embedded (``num_cpus``) or an existing cluster; yields the CPUs the
    runtime has (a cluster's: all its nodes')."""
    import ray

    os.environ.update(QUIET_ENV)
    if address is None:
        # A token already configured (by the user, or by an earlier sweep of this process:
        # Ray loads it once per process) is kept; otherwise one is made under the out dir.
        configured = os.environ.get("RAY_AUTH_TOKEN_PATH")
        if not (os.environ.get("RAY_AUTH_TOKEN") or (configured and Path(configured).is_file())):
            os.environ["RAY_AUTH_TOKEN_PATH"] = str(auth_token(out))
        ray.init(
            num_cpus=num_cpus,
            include_dashboard=False,
            _temp_dir=str(temp_dir(out)),
            log_to_driver=False,
            logging_level=logging.ERROR,
        )
    else:
        ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR)
    _quiet_disk_full()
    watchdog = RuntimeWatchdog(echo, out, embedded=address is None)
    watchdog.start()
    try:
        yield int(ray.cluster_resources().get("CPU", num_cpus))
    finally:
        watchdog.shutting_down.set()
        ray.shutdown()
        watchdog.stop()  # only now: a shutdown that hangs on a dead runtime is the watchdog's too
        if address is None:
            fold_temp_dir(out)
