"""One trial end to end with real Stable-Baselines3 training on tiny budgets: checkpoints,
resume, evaluation rows, Parquet, DuckDB ingestion, failures and bad input."""

from __future__ import annotations

import duckdb
import numpy as np
import pyarrow.parquet as pq
import pytest

from pipelines import schema as S
from pipelines.database import ingest, open_readonly
from pipelines.evaluate import controller_for, evaluate_controller, load_policy, regenerate_trace
from pipelines.results import trace_path
from pipelines.spec import EvalSpec, TrialSpec
from pipelines.train import checkpoints_in
from pipelines.trial import run_trial, trial_paths

EVAL = EvalSpec(queries=4, test_conditions=("nominal", "motor_failure"), horizon_s=2.0)
TINY = {
    "sac": {"learning_starts": 50, "batch_size": 32},
    "td3": {"learning_starts": 50, "batch_size": 32},
    "ddpg": {"learning_starts": 50, "batch_size": 32},
    "ppo": {"n_steps": 50, "batch_size": 25, "n_epochs": 2},
}


def tiny_spec(algo: str, **kw) -> TrialSpec:
    base = dict(
        algo=algo,
        layers=(8, 8),
        total_steps=200,
        checkpoints=2,
        seed=1,
        hyperparams=TINY.get(algo, {}),
        eval=EVAL,
    )
    return TrialSpec(**{**base, **kw})


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg", "ppo"])
def test_trial_trains_checkpoints_evaluates_and_writes_rows(tmp_path, algo):
    spec = tiny_spec(algo)
    seen = []
    result = run_trial(
        spec, tmp_path, report=lambda step, m: seen.append((step, sorted(m))), raise_errors=True
    )
    assert result.status == "completed" and result.checkpoints == 2 and result.trained_steps == 200
    assert result.steps_per_s > 0
    _, ckpt = trial_paths(tmp_path, spec)
    assert sorted(checkpoints_in(ckpt)) == [100, 200]
    assert seen == [(100, ["motor_failure", "nominal"]), (200, ["motor_failure", "nominal"])]
    summary = ingest(tmp_path)
    assert (summary.trials, summary.evaluations, summary.episodes) == (1, 4, 2 * 2 * 4 * 3)
    con = open_readonly(tmp_path)
    cols = [r[0] for r in con.execute("DESCRIBE evaluations").fetchall()]
    assert cols == list(S.EVALUATIONS)
    assert [r[0] for r in con.execute("DESCRIBE episodes").fetchall()] == list(S.EPISODES)
    row = con.execute("SELECT algo, layers, n_layers, width, status FROM trials").fetchall()[0]
    assert row == (algo, "8x8", 2, 8, "completed")
    scores = con.execute(
        "SELECT stl_score, (ok_rise + ok_offset + ok_overshoot) / 3 FROM evaluations "
        "WHERE ok_rise IS NOT NULL AND NOT isnan(ok_rise)"
    ).fetchall()
    for score, mean in scores:
        assert score == pytest.approx(mean)
    con.close()
    # the checkpoint is a real SB3 model: it reloads and evaluates to the same numbers
    policy = load_policy(ckpt / "step_200.zip", "err3")
    again = evaluate_controller(policy, EVAL, "nominal", "paper").metrics
    con = duckdb.connect(str(tmp_path / "sweep.duckdb"), read_only=True)
    stored = con.execute(
        "SELECT ok_overshoot, chatter FROM evaluations WHERE checkpoint_step = 200 "
        "AND test_condition = 'nominal'"
    ).fetchall()[0]
    con.close()
    np.testing.assert_allclose([again["ok_overshoot"], again["chatter"]], stored, equal_nan=True)


def test_resume_continues_from_the_last_checkpoint(tmp_path, monkeypatch):
    spec = tiny_spec("td3", total_steps=300, checkpoints=3)
    import pipelines.trial as trial_module

    real = trial_module.evaluate_checkpoint

    def crash_at_200(spec_, out, step, *args, **kwargs):
        if step == 200:
            raise KeyboardInterrupt("simulated kill after the checkpoint at 200 was saved")
        return real(spec_, out, step, *args, **kwargs)

    monkeypatch.setattr(trial_module, "evaluate_checkpoint", crash_at_200)
    with pytest.raises(KeyboardInterrupt):
        run_trial(spec, tmp_path)
    _, ckpt = trial_paths(tmp_path, spec)
    assert sorted(checkpoints_in(ckpt)) == [100, 200]
    first = (ckpt / "step_100.zip").stat().st_mtime_ns
    monkeypatch.setattr(trial_module, "evaluate_checkpoint", real)
    result = run_trial(spec, tmp_path, raise_errors=True)
    assert result.status == "completed" and result.trained_steps == 100  # only 200 -> 300
    assert sorted(checkpoints_in(ckpt)) == [100, 200, 300]
    assert (ckpt / "step_100.zip").stat().st_mtime_ns == first
    assert ingest(tmp_path).evaluations == 3 * 2  # the 200 checkpoint was evaluated on resume


