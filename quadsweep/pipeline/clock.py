"""Training time on two clocks: wall time, and the process's CPU time (the bill)."""

from __future__ import annotations

import time
from typing import NamedTuple


class TrainTime(NamedTuple):
    """Training time, saving and evaluating excluded."""

    wall_s: float
    # The process's CPU time, every thread (JAX's pools as well as torch's). Unlike wall
    # time it leaves out waiting for a busy core and the time a virtual machine's host takes.
    cpu_s: float

    def plus(self, other: TrainTime) -> TrainTime:
        return TrainTime(self.wall_s + other.wall_s, self.cpu_s + other.cpu_s)

    def minus(self, other: TrainTime) -> TrainTime:
        return TrainTime(self.wall_s - other.wall_s, self.cpu_s - other.cpu_s)


NO_TIME = TrainTime(0.0, 0.0)


def clocks() -> TrainTime:
    """Both clocks now (differences of two readings are durations)."""
    return TrainTime(time.perf_counter(), time.process_time())
