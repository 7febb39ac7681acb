"""One trial end to end with real Stable-Baselines3 training on tiny budgets: checkpoints,
resume, evaluation rows, Parquet, DuckDB ingestion, failures and bad input."""

from __future__ import annotations

import json
import os
from pathlib import Path

import duckdb
import numpy as np
import pytest

from quadsweep.pipeline.classes import ALGO_CLASSES
from quadsweep.pipeline.evaluate import evaluate_controller, load_policy
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.pipeline.trial import run_trial
from quadsweep.pipeline.trial_state import previous_train_time, trial_paths
from quadsweep.store import schema as S
from quadsweep.store.database import ingest, open_readonly
from quadsweep.store.outdir import checkpoints_in

EVAL = EvalSpec(queries=4, test_conditions=("nominal", "motor_failure"), horizon_s=2.0)
TINY = {
    "sac": {"learning_starts": 50, "batch_size": 32},
    "td3": {"learning_starts": 50, "batch_size": 32},
    "ddpg": {"learning_starts": 50, "batch_size": 32},
    "ppo": {"n_steps": 50, "batch_size": 25, "n_epochs": 2},
    # SBX only; small critics (CrossQ's default is 1024x1024), DroQ's 20 updates cut to 2
    "crossq": {"learning_starts": 50, "batch_size": 32, "critic_layers": [16, 16]},
    "tqc": {"learning_starts": 50, "batch_size": 32},
    "droq": {"learning_starts": 50, "batch_size": 32, "gradient_steps": 2, "policy_delay": 2},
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
    # the checkpoint's actor, read back without unpickling, evaluates to the same figures to the bit
    policy = load_policy(ckpt / "step_200.zip", "err3")
    again = evaluate_controller(policy, EVAL, "nominal", "paper").metrics
    con = duckdb.connect(str(tmp_path / "sweep.duckdb"), read_only=True)
    stored = con.execute(
        "SELECT ok_rise, ok_offset, ok_overshoot, chatter, mean_reward FROM evaluations "
        "WHERE checkpoint_step = 200 AND test_condition = 'nominal'"
    ).fetchall()[0]
    con.close()
    names = ("ok_rise", "ok_offset", "ok_overshoot", "chatter", "mean_reward")
    np.testing.assert_array_equal([again[k] for k in names], stored)


def killed_after_checkpoint(monkeypatch, at: int):
    """Make a trial stop as a kill would, right after checkpoint ``at`` is saved; returns the
    function that undoes it."""
    import quadsweep.pipeline.trial as trial_module

    real = trial_module.evaluate_checkpoint

    def crash(spec_, out_, step, *args, **kwargs):
        if step == at:
            raise KeyboardInterrupt(f"killed after the checkpoint at {at} was saved")
        return real(spec_, out_, step, *args, **kwargs)

    monkeypatch.setattr(trial_module, "evaluate_checkpoint", crash)
    return lambda: monkeypatch.setattr(trial_module, "evaluate_checkpoint", real)


def test_resume_continues_from_the_last_checkpoint(tmp_path, monkeypatch):
    spec = tiny_spec("td3", total_steps=300, checkpoints=3)
    undo = killed_after_checkpoint(monkeypatch, 200)
    with pytest.raises(KeyboardInterrupt):
        run_trial(spec, tmp_path)
    _, ckpt = trial_paths(tmp_path, spec)
    assert sorted(checkpoints_in(ckpt)) == [100, 200]
    first = (ckpt / "step_100.zip").stat().st_mtime_ns
    # The killed run recorded its training time up to the checkpoint it was killed at...
    killed = previous_train_time(tmp_path, spec.trial_id)
    assert killed.wall_s > 0 and killed.cpu_s > 0
    # Killed before the update that follows checkpoint 200: the resume state is checkpoint 100's
    assert sorted(p.name for p in ckpt.glob("*.pkl")) == ["replay_buffer_100.pkl", "resume_100.pkl"]
    undo()
    result = run_trial(spec, tmp_path, raise_errors=True)
    assert result.status == "completed" and result.trained_steps == 200  # 100 -> 300
    # ...and the resumed one adds its own to it: what the stored checkpoints cost.
    assert result.train_wall_s > killed.wall_s and result.train_cpu_s > killed.cpu_s
    stored = previous_train_time(tmp_path, spec.trial_id)
    assert stored == pytest.approx((result.train_wall_s, result.train_cpu_s))
    assert sorted(checkpoints_in(ckpt)) == [100, 200, 300]
    assert (ckpt / "step_100.zip").stat().st_mtime_ns == first
    assert ingest(tmp_path).evaluations == 3 * 2  # the 200 checkpoint was evaluated on resume
    assert not list(ckpt.glob("*.pkl")) and not list(ckpt.glob("resume_*"))  # an ended trial keeps none


def interrupted_then_resumed(out, monkeypatch, spec):
    undo = killed_after_checkpoint(monkeypatch, 200)
    with pytest.raises(KeyboardInterrupt):
        run_trial(spec, out)
    _, ckpt = trial_paths(out, spec)
    assert sorted(p.name for p in ckpt.glob("*.pkl")) == ["replay_buffer_100.pkl", "resume_100.pkl"]
    undo()
    assert run_trial(spec, out, raise_errors=True).status == "completed"
    from stable_baselines3 import TD3

    return TD3.load(ckpt / "step_300.zip", device="cpu").policy.state_dict()


def test_resume_is_deterministic_given_where_it_was_killed(tmp_path, monkeypatch):
    spec = tiny_spec("td3", total_steps=300, checkpoints=3)
    a = interrupted_then_resumed(tmp_path / "a", monkeypatch, spec)
    b = interrupted_then_resumed(tmp_path / "b", monkeypatch, spec)
    assert a.keys() == b.keys() and all(np.array_equal(a[k].numpy(), b[k].numpy()) for k in a)


def test_a_crash_between_the_resume_states_renames_resumes_from_the_previous_state(tmp_path, monkeypatch):
    import quadsweep.pipeline.resume as resume_module

    spec = tiny_spec("sac", total_steps=300, checkpoints=3)
    _, ckpt = trial_paths(tmp_path, spec)
    real_replace = os.replace

    def crash_before_zip_200(src, dst):
        if Path(dst).name == "resume_200.zip":
            raise KeyboardInterrupt("killed after the buffer's and the rest's renames, before the zip's")
        real_replace(src, dst)

    monkeypatch.setattr(resume_module.os, "replace", crash_before_zip_200)
    with pytest.raises(KeyboardInterrupt):
        run_trial(spec, tmp_path)
    assert sorted(checkpoints_in(ckpt)) == [100, 200]
    assert resume_module.latest_state(ckpt) == 100  # the zip is the commit: 200's is not there
    monkeypatch.setattr(resume_module.os, "replace", real_replace)
    result = run_trial(spec, tmp_path, raise_errors=True)
    assert result.status == "completed" and result.trained_steps == 200  # from 100's state
    assert not list(ckpt.glob("*.pkl"))


# TD3, SAC and PPO in `make test`; the others, whose classes share their code paths, in
# `make test-all` and CI.
@pytest.mark.parametrize(
    "algo",
    [
        "td3",
        "sac",
        "ppo",
        *(pytest.param(a, marks=pytest.mark.slow) for a in ["ddpg", "crossq", "tqc", "droq"]),
    ],
)
def test_an_sbx_trial_trains_checkpoints_resumes_and_evaluates(tmp_path, monkeypatch, algo):
    from typer.testing import CliRunner

    from quadsweep.cli.app import app

    spec = tiny_spec(algo, total_steps=300, checkpoints=3, backend="sbx")
    if algo in ALGO_CLASSES:  # an algorithm on both backends: two trials
        assert spec.trial_id != tiny_spec(algo, total_steps=300, checkpoints=3).trial_id
    undo = killed_after_checkpoint(monkeypatch, 200)
    with pytest.raises(KeyboardInterrupt):
        run_trial(spec, tmp_path)
    undo()
    result = run_trial(spec, tmp_path, raise_errors=True)
    assert result.status == "completed" and result.trained_steps == 200  # from checkpoint 100's state
    assert ingest(tmp_path).evaluations == 3 * 2
    _, ckpt = trial_paths(tmp_path, spec)
    out = CliRunner().invoke(
        app, ["evaluate", "--controller", str(ckpt / "step_300.zip"), "--queries", "3", "--json"]
    )
    assert out.exit_code == 0, out.output
    assert 0.0 <= json.loads(out.output)["metrics"]["ok_overshoot"] <= 100.0


@pytest.mark.parametrize("algo", ["td3", "sac", "ddpg", "ppo"])
def test_sbx_trains_with_sb3s_defaults_and_the_grids_values_over_them(algo):
    from quadsweep.pipeline.model import build_model
    from quadsweep.pipeline.train import make_env

    def hyperparameters(**kw):
        spec = tiny_spec(algo, **kw)
        model = build_model(spec, make_env(spec))
        return model.learning_rate, model.gamma, model.batch_size

    # SBX's TD3 and DDPG default to 3e-4, SB3's to 1e-3: the backend must not change the recipe
    assert hyperparameters(backend="sbx") == hyperparameters(backend="sb3")
    chosen = {**TINY.get(algo, {}), "learning_rate": 5e-4}
    assert hyperparameters(backend="sbx", hyperparams=chosen)[0] == 5e-4
    assert hyperparameters(backend="sbx", hyperparams=chosen) == hyperparameters(hyperparams=chosen)


def learning_rates(model) -> tuple[float, float]:
    """The actor's and the critic's learning rate a model trains with now (either backend)."""
    policy = model.policy
    if hasattr(policy, "actor_state"):  # SBX: the rate injected into each optimizer's state
        critic = getattr(policy, "qf_state", None) or policy.qf1_state  # TQC: two critic states
        return tuple(float(s.opt_state.hyperparams["learning_rate"]) for s in (policy.actor_state, critic))
    return model.actor.optimizer.param_groups[0]["lr"], model.critic.optimizer.param_groups[0]["lr"]


@pytest.mark.parametrize(
    ("backend", "algo"),
    [("sb3", "td3"), ("sbx", "td3"), ("sbx", "ddpg"), ("sbx", "sac"), ("sbx", "crossq"), ("sbx", "tqc")],
)
def test_a_linear_learning_rate_falls_to_zero_through_a_resume(tmp_path, backend, algo):
    from quadsweep.pipeline.train import train

    hyper = {**TINY[algo], "learning_rate": 1e-3}
    spec = tiny_spec(
        algo, total_steps=300, checkpoints=3, backend=backend, hyperparams=hyper, lr_schedule="linear"
    )
    assert (
        spec.trial_id
        != tiny_spec(algo, total_steps=300, checkpoints=3, backend=backend, hyperparams=hyper).trial_id
    )
    seen, killed = {}, []

    def killed_at_200(step, model, trained):
        assert seen.setdefault(step, learning_rates(model)) == learning_rates(model)
        if step == 200 and not killed:
            killed.append(step)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(spec, tmp_path, killed_at_200)
    # resumes from checkpoint 100's state: through 200 again (at the same rate) to 300
    train(spec, tmp_path, killed_at_200)
    # The last update before checkpoint s ran at step s - 1 (SB3 trains after each step): on
    # one line from 1e-3 to 0 at step 300, the resumed run continuing it, not restarting it.
    expected = {s: 1e-3 * (1 - (s - 1) / 300) for s in (100, 200, 300)}
    assert seen.keys() == expected.keys()
    for s, rate in expected.items():
        assert seen[s] == pytest.approx((rate, rate), rel=1e-5)


@pytest.mark.parametrize("backend", ["sb3", "sbx"])
def test_a_constant_learning_rate_trains_as_before_and_keeps_its_trial_id(tmp_path, backend):
    from quadsweep.pipeline.train import train

    spec = tiny_spec("td3", total_steps=200, checkpoints=2, backend=backend)
    assert "lr_schedule" not in spec.canonical()  # the ids every trial had before the field
    same = tiny_spec("td3", total_steps=200, checkpoints=2, backend=backend, lr_schedule="constant")
    assert spec.trial_id == same.trial_id
    seen = {}

    def rates(step, model, trained):
        if backend == "sbx":  # SBX's own plain Adam, its rate fixed inside: nothing injected
            seen[step] = model.learning_rate, hasattr(model.policy.actor_state.opt_state, "hyperparams")
        else:
            seen[step] = learning_rates(model)

    train(spec, tmp_path, rates)
    expected = (1e-3, False) if backend == "sbx" else (1e-3, 1e-3)
    assert seen == {100: expected, 200: expected}


def test_the_sbx_backend_without_its_extra_is_one_clear_error(monkeypatch):
    import sys

    from quadsweep.sweep.grid import GridError, parse_grid

    monkeypatch.setitem(sys.modules, "sbx", None)  # as if the extra were not installed
    grid = {"name": "g", "axes": {"algo": ["td3"]}, "total_steps": 300, "checkpoints": 3, "backend": "sbx"}
    with pytest.raises(
        GridError, match=r"backend: 'sbx' needs the optional sbx extra .*pip install -e '\.\[sbx\]'"
    ):
        parse_grid(grid)
    with pytest.raises(ValueError, match="backend: unknown value 'jax'; expected one of sb3, sbx"):
        TrialSpec(algo="td3", backend="jax")


def test_a_failed_trials_error_is_its_exceptions_text_without_a_librarys_notes(tmp_path, monkeypatch):
    import quadsweep.pipeline.trial as trial_module

    def broken(*args, **kwargs):
        exc = TypeError("a jitted function got a torch.Tensor")
        exc.add_note("For simplicity, JAX has removed its internal frames from the traceback.")
        raise exc

    monkeypatch.setattr(trial_module, "evaluate_checkpoint", broken)
    result = run_trial(tiny_spec("td3"), tmp_path)
    assert result.status == "failed"
    assert result.error == "TypeError: a jitted function got a torch.Tensor"  # what `sweep status` shows
    root, _ = trial_paths(tmp_path, tiny_spec("td3"))
    assert "JAX has removed" in (root / "error.log").read_text()  # the note, with the traceback
