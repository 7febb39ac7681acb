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
from quadsweep.errors import InputError
from quadsweep.stl.observers import PRESETS as STL_PRESETS

ALGORITHMS = ("sac", "td3", "ddpg", "ppo")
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
# Action noise by default for the deterministic-policy algorithms: TD3 does not explore
# without it (the original ran TD3 with none); DDPG gets the original's OU noise.
DEFAULT_NOISE = {"td3": ("normal", 0.1), "ddpg": ("ou", 0.5)}


@functools.cache  # importlib.metadata reads and parses METADATA at every call; trial_id calls this
def package_version() -> str:
    try:
        return version("quadsweep")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0+unknown"


def _one_of(name: str, value: Any, allowed) -> Any:
    if value not in allowed:
        raise InputError(f"{name}: unknown value {value!r}; expected one of {', '.join(allowed)}")
    return value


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

        if isinstance(self.budget, bool) or not isinstance(self.budget, int) or self.budget <= 0:
            raise InputError(
                f"eval.falsify.budget: expected a positive number of candidates, got {self.budget!r}"
            )
        _one_of("eval.falsify.optimizer", self.optimizer, OPTIMIZERS)
        _one_of("eval.falsify.objective", self.objective, OBJECTIVES)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InputError(f"eval.falsify.seed: expected an integer, got {self.seed!r}")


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
    falsify: FalsifySpec | None = None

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
        if not (isinstance(self.queries, int) and self.queries > 0):
            raise InputError(f"eval.queries: expected a positive integer, got {self.queries!r}")
        _one_of("eval.query_class", self.query_class, QUERY_CLASSES)
        _one_of("eval.stl_preset", self.stl_preset, STL_PRESETS)
        if not self.test_conditions:
            raise InputError("eval.test_conditions: expected at least one condition")
        if isinstance(self.eval_seed, bool) or not isinstance(self.eval_seed, int) or self.eval_seed < 0:
            raise InputError(f"eval.eval_seed: expected an integer >= 0, got {self.eval_seed!r}")
        if not self.horizon_s > 0:
            raise InputError(f"eval.horizon_s: expected a positive duration, got {self.horizon_s!r}")


@dataclass(frozen=True)
class NoiseSpec:
    kind: str = "normal"
    sigma: float = 0.1

    def __post_init__(self) -> None:
        _one_of("action_noise.kind", self.kind, NOISE_KINDS)
        if not self.sigma >= 0:
            raise InputError(f"action_noise.sigma: expected >= 0, got {self.sigma!r}")


