"""Every column and metric name of the experiment database, in one place.

Parquet files under ``<out>/results/`` and the DuckDB tables share these names; the
dashboards and reports read them from here. Bump :data:`SCHEMA_VERSION` on any change.
"""

from __future__ import annotations

from stl.observers import ROBUSTNESS_NAMES, STAT_NAMES, TABLE_COLUMNS

# 2: severity in the evaluation and episode keys; 3: the hyperparams table; 4: train_cpu_s;
# 5: per-axis OK columns, and the share of time at the physics' limits, of every evaluation;
# 6: cross-axis coupling in evaluations, the falsification table
SCHEMA_VERSION = 6

# The paper's nine table columns (percent and seconds), then our additions.
OK_RISE, OK_OFFSET, OK_OVERSHOOT = "ok_rise", "ok_offset", "ok_overshoot"
METRICS = TABLE_COLUMNS
METRIC_HEADERS = (  # the paper's column titles, in METRICS order
    "OK rise",
    "OK off",
    "OK ovs",
    "avg rise",
    "avg off",
    "avg ovs",
    "max rise",
    "max off",
    "max ovs",
)
STL_SCORE = "stl_score"  # mean of the three OK columns: one number to rank and schedule on
MEAN_REWARD = "mean_reward"
CHATTER = "chatter"  # mean |change| of the normalised commands per control step
# The report's columns: the paper's nine, then the smoothness a controller paid for them.
TABLE_METRICS = (*METRICS, CHATTER)
TABLE_HEADERS = (*METRIC_HEADERS, "chatter")
TOTAL_PLATEAUS = "n_plateaus"  # a checkpoint's stable plateaus: the sum of n_stable_plateaus
# The three OK columns of each axis alone (p roll, q pitch, r yaw): ok_rise_p, ..., ok_overshoot_r.
AXIS_NAMES = {"p": "roll", "q": "pitch", "r": "yaw"}
AXIS_OK = tuple(f"{ok}_{a}" for ok in (OK_RISE, OK_OFFSET, OK_OVERSHOOT) for a in AXIS_NAMES)
AXIS_OK_HEADERS = tuple(f"{h} {n}" for h in METRIC_HEADERS[:3] for n in AXIS_NAMES.values())
# What the physics left the controller, % of an evaluation's samples: the altitude loop's
# thrust at its cap (THRUST_MAX); motor 1's mixed command above its PWM ceiling (the
# failure's cap; at the thrust cap, half of motor 1's moment directions are gone); the drag
# and wind's angular acceleration beyond what the largest attitude command gives at hover
# (env.params.CrazyflieParams.authority) on some axis, where no controller holds its rates.
THRUST_SATURATED = "thrust_saturated_pct"
MOTOR1_CAPPED = "motor1_capped_pct"
BEYOND_AUTHORITY = "aero_beyond_authority_pct"
# Cross-axis coupling (pipelines.coupling): the largest and the mean share of a probe step on
# one axis that shows up on another, whose query holds still; 0 for a decoupled controller.
XCOUPLE_MAX = "xcouple_max"
XCOUPLE_MEAN = "xcouple_mean"
COUPLING_METRICS = (XCOUPLE_MAX, XCOUPLE_MEAN)
# Columns that older result files lack; ingest reads them as NULL there.
ADDED_COLUMNS = {XCOUPLE_MAX: 6, XCOUPLE_MEAN: 6}

PER_AXIS_METRICS = (*AXIS_OK, THRUST_SATURATED, MOTOR1_CAPPED, BEYOND_AUTHORITY, *COUPLING_METRICS)
PER_AXIS_HEADERS = (
    *AXIS_OK_HEADERS,
    "thrust sat %",
    "motor 1 capped %",
    "wind > authority %",
    "xcouple max",
    "xcouple mean",
)
TRIAL_KEY = ("trial_id",)
SEVERITY = "severity"  # of the test condition, resolved (0 for nominal): env.conditions
EVALUATION_KEY = ("trial_id", "checkpoint_step", "test_condition", SEVERITY)
EPISODE_KEY = (*EVALUATION_KEY, "episode", "axis")

