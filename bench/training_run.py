"""One trial's training in this process, its threads bound to a CPU of their own first or
not: what it cost and what it trained. ``bench/cpu_binding.py`` and ``bench/train_cost.py``
run it in fresh processes (JAX sizes its pools when it starts, so the binding must come
before it).

The trial is one of a grid's (``--trial ID``, else the first of ``--algo``), trained as
``quadsweep.pipeline.train.train`` trains it (checkpoint work excluded from its clocks) for
its own ``total_steps`` or ``--steps``, with ``--hyperparams`` (JSON) over its own; the
learning-rate schedule runs to the steps trained.

Usage: ``python -m bench.training_run --grid G [--trial ID | --algo td3] [--steps N]
[--hyperparams JSON] [--bind]``; prints one JSON object: ``cpu_s``, ``wall_s``, ``steps``,
``threads`` (at the end), ``params`` (a hash of the trained parameters), ``cpus``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def train_once(grid: str, trial: str | None, algo: str, steps: int, hyperparams: dict, bind: bool) -> dict:
    from quadsweep.sweep.cpus import claimed_cpus

    # as quadsweep.pipeline.trial sets it for a one-CPU trial, before JAX starts
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    with claimed_cpus(1) if bind else contextlib.nullcontext() as cpus:
        if bind and not cpus:
            raise SystemExit("no free CPU to bind to (another trial holds every one)")
        import jax
        import numpy as np

        from quadsweep.pipeline import train as T
        from quadsweep.sweep.grid import load_grid

        trials = load_grid(ROOT / grid).all_trials
        spec = next(t for t in trials if (t.trial_id == trial if trial else t.algo == algo))
        spec = dataclasses.replace(
            spec,
            total_steps=steps or spec.total_steps,
            checkpoints=1,
            hyperparams={**spec.hyperparams, **hyperparams},
        )
        built = []
        build = T.build_model
        T.build_model = lambda s, env, fast=True: built.append(build(s, env, fast)) or built[-1]
        with tempfile.TemporaryDirectory() as directory:
            trained = T.train(spec, Path(directory), lambda *a: None)
        policy = built[0].policy
        leaves = jax.tree_util.tree_leaves((policy.actor_state.params, policy.qf_state.params))
        digest = hashlib.sha256(b"".join(np.asarray(x).tobytes() for x in leaves)).hexdigest()[:16]
        return {
            "cpu_s": trained.time.cpu_s,
            "wall_s": trained.time.wall_s,
            "steps": spec.total_steps,
            "threads": len(os.listdir("/proc/self/task")),
            "params": digest,
            "cpus": sorted(cpus or os.sched_getaffinity(0)),
        }


def command(grid: str, *, trial: str | None = None, algo: str = "td3", steps: int = 0,
            hyperparams: str = "{}", bind: bool = False) -> list[str]:  # fmt: skip
    """The command line that runs :func:`train_once` in a fresh process."""
    return [
        sys.executable, "-m", "bench.training_run", "--grid", grid, "--algo", algo, "--steps", str(steps),
        "--hyperparams", hyperparams, *(["--trial", trial] if trial else []), *(["--bind"] if bind else []),
    ]  # fmt: skip


def run_at_once(command: list[str], count: int) -> list[dict]:
    """``count`` processes of ``command`` at once; the JSON object each printed last."""
    procs = [subprocess.Popen(command, stdout=subprocess.PIPE, text=True, cwd=ROOT) for _ in range(count)]
    found = []
    for proc in procs:
        stdout, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"a training run failed (exit {proc.returncode}): {' '.join(command)}")
        found.append(json.loads(stdout.strip().splitlines()[-1]))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grid", required=True)
    parser.add_argument("--trial", default=None)
    parser.add_argument("--algo", default="td3")
    parser.add_argument("--steps", type=int, default=0, help="0: the trial's own total_steps")
    parser.add_argument("--hyperparams", default="{}")
    parser.add_argument("--bind", action="store_true")
    args = parser.parse_args()
    done = train_once(args.grid, args.trial, args.algo, args.steps, json.loads(args.hyperparams), args.bind)
    print(json.dumps(done))


if __name__ == "__main__":
    main()
