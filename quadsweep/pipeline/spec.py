"""The frozen, validated description of one trial, and its content-hash ``trial_id``."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from quadsweep.env.allocation import ALLOCATIONS
from quadsweep.env.conditions import (
    CONDITIONS,
    WIND_WINDOW_VERSION,
    Condition,
    TrainingDistribution,
    mixture_mapping,
    parse_conditions,
    parse_mixture,
    single,
)
from quadsweep.env.observations import BASE_SETS, check_obs_set, is_paper_layout, split_obs
from quadsweep.env.params import MODEL_VERSION, get_preset
from quadsweep.env.params import PRESETS as MODEL_PRESETS
from quadsweep.env.queries import QUERY_CLASSES, TRAIN_QUERY_MODES
from quadsweep.env.reward import OVERSHOOT_MEASURES
from quadsweep.errors import InputError, expect_int, expect_number, expect_one_of
from quadsweep.pipeline.algorithms import ALGORITHMS, DEFAULT_NOISE, algorithm, check_policy_hyperparams
from quadsweep.stl.observers import PRESETS as STL_PRESETS

BACKENDS = ("sb3", "sbx")  # Stable-Baselines3 on torch (default), or SBX, its JAX twin
# Part of an SBX trial's identity: bump it when what an SBX trial trains with changes.
# 2: SB3's defaults where SBX's differ (TD3's and DDPG's learning rate; quadsweep.pipeline.train).
SBX_RECIPE = 2
# Not part of a trial's identity: what an SBX step costs, for the dry run's kept rates
# (quadsweep.sweep.machine_rates). Bump it when the cost changes and the numbers do not.
# 2: quadsweep.pipeline.sbx_rollout's cheaper env step (the same training to the bit).
SBX_STEP_COST = 2
# In a stored spec: a base set under a disturbance observes no feature (2), where before
# observation sets named their features it observed the paper's (TrialSpec.from_stored).
OBS_LAYOUT = 2
BASELINES = ("pid1", "pid2")
REWARDS = ("tracking", "stl")
# How the learning rate moves over a trial (quadsweep.pipeline.schedules): constant, or linear to 0.
LR_SCHEDULES = ("constant", "linear")
NOISE_KINDS = ("normal", "ou", "none")
TRAIN_EPISODE_S = 1.0  # a training episode's length (the env's default episode_s)


@functools.cache  # importlib.metadata reads and parses METADATA at every call; trial_id calls this
def package_version() -> str:
    try:
        return version("quadsweep")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0+unknown"


def from_mapping(cls, data: Any, where: str = ""):
    """Build a spec dataclass from a mapping; unknown or ill-typed fields name their path."""
    if isinstance(data, cls):
        return data
    prefix = f"{where}." if where else ""
    if not isinstance(data, dict):
        raise InputError(f"{where or cls.__name__}: expected a mapping, got {data!r}")
    known = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in known:
            raise InputError(f"{prefix}{key}: unknown field; expected one of {', '.join(sorted(known))}")
    try:
        return cls(**data)
    except TypeError as exc:
        raise InputError(f"{where or cls.__name__}: {exc}") from None


# How a field of a spec enters its trial's identity (:meth:`TrialSpec.canonical`), as field
# metadata: ``training`` fields are ignored by a baseline (a PID trains nothing); an ``added``
# field, one that trials were hashed without before it existed, is left out at its default,
# so that those trials keep their ids; ``hashed=False`` is never part of it.
def spec_field(default=dataclasses.MISSING, *, factory=None, training=True, added=False, hashed=True):
    meta = {"training": training, "added": added, "hashed": hashed}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def identity_dict(spec, training: bool = True) -> dict[str, Any]:
    """A spec dataclass as the plain data its identity hashes: every hashed field (and, in a
    nested spec, its own), less the ``added`` ones at their default and, for ``training``
    False (a baseline), the training fields."""
    out = {}
    for f in dataclasses.fields(spec):
        meta = f.metadata or {}
        value = getattr(spec, f.name)
        if not meta.get("hashed", True) or (not training and meta.get("training", False)):
            continue
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if meta.get("added") and value == default:
            continue
        if isinstance(value, EvalSpec):  # a nested spec: its own fields' metadata
            out[f.name] = identity_dict(value)
        else:
            out[f.name] = _plain(value)
    return out


def _plain(value):
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class FalsifySpec:
    """``eval.falsify``: a falsification (:mod:`quadsweep.pipeline.falsify`) of every checkpoint that the
    report's rule admits, and of the PIDs, under each test condition, once a trial ends."""

    budget: int = 2000
    optimizer: str = "cma"
    seed: int = 0
    objective: str = "all"

    def __post_init__(self) -> None:
        from quadsweep.pipeline.falsify import OBJECTIVES, OPTIMIZERS

        expect_int(self.budget, "eval.falsify.budget", 1, "a positive number of candidates")
        expect_one_of(self.optimizer, "eval.falsify.optimizer", OPTIMIZERS)
        expect_one_of(self.objective, "eval.falsify.objective", OBJECTIVES)
        expect_int(self.seed, "eval.falsify.seed")