def test_failed_trial_leaves_an_error_row_and_no_metrics(tmp_path, monkeypatch):
    import pipelines.trial as trial_module

    real = trial_module.evaluate_controller
    calls = []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) > 2:  # the first checkpoint's two conditions succeed, then it breaks
            raise RuntimeError("simulator exploded")
        return real(*args, **kwargs)

    monkeypatch.setattr(trial_module, "evaluate_controller", flaky)
    spec = tiny_spec("sac")
    result = run_trial(spec, tmp_path)
    assert result.status == "failed" and "RuntimeError: simulator exploded" in result.error
    assert not list((tmp_path / "results" / spec.trial_id).glob("evaluations_*"))
    summary = ingest(tmp_path)
    assert (summary.trials, summary.evaluations, summary.episodes) == (1, 0, 0)
    con = open_readonly(tmp_path)
    assert con.execute("SELECT status, error FROM trials").fetchall() == [
        ("failed", "RuntimeError: simulator exploded")
    ]
    con.close()


def test_ingest_is_idempotent_and_incremental(tmp_path):
    run_trial(TrialSpec(algo="pid2", eval=EVAL), tmp_path, raise_errors=True)
    first = ingest(tmp_path)
    second = ingest(tmp_path)
    assert first.changed == 1 and second.changed == 0
    assert first[:1] + first[2:] == second[:1] + second[2:] == (1, 2, 2 * 4 * 3)
    run_trial(TrialSpec(algo="pid1", eval=EVAL), tmp_path, raise_errors=True)
    run_trial(TrialSpec(algo="pid1", eval=EVAL), tmp_path, raise_errors=True)  # re-run: same id
    third = ingest(tmp_path)
    assert (third.trials, third.changed, third.evaluations) == (2, 1, 4)
    con = open_readonly(tmp_path)
    dupes = con.execute(
        "SELECT count(*) FROM (SELECT trial_id, checkpoint_step, test_condition, "
        "count(*) c FROM evaluations GROUP BY ALL HAVING c > 1)"
    ).fetchall()
    assert dupes == [(0,)]
    con.close()


def test_trial_id_is_a_content_hash():
    a = TrialSpec(algo="sac", layers=(32, 32), seed=3)
    assert a.trial_id == TrialSpec(algo="sac", layers=[32, 32], seed=3).trial_id
    assert len(a.trial_id) == 12
    assert a.trial_id != TrialSpec(algo="sac", layers=(32, 32), seed=4).trial_id
    assert a.trial_id != TrialSpec(algo="sac", layers=(32, 16), seed=3).trial_id
    # a PID has no training: training fields do not make it another trial
    assert TrialSpec(algo="pid2", seed=1).trial_id == TrialSpec(algo="pid2", seed=9).trial_id
    assert TrialSpec(algo="pid2").trial_id != TrialSpec(algo="pid2", model="original").trial_id


def test_pid_evaluation_is_deterministic_per_seed():
    spec = EvalSpec(queries=6, horizon_s=5.0, test_conditions=("wind",))
    a = evaluate_controller(controller_for("pid2"), spec, "wind", "paper").metrics
    b = evaluate_controller(controller_for("pid2"), spec, "wind", "paper").metrics
    c = evaluate_controller(
        controller_for("pid2"), EvalSpec(queries=6, horizon_s=5.0, eval_seed=1), "wind", "paper"
    ).metrics
    keys = [*S.METRICS, S.MEAN_REWARD, S.CHATTER]
    assert [a[k] for k in keys] == [b[k] for k in keys]
    assert [a[k] for k in keys] != [c[k] for k in keys]


