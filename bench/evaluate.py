"""Benchmark of one checkpoint's evaluation: 100 queries x one condition (20 s each) for a
64x64x64x64 MLP policy, including policy inference, simulation and STL.

Usage: ``python -m bench.evaluate [--json]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bench.common import best_of, report
from quadsweep.pipeline.evaluate import evaluate_controller, load_policy
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.pipeline.train import make_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--algo", default="sac")
    args = parser.parse_args()

    spec = TrialSpec(algo=args.algo, layers=(64, 64, 64, 64), total_steps=1000, checkpoints=1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ckpt.zip"
        build_model(spec, make_env(spec)).save(path)  # evaluation cost does not depend on training
        policy = load_policy(path, spec.obs)
    inference = [0.0]
    act = policy.policy

    def timed_policy(obs):
        t0 = time.perf_counter()
        out = act(obs)
        inference[0] += time.perf_counter() - t0
        return out

    policy.policy = timed_policy
    ev_spec = EvalSpec(queries=100)
    evaluate_controller(policy, EvalSpec(queries=2), "nominal", "paper")  # JIT and torch warm-up
    runs = []

    def once():
        inference[0] = 0.0
        metrics = evaluate_controller(policy, ev_spec, "nominal", "paper").metrics
        runs.append((metrics["simulate_s"], metrics["stl_s"], inference[0]))

    total = best_of(once, 5)
    simulate, stl, infer = min(runs)
    report(
        {
            "evaluate_checkpoint_s": round(total, 4),
            "simulate_s": round(simulate, 4),
            "policy_inference_s": round(infer, 4),
            "stl_s": round(stl, 4),
            "network": "64x64x64x64 " + args.algo,
            "queries": 100,
        },
        args.json,
    )


if __name__ == "__main__":
    main()