@dataclass(frozen=True)
class EvalSpec:
    """How every checkpoint is judged: the same seeded queries for every controller.

    ``test_conditions`` entries: a name (the model's default severity), ``{wind: 3.0}``,
    ``{wind: [0, 1.5, 3]}`` (one test per severity) or a :class:`Condition`."""

    queries: int = 100
    query_class: str = "easy"
    test_conditions: tuple[Condition, ...] = (Condition("nominal"),)
    stl_preset: str = "published"
    eval_seed: int = 0
    horizon_s: float = 20.0
    falsify: FalsifySpec | None = spec_field(None, training=False, added=True)

    def __post_init__(self) -> None:
        if self.falsify is not None:
            object.__setattr__(self, "falsify", from_mapping(FalsifySpec, self.falsify, "eval.falsify"))
        if isinstance(self.test_conditions, str | dict | Condition):
            raise InputError(f"eval.test_conditions: expected a list, got {self.test_conditions!r}")
        conditions = []
        for i, c in enumerate(self.test_conditions):
            conditions += parse_conditions(c, f"eval.test_conditions[{i}]")
        object.__setattr__(self, "test_conditions", tuple(conditions))
        if len(set(conditions)) != len(conditions):
            raise InputError("eval.test_conditions: a condition and severity is listed twice")
        expect_int(self.queries, "eval.queries", 1)
        expect_one_of(self.query_class, "eval.query_class", QUERY_CLASSES)
        expect_one_of(self.stl_preset, "eval.stl_preset", STL_PRESETS)
        if not self.test_conditions:
            raise InputError("eval.test_conditions: expected at least one condition")
        expect_int(self.eval_seed, "eval.eval_seed", 0)
        if expect_number(self.horizon_s, "eval.horizon_s", 0, "a positive duration") <= 0:
            raise InputError(f"eval.horizon_s: expected a positive duration, got {self.horizon_s!r}")


@dataclass(frozen=True)
class NoiseSpec:
    kind: str = "normal"
    sigma: float = 0.1

    def __post_init__(self) -> None:
        expect_one_of(self.kind, "action_noise.kind", NOISE_KINDS)
        expect_number(self.sigma, "action_noise.sigma", 0, ">= 0")