# name -> DuckDB type, in table order.
TRIALS: dict[str, str] = {
    "trial_id": "VARCHAR",
    "algo": "VARCHAR",
    "layers": "VARCHAR",  # "32x32"; "" for a PID
    "n_layers": "INTEGER",
    "width": "INTEGER",  # the widest layer
    "obs": "VARCHAR",
    "train_condition": "VARCHAR",
    "train_severity": "DOUBLE",  # resolved
    "model": "VARCHAR",
    "seed": "BIGINT",
    "total_steps": "BIGINT",
    "checkpoints": "INTEGER",
    "status": "VARCHAR",  # running, completed, stopped (early, by the sweep's scheduler), failed
    "error": "VARCHAR",
    "attempts": "INTEGER",  # runs of this trial so far (retries and resumes included)
    "started_at": "TIMESTAMP",
    "finished_at": "TIMESTAMP",
    # Training seconds behind the stored checkpoints (every run of the trial, evaluation
    # excluded), updated at each checkpoint: a stopped or interrupted trial keeps its cost.
    "train_wall_s": "DOUBLE",
    "train_cpu_s": "DOUBLE",  # the same span on the trial process's CPU clock: the bill
    "steps_per_s": "DOUBLE",  # of the latest run
    "spec_json": "VARCHAR",
    "package_version": "VARCHAR",
}
EVALUATIONS: dict[str, str] = {
    "trial_id": "VARCHAR",
    "checkpoint_step": "BIGINT",
    "test_condition": "VARCHAR",
    SEVERITY: "DOUBLE",
    **{m: "DOUBLE" for m in METRICS},
    STL_SCORE: "DOUBLE",
    MEAN_REWARD: "DOUBLE",
    CHATTER: "DOUBLE",
    **{m: "DOUBLE" for m in PER_AXIS_METRICS},
    TOTAL_PLATEAUS: "BIGINT",
    "n_episodes": "INTEGER",
    "diverged": "INTEGER",
    "left_bounds": "INTEGER",
    "query_class": "VARCHAR",
    "eval_seed": "BIGINT",
    "stl_preset": "VARCHAR",
    "simulate_s": "DOUBLE",
    "stl_s": "DOUBLE",
}
EPISODES: dict[str, str] = {
    "trial_id": "VARCHAR",
    "checkpoint_step": "BIGINT",
    "test_condition": "VARCHAR",
    SEVERITY: "DOUBLE",
    "episode": "INTEGER",
    "axis": "VARCHAR",
    **{
        s: (
            "BIGINT" if s.startswith(("n_", "rising_r", "rising_n")) or s.endswith("violations") else "DOUBLE"
        )
        for s in STAT_NAMES
    },
    **{r: "DOUBLE" for r in ROBUSTNESS_NAMES},
}
# A trial's SB3 hyperparameters (given or sampled by a search), one row each, so that a user
# filters on them in SQL and the dashboard shows them as columns.
HYPERPARAMS: dict[str, str] = {
    "trial_id": "VARCHAR",
    "name": "VARCHAR",
    "value": "DOUBLE",  # numbers (booleans as 0/1)
    "text": "VARCHAR",  # the value as written, for every type
}
HYPERPARAM_KEY = ("trial_id", "name")
# A falsification (pipelines.falsify) of one checkpoint under one test condition: the lowest
# clause margin found (rad/s; < 0 violates), each clause's at that worst case (the minimum over
# the axes), and the worst case itself, replayable (`sweep evaluate --query-file`).
WORST_ROBUSTNESS = "worst_robustness"
FALSIFICATION: dict[str, str] = {
    "trial_id": "VARCHAR",
    "checkpoint_step": "BIGINT",
    "test_condition": "VARCHAR",
    SEVERITY: "DOUBLE",
    "optimizer": "VARCHAR",
    "budget": "BIGINT",
    "search_seed": "BIGINT",
    "objective": "VARCHAR",  # all, or one clause
    WORST_ROBUSTNESS: "DOUBLE",
    "worst_overshoot": "DOUBLE",
    "worst_offset": "DOUBLE",
    "worst_rising": "DOUBLE",
    "worst_axis": "VARCHAR",  # p, q, r
    "worst_clause": "VARCHAR",
    "tried": "BIGINT",
    "violating": "BIGINT",  # candidates with a negative objective
    "search_s": "DOUBLE",
    "worst_case_json": "VARCHAR",  # pipelines.falsify.worst_case_dict
}
FALSIFICATION_KEY = (*EVALUATION_KEY, "optimizer", "budget", "search_seed", "objective")
TABLES = {
    "trials": (TRIALS, TRIAL_KEY),
    "hyperparams": (HYPERPARAMS, HYPERPARAM_KEY),
    "evaluations": (EVALUATIONS, EVALUATION_KEY),
    "episodes": (EPISODES, EPISODE_KEY),
    "falsification": (FALSIFICATION, FALSIFICATION_KEY),
}
