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

from quadsweep.env.allocation import ALLOCATIONS
from quadsweep.env.conditions import CONDITIONS
from quadsweep.env.observations import BASE_SETS, FEATURE_TOKENS
from quadsweep.env.params import PRESETS
from quadsweep.env.queries import QUERY_CLASSES, TRAIN_QUERY_MODES
from quadsweep.env.reward import OVERSHOOT_MEASURES
from quadsweep.pipeline.spec import (
    ALGORITHMS,
    BACKENDS,
    LR_SCHEDULES,
    NOISE_KINDS,
    REWARDS,
    NoiseSpec,
    TrialSpec,
)
from quadsweep.sweep.grid_field import (
    DISTRIBUTIONS,
    GridField,
    default_of,
    one_of,
)
from quadsweep.sweep.grid_fields_run import RUN_FIELDS

# The training fields here; how the trials are judged and run (eval, baselines, resources,
# tune) in quadsweep.sweep.grid_fields_run.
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
        allowed=one_of(ALGORITHMS),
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
        f"base sets {one_of(BASE_SETS)}; features {one_of(FEATURE_TOKENS)}",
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
        one_of(CONDITIONS) + ", `mixture`",
        bad=["hail"],
    ),
    GridField("axes.seed", "list of integers", "Training seeds.", "[0]", bad=[1.5]),
    GridField(
        "axes.reward",
        "list of texts",
        "The top-level `reward` as an axis of this block (one place or the other): e.g. "
        "`[tracking, stl]` compares the rewards on the same seeds.",
        "the top level's",
        one_of(REWARDS),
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
        one_of(OVERSHOOT_MEASURES),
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
        one_of(LR_SCHEDULES),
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
        one_of(QUERY_CLASSES),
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
        default_of(TrialSpec, "total_steps"),
        bad=0,
    ),
    GridField(
        "checkpoints",
        "integer",
        "Checkpoints per trial, evenly spaced; each is evaluated and is a rung for a scheduler. "
        "Must divide `total_steps`.",
        default_of(TrialSpec, "checkpoints"),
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
        "distributions " + one_of(DISTRIBUTIONS),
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
        default_of(NoiseSpec, "kind"),
        one_of(NOISE_KINDS),
        bad="pink",
    ),
    GridField(
        "action_noise.<algo>.sigma",
        "number",
        "Its standard deviation, in normalised action units.",
        default_of(NoiseSpec, "sigma"),
        bad=-1,
    ),
    GridField(
        "model",
        "text",
        "The physics preset (the presets page lists every parameter).",
        default_of(TrialSpec, "model"),
        one_of(PRESETS),
        bad="x500",
        to="vehicle",
    ),
    GridField(
        "query_mode",
        "text",
        "The training queries; none: the preset's.",
        "none",
        one_of(TRAIN_QUERY_MODES),
        bad="hard",
        to="trial",
    ),
    GridField(
        "train_query_class",
        "text",
        "The class of `multi_axis` training queries (the evaluation's classes: amplitudes, plateaus, steps).",
        default_of(TrialSpec, "train_query_class"),
        one_of(QUERY_CLASSES),
        bad="extreme",
        to="trial",
    ),
    GridField(
        "backend",
        "text",
        "`sb3` (torch) or `sbx` (SB3's JAX twin, the `sbx` extra: about 5x faster on this CPU).",
        default_of(TrialSpec, "backend"),
        one_of(BACKENDS),
        bad="jax",
        to="trial",
    ),
    GridField(
        "reward",
        "text",
        "`tracking`: the paper's reward; `stl`: the attitude spec's clause margins at every step.",
        default_of(TrialSpec, "reward"),
        one_of(REWARDS),
        bad="sparse",
        to="trial",
    ),
    GridField(
        "overshoot_penalty",
        "number",
        "Tracking-reward shaping: going past the target costs 1 + w times.",
        default_of(TrialSpec, "overshoot_penalty"),
        "≥ 0",
        bad=-1,
        to="trial",
    ),
    GridField(
        "overshoot_measure",
        "text",
        "What the overshoot shaping counts: `absolute`, rad/s past the target; `relative`, the excess "
        "as a share of the plateau's step (x 0.1 rad/s), as the STL overshoot clause judges it.",
        default_of(TrialSpec, "overshoot_measure"),
        one_of(OVERSHOOT_MEASURES),
        bad="percent",
        to="trial",
    ),
    GridField(
        "action_rate_penalty",
        "number",
        "Tracking-reward shaping: each step's command change costs c |a_t - a_(t-1)|_1.",
        default_of(TrialSpec, "action_rate_penalty"),
        "≥ 0",
        bad=-1,
        to="trial",
    ),
    GridField(
        "stl_reward_weight",
        "number",
        "With `reward: tracking`, the STL reward's clause margins (`reward: stl`) times w added to "
        "the tracking reward and its shaping: the spec as a shaping term.",
        default_of(TrialSpec, "stl_reward_weight"),
        "≥ 0",
        bad=-1,
        to="trial",
    ),
    GridField(
        "allocation",
        "text",
        "How the commands reach the motors, for every trial and baseline (the vehicle's): `mixer`, the "
        "original platform's; `desaturate`, a capped motor 1's share of the moment made by the other three.",
        default_of(TrialSpec, "allocation"),
        one_of(ALLOCATIONS),
        bad="ideal",
        to="vehicle",
    ),
    GridField(
        "lr_schedule",
        "text",
        "The learning rate over a trial's steps: `constant`; `linear`, from the hyperparameters' "
        "`learning_rate` (or the algorithm's default) to 0 at `total_steps`, on either backend.",
        default_of(TrialSpec, "lr_schedule"),
        one_of(LR_SCHEDULES),
        bad="cosine",
        to="trial",
    ),
    GridField(
        "train_flight_s",
        "number",
        "Training episodes (1 s) as consecutive windows of flights this long, with the vehicle's "
        "state, the altitude loop, motor 1's cap and the gusts carried from one to the next: `20`, "
        "the evaluation's horizon, trains on the states evaluation visits. 0: every episode afresh.",
        default_of(TrialSpec, "train_flight_s"),
        "0, or ≥ 1",
        bad=0.5,
        to="trial",
    ),
    *RUN_FIELDS,
)

BY_PATH = {f.path: f for f in FIELDS}
