"""CrossQ, TQC and DroQ on the grid's ``algo`` axis (``quadsweep.pipeline.algorithms``):
their bad fields in one line, CrossQ's actor with its batch renorm folded in, the FLOP
count of an update against a hand count, and a real sweep of the three through
``sweep run``. What they share with the four (training, checkpoints, resume, evaluation,
the fast policies, schedules) is tested beside the four, in test_pipelines,
test_checkpoint, test_sbx_rollout and test_resume_identity."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import run_grid
from test_pipelines import TINY, tiny_spec

from quadsweep.errors import InputError
from quadsweep.pipeline.algorithms import ALGORITHMS, OFF_POLICY, TABLE
from quadsweep.pipeline.checkpoint import actor_of_model
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.train import make_env
from quadsweep.pipeline.update_flops import Shapes, products, update_flops
from quadsweep.sweep.grid import GridError, parse_grid

NEW = ("crossq", "tqc", "droq")
BASE = {"name": "g", "total_steps": 300, "checkpoints": 3, "backend": "sbx"}


def grid_of(algo: str, **extra) -> dict:
    return {**BASE, "axes": {"algo": [algo]}, **extra}


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        (
            {**grid_of("crossq"), "backend": "sb3"},
            "backend: 'sb3': crossq runs on sbx (expected backend: sbx)",
        ),
        (
            grid_of("crossq", action_noise={"crossq": {"kind": "normal", "sigma": 0.1}}),
            "action_noise.crossq: crossq explores by sampling its own policy",
        ),
        (
            grid_of("tqc", hyperparams={"tqc": {"critic_layers": [64, 0]}}),
            "hyperparams.tqc.critic_layers[1]: expected a positive width, got 0",
        ),
        (
            grid_of("droq", hyperparams={"droq": {"dropout_rate": 1.5}}),
            "hyperparams.droq.dropout_rate: expected a rate in [0, 1), got 1.5",
        ),
        (
            grid_of("crossq", hyperparams={"crossq": {"layer_norm": "yes"}}),
            "hyperparams.crossq.layer_norm: expected true or false, got 'yes'",
        ),
        (  # a DroQ regulariser on an algorithm without it
            grid_of("td3", hyperparams={"td3": {"dropout_rate": 0.01}}),
            "hyperparams.td3.dropout_rate: unknown or managed by quadsweep",
        ),
        (
            grid_of("crossq", hyperparams={"crossq": {"tau": 0.005}}),  # CrossQ has no target nets
            "hyperparams.crossq.tau: unknown or managed by quadsweep",
        ),
    ],
)
def test_a_field_that_does_not_apply_to_an_algorithm_is_one_line_naming_it(grid, message):
    with pytest.raises((GridError, InputError), match=re.escape(message)) as info:
        parse_grid(grid)
    assert "\n" not in str(info.value)


def test_the_table_is_the_axis():
    assert ALGORITHMS == ("sac", "td3", "ddpg", "ppo", "crossq", "tqc", "droq")
    assert set(NEW) <= set(OFF_POLICY) and "ppo" not in OFF_POLICY
    assert all(TABLE[a].backends == ("sbx",) for a in NEW)


def test_droq_is_sacs_dropout_configuration_and_the_grid_goes_over_it():
    spec = tiny_spec("droq", backend="sbx")
    model = build_model(spec, make_env(spec))
    assert (model.gradient_steps, model.policy_delay) == (2, 2)  # TINY's, over DroQ's 20 and 20
    assert (model.policy.dropout_rate, model.policy.layer_norm) == (0.01, True)
    plain = tiny_spec("droq", backend="sbx", hyperparams={"learning_starts": 50, "batch_size": 32})
    model = build_model(plain, make_env(plain))
    assert (model.gradient_steps, model.policy_delay) == (20, 20)


def test_crossq_keeps_sbxs_wide_critics_unless_the_grid_sets_them():
    spec = tiny_spec("crossq", backend="sbx", hyperparams={"learning_starts": 50, "batch_size": 32})
    policy = build_model(spec, make_env(spec)).policy
    assert (policy.net_arch_pi, policy.net_arch_qf) == ([8, 8], [1024, 1024])
    spec = tiny_spec("crossq", backend="sbx")  # TINY: critic_layers [16, 16]
    policy = build_model(spec, make_env(spec)).policy
    assert (policy.net_arch_pi, policy.net_arch_qf) == ([8, 8], [16, 16])


@pytest.mark.parametrize("batch_norm_actor", [True, False])
def test_crossqs_folded_actor_acts_as_its_policy_does(batch_norm_actor):
    """The batch renorm layers folded into the dense ones: the safe actor against SBX's own
    deterministic step, once training has moved the running statistics from their start
    (mean 0, var 1). Without them in the actor SBX keeps one unused layer, whose statistics
    move too: the chain is SAC's, and folding them in would be wrong."""
    hyper = {**TINY["crossq"], "batch_norm_actor": batch_norm_actor}
    spec = tiny_spec("crossq", backend="sbx", layers=(16, 8), hyperparams=hyper)
    model = build_model(spec, make_env(spec))
    model.learn(300)
    stats = model.policy.actor_state.batch_stats
    moved = float(np.abs(np.asarray(stats["BatchRenorm_0"]["mean"])).max())
    assert moved > 1e-3  # unused without batch_norm_actor, its layer still keeps statistics
    actor = actor_of_model(model, "crossq")
    assert actor.layers == (16, 8)
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32)
    theirs = np.asarray(model.policy._predict(obs, deterministic=True))
    np.testing.assert_allclose(actor(obs), theirs, rtol=1e-5, atol=2e-6)


