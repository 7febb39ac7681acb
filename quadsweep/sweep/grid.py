"""grid.yaml: a validated description of a sweep, expanded into trial specs.

```yaml
name: smoke
axes:                      # a mapping, or a list of mappings (their union)
  algo: [sac, td3]
  layers: [[16, 16]]       # or: depths: [1, 2] and widths: [4, 8]
  obs: [err3]              # a base set, then +features: err3+wind+failure (quadsweep.env.observations)
  train_condition: [nominal]   # or wind, wind@2.0, {wind: [1.5, 3.0]}: severities (quadsweep.env.conditions);
      # {wind: {uniform: [0, 3]}}: drawn per episode; {mixture: {nominal: 0.5, wind: 0.5}}
  seed: [0]
total_steps: 2000          # or by algorithm, {sac: 2000, td3: 4000}: one wall budget, two speeds
checkpoints: 2
hyperparams: {sac: {learning_starts: 100}}
action_noise: {td3: {kind: normal, sigma: 0.1}}
model: paper
backend: sb3               # or sbx: SBX, SB3's JAX twin (the sbx extra)
query_mode: null           # the model preset's training queries
train_query_class: easy    # the class of multi_axis training queries (easy, medium, hard)
overshoot_penalty: 0       # reward shaping: going past the target costs 1 + w times (quadsweep.env.reward)
overshoot_measure: absolute  # or relative: that excess as a share of the plateau's step
reward: tracking           # or stl: the attitude spec's clause margins at every step (quadsweep.stl.reward)
action_rate_penalty: 0     # reward shaping: each step's command change costs c |a_t - a_(t-1)|_1
stl_reward_weight: 0       # reward shaping: w times the STL reward's clause margins added
allocation: mixer          # or desaturate: a capped motor 1's share made by the others (env.allocation)
lr_schedule: constant      # or linear: the learning rate falls to 0 at total_steps (pipeline.schedules)
train_flight_s: 0          # or 20: training episodes as windows of evaluation-length flights
eval: {queries: 100, query_class: easy, test_conditions: [nominal, motor_failure, {wind: [0, 3]}],
       stl_preset: published, eval_seed: 0}
baselines: [pid1, pid2]    # evaluated once, no training
resources: {workers: 2, cpus_per_trial: 1}
tune: {scheduler: asha, grace_period: 1, reduction_factor: 2}   # early stopping (TuneSpec)
```

Errors name the YAML path of the offending key, e.g.
``axes.algo[2]: unknown algorithm 'sax'; expected one of sac, td3, ddpg, ppo, crossq, tqc, droq``.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from quadsweep.env.conditions import parse_training_entries
from quadsweep.env.observations import split_obs
from quadsweep.errors import InputError, expect_int, expect_one_of, input_errors
from quadsweep.pipeline.hyperparam_names import check_hyperparam_names
from quadsweep.pipeline.spec import (
    ALGORITHMS,
    BASELINES,
    EvalSpec,
    NoiseSpec,
    TrialSpec,
    from_mapping,
)
from quadsweep.sweep.grid_field import BRACKET_FIELDS, DISTRIBUTIONS, SCHEDULERS, SEARCHES
from quadsweep.sweep.grid_fields import FIELDS

# The keys the parser accepts, and where they go, from the field table the grid reference
# is generated from (quadsweep.sweep.grid_fields): one source for keys, defaults and checks.
TOP = tuple(f.path for f in FIELDS if "." not in f.path)
AXES = tuple(f.path.removeprefix("axes.") for f in FIELDS if f.path.startswith("axes."))
TRIAL_KEYS = tuple(f.path for f in FIELDS if f.to in ("trial", "vehicle"))  # into every learned trial
VEHICLE_KEYS = tuple(f.path for f in FIELDS if f.to == "vehicle")  # into baselines too
# Training fields that may be axes of a block as well as top-level keys (one place or the other).
SHAPING_AXES = tuple(a for a in AXES if a in TRIAL_KEYS)


class GridError(InputError):
    """A malformed grid; the message starts with the YAML path of the offending key."""


@dataclass(frozen=True)
class Resources:
    workers: int | None = None  # None: the number of CPUs
    cpus_per_trial: int = 1

    def __post_init__(self) -> None:
        if self.workers is not None:
            expect_int(self.workers, "resources.workers", 1)
        expect_int(self.cpus_per_trial, "resources.cpus_per_trial", 1)


@dataclass(frozen=True)
class TuneSpec:
    """Early stopping with Ray Tune's own schedulers (grid.yaml's ``tune:`` block).

    ``grace_period`` counts checkpoints a trial runs before it may be stopped (Tune's clock is
    the checkpoint's number, so a resumed trial keeps its place and algorithms of different
    step budgets share the rungs); ``reduction_factor``: ASHA keeps
    the best 1/reduction_factor at each rung; ``metric`` is any ``stl_score/<test condition>``
    the trials report (the latest checkpoint's) or ``stl_score_best/<test condition>`` (the
    trial's best so far, what the report selects on), ``mode`` max or min."""

    scheduler: str = "none"
    grace_period: int = 1
    reduction_factor: int = 2
    metric: str = "stl_score/nominal"
    mode: str = "max"
    search: str = "none"  # optuna: sample the hyperparameter distributions, num_samples per point
    num_samples: int = 1
    # Of the search's sampler (the same seed proposes the same values) and, under a scheduler,
    # of the order the trials start in (quadsweep.sweep.orchestrate.scheduling_order).
    seed: int = 0
    # Trial fields whose every value gets a scheduler of its own (e.g. algo, train_condition):
    # trials compete only within their bracket, so a slow starter is judged against its peers.
    brackets: tuple[str, ...] = ()

    def bracket_of(self, spec: TrialSpec) -> tuple:
        return tuple(str(getattr(spec, name)) for name in self.brackets)

    @property
    def study(self) -> str:
        """The trials' study key: "" without a scheduler or search, else a hash of this block."""
        if self.scheduler == "none" and self.search == "none":
            return ""
        text = f"{self.scheduler}:{self.grace_period}:{self.reduction_factor}:{self.metric}:{self.mode}"
        text += f":{self.seed}"  # the order trials start in decides what a scheduler stops
        if self.brackets:  # who competes with whom
            text += ":brackets=" + ",".join(self.brackets)
        if self.search != "none":
            text += f":{self.search}:{self.num_samples}"
        return hashlib.sha256(text.encode()).hexdigest()[:8]


@dataclass(frozen=True)
class Grid:
    name: str
    trials: tuple[TrialSpec, ...]
    baselines: tuple[TrialSpec, ...]
    resources: Resources = field(default_factory=Resources)
    tune: TuneSpec = field(default_factory=TuneSpec)
    # algo -> hyperparameter -> (distribution, its arguments): what tune.search samples
    search_space: dict[str, dict[str, tuple[str, list]]] = field(default_factory=dict)

    @property
    def all_trials(self) -> tuple[TrialSpec, ...]:
        return self.baselines + self.trials


def _list(value: Any, path: str) -> list:
    if not isinstance(value, list) or not value:
        raise GridError(f"{path}: expected a non-empty list, got {value!r}")
    return value


def _layer_lists(axes: dict, path: str) -> list[tuple[int, ...]]:
    if "layers" in axes and ("depths" in axes or "widths" in axes):
        raise GridError(f"{path}: give either layers or depths and widths, not both")
    if "layers" in axes:
        out = []
        for i, layers in enumerate(_list(axes["layers"], f"{path}.layers")):
            widths = _list(layers, f"{path}.layers[{i}]")
            out.append(tuple(expect_int(w, f"{path}.layers[{i}][{k}]", 1) for k, w in enumerate(widths)))
        return out
    if "depths" in axes or "widths" in axes:
        if not ("depths" in axes and "widths" in axes):
            raise GridError(f"{path}: depths and widths go together")
        depths, widths = (
            [expect_int(v, f"{path}.{key}[{i}]", 1) for i, v in enumerate(_list(axes[key], f"{path}.{key}"))]
            for key in ("depths", "widths")
        )
        return [(w,) * d for d in depths for w in widths]
    return [(64, 64)]


class Point(NamedTuple):
    """A trial's fields from one combination of a block's axes, and where in the YAML each
    axis value came from (``axes[1].seed[2]``), so that a trial's error names that place."""

    fields: dict[str, Any]
    origins: dict[str, str]


def _expand_block(axes: Any, path: str) -> list[Point]:
    if not isinstance(axes, dict):
        raise GridError(f"{path}: expected a mapping of axes, got {axes!r}")
    for key in axes:
        if key not in AXES:
            raise GridError(f"{path}.{key}: unknown axis; expected one of {', '.join(AXES)}")
    if "algo" not in axes:
        raise GridError(f"{path}.algo: missing; expected a list of algorithms")
    values: dict[str, list[tuple[Any, str]]] = {}  # field -> [(value, its YAML path)]
    algos = _list(axes["algo"], f"{path}.algo")
    values["algo"] = [
        (expect_one_of(a, f"{path}.algo[{i}]", ALGORITHMS, "algorithm"), f"{path}.algo[{i}]")
        for i, a in enumerate(algos)
    ]
    values["layers"] = [(ly, f"{path}.layers") for ly in _layer_lists(axes, path)]
    obs = _list(axes.get("obs", ["err3"]), f"{path}.obs")
    for i, o in enumerate(obs):
        split_obs(o, f"{path}.obs[{i}]")
    values["obs"] = [(o, f"{path}.obs[{i}]") for i, o in enumerate(obs)]
    conditions = []
    for i, entry in enumerate(_list(axes.get("train_condition", ["nominal"]), f"{path}.train_condition")):
        where = f"{path}.train_condition[{i}]"
        conditions += [(c, where) for c in parse_training_entries(entry, where)]
    values["train_condition"] = conditions
    seeds = _list(axes.get("seed", [0]), f"{path}.seed")
    values["seed"] = [(expect_int(s, f"{path}.seed[{i}]"), f"{path}.seed[{i}]") for i, s in enumerate(seeds)]
    # The budget and the shaping axes are checked by the trial itself, its error worded with
    # the axis value's path.
    if "total_steps" in axes:
        budgets = _list(axes["total_steps"], f"{path}.total_steps")
        values["total_steps"] = [(v, f"{path}.total_steps[{i}]") for i, v in enumerate(budgets)]
    for key in SHAPING_AXES:
        if key in axes:
            values[key] = [(v, f"{path}.{key}[{i}]") for i, v in enumerate(_list(axes[key], f"{path}.{key}"))]
    points = []
    for combo in itertools.product(*values.values()):
        fields: dict[str, Any] = {}
        origins: dict[str, str] = {}
        for key, (value, where) in zip(values, combo, strict=True):
            if key == "train_condition":  # a condition entry is several trial fields
                fields.update(value)
                origins.update({k: where for k in value})
            else:
                fields[key] = value
                origins[key] = where
        points.append(Point(fields, origins))
    return points


def parse_grid(data: Any, source: str = "grid") -> Grid:
    """Validate a grid mapping and expand it into trial specs (baselines first), in one pass
    over the field table: each key is checked where it goes, and each trial built once."""
    try:
        return _parse(data, source)
    except GridError:
        raise
    except input_errors() as exc:  # a lower layer's message names the field: one type for callers
        raise GridError(str(exc)) from None


def _parse(data: Any, source: str) -> Grid:
    if not isinstance(data, dict):
        raise GridError(f"{source}: expected a mapping at the top level")
    for key in data:
        expect_one_of(key, key, TOP, "key")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip() or "/" in name:
        raise GridError(f"name: expected a non-empty name without '/', got {name!r}")
    if "axes" not in data:
        raise GridError("axes: missing; expected the algorithms, layers, ... to sweep")
    blocks = _list(data["axes"], "axes") if isinstance(data["axes"], list) else [data["axes"]]
    points = []
    for i, block in enumerate(blocks):
        path = "axes" if not isinstance(data["axes"], list) else f"axes[{i}]"
        points += _expand_block(block, path)
        for key in SHAPING_AXES:
            if key in block and key in data:
                raise GridError(f"{path}.{key}: also given at the top level; expected it in one place")
    ev = from_mapping(EvalSpec, data.get("eval") or {}, "eval")
    hyper, space = _split_distributions(_by_algo(data.get("hyperparams"), "hyperparams"))
    noise = _by_algo(data.get("action_noise"), "action_noise")
    noise = {algo: _noise(value, f"action_noise.{algo}") for algo, value in noise.items()}
    common = {k: data[k] for k in TRIAL_KEYS if k in data}
    # A block's total_steps axis is its budget; the top level's is every other block's.
    steps = _steps_by_algo(
        data.get("total_steps", TrialSpec.total_steps),
        {p.fields["algo"] for p in points if "total_steps" not in p.fields},
    )
    tune_spec = _tune(data.get("tune"), data, ev)
    if any(space.values()) and tune_spec.search == "none":
        where = next(f"{a}.{n}" for a, d in space.items() for n in d)
        raise GridError(f"hyperparams.{where}: a distribution needs a search (tune: {{search: optuna}})")
    if tune_spec.search != "none" and not any(space.values()):
        raise GridError(f"tune.search: {tune_spec.search} needs at least one hyperparameter distribution")
    if space:  # a searched hyperparameter is an argument like the others
        for algo, names in space.items():
            check_hyperparam_names(algo, data.get("backend", TrialSpec.backend), names)
    trials = []
    for point in points:
        algo = point.fields["algo"]
        kw = {
            "total_steps": steps.get(algo),
            **point.fields,
            **common,
            "eval": ev,
            "hyperparams": dict(hyper.get(algo, {})),
            "study": tune_spec.study,
        }
        if algo in noise:
            kw["action_noise"] = noise[algo]
        trials.append(_trial(kw, point.origins))
    baselines = []
    for i, b in enumerate(data.get("baselines") or []):
        expect_one_of(b, f"baselines[{i}]", BASELINES, "baseline")
        vehicle = {k: data[k] for k in VEHICLE_KEYS if k in data}
        baselines.append(_trial({"algo": b, **vehicle, "eval": ev}, {}))
    resources = from_mapping(Resources, data.get("resources") or {}, "resources")
    ids = [t.trial_id for t in baselines + trials]
    if len(set(ids)) != len(ids):
        raise GridError("axes: the grid repeats a point (two trials with the same trial_id)")
    return Grid(name, tuple(trials), tuple(baselines), resources, tune_spec, space)


def _by_algo(mapping: Any, key: str) -> dict[str, dict]:
    """``hyperparams`` or ``action_noise``: a mapping by algorithm."""
    mapping = mapping or {}
    if not isinstance(mapping, dict):
        raise GridError(f"{key}: expected a mapping by algorithm, got {mapping!r}")
    for algo, value in mapping.items():
        expect_one_of(algo, f"{key}.{algo}", ALGORITHMS, "algorithm")
        if not isinstance(value, dict):
            raise GridError(f"{key}.{algo}: expected a mapping, got {value!r}")
    return mapping


def _steps_by_algo(value: Any, algos: set[str]) -> dict[str, Any]:
    """``total_steps``: one number for every algorithm, or a mapping by algorithm."""
    if not isinstance(value, dict):
        return {a: value for a in algos}
    for algo in value:
        if algo not in ALGORITHMS:
            raise GridError(f"total_steps.{algo}: unknown algorithm; expected one of {', '.join(ALGORITHMS)}")
    missing = sorted(algos - set(value))
    if missing:
        raise GridError(f"total_steps.{missing[0]}: missing; the axes train {missing[0]}")
    return dict(value)


def _split_distributions(hyper: dict) -> tuple[dict, dict]:
    """Hyperparameters into fixed values and the distributions ``{kind: args}`` to search."""
    fixed: dict[str, dict] = {}
    space: dict[str, dict[str, tuple[str, list]]] = {}
    for algo, params in hyper.items():
        for name, value in params.items():
            path = f"hyperparams.{algo}.{name}"
            kind = next(iter(value)) if isinstance(value, dict) and len(value) == 1 else None
            if kind is None:
                fixed.setdefault(algo, {})[name] = value
                continue
            if kind not in DISTRIBUTIONS:
                raise GridError(
                    f"{path}: unknown distribution {kind!r}; expected one of {', '.join(DISTRIBUTIONS)}"
                )
            args = value[kind]
            if kind == "choice":
                if not isinstance(args, list) or not args:
                    raise GridError(f"{path}.choice: expected a non-empty list of values, got {args!r}")
            else:
                numbers = isinstance(args, list) and all(
                    isinstance(a, int | float) and not isinstance(a, bool) for a in args
                )
                if not (
                    numbers and len(args) == 2 and args[0] < args[1] and (kind != "loguniform" or args[0] > 0)
                ):
                    low = " and low > 0" if kind == "loguniform" else ""
                    raise GridError(f"{path}.{kind}: expected [low, high] with low < high{low}, got {args!r}")
            space.setdefault(algo, {})[name] = (kind, list(args))
    return fixed, space


def _tune(block: Any, data: dict, ev: EvalSpec) -> TuneSpec:
    """The ``tune:`` block, checked against the grid's checkpoints and reported metrics."""
    if block is None:
        return TuneSpec()
    if not isinstance(block, dict):
        raise GridError(f"tune: expected a mapping, got {block!r}")
    known = tuple(f.path.removeprefix("tune.") for f in FIELDS if f.path.startswith("tune."))
    for key in block:
        if key not in known:
            raise GridError(f"tune.{key}: unknown; expected one of {', '.join(known)}")
    brackets = block.get("brackets", [])
    if (
        not isinstance(brackets, list)
        or any(b not in BRACKET_FIELDS for b in brackets)
        or len(set(brackets)) < len(brackets)
    ):
        raise GridError(
            f"tune.brackets: expected a list of distinct trial fields among {', '.join(BRACKET_FIELDS)}, "
            f"got {brackets!r}"
        )
    spec = TuneSpec(**{**block, "brackets": tuple(brackets)})
    if spec.brackets and (spec.scheduler == "none" or spec.search != "none"):
        raise GridError("tune.brackets: needs a scheduler (asha or median) and no search")
    expect_one_of(spec.search, "tune.search", SEARCHES)
    expect_one_of(spec.scheduler, "tune.scheduler", SCHEDULERS)
    for key, low in (("num_samples", 1), ("seed", 0), ("grace_period", 1), ("reduction_factor", 2)):
        expect_int(getattr(spec, key), f"tune.{key}", low)
    checkpoints = data.get("checkpoints", TrialSpec.checkpoints)
    if spec.grace_period > checkpoints:
        grace = f"tune.grace_period: {spec.grace_period} checkpoints"
        raise GridError(f"{grace} is longer than the trials' {checkpoints}")
    from quadsweep.env.params import get_preset

    preset = get_preset(data.get("model", "paper"))
    labels = [c.label(preset) for c in ev.test_conditions]
    metrics = [f"{kind}/{label}" for kind in ("stl_score", "stl_score_best") for label in labels]
    if spec.metric not in metrics:
        raise GridError(f"tune.metric: {spec.metric!r} is not reported; expected one of {', '.join(metrics)}")
    expect_one_of(spec.mode, "tune.mode", ("max", "min"))
    return spec


def _noise(value: Any, path: str) -> NoiseSpec:
    try:
        return from_mapping(NoiseSpec, value, path)
    except input_errors() as exc:
        # NoiseSpec names its own fields action_noise.<field>: the grid's path has the algorithm
        message = str(exc)
        if message.startswith("action_noise."):
            message = f"{path}.{message.removeprefix('action_noise.')}"
        raise GridError(message) from None


def _trial(kw: dict, origins: dict[str, str]) -> TrialSpec:
    """One trial, checked; an error about a field that an axis gave names the axis value."""
    try:
        spec = TrialSpec(**kw)
        if not spec.is_baseline:
            check_hyperparam_names(spec.algo, spec.backend, spec.hyperparams)
        return spec
    except input_errors() as exc:
        message = str(exc)
        field, sep, rest = message.partition(":")
        if sep and field in origins:
            message = f"{origins[field]}:{rest}"
        elif sep and field == "action_noise":  # the grid gives it by algorithm
            message = f"action_noise.{kw['algo']}:{rest}"
        raise GridError(message) from None


def spec_of_config(config: dict) -> TrialSpec:
    """A Tune trial's spec: the grid point, with the values a search sampled (if any) among
    its hyperparameters. A searched trial's id is its content hash, like any other."""
    data = dict(config["trial"])
    if config.get("search"):
        data["hyperparams"] = {**data.get("hyperparams", {}), **config["search"]}
    return TrialSpec.from_dict(data)


def load_grid(path: str | Path) -> Grid:
    path = Path(path)
    if not path.is_file():
        raise GridError(f"{path}: no such grid file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise GridError(f"{path}: not valid YAML ({exc})") from None
    return parse_grid(data, str(path))
