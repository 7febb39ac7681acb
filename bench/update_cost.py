"""The cost of one gradient step of each off-policy algorithm, against what the CPU's matrix
multiplies allow, measured in one run on one CPU (as a trial runs).

For each recipe of the grids (default ``docs/experiments/modern-algos/grid.yaml``,
``docs/experiments/modern-algos-fast/grid.yaml``, ``docs/experiments/td3-minute/grid.yaml`` and
``docs/experiments/td3-minute-batch128/grid.yaml``: their algorithms, networks, batch and updates per call),
the model is built as a trial builds it (``quadsweep.pipeline.train.build_model``), its
replay buffer filled by ``--warmup`` env steps of random actions, then ``--warmup`` env
steps more with the policy acting as in training and no update (timed: ``env_step_ms``, the
part of a training step that no update changes: the policy's action and noise, the env, the
buffer), and then ``model.train`` timed as training calls it, the recipe's
``gradient_steps`` at a time, for ``--steps`` gradient steps (the best of ``--repeats``;
replay sampling and each call's dispatch included). The work of a gradient step is counted
by ``quadsweep.pipeline.update_flops`` (the dense layers' matrix products). Two rooflines
are measured in the same run, with XLA on the same bound CPU:

- ``peak_gflops``: a square float32 GEMM (``--peak-size``), the CPU's matrix-multiply rate;
- ``gemm_floor_ms``: the update's own products (every forward, input-gradient and
  weight-gradient GEMM at its shapes, as often as a gradient step computes it) and nothing
  else, each in a jitted loop: what those products cost at XLA's rate for such matrices.

Reported per recipe: ms and MFLOP per gradient step, the achieved GFLOP/s, its share of the
peak, the floor, and the floor's share of the measured step (what the products alone
explain; the rest is elementwise work, normalisation, sampling and dispatch).

Usage: ``python -m bench.update_cost [--json] [--grid G ...] [--algo A ...] [--steps 240]``;
the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import yaml

from bench.common import report
from quadsweep.pipeline.algorithms import OFF_POLICY, algorithm
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.train import make_env
from quadsweep.pipeline.update_flops import Product, Shapes, products, update_flops
from quadsweep.sweep.cpus import on_one_cpu
from quadsweep.sweep.grid import parse_grid

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_GRIDS = ("modern-algos", "modern-algos-fast", "td3-minute", "td3-minute-batch128")


def recipes(grid: Path, algos: list[str] | None) -> dict[str, object]:
    """The first trial of each off-policy algorithm of the grid: its recipe."""
    parsed = parse_grid(yaml.safe_load(grid.read_text()))
    found = {}
    for spec in parsed.trials:
        if spec.algo in OFF_POLICY and spec.algo not in found and (not algos or spec.algo in algos):
            found[spec.algo] = spec
    return found


def shapes_of(model, spec) -> Shapes:
    policy = model.policy
    qf = getattr(policy, "net_arch_qf", None)
    pi = getattr(policy, "net_arch_pi", None)
    if qf is None:  # SB3: net_arch is a list (both) or {"pi": ..., "qf": ...}
        arch = policy.net_arch
        pi, qf = (arch["pi"], arch["qf"]) if isinstance(arch, dict) else (arch, arch)
    return Shapes(
        obs_dim=int(model.observation_space.shape[0]),
        act_dim=int(model.action_space.shape[0]),
        actor_layers=tuple(pi),
        critic_layers=tuple(qf),
        batch=int(model.batch_size),
        n_critics=int(getattr(policy, "n_critics", None) or policy.critic_kwargs["n_critics"]),
        critic_outputs=int(getattr(policy, "n_quantiles", 1)),
        gaussian_actor=algorithm(spec.algo).noise is None,
    )


def time_updates(model, steps: int, repeats: int) -> float:
    """Seconds per gradient step as training drives them: ``model.train`` called with the
    recipe's ``gradient_steps`` (SB3's loop calls it so after every ``train_freq`` env steps),
    as many calls as make ``steps`` gradient steps; the best of ``repeats``."""
    per_call = int(model.gradient_steps)
    calls = max(1, steps // per_call)
    model.train(gradient_steps=per_call, batch_size=model.batch_size)  # compiles for this count
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            model.train(gradient_steps=per_call, batch_size=model.batch_size)
        best = min(best, time.perf_counter() - t0)
    return best / (calls * per_call)


def gemm_seconds(found: list[Product], policy_delay: int, loops: int = 200, repeats: int = 5) -> float:
    """Seconds that one gradient step's products take in XLA and nothing else: each product
    ``loops`` times inside one jitted loop, a data dependence between iterations so that
    nothing is hoisted or dropped; the actor step's share is one in ``policy_delay``."""
    import jax
    import jax.numpy as jnp

    total = 0.0
    for p in found:
        a = jnp.full((p.rows, p.inner), 0.5, jnp.float32)
        b = jnp.full((p.inner, p.cols), 1e-3, jnp.float32)

        @jax.jit
        def run(a, b, rows=p.rows, cols=p.cols):
            def body(_, carry):
                return carry + (a + carry[0, 0] * 1e-9) @ b

            return jax.lax.fori_loop(0, loops, body, jnp.zeros((rows, cols), jnp.float32))

        run(a, b).block_until_ready()
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            run(a, b).block_until_ready()
            best = min(best, time.perf_counter() - t0)
        share = p.count / (policy_delay if p.step == "actor" else 1)
        total += share * best / loops
    return total


