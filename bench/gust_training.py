"""What training under gusts does to the paper-level TD3 recipe: short diagnostic trials
(60k steps, seed 0) that differ from the nominal recipe in one lever each (the training
condition or its severity, the observation set, the learning rate, the action-rate
penalty, a mixture, gamma), judged at their final checkpoint on 50 validation queries
(eval seed 0), nominal and under wind, with the chatter. A diagnostic of where training
breaks, not a quality claim: one seed, no selection, no test queries.

Usage: ``python -m bench.gust_training [--json] [--out DIR] [--variants "a;b;..."]`` (names hold commas, so
``;`` separates them); the last
line is one JSON object. ``--out`` keeps (and resumes) the trials.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial import run_trial
from quadsweep.store.results import read_evaluations

RECIPE = {
    "algo": "td3",
    "layers": [64, 64],
    "model": "paper",
    "backend": "sbx",
    "query_mode": "multi_axis",
    "overshoot_penalty": 2.0,
    "hyperparams": {"learning_rate": 0.001, "train_freq": 8, "gradient_steps": 8},
    "action_noise": {"kind": "normal", "sigma": 0.1},
    "total_steps": 60000,
    "checkpoints": 2,
    "seed": 0,
    "eval": {"queries": 50, "test_conditions": ["nominal", "wind"]},
}
MIX = {"nominal": 0.5, "motor_failure": 0.25, "wind": 0.25}


def hyper(**kw) -> dict:
    return {"hyperparams": {**RECIPE["hyperparams"], **kw}}


VARIANTS: dict[str, dict] = {
    "nominal": {},
    "wind@0": {"train_condition": "wind", "train_severity": 0.0},
    "wind@1": {"train_condition": "wind", "train_severity": 1.0},
    "wind@U[0,3]": {"train_condition": "wind", "train_severity": {"uniform": [0, 3]}},
    "wind": {"train_condition": "wind"},
    "wind, lr 3e-4": {"train_condition": "wind", **hyper(learning_rate=0.0003)},
    "wind, action rate 0.1": {"train_condition": "wind", "action_rate_penalty": 0.1},
    "wind, err3+wind, action rate 0.1": {
        "train_condition": "wind",
        "obs": "err3+wind",
        "action_rate_penalty": 0.1,
    },
    "wind, err3+wind, gamma 0.95": {"train_condition": "wind", "obs": "err3+wind", **hyper(gamma=0.95)},
    "wind, err3+wind, gamma 0.9": {"train_condition": "wind", "obs": "err3+wind", **hyper(gamma=0.9)},
    "wind, err3+wind, gamma 0.9, overshoot 0": {
        "train_condition": "wind",
        "obs": "err3+wind",
        "overshoot_penalty": 0.0,
        **hyper(gamma=0.9),
    },
    "wind, err3+wind, gamma 0.9, overshoot 0.5": {
        "train_condition": "wind",
        "obs": "err3+wind",
        "overshoot_penalty": 0.5,
        **hyper(gamma=0.9),
    },
    "wind, err3+wind+cmd+stack3, gamma 0.9": {
        "train_condition": "wind",
        "obs": "err3+wind+cmd+stack3",
        **hyper(gamma=0.9),
    },
    "wind, err3+wind, gamma 0.9, batch 1024": {
        "train_condition": "wind",
        "obs": "err3+wind",
        **hyper(gamma=0.9, batch_size=1024),
    },
    "wind, err3+wind, SAC, gamma 0.9": {
        "train_condition": "wind",
        "obs": "err3+wind",
        "algo": "sac",
        "action_noise": None,
        **hyper(gamma=0.9),
    },
    "wind@1.5, err3+wind, gamma 0.9": {
        "train_condition": "wind",
        "train_severity": 1.5,
        "obs": "err3+wind",
        **hyper(gamma=0.9),
    },
    "nominal, reward stl": {"reward": "stl", "overshoot_penalty": 0.0},
    "mixture": {"train_condition": "mixture", "train_mixture": MIX},
    "mixture, err3+wind+failure": {
        "train_condition": "mixture",
        "train_mixture": MIX,
        "obs": "err3+wind+failure",
    },
}
# Under motor failure: judged nominal and under failure. At the default loss (0.2) motor 1's
# ceiling equals the altitude loop's cap, so the loss binds exactly when the thrust is at its
# cap: the thrust feature tells a policy when its commands on motor 1 are lost.
FAILURE_EVAL = {"eval": {"queries": 50, "test_conditions": ["nominal", "motor_failure"]}}
MEDIUM_EVAL = {"eval": {"queries": 50, "query_class": "medium", "test_conditions": ["nominal"]}}
VARIANTS |= {
    "nominal (tested under failure)": FAILURE_EVAL,
    "failure, err3": {"train_condition": "motor_failure", **FAILURE_EVAL},
    "failure, err3+failure+thrust": {
        "train_condition": "motor_failure",
        "obs": "err3+failure+thrust",
        **FAILURE_EVAL,
    },
    "failure, err3+failure+thrust, gamma 0.9": {
        "train_condition": "motor_failure",
        "obs": "err3+failure+thrust",
        **hyper(gamma=0.9),
        **FAILURE_EVAL,
    },
    # medium queries (larger, shorter plateaus): where PID2's OK overshoot leads the recipe's
    "nominal (tested on medium)": MEDIUM_EVAL,
    "nominal, medium training queries (tested on medium)": {"train_query_class": "medium", **MEDIUM_EVAL},
    "nominal, medium training queries, overshoot 4 (tested on medium)": {
        "train_query_class": "medium",
        "overshoot_penalty": 4.0,
        **MEDIUM_EVAL,
    },
    "nominal, medium training queries, err3+cmd+stack3 (tested on medium)": {
        "train_query_class": "medium",
        "obs": "err3+cmd+stack3",
        **MEDIUM_EVAL,
    },
    "nominal, medium training queries, rates_err6 (tested on medium)": {
        "train_query_class": "medium",
        "obs": "rates_err6",
        **MEDIUM_EVAL,
    },
    "nominal, medium training queries, gamma 0.9 (tested on medium)": {
        "train_query_class": "medium",
        **hyper(gamma=0.9),
        **MEDIUM_EVAL,
    },
    "nominal, err3+cmd+stack3 (tested on medium)": {"obs": "err3+cmd+stack3", **MEDIUM_EVAL},
    "nominal, medium training queries, reward stl (tested on medium)": {
        "train_query_class": "medium",
        "reward": "stl",
        "overshoot_penalty": 0.0,
        **MEDIUM_EVAL,
    },
    "nominal, hard training queries (tested on medium)": {"train_query_class": "hard", **MEDIUM_EVAL},
    "nominal, action rate 0.1 (tested on medium)": {"action_rate_penalty": 0.1, **MEDIUM_EVAL},
    "nominal, medium training queries, action rate 0.1 (tested on medium)": {
        "train_query_class": "medium",
        "action_rate_penalty": 0.1,
        **MEDIUM_EVAL,
    },
    "nominal, overshoot 8 (tested on medium)": {"overshoot_penalty": 8.0, **MEDIUM_EVAL},
    "nominal, action rate 0.3 (tested on medium)": {"action_rate_penalty": 0.3, **MEDIUM_EVAL},
    "nominal, action rate 1 (tested on medium)": {"action_rate_penalty": 1.0, **MEDIUM_EVAL},
    # the robust recipe (gamma 0.9) at its full budget, with the one lever that helped at 60k
    "nominal, gamma 0.9, action rate 0.1, 240k (tested on medium)": {
        "action_rate_penalty": 0.1,
        **hyper(gamma=0.9),
        "total_steps": 240000,
        **MEDIUM_EVAL,
    },
    "failure, err3+failure+thrust+cmd": {
        "train_condition": "motor_failure",
        "obs": "err3+failure+thrust+cmd",
        **FAILURE_EVAL,
    },
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--out", type=Path, default=None, help="keep the trials here (resumable)")
    parser.add_argument("--variants", default=None, help="names separated by ; (default: all)")
    args = parser.parse_args()
    names = args.variants.split(";") if args.variants else list(VARIANTS)
    result: dict = {"recipe": RECIPE, "variants": {}}
    with tempfile.TemporaryDirectory(prefix="qs-gusts-", dir="/tmp") as tmp:
        out = (args.out or Path(tmp)).resolve()
        for name in names:
            spec = TrialSpec.from_dict({**RECIPE, **VARIANTS[name]})
            t0 = time.perf_counter()
            run_trial(spec, out)
            last = [
                r for r in read_evaluations(out, spec.trial_id) if r["checkpoint_step"] == spec.total_steps
            ]
            rows = {r["test_condition"]: r for r in last}
            result["variants"][name] = {
                "wall_s": round(time.perf_counter() - t0, 1),
                **{
                    cond: {k: round(r[k], 3) for k in ("ok_rise", "ok_offset", "ok_overshoot", "chatter")}
                    for cond, r in rows.items()
                },
            }
            if not args.json:
                print(name, json.dumps(result["variants"][name]), flush=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
