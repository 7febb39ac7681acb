"""The firmware export measured on the shipped example controller
(``examples/controllers/td3-64x64-err3.zip``): that the C is the policy, and what it costs on
the Crazyflie's Cortex-M4.

- **Host.** Over 10,000 observations drawn across the observation box: the compiled C
  against numpy's float32 actor (pre-scaling outputs) and against a float64 evaluation, as a
  share of the per-input float32 rounding bound (tests/test_firmware.py's); the int16
  commands against numpy's.
- **Closed loop.** The simulator flies the C through ctypes and the Python policy on the same
  100 easy queries, nominal: their OK columns, the largest rate difference along the traces,
  and the episodes whose clause verdict differs, with the Python policy's margin.
- **Target.** ``arm-none-eabi-gcc`` with the firmware's flags: the policy object's and the
  app controller's text, data and bss; the linked policy (newlib's ``tanhf`` in it) run in
  unicorn: its outputs against the host C's, and its instructions per call, turned into an
  estimate of microseconds at 168 MHz (one instruction a cycle, and two: flash wait states
  and FPU latencies lie between) against the 2 ms of a 500 Hz loop.

Usage: ``python -m bench.firmware [--json]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from bench.common import report
from quadsweep.env.observations import observation_bounds
from quadsweep.env.params import CMD_LIMITS
from quadsweep.env.policy import PolicyController
from quadsweep.firmware.bounds import float64_with_bound
from quadsweep.firmware.build import CLOCK_HZ, ArmPolicy, CController, HostPolicy, compile_arm
from quadsweep.firmware.export import export_policy
from quadsweep.pipeline.checkpoint import read_checkpoint
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.spec import EvalSpec, TrialSpec

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "controllers" / "td3-64x64-err3.zip"
OK = ("ok_rise", "ok_offset", "ok_overshoot")
CLAUSES = ("overshoot_ok_min_rob", "offset_ok_min_rob", "rising_ok_min_rob")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    ck = read_checkpoint(EXAMPLE)
    spec = TrialSpec.from_stored(ck.spec)
    policy = export_policy(ck.actor, spec.obs, spec.train_condition)
    host = HostPolicy(policy)
    low, high = observation_bounds(spec.obs)
    obs = np.random.default_rng(0).uniform(low, high, (10_000, len(low))).astype(np.float32)
    c, numpy_out = host.forward(obs), ck.actor(obs)
    exact, bound = float64_with_bound(ck.actor, obs)
    n = 10_000
    rng = np.random.default_rng(1)
    rate, setpoint = rng.uniform(-8, 8, (n, 3)), rng.uniform(-8, 8, (n, 3))
    cmd = host.step(host.new_states(n), rate, setpoint, np.zeros(n))
    step_obs = np.clip(setpoint - rate, low, high).astype(np.float32)
    ours = np.rint(np.clip(ck.actor(step_obs), -1, 1) * np.asarray(CMD_LIMITS, dtype=np.float32))
    theirs = np.where(cmd >= 0, np.floor(cmd + 0.5), np.ceil(cmd - 0.5))

    ev = EvalSpec(queries=100, query_class="easy")
    python = evaluate_controller(
        PolicyController(ck.actor, spec.obs, model=spec.model), ev, "nominal", spec.model
    )
    in_c = evaluate_controller(CController(host), ev, "nominal", spec.model)
    flipped = []
    for clause in CLAUSES:
        a, b = python.episodes[clause], in_c.episodes[clause]
        for i in np.flatnonzero((a >= 0) != (b >= 0)):
            flipped.append(
                {"clause": clause, "episode": int(python.episodes["episode"][i]), "margin": float(a[i])}
            )
    trace_gap = max(float(np.max(np.abs(getattr(python.trace, x) - getattr(in_c.trace, x)))) for x in "pqr")

    with tempfile.TemporaryDirectory(prefix="qs-firmware-") as tmp:
        sizes = compile_arm(policy, Path(tmp) / "objects")
        arm = ArmPolicy(policy, Path(tmp) / "elf")
        probe = np.random.default_rng(2).uniform(low / 20, high / 20, (50, len(low))).astype(np.float32)
        runs = [arm.forward(o) for o in probe]
        counts = [k for _, k in runs]
        arm_gap = float(np.max(np.abs(np.stack([a for a, _ in runs]) - host.forward(probe))))
        linked = arm.sizes
    per_call = float(np.mean(counts))
    result = {
        "controller": "examples/controllers/td3-64x64-err3.zip",
        "inputs": len(obs),
        "c_vs_numpy_max": float(np.max(np.abs(c - numpy_out))),
        "c_vs_float64_max": float(np.max(np.abs(c - exact))),
        "c_vs_float64_share_of_bound_max": float(np.max(np.abs(c - exact) / bound)),
        "int16_max_difference": int(np.max(np.abs(theirs - ours))),
        "int16_differing_share": float(np.mean(theirs != ours)),
        "closed_loop_ok_python": [round(python.metrics[k], 3) for k in OK],
        "closed_loop_ok_c": [round(in_c.metrics[k], 3) for k in OK],
        "closed_loop_rate_gap_max": trace_gap,
        "closed_loop_flipped": flipped,
        "arm_policy_object": sizes["qs_policy.c"]._asdict(),
        "arm_controller_object": sizes["quadsweep_controller.c"]._asdict(),
        "arm_linked_policy": linked._asdict(),
        "arm_vs_host_max": arm_gap,
        "instructions_per_call_mean": per_call,
        "instructions_per_call_max": int(max(counts)),
        "us_per_call_estimate": [
            round(per_call / CLOCK_HZ * 1e6, 1),
            round(2 * per_call / CLOCK_HZ * 1e6, 1),
        ],
        "budget_us_500hz": 2000,
    }
    report(result, args.json)


if __name__ == "__main__":
    main()