def peak_gflops(size: int) -> float:
    import jax
    import jax.numpy as jnp

    a = jnp.full((size, size), 0.5, jnp.float32)
    matmul = jax.jit(lambda a: a @ a)
    matmul(a).block_until_ready()
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        matmul(a).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    return 2 * size**3 / best / 1e9


def measure(spec, args) -> dict:
    """One recipe's gradient step: its shapes, its time, its work and its floor."""
    model = build_model(spec, make_env(spec))
    model.learning_starts = 10 * args.warmup  # random actions fill the buffer, nothing trains
    model.learn(args.warmup)
    # Then the policy acts as it does in training (its action, its noise) with no update:
    # before learning_starts SB3 samples actions without the policy.
    per_call, model.gradient_steps, model.learning_starts = model.gradient_steps, 0, 0
    model.learn(args.warmup // 4, reset_num_timesteps=False)  # compiles the policy's step
    t0 = time.perf_counter()
    model.learn(args.warmup, reset_num_timesteps=False)
    env_step = (time.perf_counter() - t0) / args.warmup
    model.gradient_steps = per_call
    s = shapes_of(model, spec)
    delay = int(getattr(model, "policy_delay", 1))
    utd = model.gradient_steps / model.train_freq.frequency
    flops = update_flops(spec.algo, s).per_gradient_step(delay)
    seconds = time_updates(model, args.steps, args.repeats)
    floor = gemm_seconds(products(spec.algo, s), delay)
    return {
        "backend": spec.backend,
        "actor": list(s.actor_layers),
        "critic": list(s.critic_layers),
        "n_critics": s.n_critics,
        "batch": s.batch,
        "policy_delay": delay,
        # one env step of training without an update: the policy's step, the env's, the buffer's
        "env_step_ms": round(env_step * 1e3, 3),
        "updates_per_step": utd,
        # what a training step costs by these parts: the env step and its share of updates
        "training_step_ms": round((env_step + utd * seconds) * 1e3, 3),
        "ms_per_update": round(seconds * 1e3, 3),
        "mflop_per_update": round(flops / 1e6, 3),
        "gflops": round(flops / seconds / 1e9, 3),
        "share_of_peak": round(flops / seconds / 1e9 / args.peak, 4),
        "gemm_floor_ms": round(floor * 1e3, 3),
        "share_of_floor": round(floor / seconds, 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument(
        "--grid",
        type=Path,
        action="append",
        default=None,
        help=f"default: {', '.join(f'grids/{n}.yaml' for n in DEFAULT_GRIDS)}",
    )
    parser.add_argument("--algo", nargs="*", default=None)
    parser.add_argument("--steps", type=int, default=240, help="gradient steps per timed call")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=2000, help="env steps that fill the buffer")
    parser.add_argument("--peak-size", type=int, default=512)
    args = parser.parse_args()
    named = args.grid or [ROOT / "grids" / f"{n}.yaml" for n in DEFAULT_GRIDS]
    grids = [g.resolve() for g in named]
    shown = [str(g.relative_to(ROOT) if g.is_relative_to(ROOT) else g) for g in grids]
    result: dict[str, object] = {"grids": shown}
    with on_one_cpu():
        args.peak = peak_gflops(args.peak_size)
        result["peak_gflops"] = round(args.peak, 2)
        per_algo = {}
        for grid in grids:
            for algo, spec in recipes(grid, args.algo).items():
                label = algo if algo not in per_algo else f"{algo} ({grid.stem})"
                per_algo[label] = measure(spec, args)
        result["algos"] = per_algo
    report(result, args.json)


if __name__ == "__main__":
    main()
