"""Benchmark of ``sweep verify`` (:mod:`quadsweep.verify`) on the goals' box,
``examples/boxes/roll-step.json`` (a 0.3 rad/s roll step from rates in +-0.02 rad/s and the
sampler's other states at 10%), per controller:

- one box: its seconds (wall and CPU, on one core), every clause's bound and verdict, the
  smallest margin of 10,000 sampled trajectories and the corners, falsify's worst
  (``--budget`` candidates per clause), the tube's width at the horizon over the sampled
  spread;
- ``--split`` parts (64 and 512 by default): seconds and each clause's verified share;
- the largest box verified: the box scaled about its centre by 2^k (k from -3 to 3), the
  largest scale at which each clause is verified whole (split 1).

Usage: ``python -m bench.verify [--json] [--controller pid2 --controller PATH.zip ...]
[--split 64] [--budget 300]``; the last line is one JSON object keyed by controller. The
default controllers: PID1, PID2 and ``examples/controllers/td3-64x64-err3.zip``, a
paper-level TD3 network (``grids/quickstart.yaml``'s seed 0 at 180k steps, the report's
pick on validation queries; its safe entries only).
"""

from __future__ import annotations

import argparse
import math
import os
import time

from bench.common import report
from quadsweep.pipeline.box import AXES, Box, load_box
from quadsweep.stl.observers import CLAUSES
from quadsweep.verify.verify import (
    escapes,
    falsify_box,
    sampled_margins,
    simulate,
    target_of,
    tube_width_ratios,
    verify,
)

BOX = "examples/boxes/roll-step.json"
NETWORK = "examples/controllers/td3-64x64-err3.zip"
SCALES = tuple(2.0**k for k in range(-3, 4))


def scaled(box: Box, s: float) -> Box:
    """The box's every interval scaled by ``s`` about its centre (points stay points)."""
    ranges = []
    for _, lo, hi in box.coordinates():
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * s
        ranges.append((mid - half, mid + half))
    return box.with_ranges(ranges)


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def largest_verified(target, box: Box) -> dict[str, float | None]:
    """Per clause, the largest scale of SCALES at which the whole box is verified."""
    best: dict[str, float | None] = {}
    for s in SCALES:
        bounds = verify(target, scaled(box, s)).bounds  # a lost enclosure bounds nothing: -inf
        for key in best.keys() | bounds.keys():
            best.setdefault(key, None)
            if bounds.get(key, 0.0) > 0:
                best[key] = s
    return best


def bench(controller: str, split: list[int], budget: int) -> dict:
    target, preset = target_of(controller, None, None, None)
    box = load_box(BOX, preset)
    one, wall, cpu = timed(lambda: verify(target, box))
    trace = simulate(target, box, box.sample(10000))
    sampled = sampled_margins(trace)
    found = falsify_box(target, box, budget)
    splits = {n: timed(lambda n=n: verify(target, box, n)) for n in split}
    clauses = {}
    for key, lower in one.bounds.items():
        axis, clause = key.split(".")
        clauses[key] = {
            "lower": round(lower, 6) if math.isfinite(lower) else None,  # None: the enclosure was lost
            "verdict": "verified" if lower > 0 else "unknown",
            "sampled_min": round(float(sampled[:, AXES.index(axis), CLAUSES.index(clause)].min()), 6),
            "falsify_worst": round(found[key], 6),
            **{f"verified_share_split_{n}": round(v[0].verified_share[key], 4) for n, v in splits.items()},
        }
    whole = one.enclosure  # None: the whole box's enclosure was lost
    return {
        "box_seconds": round(wall, 2),
        "box_cpu_seconds": round(cpu, 2),
        "clauses": clauses,
        "escaped_samples": escapes(whole, trace) if whole is not None else None,
        "samples": len(trace.state),
        "tube_width_over_spread": (
            None if whole is None else {k: round(v, 2) for k, v in tube_width_ratios(whole, trace).items()}
        ),
        **{f"split_{n}_parts": len(v[0].parts) for n, v in splits.items()},
        **{f"split_{n}_seconds": round(v[1], 1) for n, v in splits.items()},
        **{f"split_{n}_cpu_seconds": round(v[2], 1) for n, v in splits.items()},
        "largest_scale_verified": largest_verified(target, box),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--controller", action="append", default=None, help="pid1, pid2 or PATH.zip")
    parser.add_argument("--split", type=int, action="append", default=None, help="parts (repeatable)")
    parser.add_argument("--budget", type=int, default=300)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):  # one core, as the goal states it
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    result: dict = {"box": BOX, "scales": list(SCALES)}
    for controller in args.controller or ["pid1", "pid2", NETWORK]:
        result[controller] = bench(controller, args.split or [64, 512], args.budget)
    report(result, args.json)


if __name__ == "__main__":
    main()
