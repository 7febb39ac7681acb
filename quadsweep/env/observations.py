"""Observation layouts: what a policy sees, independent of what it is trained under.

An observation set is a base set, then any disturbance features: ``err3``, ``err3+wind``,
``rates_err6+wind+failure``. The base sets filter the vector ``[p, q, r, e_p, e_q, e_r,
thrust, 10 i_p, 10 i_q, 10 i_r]`` with ``e = query - rate``, ``thrust`` the previous
normalised thrust command and ``i`` the integrated error. Every feature and its scale:

| token | features (count) | scale | clipped to |
|---|---|---|---|
| base sets | e (3); p, q, r (3); thrust (1); 10 i (3) | rad/s; 1; 10 rad | ±16.7; ±15.7; [0, 1]; ±5 |
| ``wind`` | air velocity at the hub, body frame, ``d (u, v, w) - R^T W`` (3) | / 3 m/s | ±10 |
| ``gust`` | the announced gust's direction (3) and peak (1) | unit; / 3 m/s | ±1; [0, 6.7] |
| ``failure`` | the loss of motor 1's maximum PWM, ``1 - factor`` (1) | fraction | [0, 1] |
| ``thrust`` | the previous thrust command of the altitude loop (1) | / ``THRUST_MAX`` | [0, 1] |
| ``cmd`` | the previous attitude command, normalised (3; zeros at an episode's start) | action | ±1 |
| ``stackK`` | memory: the last K frames of all the above, oldest first | | |
| ``paper`` | the paper's layout of the training condition (below) | raw | as published |

- ``wind``: what the drag depends on besides the rates (:mod:`quadsweep.env.kernels`); d is the preset's
  ``drag_ground_velocity`` (0 in ``paper``, whose drag sees only the wind; 1 in
  ``original``). ``WIND_SCALE`` = 3 m/s is the ``paper`` preset's default gust peak.
- ``gust``: what a ground station could announce; only the ``paper`` gust sampler has
  announced gusts (``original``'s are continuous turbulence: an error).
- ``thrust``: the base sets' thrust feature on any base set. At 1 the altitude loop is at its
  cap, and under the default motor failure motor 1's PWM is at its own ceiling (0.8 of
  65,535, equal to ``THRUST_MAX``): every command that asks more of motor 1 is lost, and only
  the other three motors can make the moment (they can: with motor 1 fixed, the mixer's
  other three rows are invertible). A policy that sees the thrust and the loss can know when.
- ``stackK`` (K >= 1): Gymnasium's ``FrameStackObservation`` (padded with the episode's first
  frame) around the env, flattened; the batch evaluation stacks the same way
  (:class:`FrameStack`). With ``cmd``, a policy can infer an unobserved failure or gust
  from what its commands did, as adaptive controllers do.
- ``paper``: nothing when nominal; the failure factor (1) under motor failure; under wind the
  sampler's wind direction and magnitude (4) and raw u, v, w (3, m/s, ±30).

Outside a disturbance, its features read as calm: zero wind, zero loss, no gust. The
``paper`` token keeps the published layouts (and their trial ids); its raw u, v, w grow
without bound on a task with no velocity loop, which is why the scaled ``wind`` exists.

The integrated error is integral action for a network: ``I_k = clip(I_{k-1} + e_k dt,
+-INTEGRAL_MAX)`` with ``I_{-1} = 0`` at the start of every episode (the clip is the
anti-windup), observed as ``INTEGRAL_GAIN * I`` so that its scale is the error's. The small
steady offsets on a plateau, which an error-only policy cannot see, add up in it.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

import numpy as np
from numba import njit

from quadsweep.env.conditions import check_condition
from quadsweep.env.errors import InputError
from quadsweep.env.kernels import wind_in_body
from quadsweep.env.params import CONTROL_DT, StateIndex, get_preset

INTEGRAL_MAX = 0.5  # rad: the anti-windup bound of the integrated rate error
INTEGRAL_GAIN = 10.0  # 1/s: the observation is 10 I, so a 0.1 s old error weighs as the error
WIND_SCALE = 3.0  # m/s: the wind features' unit (the paper preset's default gust peak)
WIND_CLIP = 10.0  # in WIND_SCALE units: 30 m/s

RATE_MAX = 5 * math.pi
VEL_MAX = 30.0
Z_MIN = -1000.0
_STATE_BOUNDS = {  # (low, high) of each state field: the params1 bounds
    StateIndex.Z: (Z_MIN, np.inf),
    **{i: (-VEL_MAX, VEL_MAX) for i in (StateIndex.U, StateIndex.V, StateIndex.W)},
    **{i: (-math.pi, math.pi) for i in (StateIndex.PHI, StateIndex.THETA, StateIndex.PSI)},
    **{i: (-RATE_MAX, RATE_MAX) for i in (StateIndex.P, StateIndex.Q, StateIndex.R)},
}
STATE_LOW = np.array([_STATE_BOUNDS[i][0] for i in StateIndex])
STATE_HIGH = np.array([_STATE_BOUNDS[i][1] for i in StateIndex])
# The bounds that end a training episode or flag an evaluation one: angles never do.
_ANGLES = np.isin(np.arange(len(StateIndex)), (StateIndex.PHI, StateIndex.THETA, StateIndex.PSI))
CHECK_LOW = np.where(_ANGLES, -np.inf, STATE_LOW)
CHECK_HIGH = np.where(_ANGLES, np.inf, STATE_HIGH)

_ERR_MAX = RATE_MAX + 1.0
_INT_MAX = INTEGRAL_GAIN * INTEGRAL_MAX


class Feature(NamedTuple):
    """One observation column: its name, and the bounds it is clipped to."""

    name: str
    low: float
    high: float


def _axes(prefix: str, low: float, high: float, names: str = "pqr") -> list[Feature]:
    return [Feature(f"{prefix}{a}", low, high) for a in names]


# Every feature a policy can observe, once: its code is its index here (observation_kernel
# fills them in this order; observation_reference builds them by name).
FEATURES: tuple[Feature, ...] = (
    *_axes("", -RATE_MAX, RATE_MAX),  # p, q, r
    *_axes("e_", -_ERR_MAX, _ERR_MAX),  # e = query - rate
    Feature("thrust", 0.0, 1.0),  # the previous normalised thrust command
    *_axes("i_", -_INT_MAX, _INT_MAX),  # 10 I: the integrated error
    *_axes("paper_gust_", -1.0, 1.0, "xyz"),  # paper: the sampler's wind direction
    Feature("paper_gust_peak", 0.0, 20.0),  # paper: the sampler's wind magnitude (m/s)
    *_axes("paper_", -VEL_MAX, VEL_MAX, "uvw"),  # paper: u, v, w (m/s)
    Feature("paper_factor", 0.0, 1.0),  # paper: the failure factor
    *_axes("wind_", -WIND_CLIP, WIND_CLIP, "xyz"),  # wind: the air velocity / WIND_SCALE
    Feature("loss", 0.0, 1.0),  # failure: 1 - factor
    *_axes("gust_", -1.0, 1.0, "xyz"),  # gust: the announced direction
    Feature("gust_peak", 0.0, 20.0 / WIND_SCALE),  # gust: the announced peak / WIND_SCALE
    *_axes("cmd_", -1.0, 1.0),  # cmd: the previous normalised attitude command
)
CODE = {f.name: i for i, f in enumerate(FEATURES)}
_CODE_BOUNDS = np.array([(f.low, f.high) for f in FEATURES])


def codes(*names: str) -> tuple[int, ...]:
    return tuple(CODE[n] for n in names)


# The first code of each group of three (and the single ones), for the compiled kernel.
C_RATE, C_ERR, C_THRUST, C_INT = CODE["p"], CODE["e_p"], CODE["thrust"], CODE["i_p"]
C_PAPER_GUST, C_PAPER_VEL, C_PAPER_FACTOR = CODE["paper_gust_x"], CODE["paper_u"], CODE["paper_factor"]
C_WIND, C_LOSS, C_GUST, C_GUST_PEAK, C_CMD = (
    CODE["wind_x"],
    CODE["loss"],
    CODE["gust_x"],
    CODE["gust_peak"],
    CODE["cmd_p"],
)
N_FEATURES = len(FEATURES)

BASE_SETS: dict[str, tuple[int, ...]] = {
    "err3": codes("e_p", "e_q", "e_r"),
    "rates_err6": codes("p", "q", "r", "e_p", "e_q", "e_r"),
    "rates_err_thrust7": codes("p", "q", "r", "e_p", "e_q", "e_r", "thrust"),
    "err_int6": codes("e_p", "e_q", "e_r", "i_p", "i_q", "i_r"),
}
OBS_SETS = BASE_SETS  # the paper's names: a base set alone observes no disturbance
TOKENS: dict[str, tuple[int, ...]] = {
    "wind": codes("wind_x", "wind_y", "wind_z"),
    "gust": codes("gust_x", "gust_y", "gust_z", "gust_peak"),
    "failure": codes("loss"),
    "thrust": codes("thrust"),
    "cmd": codes("cmd_p", "cmd_q", "cmd_r"),
}
PAPER_FEATURES: dict[str, tuple[int, ...]] = {
    "nominal": (),
    "motor_failure": codes("paper_factor"),
    "wind": codes(*(f"paper_gust_{c}" for c in "xyz"), "paper_gust_peak", *(f"paper_{c}" for c in "uvw")),
}
FEATURE_TOKENS = (*TOKENS, "paper", "stackK")
_STACK = re.compile(r"stack(\d+)$")


class ObservationLayout(NamedTuple):
    """An observation set resolved for a training condition: one frame's feature codes and
    clip bounds (float32), and how many frames the policy sees."""

    name: str
    codes: np.ndarray  # [frame dim] int64
    low: np.ndarray  # [frame dim] float32
    high: np.ndarray  # [frame dim] float32
    stack: int = 1

    @property
    def frame_dim(self) -> int:
        return int(self.codes.shape[0])

    @property
    def dim(self) -> int:
        """What the policy sees: ``stack`` frames."""
        return self.frame_dim * self.stack


def split_obs(obs_set: str, field: str = "obs_set") -> tuple[str, tuple[str, ...]]:
    """(base set, feature tokens) of an observation set's name; InputError naming ``field``."""
    if not isinstance(obs_set, str):
        raise InputError(f"{field}: expected an observation set name, got {obs_set!r}")
    base, *tokens = obs_set.split("+")
    if base not in BASE_SETS:
        raise InputError(
            f"{field}: unknown observation set {obs_set!r}; expected one of {', '.join(BASE_SETS)}, "
            f"then any of +{', +'.join(FEATURE_TOKENS)}"
        )
    for tok in tokens:
        if m := _STACK.match(tok):
            if int(m.group(1)) < 1:
                raise InputError(f"{field}: {obs_set!r}: a stack of {m.group(1)} frames; expected at least 1")
            continue
        if tok not in FEATURE_TOKENS:
            raise InputError(
                f"{field}: unknown feature {tok!r} in {obs_set!r}; "
                f"expected one of {', '.join(FEATURE_TOKENS)}"
            )
    if len(set(tokens)) != len(tokens):
        raise InputError(f"{field}: {obs_set!r} names a feature twice")
    if sum(bool(_STACK.match(t)) for t in tokens) > 1:
        raise InputError(f"{field}: {obs_set!r} names two frame stacks; expected one stackK")
    return base, tuple(tokens)


