"""A box of episodes: the set that ``sweep verify`` bounds and ``sweep falsify --box`` searches.

A box is one plateau of the attitude spec, started from a set of states: every initial
state, step amplitude and motor loss within its intervals. Its JSON:

```json
{
  "initial_state": {"z": [0.45, 0.55], "u": [-0.1, 0.1], "v": [-0.1, 0.1], "w": [-0.1, 0.1],
                    "phi": [-0.03, 0.03], "theta": [-0.03, 0.03], "psi": [-0.1, 0.1],
                    "p": [-0.02, 0.02], "q": [-0.02, 0.02], "r": [-0.02, 0.02]},
  "query": {"p": 0.3, "q": 0.0, "r": 0.0},
  "plateau_start": 0.03,
  "condition": "nominal",
  "model": "paper"
}
```

| key | holds | default |
|---|---|---|
| ``initial_state`` | ``[lo, hi]`` or a number per state (the sampler's names) | the sampler's range |
| ``query`` | per axis, the step's amplitude (rad/s): a number or an interval; 0 is no step | 0 |
| ``plateau_start`` | when the step comes (s): on the 0.03 s control grid, after the spec's look-back | 0.03 |
| ``condition`` | ``nominal``, or ``{"motor_failure": [lo, hi]}``: the loss of motor 1's maximum | nominal |
| ``model`` | the physics preset | the controller's, else ``paper`` |

Before the plateau the query is 0; from ``plateau_start`` it holds the amplitude to the
horizon, the spec's stability window ``T`` and one sample past it: one plateau per axis
with a step, and the clauses of that plateau (overshoot, offset, rising time).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from quadsweep.env.disturbances import _INITIAL_HIGH, _INITIAL_LOW
from quadsweep.env.params import CONTROL_DT, PRESETS, SIM_DT, STATE_FIELDS
from quadsweep.env.queries import QUERY_CLASSES, Breakpoints, n_control_steps
from quadsweep.errors import InputError, expect_number
from quadsweep.stl.observers import observer_params

AXES = ("p", "q", "r")
# The sampler's support of an amplitude: the widest query class's.
AMPLITUDE_MAX = max(max(abs(a) for a in c.amplitude) for c in QUERY_CLASSES.values())
CONDITIONS = ("nominal", "motor_failure")


class Box(NamedTuple):
    """A checked box; every interval as (lo, hi)."""

    initial_state: tuple[tuple[float, float], ...]  # [10], StateIndex order
    amplitude: tuple[tuple[float, float], ...]  # [3] p, q, r
    plateau_start: float
    condition: str
    loss: tuple[float, float]  # motor 1's lost share of its maximum (0, 0 nominal)
    model: str
    horizon_s: float | None = None  # enclose this long (``--horizon``); None: the window's

    @property
    def horizon(self) -> float:
        """The plateau's stability window and two samples past it, or ``horizon_s`` if
        longer, on the control grid."""
        window = observer_params("published")["T"]
        end = max(self.plateau_start + window + 2 * SIM_DT, self.horizon_s or 0.0)
        k = math.ceil(end / CONTROL_DT - 1e-9)
        return round(k * CONTROL_DT, 10)

    @property
    def stepped_axes(self) -> tuple[int, ...]:
        return tuple(a for a, (lo, hi) in enumerate(self.amplitude) if (lo, hi) != (0.0, 0.0))

    def coordinates(self) -> list[tuple[str, float, float]]:
        """Every coordinate of the box: (name, lo, hi), points included."""
        names = [*STATE_FIELDS, *(f"amplitude_{a}" for a in AXES), "loss"]
        ranges = [*self.initial_state, *self.amplitude, self.loss]
        return [(n, lo, hi) for n, (lo, hi) in zip(names, ranges, strict=True)]

    def with_ranges(self, ranges: list[tuple[float, float]]) -> Box:
        """The same box over other ranges of its coordinates (a part of a split)."""
        return self._replace(
            initial_state=tuple(ranges[:10]), amplitude=tuple(ranges[10:13]), loss=ranges[13]
        )

    def volume_dims(self) -> list[int]:
        return [i for i, (_, lo, hi) in enumerate(self.coordinates()) if hi > lo]

    def to_dict(self) -> dict[str, Any]:
        cond: Any = "nominal" if self.condition == "nominal" else {"motor_failure": list(self.loss)}
        return {
            "initial_state": {n: list(r) for n, r in zip(STATE_FIELDS, self.initial_state, strict=True)},
            "query": {a: list(r) for a, r in zip(AXES, self.amplitude, strict=True)},
            "plateau_start": self.plateau_start,
            "condition": cond,
            "model": self.model,
            **({"horizon_s": self.horizon_s} if self.horizon_s is not None else {}),
        }

    # --- the concrete episodes of the box (for falsification and containment) ---
    def queries(self, amplitudes: np.ndarray) -> np.ndarray:
        """[N, control steps, 3]: 0 before the plateau, the amplitude from it on."""
        k = n_control_steps(self.horizon)
        start = round(self.plateau_start / CONTROL_DT)
        q = np.zeros((len(amplitudes), k, 3))
        q[:, start:, :] = amplitudes[:, None, :]
        return q

    def breakpoints(self, amplitude: np.ndarray) -> tuple[Breakpoints, Breakpoints, Breakpoints]:
        return tuple(
            Breakpoints(np.array([0.0, self.plateau_start]), np.array([0.0, float(a)])) for a in amplitude
        )  # type: ignore[return-value]

    def decode(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(initial state [10], amplitudes [3], failure factor) at a point of the unit cube [14]."""
        lo = np.array([r[1] for r in self.coordinates()])
        hi = np.array([r[2] for r in self.coordinates()])
        x = lo + (hi - lo) * np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        return x[:10], x[10:13], 1.0 - float(x[13])

    def sample(self, n: int, seed: int = 0, corners: bool = True) -> np.ndarray:
        """Points of the unit cube [n (+ corners), 14]: uniform, then every corner of the
        coordinates that vary (at most 2^14)."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xB0C5]))
        points = rng.random((n, 14))
        if corners:
            dims = self.volume_dims()
            grid = np.array(np.meshgrid(*[[0.0, 1.0]] * len(dims))).reshape(len(dims), -1).T if dims else []
            extra = np.full((len(grid), 14), 0.5)
            if len(grid):
                extra[:, dims] = grid
            points = np.concatenate([points, extra]) if len(grid) else points
        return points


def _interval(value: Any, path: str) -> tuple[float, float]:
    if isinstance(value, list | tuple):
        if len(value) != 2:
            raise InputError(f"{path}: expected [lo, hi], got {value!r}")
        lo = expect_number(value[0], f"{path}[0]")
        hi = expect_number(value[1], f"{path}[1]")
        if lo > hi:
            raise InputError(f"{path}: lo {lo:g} > hi {hi:g}; expected lo <= hi")
        return lo, hi
    v = expect_number(value, path)
    return v, v


def parse_box(data: Any, source: str = "box", model: str | None = None) -> Box:
    """A box from its JSON mapping; every bad value is one line naming its key."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a JSON object")
    known = ("initial_state", "query", "plateau_start", "condition", "model")
    for key in data:
        if key not in known:
            raise InputError(f"{key}: unknown key; expected one of {', '.join(known)}")
    states = data.get("initial_state", {})
    if not isinstance(states, dict):
        raise InputError(f"initial_state: expected an object of intervals by state, got {states!r}")
    for name in states:
        if name not in STATE_FIELDS:
            raise InputError(
                f"initial_state.{name}: no such state; expected one of {', '.join(STATE_FIELDS)}"
            )
    initial = tuple(
        _interval(states[n], f"initial_state.{n}") if n in states else (float(lo), float(hi))
        for n, lo, hi in zip(STATE_FIELDS, _INITIAL_LOW, _INITIAL_HIGH, strict=True)
    )
    query = data.get("query", {})
    if not isinstance(query, dict):
        raise InputError(f"query: expected an object of amplitudes by axis, got {query!r}")
    for axis in query:
        if axis not in AXES:
            raise InputError(f"query.{axis}: no such axis; expected one of p, q, r")
    d = observer_params("published")["d"]
    amplitude = []
    for axis in AXES:
        lo, hi = _interval(query.get(axis, 0.0), f"query.{axis}")
        if max(abs(lo), abs(hi)) > AMPLITUDE_MAX:
            raise InputError(
                f"query.{axis}: [{lo:g}, {hi:g}] leaves the sampler's support; expected amplitudes "
                f"within +-{AMPLITUDE_MAX:g} rad/s"
            )
        if (lo, hi) != (0.0, 0.0) and not (lo > d or hi < -d):
            raise InputError(
                f"query.{axis}: [{lo:g}, {hi:g}]: a step must be larger than the spec's d = {d:g} rad/s "
                "and of one sign (0 for no step)"
            )
        amplitude.append((lo, hi))
    start = expect_number(data.get("plateau_start", CONTROL_DT), "plateau_start", 0.0)
    grid = round(start / CONTROL_DT)
    eps = observer_params("published")["eps"]
    if abs(grid * CONTROL_DT - start) > 1e-9 or start <= eps:
        raise InputError(
            f"plateau_start: {start:g} s; expected a time on the {CONTROL_DT:g} s control grid after "
            f"the spec's look-back ({eps:g} s)"
        )
    condition = data.get("condition", "nominal")
    loss = (0.0, 0.0)
    if isinstance(condition, dict):
        if list(condition) != ["motor_failure"]:
            raise InputError(f"condition: {condition!r}; expected nominal or {{motor_failure: [lo, hi]}}")
        loss = _interval(condition["motor_failure"], "condition.motor_failure")
        if not (0.0 <= loss[0] and loss[1] < 1.0):
            raise InputError(f"condition.motor_failure: {list(loss)}; expected a loss within [0, 1)")
        condition = "motor_failure"
    elif condition not in CONDITIONS:
        raise InputError(f"condition: unknown value {condition!r}; expected nominal or motor_failure")
    preset = data.get("model", model or "paper")
    if preset not in PRESETS:
        raise InputError(f"model: unknown value {preset!r}; expected one of {', '.join(PRESETS)}")
    box = Box(initial, tuple(amplitude), round(grid * CONTROL_DT, 10), condition, loss, preset)
    if not box.stepped_axes:
        raise InputError("query: no axis has a step; expected a nonzero amplitude on at least one axis")
    return box


def load_box(path: str | Path, model: str | None = None) -> Box:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such box file")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return parse_box(data, str(path), model)
