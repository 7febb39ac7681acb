"""Every grid.yaml field: its type, default, allowed values and meaning, in one table.

The generated grid reference (``docs/reference/grid.md``, :mod:`quadsweep.cli.reference_docs`) is
built from :data:`FIELDS`, and each field's error is the parser's own message for the
field's ``bad`` example, so the page cannot drift from :mod:`quadsweep.sweep.grid`. A test fails when
the parser accepts a key that has no entry here (or an entry without a description).

| column | holds |
|---|---|
| ``path`` | the YAML path; ``<algo>`` stands for an algorithm's name, ``<name>`` for any |
| ``type`` | what the value is, as a user writes it |
| ``default`` | the value when the key is absent (text; computed from the dataclasses) |
| ``allowed`` | the allowed values (computed from the constants the parser checks against) |
| ``bad`` | a value the parser refuses, whose message the reference shows |
| ``context`` | other keys that example needs, by path |
| ``to`` | ``trial``: every learned trial's field of that name; ``vehicle``: every trial's, a baseline's too |
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

from quadsweep.env.allocation import ALLOCATIONS
from quadsweep.env.conditions import CONDITIONS
from quadsweep.env.observations import BASE_SETS, FEATURE_TOKENS
from quadsweep.env.params import PRESETS
from quadsweep.env.queries import QUERY_CLASSES, TRAIN_QUERY_MODES
from quadsweep.env.reward import OVERSHOOT_MEASURES
from quadsweep.pipeline.spec import (
    ALGORITHMS,
    BACKENDS,
    BASELINES,
    LR_SCHEDULES,
    NOISE_KINDS,
    REWARDS,
    EvalSpec,
    FalsifySpec,
    NoiseSpec,
    TrialSpec,
)
from quadsweep.stl.observers import PRESETS as STL_PRESETS

NO_BAD = object()  # a field whose every value of its type is accepted


class GridField(NamedTuple):
    path: str
    type: str
    description: str
    default: str = "required"
    allowed: str = ""
    bad: Any = NO_BAD
    context: dict[str, Any] = {}  # other keys the bad example needs (path -> value)
    to: str = ""  # "trial", "vehicle" or "" (the parser's own)


def _default(cls, name: str) -> str:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    value = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return "[" + ", ".join(getattr(v, "name", str(v)) for v in value) + "]"
    return str(value)


def _one_of(values) -> str:
    return ", ".join(f"`{v}`" for v in values)


# The values the parser checks the tune block and distributions against (quadsweep.sweep.grid).
SCHEDULERS = ("none", "asha", "median")
SEARCHES = ("none", "optuna")
DISTRIBUTIONS = ("loguniform", "uniform", "randint", "choice")
BRACKET_FIELDS = ("algo", "train_condition", "obs", "backend")

FIELDS: tuple[GridField, ...] = (
    GridField("name", "text", "The sweep's name: the default out dir is `runs/<name>`.", bad="a/b"),
    GridField(
        "axes",
        "mapping, or list of mappings",
        "The axes to sweep; every combination is a trial. A list of mappings is the union of "
        "their grids (e.g. two algorithms with different widths).",
        bad=[],
    ),
    GridField(
        "axes.algo",
        "list",
        "The algorithms to train; `crossq`, `tqc` and `droq` on `backend: sbx` (docs/recipes.md).",
        allowed=_one_of(ALGORITHMS),
        bad=["sax"],
    ),
    GridField(
        "axes.layers",
        "list of lists of widths",
        "The policy's (and critic's) hidden layers, e.g. `[[64, 64], [32, 32, 32]]`.",
        "[[64, 64]]",
        bad=[[64, 0]],
    ),
    GridField(
        "axes.depths",
        "list of integers",
        "With `widths`: every depth with every width, `(w,) * d` (the paper's 20 architectures).",
        "none",
        bad=[0],
        context={"axes.widths": [8]},
    ),
    GridField(
        "axes.widths",
        "list of integers",
        "With `depths`: the layer widths.",
        "none",
        bad=[-4],
        context={"axes.depths": [2]},
    ),
    GridField(
        "axes.obs",
        "list of observation sets",
        "What the policy observes: a base set, then `+feature` tokens, e.g. `err3+wind+stack4` "
        "(the trial page lists every feature and its scale).",
        "[err3]",
        f"base sets {_one_of(BASE_SETS)}; features {_one_of(FEATURE_TOKENS)}",
        bad=["err4"],
    ),
    GridField(
        "axes.train_condition",
        "list",
        "What training episodes run under: a condition (its default severity), `wind@1.5`, "
        "`{wind: [1.5, 3.0]}` (one trial per severity), `{wind: {uniform: [0, 3]}}` (drawn per "
        "episode), or `{mixture: {nominal: 0.5, motor_failure: 0.25, wind: {weight: 0.25, "
        "severity: 1.5}}}` (a condition drawn per episode).",
        "[nominal]",
        _one_of(CONDITIONS) + ", `mixture`",
        bad=["hail"],
    ),
    GridField("axes.seed", "list of integers", "Training seeds.", "[0]", bad=[1.5]),
    GridField(
        "axes.reward",
        "list of texts",
        "The top-level `reward` as an axis of this block (one place or the other): e.g. "
        "`[tracking, stl]` compares the rewards on the same seeds.",
        "the top level's",
        _one_of(REWARDS),
        bad=["sparse"],
    ),
    GridField(
        "axes.overshoot_penalty",
        "list of numbers",
        "The top-level `overshoot_penalty` as an axis of this block.",
        "the top level's",
        "≥ 0",
        bad=[-1],
    ),
    GridField(
        "axes.overshoot_measure",
        "list of texts",
        "The top-level `overshoot_measure` as an axis of this block.",
        "the top level's",
        _one_of(OVERSHOOT_MEASURES),
        bad=["percent"],
    ),
    GridField(
        "axes.stl_reward_weight",
        "list of numbers",
        "The top-level `stl_reward_weight` as an axis of this block.",
        "the top level's",
        "≥ 0",
        bad=[-1],
    ),
    GridField(
        "axes.lr_schedule",
        "list of texts",
        "The top-level `lr_schedule` as an axis of this block.",
        "the top level's",
        _one_of(LR_SCHEDULES),
        bad=["cosine"],
    ),
    GridField(
        "axes.train_flight_s",
        "list of numbers",
        "The top-level `train_flight_s` as an axis of this block: e.g. `[0, 20]` compares fresh "
        "episodes with flights on the same seeds.",
        "the top level's",
        "0, or ≥ 1",
        bad=[0.5],
    ),
    GridField(
        "axes.train_query_class",
        "list of texts",
        "The top-level `train_query_class` as an axis of this block.",
        "the top level's",
        _one_of(QUERY_CLASSES),
        bad=["extreme"],
        context={"query_mode": "multi_axis"},
    ),
    GridField(
        "axes.total_steps",
        "list of integers",
        "Environment steps per trial in this block: e.g. `[240000, 480000]` compares budgets on "
        "the same seeds. The top-level `total_steps` is the budget of the blocks without it.",
        "the top level's",
        "≥ 1, divisible into `checkpoints`",
        bad=[0],
    ),
    GridField(
        "total_steps",
        "integer, or mapping by algorithm",
        "Environment steps per trial, e.g. `{sac: 120000, td3: 240000}`.",
        _default(TrialSpec, "total_steps"),
        bad=0,
    ),
    GridField(
        "checkpoints",
        "integer",
        "Checkpoints per trial, evenly spaced; each is evaluated and is a rung for a scheduler. "
        "Must divide `total_steps`.",
        _default(TrialSpec, "checkpoints"),
        bad=0,
        to="trial",
    ),
    GridField(
        "hyperparams",
        "mapping by algorithm",
        "Keyword arguments of the algorithm's SB3 (or SBX) constructor, checked against its "
        "signature; a value `{kind: args}` is a distribution for `tune.search`.",
        "{}",
        bad={"sax": {}},
    ),
    GridField(
        "hyperparams.<algo>.<name>",
        "value, or distribution",
        "One constructor argument, e.g. `learning_rate: 0.001`, or searched: "
        "`{loguniform: [1e-4, 1e-2]}`, `{uniform: [a, b]}`, `{randint: [a, b]}`, `{choice: [...]}`.",
        "SB3's",
        "distributions " + _one_of(DISTRIBUTIONS),
        bad={"normal": [0, 1]},
    ),
    GridField(
        "action_noise",
        "mapping by algorithm",
        "Exploration noise of TD3 and DDPG (`{kind, sigma}`). Default: TD3 normal 0.1, DDPG OU 0.5.",
        "{}",
        bad={"td3": 0.1},
    ),
    GridField(
        "action_noise.<algo>.kind",
        "text",
        "The noise process.",
        _default(NoiseSpec, "kind"),
        _one_of(NOISE_KINDS),
        bad="pink",
    ),
    GridField(
        "action_noise.<algo>.sigma",
        "number",
        "Its standard deviation, in normalised action units.",
        _default(NoiseSpec, "sigma"),
        bad=-1,
    ),
    GridField(
        "model",
        "text",
        "The physics preset (the presets page lists every parameter).",
        _default(TrialSpec, "model"),
        _one_of(PRESETS),
        bad="x500",
        to="vehicle",
    ),
    GridField(
        "query_mode",
        "text",
        "The training queries; none: the preset's.",
        "none",
        _one_of(TRAIN_QUERY_MODES),
        bad="hard",
        to="trial",
    ),
    GridField(
        "train_query_class",
        "text",
        "The class of `multi_axis` training queries (the evaluation's classes: amplitudes, plateaus, steps).",
        _default(TrialSpec, "train_query_class"),
        _one_of(QUERY_CLASSES),
        bad="extreme",
        to="trial",
    ),
    GridField(
        "backend",
        "text",
        "`sb3` (torch) or `sbx` (SB3's JAX twin, the `sbx` extra: about 5x faster on this CPU).",
        _default(TrialSpec, "backend"),
        _one_of(BACKENDS),
        bad="jax",
        to="trial",
    ),
    GridField(
        "reward",
        "text",
        "`tracking`: the paper's reward; `stl`: the attitude spec's clause margins at every step.",
        _default(TrialSpec, "reward"),
        _one_of(REWARDS),
        bad="sparse",
        to="trial",
    ),
    GridField(
        "overshoot_penalty",
        "number",
        "Tracking-reward shaping: going past the target costs 1 + w times.",
        _default(TrialSpec, "overshoot_penalty"),
        "≥ 0",
        bad=-1,
        to="trial",
    ),
    GridField(
        "overshoot_measure",
        "text",
        "What the overshoot shaping counts: `absolute`, rad/s past the target; `relative`, the excess "
        "as a share of the plateau's step (x 0.1 rad/s), as the STL overshoot clause judges it.",
        _default(TrialSpec, "overshoot_measure"),
        _one_of(OVERSHOOT_MEASURES),
        bad="percent",
        to="trial",
    ),
    GridField(
        "action_rate_penalty",
        "number",
        "Tracking-reward shaping: each step's command change costs c |a_t - a_(t-1)|_1.",
        _default(TrialSpec, "action_rate_penalty"),
        "≥ 0",
        bad=-1,
        to="trial",
    ),
    GridField(
        "stl_reward_weight",
        "number",
        "With `reward: tracking`, the STL reward's clause margins (`reward: stl`) times w added to "
        "the tracking reward and its shaping: the spec as a shaping term.",
        _default(TrialSpec, "stl_reward_weight"),
        "≥ 0",
        bad=-1,
        to="trial",
    ),
    GridField(
        "allocation",
        "text",
        "How the commands reach the motors, for every trial and baseline (the vehicle's): `mixer`, the "
        "original platform's; `desaturate`, a capped motor 1's share of the moment made by the other three.",
        _default(TrialSpec, "allocation"),
        _one_of(ALLOCATIONS),
        bad="ideal",
        to="vehicle",
    ),
    GridField(
        "lr_schedule",
        "text",
        "The learning rate over a trial's steps: `constant`; `linear`, from the hyperparameters' "
        "`learning_rate` (or the algorithm's default) to 0 at `total_steps`, on either backend.",
        _default(TrialSpec, "lr_schedule"),
        _one_of(LR_SCHEDULES),
        bad="cosine",
        to="trial",
    ),
    GridField(
        "train_flight_s",
        "number",
        "Training episodes (1 s) as consecutive windows of flights this long, with the vehicle's "
        "state, the altitude loop, motor 1's cap and the gusts carried from one to the next: `20`, "
        "the evaluation's horizon, trains on the states evaluation visits. 0: every episode afresh.",
        _default(TrialSpec, "train_flight_s"),
        "0, or ≥ 1",
        bad=0.5,
        to="trial",
    ),
    GridField(
        "eval", "mapping", "How every checkpoint is judged (the same seeded queries for all).", "{}", bad=3
    ),
    GridField(
        "eval.queries",
        "integer",
        "Episodes per evaluation (one query each).",
        _default(EvalSpec, "queries"),
        bad=0,
    ),
    GridField(
        "eval.query_class",
        "text",
        "The query distribution of the evaluation.",
        _default(EvalSpec, "query_class"),
        _one_of(QUERY_CLASSES),
        bad="extreme",
    ),
    GridField(
        "eval.test_conditions",
        "list",
        "The conditions every checkpoint is evaluated under: a name (default severity), "
        "`{wind: 3.0}`, or `{wind: [0, 1.5, 3]}` (one evaluation per severity).",
        _default(EvalSpec, "test_conditions"),
        _one_of(CONDITIONS),
        bad=["fog"],
    ),
    GridField(
        "eval.stl_preset",
        "text",
        "The observer's constants: `published` (the paper's tables) or another preset.",
        _default(EvalSpec, "stl_preset"),
        _one_of(STL_PRESETS),
        bad="strict",
    ),
    GridField(
        "eval.eval_seed",
        "integer",
        "Seed of the validation queries (the report's `--test-seed` draws fresh ones).",
        _default(EvalSpec, "eval_seed"),
        "≥ 0",
        bad=-1,
    ),
    GridField(
        "eval.horizon_s",
        "number",
        "Seconds per evaluation episode.",
        _default(EvalSpec, "horizon_s"),
        bad=0,
    ),
    GridField(
        "eval.falsify",
        "mapping",
        "When set, every admitted checkpoint (and each PID) is falsified under each test "
        "condition once its trial ends: the worst case beside the average.",
        "none",
        bad=3,
    ),
    GridField(
        "eval.falsify.budget",
        "integer",
        "Candidate episodes per search.",
        _default(FalsifySpec, "budget"),
        bad=0,
    ),
    GridField(
        "eval.falsify.optimizer",
        "text",
        "`cma`: a random quarter, then CMA-ES; `random`: uniform random search.",
        _default(FalsifySpec, "optimizer"),
        "`cma`, `random`",
        bad="anneal",
    ),
    GridField(
        "eval.falsify.seed",
        "integer",
        "Seed of the search.",
        _default(FalsifySpec, "seed"),
        bad="x",
    ),
    GridField(
        "eval.falsify.objective",
        "text",
        "Minimise every clause's margin, or one clause's.",
        _default(FalsifySpec, "objective"),
        "`all`, `overshoot`, `offset`, `rising`",
        bad="chatter",
    ),
    GridField(
        "baselines",
        "list",
        "PIDs evaluated once beside the trials (no training).",
        "[]",
        _one_of(BASELINES),
        bad=["pid3"],
    ),
    GridField("resources", "mapping", "How many trials run at once.", "{}", bad=2),
    GridField(
        "resources.workers",
        "integer",
        "Concurrent trials (`sweep run --workers` overrides it).",
        "the CPUs",
        bad=0,
    ),
    GridField("resources.cpus_per_trial", "integer", "CPUs Ray reserves per trial.", "1", bad=0),
    GridField(
        "tune",
        "mapping",
        "Early stopping and search with Ray Tune's own schedulers and Optuna. A grid with a "
        "`tune:` block is a study of its own (its trials have their own ids).",
        "none",
        bad=1,
    ),
    GridField(
        "tune.scheduler",
        "text",
        "`asha`: ASHA (stops the worst at each rung); `median`: the median stopping rule.",
        "none",
        _one_of(SCHEDULERS),
        bad="hyperband",
    ),
    GridField(
        "tune.grace_period",
        "integer",
        "Checkpoints a trial runs before it may be stopped (≤ `checkpoints`).",
        "1",
        bad=0,
    ),
    GridField(
        "tune.reduction_factor",
        "integer",
        "ASHA keeps the best 1/reduction_factor at each rung.",
        "2",
        "≥ 2",
        bad=1,
    ),
    GridField(
        "tune.metric",
        "text",
        "What the scheduler ranks on: `stl_score/<test condition>` (the latest checkpoint) or "
        "`stl_score_best/<test condition>` (the best so far).",
        "stl_score/nominal",
        "the test conditions' labels",
        bad="reward",
    ),
    GridField(
        "tune.mode", "text", "Whether the metric is maximised or minimised.", "max", "`max`, `min`", bad="up"
    ),
    GridField(
        "tune.search",
        "text",
        "`optuna`: sample the hyperparameter distributions (TPE), `num_samples` per grid point.",
        "none",
        _one_of(SEARCHES),
        bad="bayes",
    ),
    GridField("tune.num_samples", "integer", "Samples per grid point of the search.", "1", bad=0),
    GridField(
        "tune.seed",
        "integer",
        "Seed of the sampler and of the order trials start in (which decides what a scheduler stops).",
        "0",
        bad=-1,
    ),
    GridField(
        "tune.brackets",
        "list of trial fields",
        "A scheduler of its own for every value of these fields, e.g. `[algo, train_condition]`: "
        "trials compete only within their bracket (a slow-starting algorithm against its peers, "
        "not against the fastest one), one bracket after another.",
        "[] (one scheduler for all)",
        _one_of(BRACKET_FIELDS),
        bad=["width"],
        context={"tune.scheduler": "asha"},
    ),
)

BY_PATH = {f.path: f for f in FIELDS}