def check_obs_set(obs_set: str, model: str | None = None, field: str = "obs_set") -> str:
    """A valid observation set name, and (with ``model``) one whose features the model provides."""
    _, tokens = split_obs(obs_set, field)
    if model is not None and "gust" in tokens and get_preset(model).gust_sampler != "paper":
        raise InputError(
            f"{field}: {obs_set!r}: model {model!r} cannot provide 'gust' (its gusts are continuous "
            "turbulence, never announced); expected wind or failure"
        )
    return obs_set


def is_paper_layout(obs_set: str) -> bool:
    return "paper" in split_obs(obs_set)[1]


def observation_layout(obs_set: str, condition: str = "nominal") -> ObservationLayout:
    """The layout of ``obs_set`` for a policy trained under ``condition`` (which only the
    ``paper`` token reads: the published layouts depend on the training condition)."""
    base, tokens = split_obs(obs_set)
    codes = list(BASE_SETS[base])
    stack = 1
    for tok in tokens:
        if m := _STACK.match(tok):
            stack = int(m.group(1))
        elif tok == "paper":
            if condition not in PAPER_FEATURES:
                check_condition(condition)
                raise InputError(
                    f"obs_set: {obs_set!r}: 'paper' needs a single training condition, got {condition!r}"
                )
            codes += PAPER_FEATURES[condition]
        else:
            codes += TOKENS[tok]
    arr = np.array(codes, dtype=np.int64)
    bounds = _CODE_BOUNDS[arr].astype(np.float32)
    return ObservationLayout(
        obs_set, arr, np.ascontiguousarray(bounds[:, 0]), np.ascontiguousarray(bounds[:, 1]), stack
    )


