"""Test and training conditions: what each one is, its severity, and how the disturbances of
one episode are sampled. The gymnasium env and the batch rollout both sample through
:func:`sample_episode`, so they see the same episode for the same seed and index.

| condition | severity | 0 means | valid range | default: paper / original |
|---|---|---|---|---|
| ``nominal`` | none (always 0) | - | - | - |
| ``motor_failure`` | loss of motor 1's maximum PWM, ``1 - factor`` | a healthy motor | [0, 1) | 0.2 / 0.2 |
| ``wind`` | peak gust speed (m/s) | drag on, still air | [0, 20] | 3 / 10 |

- Motor failure caps motor 1's PWM at ``(1 - severity) * 65535`` in every episode (the
  original code's fixed factor; 0.2 is its factor 0.8). The altitude loop clips thrust at
  52,428 = 0.8 * 65535, so the cap binds from severity 0.2 on (below it, only when mixing
  adds to a saturated thrust); beyond about 0.21 a PID2-held vehicle can no longer fly.
- Wind turns drag on (the nominal model neglects aerodynamic effects) and blows the
  preset's gusts (:mod:`quadsweep.env.disturbances`), whose peaks scale with the severity.

Training may draw its condition per episode (:class:`TrainingDistribution`): a severity
range, ``{wind: {uniform: [0, 3]}}``, or a mixture, ``{mixture: {nominal: 0.5, wind: 0.5}}``
(a member may carry its own severity: ``{wind: {weight: 0.5, severity: {uniform: [0, 3]}}}``).
A fixed condition and severity draws nothing, so its episode stream is the one it always had.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from quadsweep.env.disturbances import episode_signals, sample_gusts, sample_initial_state
from quadsweep.env.errors import InputError
from quadsweep.env.params import CONTROL_DT, SIM_DT, ModelPreset, check_failure_factor


@dataclass(frozen=True)
class ConditionKind:
    """What a condition does to an episode."""

    name: str
    severity_unit: str  # "" for nominal: it takes no severity
    max_severity: float
    max_inclusive: bool
    aero: bool  # drag and wind act


KINDS: dict[str, ConditionKind] = {
    "nominal": ConditionKind("nominal", "", 0.0, True, False),
    "motor_failure": ConditionKind("motor_failure", "loss of motor 1's maximum", 1.0, False, False),
    "wind": ConditionKind("wind", "peak gust speed, m/s", 20.0, True, True),
}
CONDITIONS: tuple[str, ...] = tuple(KINDS)
# Part of a wind-trained trial's identity: bump it when what its training episodes see
# changes. 2: a training episode is a window at a random time of a 20 s gust schedule
# (before, every episode started at t = 0, and the paper sampler's first gust never came
# before 1 s: training "under wind" met almost no gust).
WIND_WINDOW_VERSION = 2


def check_condition(condition: str) -> str:
    if condition not in KINDS:
        raise InputError(f"condition: unknown value {condition!r}; expected one of {', '.join(CONDITIONS)}")
    return condition


def check_severity(condition: str, severity: float | None, field: str = "severity") -> float | None:
    """A severity for ``condition`` (None: the preset's default); ValueError naming ``field``."""
    kind = KINDS[check_condition(condition)]
    if severity is None:
        return None
    if condition == "nominal":
        raise InputError(f"{field}: nominal takes no severity, got {severity!r}")
    if isinstance(severity, bool) or not isinstance(severity, int | float) or not math.isfinite(severity):
        raise InputError(f"{field}: expected a number for {condition}, got {severity!r}")
    upper_ok = severity <= kind.max_severity if kind.max_inclusive else severity < kind.max_severity
    if severity < 0 or not upper_ok:
        bracket = "]" if kind.max_inclusive else ")"
        raise InputError(
            f"{field}: {severity!r} is outside [0, {kind.max_severity:g}{bracket} for {condition} "
            f"({kind.severity_unit})"
        )
    return float(severity)


def default_severity(condition: str, preset: ModelPreset) -> float:
    return {"nominal": 0.0, "motor_failure": preset.failure_severity, "wind": preset.wind_severity}[
        check_condition(condition)
    ]


@dataclass(frozen=True)
class Condition:
    """A condition and its severity (None: the model preset's default)."""

    name: str
    severity: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "severity", check_severity(self.name, self.severity))

    def resolved(self, preset: ModelPreset) -> float:
        """The severity in force under ``preset``."""
        return default_severity(self.name, preset) if self.severity is None else self.severity

    def label(self, preset: ModelPreset) -> str:
        """``wind`` at the preset's default severity, ``wind@1.5`` at another."""
        sev = self.resolved(preset)
        return self.name if sev == default_severity(self.name, preset) else f"{self.name}@{sev:g}"


