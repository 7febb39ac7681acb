"""The sweep driver's Ray Tune callbacks, one job each: write a stopped trial's state,
ingest each evaluated checkpoint (and log what it cost), track where the sweep stands, and
draw it. Imported when a sweep runs (Ray Tune is slow to import, and a refused ``sweep run``
answers at once)."""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ray.tune import Callback

from quadsweep.pipeline.spec import BASELINES
from quadsweep.pipeline.trial_state import mark_stopped
from quadsweep.store.atomic import DiskFull, no_space_is
from quadsweep.store.database import DatabaseBusy, ingest
from quadsweep.sweep.grid import spec_of_config
from quadsweep.sweep.status import eta_minutes

if TYPE_CHECKING:
    from quadsweep.sweep.live import LiveView


DISK_FULL = "quadsweep_disk_full"  # what a trial reports when a write found no space


def paused(trial) -> bool:
    """A Tune trial that ended because its disk was full: it is resumed, not done."""
    return bool((trial.last_result or {}).get(DISK_FULL))


def ended_early(trial) -> bool:
    """A Tune trial that ended before its last step: the scheduler stopped it (a baseline has
    no steps, and never is)."""
    if paused(trial):
        return False
    total = 0 if trial.config["trial"]["algo"] in BASELINES else trial.config["trial"]["total_steps"]
    return total > int((trial.last_result or {}).get("checkpoint_step", 0))


class Halt:
    """Ends a sweep from inside it, as Ctrl-C does (Tune's own handler stops it cleanly and
    every running trial stays resumable), and keeps why, for the driver's one line."""

    def __init__(self):
        self.reason: DiskFull | None = None

    def now(self, reason: DiskFull) -> None:
        if self.reason is None:
            self.reason = reason
            os.kill(os.getpid(), signal.SIGINT)


class _SweepCallback(Callback):
    """A callback of the sweep's driver. Every one skips the done trials that a re-run replays
    to its scheduler (:func:`scheduler_replays`): they are counted done already, and their
    rows are in the database already."""

    def __init__(self, replayed: frozenset[str] = frozenset()):
        self.replayed = replayed

    def replaying(self, trial) -> bool:
        return trial.config["trial"].get("identity") in self.replayed


class WatchDisk(_SweepCallback):
    """A trial whose write found the disk full halts the sweep (retrying would meet it again)."""

    def __init__(self, halt: Halt, replayed: frozenset[str] = frozenset()):
        super().__init__(replayed)
        self.halt = halt

    def on_trial_result(self, iteration, trials, trial, result, **info):
        if result.get(DISK_FULL):
            self.halt.now(DiskFull.from_message(result[DISK_FULL]))


class RecordStopped(_SweepCallback):
    """Writes the state of a trial the scheduler stopped early: its evaluated checkpoints stay
    (candidates like any other), and a re-run does not train it on."""

    def __init__(self, out: Path, replayed: frozenset[str] = frozenset()):
        super().__init__(replayed)
        self.out = out

    def on_trial_complete(self, iteration, trials, trial, **info):
        if not self.replaying(trial) and ended_early(trial):
            mark_stopped(self.out, spec_of_config(trial.config).trial_id)


class DriverLog:
    """The driver's own record, one JSON object a line (``<out>/driver.jsonl``, appended; a
    line cut short by a crash is skipped by its readers): each ingest's seconds, and the
    driver's resident memory, so that a study can show neither grows with the run."""

    def __init__(self, path: Path, halt: Halt | None = None):
        self.path, self.halt = path, halt

    def write(self, event: str, **fields) -> None:
        row = {"t": round(time.time(), 3), "event": event, "rss_mb": round(resident_mb(), 1), **fields}
        try:
            with no_space_is(self.path, None, "the driver's log"), open(self.path, "a") as fh:
                fh.write(json.dumps(row) + "\n")
        except DiskFull as exc:
            if self.halt is None:
                raise
            self.halt.now(exc)


def resident_mb() -> float:
    """This process's resident memory now, in MiB (Linux; the peak elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def read_driver_log(path: Path) -> list[dict]:
    """The driver log's rows (a torn last line is skipped)."""
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return rows


class LiveIngest(_SweepCallback):
    """Live results: the driver ingests each evaluated checkpoint at once, reading only that
    trial's changed files (and those of any trial a busy database left behind). A reader
    holding the database only delays this (the Parquet files are the truth, and the next
    event or the end of the sweep catches up): it never fails a trial."""

    def __init__(self, out: Path, log: DriverLog, halt: Halt, replayed: frozenset[str] = frozenset()):
        super().__init__(replayed)
        self.out, self.log, self.halt = out, log, halt
        self.behind: set[str] = set()  # trials whose latest checkpoint is not ingested yet

    def ingest(self, trial) -> None:
        self.behind.add(spec_of_config(trial.config).trial_id)
        t0 = time.perf_counter()
        try:
            ingest(self.out, wait_s=2.0, trials=sorted(self.behind))
        except DatabaseBusy:
            self.log.write("ingest_busy", trials=len(self.behind))
            return
        except DiskFull as exc:  # the Parquet files stay the truth: the re-run ingests them
            self.halt.now(exc)
            return
        self.log.write("ingest", seconds=round(time.perf_counter() - t0, 4), trials=len(self.behind))
        self.behind.clear()

    def on_trial_result(self, iteration, trials, trial, result, **info):
        if not self.replaying(trial):
            self.ingest(trial)

    def on_trial_complete(self, iteration, trials, trial, **info):
        if not self.replaying(trial):
            self.ingest(trial)

    def on_trial_error(self, iteration, trials, trial, **info):
        if not self.replaying(trial):
            self.ingest(trial)