def observation_bounds(obs_set: str, condition: str = "nominal") -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (float32) of the observation vector (every frame of a stack)."""
    layout = observation_layout(obs_set, condition)
    return np.tile(layout.low, layout.stack), np.tile(layout.high, layout.stack)


class FrameStack:
    """The batch evaluation's frame stack, built as Gymnasium's ``FrameStackObservation``
    (``padding_type="reset"``) then ``FlattenObservation`` build the env's: an episode's first
    frame fills the stack; each later one pushes the oldest out.

    | buffer | content |
    |---|---|
    | ``frames`` [N, K, d] | frame K - 1 the newest, frame k the one K - 1 - k steps older |
    """

    def __init__(self, k: int):
        self.k = k
        self.frames: np.ndarray | None = None

    def reset(self) -> None:
        self.frames = None

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        if self.k == 1:
            return frame
        if self.frames is None:
            self.frames = np.repeat(frame[:, None], self.k, axis=1)
        else:
            self.frames = np.concatenate([self.frames[:, 1:], frame[:, None]], axis=1)
        return self.frames.reshape(frame.shape[0], -1)


@njit(cache=True)
def integrate_error(state, query, integral):
    """Add this control step's error to ``integral`` [N, 3] (in place), clipped to the bound."""
    for n in range(state.shape[0]):
        for a in range(3):
            v = integral[n, a] + (query[n, a] - state[n, StateIndex.P + a]) * CONTROL_DT
            integral[n, a] = min(max(v, -INTEGRAL_MAX), INTEGRAL_MAX)


