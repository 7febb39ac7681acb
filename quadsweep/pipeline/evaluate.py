"""Judge a controller: batched rollouts on the seeded evaluation queries, then the STL
observers; PIDs and learned policies go through the same path.

The queries and disturbances depend only on the evaluation spec and the test condition,
so every controller of a sweep meets the same 100 queries, initial states, failure
factors and gusts (paired comparisons), and a trace can be regenerated exactly.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quadsweep.env.conditions import KINDS, Condition, check_condition, check_severity
from quadsweep.env.controllers import Controller
from quadsweep.env.kernels import aero_accelerations
from quadsweep.env.observations import observation_layout
from quadsweep.env.params import CMD_LIMITS, SUBSTEPS, THRUST_MAX, get_preset, pack
from quadsweep.env.pid import make_controller
from quadsweep.env.policy import PolicyController
from quadsweep.env.queries import sample_queries
from quadsweep.env.reward import tracking_reward
from quadsweep.env.rollout import Trace, rollout, sample_disturbances
from quadsweep.errors import InputError
from quadsweep.pipeline.checkpoint import read_checkpoint
from quadsweep.pipeline.coupling import coupling_metrics
from quadsweep.pipeline.spec import BASELINES, EvalSpec
from quadsweep.stl.observers import AXES, N_STABLE_PLATEAUS, observe, table_columns
from quadsweep.store import schema as S


class Evaluation(NamedTuple):
    metrics: dict[str, float]  # one row of the evaluations table (without its key)
    episodes: dict[str, np.ndarray]  # columns of the episodes table (without its key)
    trace: Trace


@functools.lru_cache(maxsize=8)
def _queries(seed: int, n: int, query_class: str, horizon: float) -> np.ndarray:
    q = sample_queries(seed, n, query_class, horizon)
    q.setflags(write=False)
    return q


def load_policy(
    path: str | Path, obs_set: str, obs_condition: str = "nominal", model_preset: str = "paper"
) -> PolicyController:
    """A checkpoint zip's actor as a controller, read without unpickling anything
    (:mod:`quadsweep.pipeline.checkpoint`), checking that its observation size matches."""
    path = Path(path)
    actor = read_checkpoint(path).actor
    expected = observation_layout(obs_set, obs_condition).dim
    if actor.obs_dim != expected:
        raise InputError(
            f"controller {path}: observation space ({actor.obs_dim},) does not match "
            f"obs set {obs_set!r} under {obs_condition} (expected ({expected},))"
        )
    return PolicyController(actor, obs_set, obs_condition, model=model_preset)


def controller_for(
    source: str, obs_set: str = "err3", obs_condition: str = "nominal", model: str = "paper"
) -> Controller:
    """``pid1``, ``pid2`` or the path of a checkpoint zip (trained on ``model``, whose drag the
    ``wind`` features describe)."""
    if source in BASELINES:
        return make_controller(source)
    return load_policy(source, obs_set, obs_condition, model)


def as_condition(condition: Condition | str) -> Condition:
    return condition if isinstance(condition, Condition) else Condition(condition)


def regenerate_trace(controller: Controller, spec: EvalSpec, condition: Condition | str, model: str) -> Trace:
    """The exact trace an evaluation saw, from the controller and the evaluation spec."""
    cond = as_condition(condition)
    queries = _queries(spec.eval_seed, spec.queries, spec.query_class, spec.horizon_s)
    dist = sample_disturbances(spec.eval_seed, spec.queries, cond.name, model, spec.horizon_s, cond.severity)
    return rollout(controller, queries, cond.name, model, horizon=spec.horizon_s, disturbances=dist)


def axis_columns(rows: dict[str, np.ndarray]) -> dict[str, float]:
    """The three OK columns of each axis alone (``ok_rise_p`` ... ``ok_overshoot_r``)."""
    out = {}
    for a, name in enumerate(AXES):
        mine = rows["axis"] == a
        cols = table_columns({k: np.asarray(v)[mine] for k, v in rows.items()})
        out.update({f"{ok}_{name}": cols[ok] for ok in (S.OK_RISE, S.OK_OFFSET, S.OK_OVERSHOOT)})
    return out


def saturation(trace: Trace, model: str, aero: bool = False) -> dict[str, float]:
    """% of a trace's samples at the caps and beyond authority (:func:`saturation_shares`)."""
    return saturation_shares(trace.commands, trace.state, trace.failure_factor, trace.wind, model, aero)