def test_crossq_under_a_schedule_keeps_its_adam():
    """A schedule injects the learning rate into Adam (quadsweep.pipeline.schedules); CrossQ's
    Adam keeps the b1 of 0.5 that SBX gives it, constant or scheduled."""
    hyper = {**TINY["crossq"], "learning_rate": 1e-3}
    for schedule in ("constant", "linear"):
        spec = tiny_spec("crossq", backend="sbx", hyperparams=hyper, lr_schedule=schedule)
        policy = build_model(spec, make_env(spec)).policy
        assert policy.optimizer_kwargs == {"b1": 0.5}
    hyper = getattr(policy.qf_state.opt_state, "hyperparams", None)
    assert hyper is not None and float(hyper["b1"]) == 0.5


def test_the_flop_count_of_an_update_is_the_hand_count():
    """obs 3, action 3, actor [4], critic [5], batch 2, two critics; a dense layer n -> m on
    B rows: 2 B n m per product. TD3's actor 3-4-3, its critics 6-5-1:
    forward of the actor 2*2*(12+12) = 96, trained 2*2*(12*2 + 12*3) = 240;
    a critic's forward 2*2*(30+5) = 140, to its input 280, trained 2*2*(30*2 + 5*3) = 300."""
    s = Shapes(3, 3, (4,), (5,), batch=2, gaussian_actor=False)
    td3 = update_flops("td3", s)
    assert td3.critic == 96 + 2 * 140 + 2 * 300
    assert td3.actor == 240 + 2 * 280
    assert td3.per_gradient_step(2) == 976 + 400
    # CrossQ: a Gaussian actor 3-4-6 (mean and log-std), both critics trained on 2B rows,
    # no target networks: forward 2*2*(12+24) = 144, trained 2*2*(24+72) = 384; a critic on
    # 4 rows trained 2*4*(60+15) = 600.
    g = s._replace(gaussian_actor=True)
    crossq = update_flops("crossq", g)
    assert crossq == (144 + 2 * 600, 384 + 2 * 280)
    # TQC: 25 quantiles per critic: the last layer 5 -> 25
    tqc = update_flops("tqc", g._replace(critic_outputs=25))
    forward, trained, to_input = 2 * 2 * (30 + 125), 2 * 2 * (60 + 375), 2 * 2 * 2 * (30 + 125)
    assert tqc == (144 + 2 * forward + 2 * trained, 384 + 2 * to_input)
    assert all(p.rows > 0 and p.inner > 0 and p.cols > 0 for p in products("sac", g))
    with pytest.raises(ValueError, match="no FLOP model for 'ppo'"):
        update_flops("ppo", s)


@pytest.mark.slow
@pytest.mark.ray
def test_the_three_train_checkpoint_evaluate_and_report_through_sweep_run(tmp_path):
    grid = {
        "name": "modern",
        "axes": {"algo": list(NEW), "layers": [[8]], "seed": [0]},
        "total_steps": 200,
        "checkpoints": 2,
        "backend": "sbx",
        "hyperparams": {a: TINY[a] for a in NEW},
        "eval": {"queries": 3, "horizon_s": 2.0},
        "resources": {"workers": 2},
    }
    _, out, command = run_grid(grid, tmp_path)
    import duckdb

    con = duckdb.connect(str(out / "sweep.duckdb"), read_only=True)
    rows = con.execute(
        "SELECT t.algo, t.status, count(DISTINCT e.checkpoint_step) FROM trials t "
        "JOIN evaluations e USING (trial_id) GROUP BY 1, 2 ORDER BY 1"
    ).fetchall()
    con.close()
    assert rows == [("crossq", "completed", 2), ("droq", "completed", 2), ("tqc", "completed", 2)]
    report = subprocess.run(
        [sys.executable, "-m", "quadsweep", "report", str(out), "--format", "md"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert report.returncode == 0, report.stderr
    assert all(a in report.stdout for a in NEW)
    before = sorted(p.name for p in out.rglob("step_*.zip"))
    assert len(before) == 6
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "(3 already completed)" in again.stdout
    assert sorted(p.name for p in out.rglob("step_*.zip")) == before