def integrate_error_reference(errors: np.ndarray) -> np.ndarray:
    """The plain definition, one episode of errors [T, 3] at a time: I_k for every k."""
    out = np.empty_like(errors, dtype=np.float64)
    acc = np.zeros(errors.shape[1])
    for k in range(errors.shape[0]):
        acc = np.clip(acc + errors[k] * CONTROL_DT, -INTEGRAL_MAX, INTEGRAL_MAX)
        out[k] = acc
    return out


@njit(cache=True)
def observation_kernel(
    state, query, prev_thrust, integral, factor, gust, wind, ground, prev_cmd, codes, low, high, out
):
    """Fill out [N, frame dim] with one frame of a batch's observations, clipped to [low, high].

    Inputs per row n: ``factor[n]`` motor 1's PWM ceiling, ``gust[n]`` [4] the sampler's wind
    features (direction, magnitude), ``wind[n]`` [3] the inertial wind now; ``ground`` is the
    preset's ``drag_ground_velocity`` (0 or 1), ``prev_cmd[n]`` [3] the previous normalised
    attitude command. Column i holds feature ``codes[i]`` of :data:`FEATURES`."""
    f = np.empty(N_FEATURES)
    for n in range(state.shape[0]):
        x = state[n]
        for a in range(3):
            f[C_RATE + a] = x[StateIndex.P + a]
            f[C_ERR + a] = query[n, a] - x[StateIndex.P + a]
            f[C_INT + a] = INTEGRAL_GAIN * integral[n, a]
            f[C_PAPER_VEL + a] = x[StateIndex.U + a]
            f[C_CMD + a] = prev_cmd[n, a]
        f[C_THRUST] = prev_thrust[n]
        for c in range(4):
            f[C_PAPER_GUST + c] = gust[n, c]
            f[C_GUST + c] = gust[n, c]
        f[C_GUST_PEAK] = gust[n, 3] / WIND_SCALE
        f[C_PAPER_FACTOR] = factor[n]
        f[C_LOSS] = 1.0 - factor[n]
        bx, by, bz = wind_in_body(x, wind[n, 0], wind[n, 1], wind[n, 2])
        f[C_WIND] = (ground * x[StateIndex.U] - bx) / WIND_SCALE
        f[C_WIND + 1] = (ground * x[StateIndex.V] - by) / WIND_SCALE
        f[C_WIND + 2] = (ground * x[StateIndex.W] - bz) / WIND_SCALE
        for i in range(codes.shape[0]):
            out[n, i] = min(max(f[codes[i]], low[i]), high[i])