class ProgressTracker(_SweepCallback):
    """Where the sweep stands: trials done, running, failed and left, their rates, the best
    score so far, and the ETA (the display draws it; the driver's summary counts with it)."""

    def __init__(self, total: int, skipped: int, mean_steps: float, replayed: frozenset[str] = frozenset()):
        super().__init__(replayed)
        self.start = time.time()
        self.total, self.done, self.failed, self.stopped = total, skipped, 0, 0
        self.running: set[str] = set()
        self.best: tuple[float, str] | None = None
        self.rates: dict[str, float] = {}
        self.steps: dict[str, int] = {}
        self.total_steps: dict[str, int] = {}
        self.names: dict[str, str] = {}
        self.searched: dict[str, None] = {}  # trial_ids a search proposed (an ordered set)
        self.scores: dict[str, float] = {}
        self.mean_steps = mean_steps

    def eta(self, left: int) -> str:
        """Remaining steps of the running trials, plus the pending ones at the mean trial
        length, at the running trials' rates; baselines count as no steps."""
        remaining = sum(max(0, self.total_steps.get(k, 0) - self.steps.get(k, 0)) for k in self.running)
        minutes = eta_minutes(remaining, left * self.mean_steps, sum(self.rates.values()))
        return "-" if minutes is None else f"{minutes:.1f} min"

    def summary(self) -> str:
        left = self.total - self.done - self.failed - len(self.running)
        best = f"best stl_score {self.best[0]:.1f} ({self.best[1]})" if self.best else "best -"
        return (
            f"[{time.time() - self.start:5.0f}s] {self.done}/{self.total} done ({self.stopped} stopped), "
            f"{len(self.running)} running, {self.failed} failed, {left} left | "
            f"{sum(self.rates.values()):.0f} steps/s | {best} | ETA {self.eta(left)}"
        )

    def running_rows(self) -> list[tuple[str, str, str, str]]:
        rows = []
        for k in sorted(self.running):
            score = self.scores.get(k)
            rows.append(
                (
                    self.names.get(k, k),
                    f"{self.steps.get(k, 0)}/{self.total_steps.get(k, 0)}",
                    "-" if score is None else f"{score:.1f}",
                    f"{self.rates.get(k, 0.0):.0f}",
                )
            )
        return rows

    def on_trial_start(self, iteration, trials, trial, **info):
        if self.replaying(trial):
            return
        self.running.add(trial.trial_id)
        if trial.config.get("search"):
            self.searched[spec_of_config(trial.config).trial_id] = None
        spec = trial.config["trial"]
        self.names[trial.trial_id] = f"{spec['algo']} {'x'.join(map(str, spec.get('layers', [])))}"
        self.total_steps[trial.trial_id] = 0 if spec["algo"] in BASELINES else spec["total_steps"]

    def on_trial_result(self, iteration, trials, trial, result, **info):
        if self.replaying(trial):
            return
        score = result.get("stl_score")
        name = f"{trial.config['trial']['algo']} {result.get('quadsweep_trial', '')}"
        if score is not None and score == score and (self.best is None or score > self.best[0]):
            self.best = (float(score), name)
        self.rates[trial.trial_id] = float(result.get("steps_per_s", 0.0))
        self.steps[trial.trial_id] = int(result.get("checkpoint_step", 0))
        if score is not None and score == score:
            self.scores[trial.trial_id] = float(score)

    def on_trial_complete(self, iteration, trials, trial, **info):
        if self.replaying(trial):
            return
        if paused(trial):
            self.running.discard(trial.trial_id)
            self.rates.pop(trial.trial_id, None)
            return
        self.stopped += ended_early(trial)
        self._finished(trial, done=True)

    def on_trial_error(self, iteration, trials, trial, **info):
        if not self.replaying(trial):
            self._finished(trial, done=False)

    def _finished(self, trial, done: bool) -> None:
        self.running.discard(trial.trial_id)
        self.rates.pop(trial.trial_id, None)
        self.done += done
        self.failed += not done


class ProgressDisplay(_SweepCallback):
    """Draws the tracker after every event: a live table on a terminal, else one plain line."""

    def __init__(
        self,
        tracker: ProgressTracker,
        echo: Callable[[str], None],
        live: LiveView | None = None,
        replayed: frozenset[str] = frozenset(),
    ):
        super().__init__(replayed)
        self.tracker, self.echo, self.live = tracker, echo, live

    def line(self, event: str) -> None:
        if self.live is not None:
            self.live.update(self.tracker, event)
        else:
            self.echo(f"{self.tracker.summary()} | {event}")

    def on_trial_start(self, iteration, trials, trial, **info):
        if not self.replaying(trial):
            self.line(f"started {trial.config['trial']['algo']}")

    def on_trial_result(self, iteration, trials, trial, result, **info):
        if self.replaying(trial) or not self.tracker.total_steps.get(trial.trial_id) or result.get(DISK_FULL):
            return
        name = f"{trial.config['trial']['algo']} {result.get('quadsweep_trial', '')}"
        score = result.get("stl_score")
        self.line(f"{name}: checkpoint {self.tracker.steps[trial.trial_id]}, stl_score {score:.1f}")

    def on_trial_complete(self, iteration, trials, trial, **info):
        if not self.replaying(trial):
            how = "paused (disk full)" if paused(trial) else "stopped" if ended_early(trial) else "completed"
            self.line(f"{how} {trial.config['trial']['algo']}")

    def on_trial_error(self, iteration, trials, trial, **info):
        if not self.replaying(trial):
            self.line(f"failed {trial.config['trial']['algo']}")
