"""Sound lower bounds on the attitude spec's clause margins (rad/s, as ``sweep falsify``
minimises them: :func:`quadsweep.stl.observers.plateau_margins`), from an enclosure.

At the plateau start ``t0`` of an axis with step ``s`` (rate x, query q = s on the plateau):

| clause | margin | its lower bound, from each sample's |
|---|---|---|
| overshoot | ``alpha |s| - max_[t0, t0+T1] (x - q)`` (``q - x`` stepping down) | the smallest |
| offset | ``beta |s| - max_[t0+T1, t0+T] |x - q|`` | the smallest (``|y|``: both signs) |
| rising | ``max_[t0, t0+T] (gamma |q| - |x - q|)`` | the largest |

Each sample's bound is the lower end of an affine form (the step and the rate share the
box's symbols, so ``x - q`` keeps their correlation). A window is the samples whose time lies
in it, as the observers take them; where that is a maximum of margins (rising), a sample on
the window's far edge is left out (a lower bound over fewer samples is still one), and
where it is a minimum (overshoot, offset), it is kept.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from quadsweep.pipeline.box import AXES, Box
from quadsweep.stl.observers import CLAUSES, observer_params
from quadsweep.verify.affine import Affine
from quadsweep.verify.closed_loop import Enclosure

EDGE = 1e-9  # s: sample times carry float error (0.060000000000000005)


class ClauseBound(NamedTuple):
    axis: str
    clause: str
    lower: float

    @property
    def verdict(self) -> str:
        return "verified" if self.lower > 0 else "unknown"


def _lower_abs_margin(bound: Affine, y: Affine) -> float:
    """A lower bound of ``bound - |y|``: the smaller of ``bound - y`` and ``bound + y``."""
    return min((bound - y).interval().lo, (bound + y).interval().lo)


def clause_bounds(enc: Enclosure, box: Box, stl_preset: str = "published") -> list[ClauseBound]:
    """Every clause of every stepped axis, its margin's lower bound over the box."""
    values = observer_params(stl_preset)
    alpha, beta, gamma, T1, T = values["alpha"], values["beta"], values["gamma"], values["T1"], values["T"]
    t0 = box.plateau_start
    out = []
    for a in box.stepped_axes:
        s = enc.amplitude[a]
        up = box.amplitude[a][0] > 0
        size = s if up else -s  # |s|: the step is of one sign over the box
        over, off, reach = math.inf, math.inf, -math.inf
        for j, t in enumerate(enc.t):
            x, q = enc.rates[j][a], enc.queries[j][a]
            y = x - q
            if t0 - EDGE <= t <= t0 + T1 + EDGE:
                past = y if up else -y
                over = min(over, (alpha * size - past).interval().lo)
            if t0 + T1 - EDGE <= t <= t0 + T + EDGE:
                off = min(off, _lower_abs_margin(beta * size, y))
            if t0 - EDGE <= t <= t0 + T - EDGE:
                reach = max(reach, _lower_abs_margin(gamma * size, y))
        for clause, lower in zip(CLAUSES, (over, off, reach), strict=True):
            out.append(ClauseBound(AXES[a], clause, float(lower)))
    return out
