"""Claiming CPUs for a trial (quadsweep.sweep.cpus): claims are the machine's, exclusive, bound
to every thread, and given back, by the block's end or by the holder's death."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from quadsweep.sweep.cpus import CAN_BIND, claimed_cpus

pytestmark = pytest.mark.skipif(
    not CAN_BIND or len(os.sched_getaffinity(0)) < 2, reason="needs an OS that binds and two CPUs"
)

HOLDER = """
import sys
from pathlib import Path
from quadsweep.sweep.cpus import claimed_cpus
with claimed_cpus(int(sys.argv[1]), Path(sys.argv[2])) as cpus:
    print(",".join(map(str, sorted(cpus))), flush=True)
    sys.stdin.read()  # until the test closes it (or kills this process)
"""


def holder(count: int, directory: Path) -> tuple[subprocess.Popen, set[int]]:
    """A process of this test's holding ``count`` CPUs' claims, and the CPUs it got."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(count), str(directory)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline().strip()
    return proc, {int(c) for c in line.split(",") if c}


def release(proc: subprocess.Popen) -> None:
    proc.stdin.close()
    proc.wait(timeout=30)


def test_a_claim_binds_every_thread_to_a_cpu_no_one_else_holds_and_gives_it_back(tmp_path):
    allowed = os.sched_getaffinity(0)
    other, theirs = holder(1, tmp_path)
    try:
        assert len(theirs) == 1
        seen: dict[str, set[int]] = {}
        go = threading.Event()
        pool = threading.Thread(target=lambda: (go.wait(), seen.update(pool=os.sched_getaffinity(0))))
        pool.start()  # a thread that exists before the claim, as JAX's pools do
        with claimed_cpus(1, tmp_path) as ours:
            seen["main"] = os.sched_getaffinity(0)
            go.set()
            pool.join()
        assert len(ours) == 1 and not ours & theirs
        assert seen == {"main": set(ours), "pool": set(ours)}
        assert os.sched_getaffinity(0) == allowed  # given back
    finally:
        release(other)
    assert list(tmp_path.iterdir()) == []  # every claim given back took its file with it


def test_with_too_few_free_cpus_nothing_is_bound_and_nothing_is_held(tmp_path):
    allowed = os.sched_getaffinity(0)
    other, theirs = holder(len(allowed) - 1, tmp_path)
    try:
        with claimed_cpus(2, tmp_path) as ours:
            assert ours == frozenset()
            assert os.sched_getaffinity(0) == allowed
            # the one free CPU was not kept by the failed claim of two
            with claimed_cpus(1, tmp_path) as one:
                assert one == frozenset(allowed - theirs)
    finally:
        release(other)


def test_a_claim_is_given_back_when_its_process_dies(tmp_path):
    allowed = os.sched_getaffinity(0)
    other, theirs = holder(len(allowed), tmp_path)
    assert theirs == allowed
    with claimed_cpus(1, tmp_path) as ours:
        assert ours == frozenset()
    other.send_signal(signal.SIGKILL)  # our own child: its descriptors close with it
    other.wait(timeout=30)
    with claimed_cpus(1, tmp_path) as ours:
        assert ours == frozenset({min(allowed)})