def saturation_shares(
    commands: np.ndarray,
    states: np.ndarray,
    failure_factor: np.ndarray,
    wind: np.ndarray,
    model: str,
    aero: bool = False,
) -> dict[str, float]:
    """% of samples [N, S] with the altitude loop's thrust at its cap, with motor 1's mixed
    command (thrust - phi/2 - theta/2 - psi, :func:`quadsweep.env.kernels.rotor_omegas`) above its
    ceiling, and (where drag acts: ``aero``) with the drag and wind's angular acceleration
    beyond the largest command's on some axis: what the physics took from every controller
    alike. ``commands`` [N, S, 4] are the PWM commands in force at each sample, ``states``
    [N, S, 10] and ``wind`` [N, S, 3] the state and wind there, ``failure_factor`` [N]."""
    c = commands
    pwm1 = c[..., 0] - 0.5 * c[..., 1] - 0.5 * c[..., 2] - c[..., 3]
    params = get_preset(model).params
    ceiling = params.pwm_max * np.asarray(failure_factor)[:, None]
    beyond = 0.0
    if aero:
        accel = np.empty(states.shape[:2] + (3,))
        aero_accelerations(
            np.ascontiguousarray(states, dtype=np.float64),
            np.ascontiguousarray(c, dtype=np.float64),
            np.ascontiguousarray(failure_factor, dtype=np.float64),
            np.ascontiguousarray(wind, dtype=np.float64),
            pack(params),
            accel,
        )
        beyond = float(100 * np.mean((np.abs(accel) > np.array(params.authority())).any(axis=-1)))
    return {
        S.THRUST_SATURATED: float(100 * np.mean(c[..., 0] >= THRUST_MAX)),
        S.MOTOR1_CAPPED: float(100 * np.mean(np.rint(pwm1) > ceiling)),
        S.BEYOND_AUTHORITY: beyond,
    }


def evaluate_controller(
    controller: Controller,
    spec: EvalSpec,
    condition: Condition | str,
    model: str,
    coupling: dict[str, float] | None = None,
) -> Evaluation:
    """One controller under one test condition (and severity): the paper's columns and more.
    ``coupling``: the controller's :func:`~quadsweep.pipeline.coupling.coupling_metrics`, when the
    caller measured them already (they do not depend on the condition)."""
    cond = as_condition(condition)
    t0 = time.perf_counter()
    trace = regenerate_trace(controller, spec, cond, model)
    t1 = time.perf_counter()
    rates = np.stack([trace.p, trace.q, trace.r], axis=-1)
    rows = observe(trace.t, rates, trace.query, spec.stl_preset)
    t2 = time.perf_counter()
    metrics = table_columns(rows)
    oks = [metrics[S.OK_RISE], metrics[S.OK_OFFSET], metrics[S.OK_OVERSHOOT]]
    metrics[S.STL_SCORE] = float(np.mean(oks)) if np.all(np.isfinite(oks)) else float("nan")
    metrics[S.MEAN_REWARD] = float(tracking_reward(np.abs(trace.query - rates).sum(axis=-1)).mean())
    commands = trace.commands[:, ::SUBSTEPS, 1:] / np.asarray(CMD_LIMITS)  # one row per control step
    metrics[S.CHATTER] = float(np.abs(np.diff(commands, axis=1)).mean())
    metrics[S.TOTAL_PLATEAUS] = int(rows[N_STABLE_PLATEAUS].sum())
    metrics.update(axis_columns(rows))
    metrics.update(saturation(trace, model, KINDS[cond.name].aero))
    metrics.update(coupling or coupling_metrics(controller, spec.query_class, model))
    metrics.update(
        severity=cond.resolved(get_preset(model)),
        n_episodes=spec.queries,
        diverged=int(trace.diverged.sum()),
        left_bounds=int(trace.left_bounds.sum()),
        query_class=spec.query_class,
        eval_seed=spec.eval_seed,
        stl_preset=spec.stl_preset,
        simulate_s=t1 - t0,
        stl_s=t2 - t1,
    )
    episodes = {k: v for k, v in rows.items() if k != "axis"}
    episodes["axis"] = np.array([AXES[a] for a in rows["axis"]])
    return Evaluation(metrics, episodes, trace)


def evaluate_once(
    controller: Controller,
    episodes: int,
    condition: str,
    model: str,
    query_class: str = "easy",
    seed: int = 0,
    stl_preset: str = "published",
    severity: float | None = None,
) -> Evaluation:
    """One controller on ``episodes`` seeded queries under one condition and severity."""
    cond = Condition(check_condition(condition), check_severity(condition, severity))
    spec = EvalSpec(
        queries=episodes,
        query_class=query_class,
        test_conditions=(cond,),
        stl_preset=stl_preset,
        eval_seed=seed,
    )
    return evaluate_controller(controller, spec, cond, model)


def evaluate_pid(
    name: str,
    episodes: int,
    condition: str,
    model: str,
    query_class: str,
    seed: int,
    stl_preset: str,
    severity: float | None = None,
) -> dict:
    """The paper's nine columns (and the evaluation's other figures) for one PID."""
    metrics = evaluate_once(
        make_controller(name), episodes, condition, model, query_class, seed, stl_preset, severity
    ).metrics
    return {"controller": name, "condition": condition, "model": model, **metrics}
