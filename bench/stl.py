"""Benchmark of stl/: the attitude observers on 100 traces x 3 axes x 2000 samples.

The fast evaluator, the reference evaluator and RTAMT (on equivalent G/F formulas) in one
run, with ratios; and the time per sample when every window grows 10x (it should stay flat).
Usage: ``python -m bench.stl [--json]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import time

# Keep this folder off the import path (bench/env.py is named like the env package).
import numpy as np

from bench.common import best_of, report
from quadsweep.env.pid import PIDController
from quadsweep.env.queries import sample_queries
from quadsweep.env.rollout import rollout
from quadsweep.stl.fast import CompiledSpec
from quadsweep.stl.observers import SPEC_PATH, observe, observer_params
from quadsweep.stl.parser import load_spec, parse_formula
from quadsweep.stl.reference import evaluate_reference
from quadsweep.stl.signals import TraceBatch

GF_OURS = "G[25,50](abs(x - q) < 0.02) & F[0,50](abs(x - q) < 0.01)"
GF_RTAMT = "always[25,50](abs(x - q) < 0.02) and eventually[0,50](abs(x - q) < 0.01)"


def rtamt_seconds(x: np.ndarray, q: np.ndarray) -> float:
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    for name in ("x", "q", "out"):
        spec.declare_var(name, "float")
    spec.spec = f"out = {GF_RTAMT}"
    spec.parse()
    data = {"time": list(range(x.size)), "x": x.tolist(), "q": q.tolist()}
    t0 = time.perf_counter()
    spec.evaluate(data)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--rtamt-traces", type=int, default=3)
    parser.add_argument("--reference-samples", type=int, default=400)
    args = parser.parse_args()

    trace = rollout(PIDController("pid2"), sample_queries(0, 100), preset="original")
    rates = np.stack([trace.p, trace.q, trace.r], axis=-1)
    t = trace.t
    long_params = {"T": 5.0, "T1": 2.5}  # every window 10x longer
    observe(t, rates, trace.query)  # compile
    observe(t, rates, trace.query, params=long_params)
    # Interleaved, so that both see the same machine: this one is noisy.
    short_times, long_times = [], []
    for _ in range(9):
        short_times.append(best_of(lambda: observe(t, rates, trace.query), 1))
        long_times.append(best_of(lambda: observe(t, rates, trace.query, params=long_params), 1))
    fast_s, long_s = min(short_times), min(long_times)
    n_rows, n = rates.shape[0] * 3, t.size

    # Reference vs fast on the same work: one (episode, axis) trace, first samples only.
    spec = load_spec(SPEC_PATH, observer_params())
    m = args.reference_samples
    one = TraceBatch(t[:m], {"x": rates[0, :m, 0], "q": trace.query[0, :m, 0]})
    compiled = CompiledSpec(spec.exports)
    compiled.evaluate(one)
    ref_s = best_of(lambda: [evaluate_reference(node, one) for node in spec.exports.values()], 1)
    fast_small_s = best_of(lambda: compiled.evaluate(one))

    # RTAMT vs fast on equivalent G/F formulas (unit time steps, windows of 25-50 samples).
    x = rates.transpose(0, 2, 1).reshape(n_rows, n)
    q = trace.query.transpose(0, 2, 1).reshape(n_rows, n)
    batch = TraceBatch(np.arange(n, dtype=float), {"x": x, "q": q})
    gf = CompiledSpec({"gf": parse_formula(GF_OURS)}, robust=True)
    gf.evaluate(batch)
    fast_gf_s = best_of(lambda: gf.evaluate(batch))
    k = args.rtamt_traces
    rtamt_per_trace = sum(rtamt_seconds(x[i], q[i]) for i in range(k)) / k

    result = {
        "observers_300x2000_ms": round(fast_s * 1e3, 2),
        "observers_300x2000_median_ms": round(float(np.median(short_times)) * 1e3, 2),
        "per_sample_ns": round(fast_s / (n_rows * n) * 1e9, 2),
        "reference_same_work_ratio": round(ref_s / fast_small_s, 1),
        "reference_same_work": f"1 trace x {m} samples",
        "reference_per_sample_ratio": round((ref_s / m) / (fast_s / (n_rows * n)), 1),
        "gf_fast_300x2000_ms": round(fast_gf_s * 1e3, 2),
        "gf_rtamt_300x2000_s_extrapolated": round(rtamt_per_trace * n_rows, 2),
        "rtamt_ratio": round(rtamt_per_trace * n_rows / fast_gf_s, 1),
        "window_10x_per_sample_ratio": round(long_s / fast_s, 3),
        "original_platform_300_s": 12.4,
    }
    report(result, args.json)


if __name__ == "__main__":
    main()