def build_observation(
    layout: ObservationLayout,
    state: np.ndarray,
    query: np.ndarray,
    prev_thrust: np.ndarray,
    integral: np.ndarray | None = None,
    factor: np.ndarray | None = None,
    gust: np.ndarray | None = None,
    wind: np.ndarray | None = None,
    ground: float = 0.0,
    prev_cmd: np.ndarray | None = None,
) -> np.ndarray:
    """One frame of observations [N, frame dim] (float32) of a batch, clipped to the layout's
    bounds. ``integral`` [N, 3] (:func:`integrate_error`), ``factor`` [N], ``gust`` [N, 4],
    ``wind`` [N, 3] and ``prev_cmd`` [N, 3] default to calm (zeros, a healthy motor)."""
    n = state.shape[0]
    out = np.empty((n, layout.frame_dim), dtype=np.float32)

    def arr(a, shape, fill=0.0):
        return np.full(shape, fill) if a is None else np.ascontiguousarray(a, dtype=np.float64).reshape(shape)

    observation_kernel(
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(query, dtype=np.float64),
        np.ascontiguousarray(prev_thrust, dtype=np.float64),
        arr(integral, (n, 3)),
        arr(factor, (n,), 1.0),
        arr(gust, (n, 4)),
        arr(wind, (n, 3)),
        float(ground),
        arr(prev_cmd, (n, 3)),
        layout.codes,
        layout.low,
        layout.high,
        out,
    )
    return out


def observation_reference(
    layout: ObservationLayout, state, query, prev_thrust, integral, factor, gust, wind, ground, prev_cmd=None
) -> np.ndarray:
    """The plain numpy definition of :func:`build_observation` (the differential tests' oracle)."""
    phi, theta, psi = state[:, StateIndex.PHI], state[:, StateIndex.THETA], state[:, StateIndex.PSI]
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    # R: body to inertial (ZYX Euler); the wind in the body frame is R^T W
    R = np.stack(
        [
            np.stack([ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp], -1),
            np.stack([ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp], -1),
            np.stack([-st, sf * ct, cf * ct], -1),
        ],
        -2,
    )
    body = np.einsum("nji,nj->ni", R, wind)
    prev_cmd = np.zeros((state.shape[0], 3)) if prev_cmd is None else prev_cmd
    rates = state[:, StateIndex.P : StateIndex.R + 1]
    velocity = state[:, StateIndex.U : StateIndex.W + 1]
    groups = {  # each group of FEATURES by its first name, as the paper defines it
        "p": rates,
        "e_p": query - rates,
        "thrust": prev_thrust[:, None],
        "i_p": INTEGRAL_GAIN * integral,
        "paper_gust_x": gust,
        "paper_u": velocity,
        "paper_factor": factor[:, None],
        "wind_x": (ground * velocity - body) / WIND_SCALE,
        "loss": 1.0 - factor[:, None],
        "gust_x": gust[:, :3],
        "gust_peak": gust[:, 3:] / WIND_SCALE,
        "cmd_p": prev_cmd,
    }
    features = np.concatenate([groups[name] for name in sorted(groups, key=CODE.__getitem__)], axis=1)
    assert features.shape[1] == N_FEATURES
    return np.clip(features[:, layout.codes], layout.low, layout.high).astype(np.float32)


def out_of_bounds(state: np.ndarray) -> np.ndarray:
    """True where a state [..., 10] leaves the params1 bounds (angles excepted) or is non-finite."""
    s = np.asarray(state)
    return ~((s >= CHECK_LOW) & (s <= CHECK_HIGH)).all(axis=-1)
