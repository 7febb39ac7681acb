"""Cross-axis coupling: how much a step on one axis moves the other two, whose queries hold
still. The paper traced its controllers' "spikes" to "spurious correlations between the
errors on one axis and the command on another axis"; this measures them directly.

Probe queries, the same for every controller (no randomness), one episode per stepped axis:

| time (s) | 0-0.5 | 0.5-1.5 | 1.5-2.5 | 2.5-3.5 | 3.5-4.5 |
|---|---|---|---|---|---|
| stepped axis | 0 | +A | 0 | -A | 0 |
| the other two | 0 | 0 | 0 | 0 | 0 |

with A the evaluation class's largest amplitude (0.2 rad/s for ``easy``), from rest at hover
(every state zero), in the nominal model. Why nominal and from rest: the rigid body and the
mixer are then symmetric, so the rates of axes that nobody commands stay at exactly 0
unless the controller itself moves them (a decoupled controller reads 0; a test checks it),
and wind or a capped motor, which couple the axes physically, do not count against it.

For each ordered pair (stepped a, other b), the response is ``max_t |rate_b(t)| / A``: the
share of the step that leaks into b. ``xcouple_max`` is the largest over the six pairs,
``xcouple_mean`` their mean; both are 0 for a decoupled controller.
"""

from __future__ import annotations

import numpy as np

from quadsweep.env.controllers import Controller
from quadsweep.env.params import CONTROL_DT, SUBSTEPS
from quadsweep.env.queries import get_query_class, n_control_steps
from quadsweep.env.rollout import Disturbances, rollout
from quadsweep.store import schema as S

PROBE_HORIZON_S = 4.5
PROBE_STEPS = ((0.5, 1.0), (1.5, 0.0), (2.5, -1.0), (3.5, 0.0))  # (from t, the level in A)


def probe_queries(amplitude: float) -> np.ndarray:
    """[3 episodes, control steps, 3]: episode a steps axis a as the table says."""
    k = n_control_steps(PROBE_HORIZON_S)
    t = CONTROL_DT * np.arange(k)
    level = np.zeros(k)
    for start, value in PROBE_STEPS:
        level[t >= start - 1e-9] = value * amplitude
    out = np.zeros((3, k, 3))
    for a in range(3):
        out[a, :, a] = level
    return out


def pair_responses(controller: Controller, query_class: str = "easy", model: str = "paper") -> np.ndarray:
    """[3 stepped, 3 other]: the peak response of each other axis over the step (the
    diagonal is 0)."""
    amplitude = max(abs(v) for v in get_query_class(query_class).amplitude)
    queries = probe_queries(amplitude)
    k = queries.shape[1]
    calm = Disturbances(np.zeros((3, 10)), np.ones(3), np.zeros((3, k * SUBSTEPS, 3)), np.zeros((3, k, 4)))
    trace = rollout(controller, queries, "nominal", model, horizon=PROBE_HORIZON_S, disturbances=calm)
    rates = np.stack([trace.p, trace.q, trace.r], axis=-1)  # [3, samples, 3]
    peak = np.abs(rates).max(axis=1) / amplitude
    np.fill_diagonal(peak, 0.0)
    return peak


def coupling_metrics(
    controller: Controller, query_class: str = "easy", model: str = "paper"
) -> dict[str, float]:
    """``xcouple_max`` and ``xcouple_mean`` (fractions of the step) of one controller."""
    peak = pair_responses(controller, query_class, model)
    off = peak[~np.eye(3, dtype=bool)]
    return {S.XCOUPLE_MAX: float(off.max()), S.XCOUPLE_MEAN: float(off.mean())}