def parse_conditions(value: Any, path: str) -> list[Condition]:
    """One entry of a condition list: ``wind``, ``wind@3.0``, ``{wind: 3.0}``, ``{wind: [0, 1.5,
    3]}`` (one condition per severity) or ``{name: wind, severity: 3.0}`` (the stored form)."""
    if isinstance(value, Condition):
        return [value]
    if isinstance(value, str):
        name, at, sev = value.partition("@")
        check_named(name, path)
        if not at:
            return [Condition(name)]
        try:
            severity = float(sev)
        except ValueError:
            raise InputError(f"{path}: severity {sev!r} of {value!r} is not a number") from None
        return [Condition(name, check_severity(name, severity, path))]
    if isinstance(value, dict) and set(value) <= {"name", "severity"} and "name" in value:
        check_named(value["name"], f"{path}.name")
        return [
            Condition(value["name"], check_severity(value["name"], value.get("severity"), f"{path}.severity"))
        ]
    if isinstance(value, dict) and len(value) == 1:
        ((name, sev),) = value.items()
        check_named(name, path)
        severities = sev if isinstance(sev, list) else [sev]
        if not severities:
            raise InputError(f"{path}.{name}: expected a severity or a non-empty list of severities")
        return [
            Condition(
                name, check_severity(name, s, f"{path}.{name}" + (f"[{i}]" if isinstance(sev, list) else ""))
            )
            for i, s in enumerate(severities)
        ]
    raise InputError(f"{path}: expected a condition name or {{condition: severity}}, got {value!r}")


def check_named(name: Any, path: str) -> None:
    if name not in KINDS:
        raise InputError(f"{path}: unknown condition {name!r}; expected one of {', '.join(CONDITIONS)}")


class SeverityRange(NamedTuple):
    """A training severity drawn per episode, uniform on [low, high]."""

    low: float
    high: float


TrainSeverity = float | SeverityRange | None  # None: the preset's default


def parse_train_severity(condition: str, value: Any, field: str) -> TrainSeverity:
    """A training severity: a number, ``{uniform: [low, high]}`` within the condition's range,
    or None (the preset's default)."""
    if isinstance(value, SeverityRange):
        value = {"uniform": list(value)}
    if isinstance(value, dict):
        if set(value) != {"uniform"}:
            raise InputError(f"{field}: expected a number or {{uniform: [low, high]}}, got {value!r}")
        args = value["uniform"]
        if condition == "nominal":
            raise InputError(f"{field}: nominal takes no severity, got {value!r}")
        if not (isinstance(args, list | tuple) and len(args) == 2) or any(
            isinstance(a, bool) or not isinstance(a, int | float) for a in args
        ):
            raise InputError(f"{field}.uniform: expected [low, high], got {args!r}")
        low = check_severity(condition, args[0], f"{field}.uniform[0]")
        high = check_severity(condition, args[1], f"{field}.uniform[1]")
        if not low < high:
            raise InputError(f"{field}.uniform: expected low < high, got {list(args)!r}")
        return SeverityRange(low, high)
    return check_severity(condition, value, field)


class TrainingMember(NamedTuple):
    name: str
    weight: float
    severity: TrainSeverity


@dataclass(frozen=True)
class TrainingDistribution:
    """What each training episode is trained under: one member, or a mixture drawn per
    episode with the given weights; each member's severity is fixed or drawn per episode.

    Draws come from the env's generator, before the episode's own disturbances: one
    ``rng.choice`` for a mixture, one ``rng.uniform`` for a severity range, none otherwise."""

    members: tuple[TrainingMember, ...]

    @property
    def is_mixture(self) -> bool:
        return len(self.members) > 1

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.members)

    def draw(self, rng: np.random.Generator, preset: ModelPreset) -> tuple[str, float]:
        """(condition, severity) of one training episode."""
        member = self.members[0]
        if self.is_mixture:
            weights = np.array([m.weight for m in self.members])
            member = self.members[int(rng.choice(len(self.members), p=weights / weights.sum()))]
        sev = member.severity
        if isinstance(sev, SeverityRange):
            return member.name, float(rng.uniform(sev.low, sev.high))
        return member.name, Condition(member.name, sev).resolved(preset)

    def label(self, preset: ModelPreset) -> str:
        """``wind@1.5`` (:meth:`Condition.label`), ``motor_failure@0-0.2`` for a drawn severity,
        and a mixture's members with their weights: ``nominal 0.5 + motor_failure 0.5``."""

        def member(m: TrainingMember) -> str:
            if isinstance(m.severity, SeverityRange):
                return f"{m.name}@{m.severity.low:g}-{m.severity.high:g}"
            return Condition(m.name, m.severity).label(preset)

        if not self.is_mixture:
            return member(self.members[0])
        return " + ".join(f"{member(m)} {m.weight:g}" for m in self.members)

    def max_severity(self, name: str, preset: ModelPreset) -> float:
        """The largest severity of ``name`` this distribution can draw (0 if never drawn)."""
        out = 0.0
        for m in self.members:
            if m.name == name:
                sev = m.severity
                out = max(
                    out,
                    sev.high if isinstance(sev, SeverityRange) else Condition(m.name, sev).resolved(preset),
                )
        return out


def single(condition: str, severity: Any = None, field: str = "train_severity") -> TrainingDistribution:
    check_condition(condition)
    return TrainingDistribution(
        (TrainingMember(condition, 1.0, parse_train_severity(condition, severity, field)),)
    )