@dataclass(frozen=True)
class TrialSpec:
    """One point of a sweep: a controller to train (or a PID baseline) and how to judge it.

    Each field's metadata says how it enters the trial's id (:func:`spec_field`)."""

    algo: str = spec_field(training=False)
    layers: tuple[int, ...] = spec_field((64, 64))
    # What the policy observes (env.observations): a base set, then +features (err3+wind).
    obs: str = spec_field("err3")
    # What it is trained under: a condition, or "mixture" (drawn per episode, train_mixture).
    train_condition: str = spec_field("nominal")
    # None: the model preset's default; a number; or {uniform: [low, high]} drawn per episode.
    train_severity: float | dict | None = spec_field(None)
    # {condition: weight or {weight, severity}}: env.conditions
    train_mixture: dict | None = spec_field(None, added=True)
    model: str = spec_field("paper", training=False)
    total_steps: int = spec_field(100_000)
    checkpoints: int = spec_field(10)
    seed: int = spec_field(0)
    query_mode: str | None = spec_field(None)  # None: the model preset's training query mode
    # The class of multi_axis training queries (env.queries): easy, the recipe's, or harder.
    train_query_class: str = spec_field("easy", added=True)
    hyperparams: dict[str, Any] = spec_field(factory=dict)
    action_noise: NoiseSpec | None = spec_field(None)  # None: the algorithm's default
    eval: EvalSpec = spec_field(factory=EvalSpec, training=False)
    # The trial_id as computed where the sweep was planned, carried to the workers so that a
    # node with another install (package or model version) never files the trial elsewhere.
    identity: str | None = spec_field(None, training=False, hashed=False)
    # The study a trial belongs to: a hash of the sweep's early-stopping choices ("" for none).
    # A trial stopped early by one scheduler is not the same result as one trained to the end,
    # so the same grid with another `tune:` block is another study, with trials of its own.
    study: str = spec_field("", added=True)
    backend: str = spec_field("sb3", added=True)
    # The reward's overshoot shaping weight (env.reward; 0: the paper's reward).
    overshoot_penalty: float = spec_field(0.0, added=True)
    # What that shaping counts (env.reward.OvershootMeasure): rad/s past the target, or the
    # excess as a share of the plateau's step, as the STL overshoot clause judges it.
    overshoot_measure: str = spec_field("absolute", added=True)
    # tracking: the paper's reward (with overshoot_penalty); stl: the attitude spec's clause
    # margins at every step (stl.reward), judged by the same spec as the evaluation.
    reward: str = spec_field("tracking", added=True)
    # The reward's action-rate weight (env.reward; 0: none): c |a_t - a_(t-1)|_1 per step.
    action_rate_penalty: float = spec_field(0.0, added=True)
    # With reward tracking, the weight w of the STL reward's clause margins (stl.reward) added
    # to the tracking reward and its shaping, as a shaping term (0: none).
    stl_reward_weight: float = spec_field(0.0, added=True)
    # How the commands reach the motors (env.allocation), in training and evaluation alike:
    # the vehicle's, so a baseline flies with it too.
    allocation: str = spec_field("mixer", training=False, added=True)
    # The learning rate over the trial's steps (pipeline.schedules): constant (SB3's), or
    # linear from the hyperparameters' rate to 0 at total_steps.
    lr_schedule: str = spec_field("constant", added=True)
    # Training episodes as consecutive windows of flights this long (env.crazyflie_attitude:
    # the vehicle, the altitude loop, motor 1's cap and the gusts carry between them); 0:
    # every episode from a fresh reset. The evaluation's horizon_s (20) matches what it judges.
    train_flight_s: float = spec_field(0.0, added=True)

    def __post_init__(self) -> None:
        expect_one_of(self.algo, "algo", ALGORITHMS + BASELINES)
        expect_one_of(self.backend, "backend", BACKENDS)
        object.__setattr__(self, "layers", tuple(self.layers))
        expect_one_of(self.model, "model", MODEL_PRESETS)
        check_obs_set(self.obs, self.model, "obs")
        expect_one_of(self.train_condition, "train_condition", (*CONDITIONS, "mixture"))
        if self.train_condition == "mixture":
            if self.train_severity is not None:
                raise InputError("train_severity: a mixture gives its members' severities in train_mixture")
            if is_paper_layout(self.obs):
                raise InputError(
                    f"obs: {self.obs!r}: '+paper' needs a single training condition, not a mixture"
                )
            parse_mixture(self.train_mixture, "train_mixture")
        elif self.train_mixture is not None:
            raise InputError("train_mixture: given, but train_condition is not 'mixture'")
        self.training  # noqa: B018 - validates train_severity
        if self.query_mode is not None:
            expect_one_of(self.query_mode, "query_mode", TRAIN_QUERY_MODES)
        expect_one_of(self.train_query_class, "train_query_class", QUERY_CLASSES)
        expect_one_of(self.allocation, "allocation", ALLOCATIONS)
        mode = self.query_mode or get_preset(self.model).train_query_mode
        if self.train_query_class != "easy" and mode != "multi_axis":
            raise InputError(
                f"train_query_class: {self.train_query_class!r} shapes multi_axis training queries; "
                f"this trial's query_mode is {mode!r} (expected query_mode: multi_axis)"
            )
        object.__setattr__(self, "eval", from_mapping(EvalSpec, self.eval, "eval"))
        if self.action_noise is not None:
            noise = from_mapping(NoiseSpec, self.action_noise, "action_noise")
            object.__setattr__(self, "action_noise", noise)
        if self.is_baseline:
            return
        algo = algorithm(self.algo)
        if self.backend not in algo.backends:
            raise InputError(
                f"backend: {self.backend!r}: {self.algo} runs on {', '.join(algo.backends)} "
                f"(expected backend: {algo.backends[0]})"
            )
        if self.action_noise is not None and algo.noise is None and not algo.noise_ignored:
            raise InputError(
                f"action_noise: {self.algo} explores by sampling its own policy; action noise "
                "does not apply to it (expected no action_noise for it)"
            )
        if not self.layers or not all(isinstance(w, int) and w > 0 for w in self.layers):
            raise InputError(f"layers: expected a non-empty list of positive widths, got {list(self.layers)}")
        expect_int(self.total_steps, "total_steps", 1)
        expect_int(self.checkpoints, "checkpoints", 1)
        if self.total_steps % self.checkpoints:
            raise InputError(
                f"total_steps: {self.total_steps} is not divisible into {self.checkpoints} checkpoints"
            )
        expect_one_of(self.reward, "reward", REWARDS)
        expect_one_of(self.lr_schedule, "lr_schedule", LR_SCHEDULES)
        flight = expect_number(self.train_flight_s, "train_flight_s", 0, "a flight length >= 0 (s)")
        if flight and flight < TRAIN_EPISODE_S:
            raise InputError(
                f"train_flight_s: {flight!r} s is shorter than a training episode ({TRAIN_EPISODE_S:g} s); "
                f"expected 0 (every episode afresh) or at least {TRAIN_EPISODE_S:g}"
            )
        object.__setattr__(self, "train_flight_s", float(flight))  # 20 and 20.0: one trial id
        if self.reward == "stl" and self.overshoot_penalty:
            raise InputError(
                f"overshoot_penalty: {self.overshoot_penalty!r} shapes the tracking reward; "
                "reward stl judges overshoot itself (expected 0)"
            )
        rate = expect_number(self.action_rate_penalty, "action_rate_penalty", 0, "a weight >= 0")
        if self.reward == "stl" and rate:
            raise InputError(
                f"action_rate_penalty: {rate!r} shapes the tracking reward; expected 0 with reward stl"
            )
        stl_weight = expect_number(self.stl_reward_weight, "stl_reward_weight", 0, "a weight >= 0")
        if self.reward == "stl" and stl_weight:
            raise InputError(
                f"stl_reward_weight: {stl_weight!r} adds the STL margins to the tracking reward; "
                "expected 0 with reward stl (the margins alone)"
            )
        object.__setattr__(self, "stl_reward_weight", float(stl_weight))
        penalty = expect_number(self.overshoot_penalty, "overshoot_penalty", 0, "a weight >= 0")
        expect_one_of(self.overshoot_measure, "overshoot_measure", OVERSHOOT_MEASURES)
        if self.overshoot_measure != "absolute" and not penalty:
            raise InputError(
                f"overshoot_measure: {self.overshoot_measure!r} measures the overshoot_penalty's "
                "excess; this trial's overshoot_penalty is 0 (expected a weight > 0)"
            )
        # 2 and 2.0 are one weight, and one trial id
        object.__setattr__(self, "overshoot_penalty", penalty)
        object.__setattr__(self, "action_rate_penalty", rate)
        if not isinstance(self.hyperparams, dict):
            raise InputError(f"hyperparams: expected a mapping, got {self.hyperparams!r}")
        check_policy_hyperparams(self.algo, self.hyperparams)

    @property
    def is_baseline(self) -> bool:
        return self.algo in BASELINES

    @property
    def training(self) -> TrainingDistribution:
        """What each training episode is trained under (quadsweep.env.conditions)."""
        if self.train_condition == "mixture":
            return parse_mixture(self.train_mixture, "train_mixture")
        return single(self.train_condition, self.train_severity)

    def train_severity_value(self) -> float:
        """The training severity as one number: the fixed one (resolved), a range's upper
        end, NaN for a mixture (the trials table's ``train_severity``)."""
        if self.train_condition == "mixture":
            return math.nan
        return self.training.max_severity(self.train_condition, MODEL_PRESETS[self.model])

    @property
    def checkpoint_every(self) -> int:
        return self.total_steps // self.checkpoints

    @property
    def noise(self) -> NoiseSpec | None:
        if self.algo not in DEFAULT_NOISE:
            return None
        if self.action_noise is not None:
            return None if self.action_noise.kind == "none" else self.action_noise
        kind, sigma = DEFAULT_NOISE[self.algo]
        return NoiseSpec(kind, sigma)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def canonical(self) -> str:
        """Canonical JSON of the trial's identity (:func:`identity_dict`): sorted keys, tuples
        as lists. Two normal forms keep ids where the meaning is the same: a mixture is hashed
        as its resolved members, and the paper's layouts (``+paper``) as their base set. Two
        marks say what a trained trial's data came from where that changed under its fields:
        the observation layout of a base set under a disturbance, and a wind-trained trial's
        training window."""
        d = identity_dict(self, training=not self.is_baseline)
        if self.is_baseline:
            return json.dumps(d, sort_keys=True, separators=(",", ":"), default=list)
        if self.train_mixture is not None:
            d["train_mixture"] = mixture_mapping(self.training)
        base, tokens = split_obs(self.obs)
        if tokens == ("paper",):
            d["obs"] = base  # the published layouts keep the ids they always had
        elif self.train_condition != "nominal" and not tokens:
            d["obs_layout"] = OBS_LAYOUT  # a base set alone under a disturbance: no features
        if "wind" in self.training.names:
            d["wind_window"] = WIND_WINDOW_VERSION
        return json.dumps(d, sort_keys=True, separators=(",", ":"), default=list)

    @property
    def trial_id(self) -> str:
        """Short content hash of the canonical spec, the package version, the model version
        (so that results of older physics are never taken for this trial's) and an SBX
        trial's recipe version; ``identity`` when the planner set it."""
        if self.identity is not None:
            return self.identity
        recipe = f"sbx recipe {SBX_RECIPE}\n" if self.backend == "sbx" and not self.is_baseline else ""
        text = f"{package_version()}\nmodel {MODEL_VERSION}\n{recipe}{self.canonical()}"
        digest = hashlib.sha256(text.encode()).hexdigest()
        return digest[:12]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialSpec:
        return from_mapping(cls, data)

    @classmethod
    def from_stored(cls, data: dict[str, Any]) -> TrialSpec:
        """A spec from its stored canonical form (``spec.json``, the ``spec_json`` column).
        Before observation sets named their features, a base set under a disturbance observed
        the paper's features of its training condition: a stored base set under a disturbance
        without the ``obs_layout`` mark is that layout, ``+paper``."""
        data = dict(data)
        marked = data.pop("obs_layout", None) is not None
        data.pop("wind_window", None)
        obs, condition = data.get("obs", "err3"), data.get("train_condition", "nominal")
        if not marked and condition in CONDITIONS and condition != "nominal" and obs in BASE_SETS:
            data["obs"] = f"{obs}+paper"
        return from_mapping(cls, data)

    def layers_text(self) -> str:
        return "x".join(str(w) for w in self.layers) if not self.is_baseline else ""