@dataclass(frozen=True)
class TrialSpec:
    """One point of a sweep: a controller to train (or a PID baseline) and how to judge it."""

    algo: str
    layers: tuple[int, ...] = (64, 64)
    # What the policy observes (quadsweep.env.observations): a base set, then +features (err3+wind).
    obs: str = "err3"
    # What it is trained under: a condition, or "mixture" (drawn per episode, train_mixture).
    train_condition: str = "nominal"
    # None: the model preset's default; a number; or {uniform: [low, high]} drawn per episode.
    train_severity: float | dict | None = None
    train_mixture: dict | None = None  # {condition: weight or {weight, severity}}: quadsweep.env.conditions
    model: str = "paper"
    total_steps: int = 100_000
    checkpoints: int = 10
    seed: int = 0
    query_mode: str | None = None  # None: the model preset's training query mode
    # The class of multi_axis training queries (quadsweep.env.queries): easy, the recipe's, or harder.
    train_query_class: str = "easy"
    hyperparams: dict[str, Any] = field(default_factory=dict)
    action_noise: NoiseSpec | None = None  # None: the algorithm's default
    eval: EvalSpec = field(default_factory=EvalSpec)
    # The trial_id as computed where the sweep was planned, carried to the workers so that a
    # node with another install (package or model version) never files the trial elsewhere.
    # Not part of the identity itself.
    identity: str | None = None
    # The study a trial belongs to: a hash of the sweep's early-stopping choices ("" for none).
    # A trial stopped early by one scheduler is not the same result as one trained to the end,
    # so the same grid with another `tune:` block is another study, with trials of its own.
    study: str = ""
    backend: str = "sb3"
    # The reward's overshoot shaping weight (quadsweep.env.reward; 0: the paper's reward).
    overshoot_penalty: float = 0.0
    # tracking: the paper's reward (with overshoot_penalty); stl: the attitude spec's clause
    # margins at every step (quadsweep.stl.reward), judged by the same spec as the evaluation.
    reward: str = "tracking"
    # The reward's action-rate weight (quadsweep.env.reward; 0: none): c |a_t - a_(t-1)|_1 per step.
    action_rate_penalty: float = 0.0
    # How the commands reach the motors (quadsweep.env.allocation), in training and evaluation alike:
    # the vehicle's, so a baseline flies with it too.
    allocation: str = "mixer"
    # The learning rate over the trial's steps (quadsweep.pipeline.schedules): constant (SB3's), or
    # linear from the hyperparameters' rate to 0 at total_steps.
    lr_schedule: str = "constant"

    def __post_init__(self) -> None:
        _one_of("algo", self.algo, ALGORITHMS + BASELINES)
        _one_of("backend", self.backend, BACKENDS)
        object.__setattr__(self, "layers", tuple(self.layers))
        _one_of("model", self.model, MODEL_PRESETS)
        check_obs_set(self.obs, self.model, "obs")
        _one_of("train_condition", self.train_condition, (*CONDITIONS, "mixture"))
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
            _one_of("query_mode", self.query_mode, TRAIN_QUERY_MODES)
        _one_of("train_query_class", self.train_query_class, QUERY_CLASSES)
        _one_of("allocation", self.allocation, ALLOCATIONS)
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
        if not self.layers or not all(isinstance(w, int) and w > 0 for w in self.layers):
            raise InputError(f"layers: expected a non-empty list of positive widths, got {list(self.layers)}")
        if not (isinstance(self.total_steps, int) and self.total_steps > 0):
            raise InputError(f"total_steps: expected a positive integer, got {self.total_steps!r}")
        if not (isinstance(self.checkpoints, int) and self.checkpoints > 0):
            raise InputError(f"checkpoints: expected a positive integer, got {self.checkpoints!r}")
        if self.total_steps % self.checkpoints:
            raise InputError(
                f"total_steps: {self.total_steps} is not divisible into {self.checkpoints} checkpoints"
            )
        _one_of("reward", self.reward, REWARDS)
        _one_of("lr_schedule", self.lr_schedule, LR_SCHEDULES)
        if self.reward == "stl" and self.overshoot_penalty:
            raise InputError(
                f"overshoot_penalty: {self.overshoot_penalty!r} shapes the tracking reward; "
                "reward stl judges overshoot itself (expected 0)"
            )
        rate = self.action_rate_penalty
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate >= 0:
            raise InputError(f"action_rate_penalty: expected a weight >= 0, got {rate!r}")
        if self.reward == "stl" and rate:
            raise InputError(
                f"action_rate_penalty: {rate!r} shapes the tracking reward; expected 0 with reward stl"
            )
        penalty = self.overshoot_penalty
        if isinstance(penalty, bool) or not isinstance(penalty, int | float) or not penalty >= 0:
            raise InputError(f"overshoot_penalty: expected a weight >= 0, got {penalty!r}")
        # 2 and 2.0 are one weight, and one trial id
        object.__setattr__(self, "overshoot_penalty", float(penalty))
        object.__setattr__(self, "action_rate_penalty", float(rate))
        if not isinstance(self.hyperparams, dict):
            raise InputError(f"hyperparams: expected a mapping, got {self.hyperparams!r}")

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
        """Canonical JSON: sorted keys, tuples as lists; baselines ignore training fields."""
        d = self.to_dict()
        d.pop("identity")
        if not self.study:  # grids without early stopping keep the ids they always had
            d.pop("study")
        if self.backend == "sb3":  # likewise SB3 trials; an SBX trial is another trial
            d.pop("backend")
        if d["eval"]["falsify"] is None:  # and trials judged without a falsification
            d["eval"].pop("falsify")
        if not self.overshoot_penalty:  # and trials on the paper's reward
            d.pop("overshoot_penalty")
        if self.reward == "tracking":  # the reward every trial had before
            d.pop("reward")
        if self.train_query_class == "easy":  # the training queries every trial had before
            d.pop("train_query_class")
        if not self.action_rate_penalty:
            d.pop("action_rate_penalty")
        if self.allocation == "mixer":  # the mixer every trial flew before
            d.pop("allocation")
        if self.lr_schedule == "constant":  # the learning rate every trial had before
            d.pop("lr_schedule")
        if self.train_mixture is None:
            d.pop("train_mixture")
        else:
            d["train_mixture"] = mixture_mapping(self.training)
        base, tokens = split_obs(self.obs)
        if tokens == ("paper",):
            d["obs"] = base  # the published layouts keep the ids they always had
        elif self.train_condition != "nominal" and not tokens:
            d["obs_layout"] = OBS_LAYOUT  # a base set alone under a disturbance: no features
        if "wind" in self.training.names:
            d["wind_window"] = WIND_WINDOW_VERSION
        if self.is_baseline:
            for key in (
                "layers",
                "obs",
                "train_condition",
                "train_severity",
                "train_mixture",
                "obs_layout",
                "wind_window",
                "total_steps",
                "checkpoints",
                "seed",
                "query_mode",
                "train_query_class",
                "hyperparams",
                "action_noise",
                "study",
                "backend",
                "overshoot_penalty",
                "reward",
                "action_rate_penalty",
                "lr_schedule",
            ):
                d.pop(key, None)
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
