"""Every column and metric name of the experiment database, in one place.

Parquet files under ``<out>/results/`` and the DuckDB tables share these names; the
dashboards and reports read them from here. Bump :data:`SCHEMA_VERSION` on any change.
"""

from __future__ import annotations

from quadsweep.stl.observers import ROBUSTNESS_NAMES, STAT_NAMES, TABLE_COLUMNS

# 2: severity in the evaluation and episode keys; 3: the hyperparams table; 4: train_cpu_s;
# 5: per-axis OK columns, and the share of time at the physics' limits, of every evaluation;
# 6: cross-axis coupling in evaluations, the falsification table; 7: a trial's resume_note
SCHEMA_VERSION = 7

# The paper's nine table columns (percent and seconds), then our additions.
OK_RISE, OK_OFFSET, OK_OVERSHOOT = "ok_rise", "ok_offset", "ok_overshoot"
OK_COLUMNS = (OK_RISE, OK_OFFSET, OK_OVERSHOOT)  # the three OK percentages, in the paper's order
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
AXIS_OK = tuple(f"{ok}_{a}" for ok in OK_COLUMNS for a in AXIS_NAMES)
AXIS_OK_HEADERS = tuple(f"{h} {n}" for h in METRIC_HEADERS[:3] for n in AXIS_NAMES.values())
# What the physics left the controller, % of an evaluation's samples: the altitude loop's
# thrust at its cap (THRUST_MAX); motor 1's mixed command above its PWM ceiling (the
# failure's cap; at the thrust cap, half of motor 1's moment directions are gone); the drag
# and wind's angular acceleration beyond what the largest attitude command gives at hover
# (quadsweep.env.params.CrazyflieParams.authority) on some axis, where no controller holds its rates.
THRUST_SATURATED = "thrust_saturated_pct"
MOTOR1_CAPPED = "motor1_capped_pct"
BEYOND_AUTHORITY = "aero_beyond_authority_pct"
# Cross-axis coupling (quadsweep.pipeline.coupling): the largest and the mean share of a probe step on
# one axis that shows up on another, whose query holds still; 0 for a decoupled controller.
XCOUPLE_MAX = "xcouple_max"
XCOUPLE_MEAN = "xcouple_mean"
COUPLING_METRICS = (XCOUPLE_MAX, XCOUPLE_MEAN)
# Columns that older result files lack; ingest reads them as NULL there.
ADDED_COLUMNS = {XCOUPLE_MAX: 6, XCOUPLE_MEAN: 6, "resume_note": 7}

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
SEVERITY = "severity"  # of the test condition, resolved (0 for nominal): quadsweep.env.conditions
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
    # "" when every resume of the trial continued its uninterrupted run to the bit; else why
    # that is not promised (it resumed under other code: quadsweep.pipeline.resume)
    "resume_note": "VARCHAR",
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
# A falsification (quadsweep.pipeline.falsify) of one checkpoint under one test condition: the lowest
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
    "worst_case_json": "VARCHAR",  # quadsweep.pipeline.worst_case_file.worst_case_dict
}
FALSIFICATION_KEY = (*EVALUATION_KEY, "optimizer", "budget", "search_seed", "objective")
TABLES = {
    "trials": (TRIALS, TRIAL_KEY),
    "hyperparams": (HYPERPARAMS, HYPERPARAM_KEY),
    "evaluations": (EVALUATIONS, EVALUATION_KEY),
    "episodes": (EPISODES, EPISODE_KEY),
    "falsification": (FALSIFICATION, FALSIFICATION_KEY),
}

