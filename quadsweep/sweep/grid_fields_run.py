"""The grid.yaml fields of how a grid's trials are judged and run: ``eval`` (every
checkpoint's evaluation and falsification), ``baselines``, ``resources`` and the ``tune:``
block; the training fields are in :mod:`quadsweep.sweep.grid_fields`, which joins both."""

from __future__ import annotations

from quadsweep.env.conditions import CONDITIONS
from quadsweep.env.queries import QUERY_CLASSES
from quadsweep.pipeline.spec import (
    BASELINES,
    EvalSpec,
    FalsifySpec,
)
from quadsweep.stl.observers import PRESETS as STL_PRESETS
from quadsweep.sweep.grid_field import (
    BRACKET_FIELDS,
    SCHEDULERS,
    SEARCHES,
    GridField,
    default_of,
    one_of,
)

RUN_FIELDS: tuple[GridField, ...] = (
    GridField(
        "eval", "mapping", "How every checkpoint is judged (the same seeded queries for all).", "{}", bad=3
    ),
    GridField(
        "eval.queries",
        "integer",
        "Episodes per evaluation (one query each).",
        default_of(EvalSpec, "queries"),
        bad=0,
    ),
    GridField(
        "eval.query_class",
        "text",
        "The query distribution of the evaluation.",
        default_of(EvalSpec, "query_class"),
        one_of(QUERY_CLASSES),
        bad="extreme",
    ),
    GridField(
        "eval.test_conditions",
        "list",
        "The conditions every checkpoint is evaluated under: a name (default severity), "
        "`{wind: 3.0}`, or `{wind: [0, 1.5, 3]}` (one evaluation per severity).",
        default_of(EvalSpec, "test_conditions"),
        one_of(CONDITIONS),
        bad=["fog"],
    ),
    GridField(
        "eval.stl_preset",
        "text",
        "The observer's constants: `published` (the paper's tables) or another preset.",
        default_of(EvalSpec, "stl_preset"),
        one_of(STL_PRESETS),
        bad="strict",
    ),
    GridField(
        "eval.eval_seed",
        "integer",
        "Seed of the validation queries (the report's `--test-seed` draws fresh ones).",
        default_of(EvalSpec, "eval_seed"),
        "≥ 0",
        bad=-1,
    ),
    GridField(
        "eval.horizon_s",
        "number",
        "Seconds per evaluation episode.",
        default_of(EvalSpec, "horizon_s"),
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
        default_of(FalsifySpec, "budget"),
        bad=0,
    ),
    GridField(
        "eval.falsify.optimizer",
        "text",
        "`cma`: a random quarter, then CMA-ES; `random`: uniform random search.",
        default_of(FalsifySpec, "optimizer"),
        "`cma`, `random`",
        bad="anneal",
    ),
    GridField(
        "eval.falsify.seed",
        "integer",
        "Seed of the search.",
        default_of(FalsifySpec, "seed"),
        bad="x",
    ),
    GridField(
        "eval.falsify.objective",
        "text",
        "Minimise every clause's margin, or one clause's.",
        default_of(FalsifySpec, "objective"),
        "`all`, `overshoot`, `offset`, `rising`",
        bad="chatter",
    ),
    GridField(
        "baselines",
        "list",
        "PIDs evaluated once beside the trials (no training).",
        "[]",
        one_of(BASELINES),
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
        one_of(SCHEDULERS),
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
        one_of(SEARCHES),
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
        one_of(BRACKET_FIELDS),
        bad=["width"],
        context={"tune.scheduler": "asha"},
    ),
)