def parse_mixture(value: Any, field: str) -> TrainingDistribution:
    """``{nominal: 0.5, wind: 0.25, motor_failure: {weight: 0.25, severity: {uniform: [0, 0.2]}}}``."""
    if not isinstance(value, dict) or not value:
        raise InputError(f"{field}: expected a mapping of conditions to weights, got {value!r}")
    members = []
    for name, spec in value.items():
        check_named(name, f"{field}.{name}")
        severity = None
        if isinstance(spec, dict):
            unknown = set(spec) - {"weight", "severity"}
            if unknown or "weight" not in spec:
                raise InputError(
                    f"{field}.{name}: expected a weight or {{weight: w, severity: s}}, got {spec!r}"
                )
            weight, severity = spec["weight"], spec.get("severity")
        else:
            weight = spec
        if (
            isinstance(weight, bool)
            or not isinstance(weight, int | float)
            or not math.isfinite(weight)
            or weight < 0
        ):
            raise InputError(f"{field}.{name}: expected a weight >= 0, got {weight!r}")
        members.append(
            TrainingMember(
                name, float(weight), parse_train_severity(name, severity, f"{field}.{name}.severity")
            )
        )
    if sum(m.weight for m in members) <= 0:
        raise InputError(f"{field}: the weights sum to 0; expected a positive total")
    return TrainingDistribution(tuple(members))


def mixture_mapping(dist: TrainingDistribution) -> dict[str, Any]:
    """The stored form of a mixture (what :func:`parse_mixture` reads)."""
    out: dict[str, Any] = {}
    for m in dist.members:
        if m.severity is None:
            out[m.name] = m.weight
        else:
            sev = {"uniform": list(m.severity)} if isinstance(m.severity, SeverityRange) else m.severity
            out[m.name] = {"weight": m.weight, "severity": sev}
    return out


def parse_training_entries(value: Any, path: str) -> list[dict[str, Any]]:
    """One entry of a grid's ``train_condition`` axis as trial fields (``train_condition``,
    ``train_severity``, ``train_mixture``): the test-condition forms (``wind``, ``wind@2``,
    ``{wind: [1.5, 3]}``), a severity range ``{wind: {uniform: [0, 3]}}``, or a mixture
    ``{mixture: {...}}``."""
    if isinstance(value, dict) and len(value) == 1:
        ((name, arg),) = value.items()
        if name == "mixture":
            parse_mixture(arg, f"{path}.mixture")
            return [{"train_condition": "mixture", "train_severity": None, "train_mixture": dict(arg)}]
        if isinstance(arg, dict) and "uniform" in arg:
            check_named(name, path)
            parse_train_severity(name, arg, f"{path}.{name}")
            return [{"train_condition": name, "train_severity": dict(arg), "train_mixture": None}]
    return [
        {"train_condition": c.name, "train_severity": c.severity, "train_mixture": None}
        for c in parse_conditions(value, path)
    ]


class EpisodeDisturbance(NamedTuple):
    """Everything random about one episode except its query."""

    initial_state: np.ndarray  # [10]
    failure_factor: float  # motor 1's PWM ceiling, as a fraction of PWM_MAX
    wind: np.ndarray  # [J, 3] absolute wind at each integration step (inertial frame)
    features: np.ndarray  # [K, 4] the gust sampler's wind features per control step (zeros: calm)


@functools.lru_cache(maxsize=16)
def _times(dt: float, n: int) -> np.ndarray:
    times = dt * np.arange(n)
    times.setflags(write=False)
    return times


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator of episode ``episode`` of an evaluation seeded ``seed``: each episode has
    its own stream, so episode i is the same whatever the batch size, in the env or in a batch."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(episode)]))


def sample_episode(
    rng: np.random.Generator,
    condition: str,
    severity: float,
    preset: ModelPreset,
    n_control: int,
    n_sim: int,
    wind_out: np.ndarray | None = None,
    wind_features_out: np.ndarray | None = None,
) -> EpisodeDisturbance:
    """Initial state, then the condition's disturbances, for ``n_control`` control steps and
    ``n_sim`` integration steps. Draws happen in this order whatever the lengths, so a
    shorter episode sees a prefix of a longer one's wind. The wind [n_sim, 3] and its features
    [n_control, 4] are written into the ``*_out`` arrays when given (a batch's rows: no
    copies); they stay zero but under wind."""
    check_condition(condition)
    x0 = sample_initial_state(rng)
    factor = 1.0
    wind = np.zeros((n_sim, 3)) if wind_out is None else wind_out
    features = np.zeros((n_control, 4)) if wind_features_out is None else wind_features_out
    if condition == "motor_failure":
        factor = check_failure_factor(1.0 - severity)
    elif condition == "wind":
        horizon = max(n_sim * SIM_DT, n_control * CONTROL_DT)
        gusts = sample_gusts(rng, preset.gust_sampler, horizon, severity)
        wind, features = episode_signals(
            gusts, _times(SIM_DT, n_sim), _times(CONTROL_DT, n_control), wind, features
        )
    return EpisodeDisturbance(x0, factor, wind, features)