# What every column means: the generated database reference (docs/reference/database.md) is
# built from this, and a test fails for a column without an entry.
_AXIS_OK_TEXT = {
    f"{ok}_{a}": f"{h} of the {n} axis alone (%)"
    for ok, h in zip(OK_COLUMNS, METRIC_HEADERS[:3], strict=True)
    for a, n in AXIS_NAMES.items()
}
DESCRIPTIONS: dict[str, str] = {
    "trial_id": "Content hash of the trial's spec, package and model version (12 hex digits).",
    "algo": "sac, td3, ddpg, ppo; crossq, tqc, droq (SBX); pid1, pid2 for the baselines.",
    "layers": 'Hidden layers, "32x32"; "" for a PID.',
    "n_layers": "Number of hidden layers.",
    "width": "The widest hidden layer.",
    "obs": "The observation set (a base set and its +features).",
    "train_condition": "nominal, motor_failure, wind, or mixture.",
    "train_severity": "The training severity, resolved; a range's upper end; NaN for a mixture.",
    "model": "The physics preset: paper or original.",
    "seed": "The training seed.",
    "total_steps": "Environment steps of the whole trial.",
    "checkpoints": "Checkpoints of the whole trial.",
    "status": "running, completed, stopped (early, by the sweep's scheduler) or failed.",
    "error": "A failed trial's error (its last line); NULL otherwise.",
    "attempts": "Runs of this trial so far, retries and resumes included.",
    "started_at": "When the first run started (UTC).",
    "finished_at": "When it completed, stopped or failed (UTC); NULL while running.",
    "train_wall_s": "Training seconds behind the stored checkpoints, every run, evaluation excluded.",
    "train_cpu_s": "The same span on the trial process's CPU clock: the bill.",
    "steps_per_s": "Training steps per wall second, of the latest run.",
    "spec_json": "The trial's canonical spec (what its id hashes).",
    "package_version": "The quadsweep version that wrote the row.",
    "resume_note": (
        "Empty when every resume of the trial went on exactly as its uninterrupted run; "
        "else why that is not promised."
    ),
    "name": "A hyperparameter's name, as given to the SB3/SBX constructor.",
    "value": "Its value as a number (booleans as 0/1); NULL for other types.",
    "text": "Its value as written, for every type.",
    "checkpoint_step": "The environment step of the checkpoint; 0 for a PID.",
    "test_condition": "The condition the evaluation ran under.",
    SEVERITY: "Its severity, resolved (0 for nominal).",
    "ok_rise": "OK rise (%): rises that reached / rises, per (episode, axis) row; the rows' mean.",
    "ok_offset": "OK offset (%): 100 (1 - offset violations / plateaus) per row; the rows' mean.",
    "ok_overshoot": "OK overshoot (%): 100 (1 - overshoot violations / plateaus) per row; the rows' mean.",
    "avg_rise": "The rows' mean of rising_time_avg_s (s).",
    "avg_offset": "The rows' mean of offset_rel_pct_avg (%).",
    "avg_overshoot": "The rows' mean of overshoot_rel_pct_avg (%).",
    "max_rise": "The rows' mean of rising_time_max_s (s).",
    "max_offset": "The rows' mean of offset_rel_pct_max (%).",
    "max_overshoot": "The rows' mean of overshoot_rel_pct_max (%).",
    STL_SCORE: "Mean of the three OK columns: one number to rank and schedule on.",
    MEAN_REWARD: "Mean per-step tracking reward of the evaluation's episodes.",
    CHATTER: "Mean |change| of the normalised attitude commands per control step.",
    **_AXIS_OK_TEXT,
    THRUST_SATURATED: "% of samples with the altitude loop's thrust at its cap (52,428).",
    MOTOR1_CAPPED: "% of samples with motor 1's mixed command above its PWM ceiling.",
    BEYOND_AUTHORITY: "% of samples where drag and wind accelerate an axis beyond the largest command.",
    XCOUPLE_MAX: "Largest share of a probe step on one axis that shows on another, held still.",
    XCOUPLE_MEAN: "Mean of that share over the probes; 0 for a decoupled controller.",
    TOTAL_PLATEAUS: "Stable plateaus of the evaluation (the sum of n_stable_plateaus).",
    "n_episodes": "Episodes of the evaluation (the grid's eval.queries).",
    "diverged": "Episodes whose state became non-finite.",
    "left_bounds": "Episodes that left the state bounds of the paper's params1 table.",
    "query_class": "The evaluation's query class.",
    "eval_seed": "Seed of its queries.",
    "stl_preset": "The observer's constants.",
    "simulate_s": "Seconds spent simulating the evaluation.",
    "stl_s": "Seconds spent judging it with the STL observers.",
    "episode": "The episode's index within the evaluation.",
    "axis": "p (roll), q (pitch) or r (yaw).",
    "n_stable_plateaus": "Stable plateaus of this episode and axis.",
    "offset_violations": "Plateaus whose offset exceeded beta times the step.",
    "offset_rel_pct_avg": "Mean over the plateaus of the violating offset / step (%; 0 where none).",
    "offset_rel_pct_max": "Largest violating offset / step (%).",
    "overshoot_violations": "Plateaus whose overshoot exceeded alpha times the step.",
    "overshoot_rel_pct_avg": "Mean over the plateaus of the violating overshoot / step (%; 0 where none).",
    "overshoot_rel_pct_max": "Largest violating overshoot / step (%).",
    "rising_reached": "Plateaus whose rise reached the target (a finite rising time).",
    "rising_not_reached": "Plateaus whose rise did not.",
    "rising_time_avg_s": "Mean rising time of the rises that reached (s).",
    "rising_time_max_s": "Longest rising time (s).",
    "overshoot_ok_min_rob": "Minimum robustness of the overshoot clause over the samples.",
    "offset_ok_min_rob": "Minimum robustness of the offset clause over the samples.",
    "rising_ok_min_rob": "Minimum robustness of the rising clause over the samples.",
    "optimizer": "The falsifier's optimizer: cma or random.",
    "budget": "Candidate episodes of the search.",
    "search_seed": "Seed of the search.",
    "objective": "all, or the one clause minimised.",
    WORST_ROBUSTNESS: "The lowest clause margin found (rad/s); < 0 is a violation.",
    "worst_overshoot": "The overshoot clause's margin at that worst case (minimum over the axes).",
    "worst_offset": "The offset clause's margin there.",
    "worst_rising": "The rising clause's margin there.",
    "worst_axis": "The axis of the worst margin: p, q or r.",
    "worst_clause": "The clause of the worst margin.",
    "tried": "Candidates evaluated.",
    "violating": "Candidates with a negative objective.",
    "search_s": "Seconds the search took.",
    "worst_case_json": "The worst case, replayable with `sweep evaluate --query-file`.",
}
TABLE_DOCS = {
    "trials": "One row per trial (and per PID baseline): what it is and how it ran.",
    "hyperparams": "A trial's constructor arguments, given or sampled by a search, one row each.",
    "evaluations": "One row per checkpoint and test condition: the paper's columns and more.",
    "episodes": "One row per evaluation episode and axis: the observers' statistics.",
    "falsification": "One row per falsified checkpoint and test condition: the worst case found.",
}