def test_saved_traces_are_regenerated_exactly(tmp_path):
    spec = TrialSpec(algo="pid2", eval=EVAL)
    run_trial(spec, tmp_path, save_traces="all", raise_errors=True)
    table = pq.read_table(trace_path(tmp_path, spec.trial_id, 0, "motor_failure"))
    trace = regenerate_trace(controller_for("pid2"), EVAL, "motor_failure", "paper")
    assert table.num_rows == 4 * 200
    np.testing.assert_array_equal(table.column("p").to_numpy(), trace.p.ravel())
    np.testing.assert_array_equal(table.column("failure_factor").to_numpy()[::200], trace.failure_factor)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"algo": "sax"}, "algo: unknown value 'sax'; expected one of sac, td3, ddpg, ppo"),
        ({"algo": "sac", "layers": ()}, "layers: expected a non-empty list"),
        ({"algo": "sac", "layers": (32, 0)}, "layers: expected a non-empty list of positive widths"),
        ({"algo": "sac", "total_steps": 1000, "checkpoints": 3}, "not divisible into 3 checkpoints"),
        ({"algo": "sac", "obs": "err4"}, "obs: unknown value 'err4'"),
        ({"algo": "sac", "eval": {"queries": 0}}, "eval.queries: expected a positive integer"),
        ({"algo": "sac", "eval": {"test_conditions": ["rain"]}}, "eval.test_conditions[0]: unknown"),
        ({"algo": "sac", "action_noise": {"kind": "pink"}}, "action_noise.kind: unknown value 'pink'"),
    ],
)
def test_bad_specs_are_rejected_with_the_field(kwargs, message):
    with pytest.raises(ValueError) as info:
        TrialSpec(**kwargs)
    assert message in str(info.value)


def test_bad_hyperparams_and_controllers_fail_before_training(tmp_path):
    with pytest.raises(ValueError, match=r"hyperparams.sac.learning_rat: unknown"):
        run_trial(TrialSpec(algo="sac", hyperparams={"learning_rat": 1e-3}), tmp_path)
    assert not (tmp_path / "results").exists()
    not_zip = tmp_path / "x.zip"
    not_zip.write_text("hello")
    with pytest.raises(ValueError, match="not a Stable-Baselines3 zip"):
        controller_for(str(not_zip))
    with pytest.raises(ValueError, match="no such file"):
        controller_for(str(tmp_path / "missing.zip"))


def test_reader_refuses_a_missing_or_foreign_database(tmp_path):
    with pytest.raises(ValueError, match="no experiment database"):
        open_readonly(tmp_path)
    con = duckdb.connect(str(tmp_path / "sweep.duckdb"))
    con.execute("CREATE TABLE meta (key VARCHAR, value VARCHAR)")
    con.execute("INSERT INTO meta VALUES ('schema_version', '0')")
    con.close()
    with pytest.raises(ValueError, match=f"schema version 0, expected {S.SCHEMA_VERSION}"):
        open_readonly(tmp_path)
    with pytest.raises(ValueError, match="schema version 0"):
        ingest(tmp_path)


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg", "ppo"])
def test_fast_batched_policy_equals_sb3_predict(algo):
    from pipelines.evaluate import policy_of
    from pipelines.train import build_model, make_env

    spec = tiny_spec(algo)
    model = build_model(spec, make_env(spec))
    obs = np.random.default_rng(0).normal(scale=2.0, size=(100, 3)).astype(np.float32)
    fast = np.clip(policy_of(model)(obs), -1, 1)
    plain = model.predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(fast, plain, rtol=1e-6, atol=1e-7)


def test_training_curves_hold_the_reward_losses_and_the_evaluations(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    spec = tiny_spec("td3", total_steps=300, checkpoints=2)
    assert run_trial(spec, tmp_path).status == "completed"
    root, _ = trial_paths(tmp_path, spec)
    acc = EventAccumulator(str(root / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"rollout/ep_rew_mean", "train/critic_loss", "eval/stl_score/nominal"} <= tags
    rewards = [e.value for e in acc.Scalars("rollout/ep_rew_mean")]
    assert rewards and all(-34.0 <= r <= 0.0 for r in rewards)  # 34 steps of reward in [-1, 0]
    curve = {e.step: e.value for e in acc.Scalars("eval/stl_score/nominal")}
    stored = {}
    for step in (150, 300):
        rows = pq.read_table(tmp_path / "results" / spec.trial_id / f"evaluations_{step}.parquet").to_pylist()
        stored[step] = next(r["stl_score"] for r in rows if r["test_condition"] == "nominal")
    assert curve == pytest.approx(stored, abs=1e-4)  # the report's numbers, float32 in the event file


def test_no_training_litter_in_the_system_temp_dir(tmp_path, monkeypatch):
    temp = tmp_path / "systemp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    for curves in (True, False):
        out = tmp_path / f"out{curves}"
        assert (
            run_trial(tiny_spec("sac", total_steps=100, checkpoints=1), out, curves=curves).status
            == "completed"
        )
    assert list(temp.iterdir()) == []
