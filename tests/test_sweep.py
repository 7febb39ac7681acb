"""The sweep on a real Ray runtime: grid validation and expansion, resume after kill -9,
one owner per out dir, `sweep status`, retries of a failing trial, and a sweep on an
existing cluster (`--address`)."""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import duckdb
import pytest
import yaml
from conftest import SHIPPED_GRIDS
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.sweep.cpus import CAN_BIND, LOCK_DIR_VARIABLE
from quadsweep.sweep.grid import GridError, load_grid, parse_grid
from quadsweep.sweep.ownership import live_owner

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def test_grid_expansion_counts_and_stable_ids():
    paper = load_grid(ROOT / "grids" / "paper.yaml")
    assert len(paper.trials) == 4 * 20 * 3 + 2 * 20 * 2 and len(paper.baselines) == 2
    again = load_grid(ROOT / "grids" / "paper.yaml")
    assert [t.trial_id for t in paper.all_trials] == [t.trial_id for t in again.all_trials]
    assert len({t.trial_id for t in paper.all_trials}) == 322
    assert {t.layers for t in paper.trials} == {(w,) * d for d in (1, 2, 3, 4) for w in (4, 8, 16, 32, 64)}
    smoke = load_grid(ROOT / "grids" / "smoke.yaml")
    assert [t.algo for t in smoke.all_trials] == ["pid1", "pid2", "sac", "td3", "ddpg", "ppo"]
    assert smoke.resources.workers == 2
    # the same point in another grid is the same trial
    one = parse_grid(
        {
            "name": "one",
            "axes": {"algo": ["sac"], "layers": [[16, 16]]},
            "total_steps": 2000,
            "checkpoints": 2,
            "hyperparams": {"sac": {"learning_starts": 200}},
            "eval": {"queries": 100},
        }
    )
    assert one.trials[0].trial_id == smoke.trials[0].trial_id
    # steps by algorithm: one wall budget for algorithms of different speeds
    both = parse_grid(
        {**{"name": "b", "axes": {"algo": ["sac", "td3"]}}, "total_steps": {"sac": 1000, "td3": 3000}}
    )
    assert [(t.algo, t.total_steps) for t in both.trials] == [("sac", 1000), ("td3", 3000)]


def test_a_block_of_its_own_budget_trains_it_and_the_others_train_the_top_levels():
    grid = {
        "name": "budgets",
        "axes": [{"algo": ["td3"]}, {"algo": ["td3"], "seed": [1], "total_steps": [2000, 4000]}],
        "total_steps": {"td3": 3000},
        "checkpoints": 2,
    }
    top, short, longer = parse_grid(grid).trials
    assert (top.total_steps, short.total_steps, longer.total_steps) == (3000, 2000, 4000)
    # a budget spelled as an axis is the top level's trial: only its value is in the id
    axis = parse_grid({**grid, "axes": [{"algo": ["td3"], "total_steps": [3000]}]}).trials[0]
    assert axis.trial_id == top.trial_id
    # a block of its own budget needs no top-level entry for its algorithm
    own = {"name": "own", "axes": [{"algo": ["sac"], "total_steps": [2000]}], "total_steps": {"td3": 10}}
    assert [t.total_steps for t in parse_grid(own).trials] == [2000]
    with pytest.raises(GridError, match=r"^axes\[1\]\.total_steps\[1\]: 3001 is not divisible into 2"):
        parse_grid({**grid, "axes": [{"algo": ["td3"]}, {"algo": ["td3"], "total_steps": [2000, 3001]}]})


@pytest.mark.parametrize("name", sorted(SHIPPED_GRIDS))
def test_every_shipped_grid_parses_and_has_trials(name):
    assert load_grid(SHIPPED_GRIDS[name]).trials


def test_quality_grids_parse_and_expand():
    level = load_grid(ROOT / "grids" / "paper-level.yaml")
    nominal = [t for t in level.trials if t.train_condition == "nominal"]
    assert sorted({t.algo for t in nominal}) == ["ddpg", "ppo", "sac", "td3"]
    assert {t.seed for t in nominal} == set(range(5)) and len(nominal) == 20
    assert {t.train_condition for t in level.trials} == {"nominal", "motor_failure", "wind"}
    assert all(t.backend == "sbx" and t.overshoot_penalty == 2.0 for t in level.trials)
    assert all(t.query_mode == "multi_axis" for t in level.trials)
    # the robustness block keeps the paper's layouts (and the ids of its failure trials)
    assert {t.obs for t in level.trials} == {"err3", "err3+paper"}
    protocol = load_grid(ROOT / "grids" / "paper-protocol.yaml")
    assert len(protocol.trials) == 4 * 3 * 5
    assert {t.obs for t in protocol.trials} == {"err3", "rates_err6", "rates_err_thrust7"}
    assert all(t.backend == "sb3" and not t.hyperparams and t.query_mode is None for t in protocol.trials)
    assert all(not t.overshoot_penalty for t in protocol.trials)
    # the same seeds, so that the two can be set side by side
    assert {t.seed for t in protocol.trials} == {t.seed for t in nominal}
    point = load_grid(SHIPPED_GRIDS["pruning-best-point"])
    assert [(t.algo, t.layers, t.obs, t.seed) for t in point.trials] == [
        ("td3", (16, 16), "err3", s) for s in range(4)
    ]
    assert all(t.backend == "sb3" and (t.total_steps, t.checkpoints) == (45_000, 9) for t in point.trials)


def test_quickstart_grid_parses_and_expands_to_the_recipe():
    quick = load_grid(ROOT / "grids" / "quickstart.yaml")
    measured = load_grid(SHIPPED_GRIDS["td3-minute-batch128"]).trials[0]  # docs/recipes.md measures it
    assert [t.seed for t in quick.trials] == [0, 1] and [b.algo for b in quick.baselines] == ["pid1", "pid2"]
    same = ("backend", "query_mode", "overshoot_penalty", "lr_schedule", "total_steps", "layers", "obs")
    for t in quick.trials:  # that recipe, on two seeds with the quickstart's checkpoints
        assert [getattr(t, f) for f in same] == [getattr(measured, f) for f in same]
        assert (t.hyperparams, t.action_noise) == (measured.hyperparams, measured.action_noise)
    conditions = {c.name for c in quick.trials[0].eval.test_conditions}
    assert "nominal" in conditions and conditions - {"nominal"}  # the robustness table has a row
    assert quick.resources.workers == 2


def test_lr_schedule_is_a_top_level_field_or_an_axis_of_a_block():
    top = parse_grid({"name": "g", "axes": {"algo": ["td3", "sac"]}, "lr_schedule": "linear"})
    assert [t.lr_schedule for t in top.trials] == ["linear", "linear"]
    blocks = parse_grid(
        {"name": "g", "axes": [{"algo": ["td3"], "lr_schedule": ["constant", "linear"]}, {"algo": ["sac"]}]}
    )
    assert [(t.algo, t.lr_schedule) for t in blocks.trials] == [
        ("td3", "constant"),
        ("td3", "linear"),
        ("sac", "constant"),
    ]
    assert len({t.trial_id for t in blocks.trials}) == 3


@pytest.mark.parametrize(
    "grid, message",
    [
        (
            {"name": "g", "axes": {"algo": ["sac", "td3", "sax"]}},
            "axes.algo[2]: unknown algorithm 'sax'; expected one of sac, td3, ddpg, ppo, crossq, tqc, droq",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"], "layers": [[16, -1]]}},
            "axes.layers[0][1]: expected a positive",
        ),
        ({"name": "g", "axes": {"algo": ["sac"], "depths": [1]}}, "axes: depths and widths go together"),
        (
            {"name": "g", "axes": {"algo": ["sac"], "obs": ["err3", "err9"]}},
            "axes.obs[1]: unknown observation set 'err9'",
        ),
        (
            {"name": "g", "axes": [{"algo": ["sac"]}, {"algo": ["td3"], "colour": [1]}]},
            "axes[1].colour: unknown axis",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "total_steps": 1000, "checkpoints": 3},
            "total_steps: 1000 is not divisible into 3 checkpoints",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "eval": {"test_conditions": ["rain"]}},
            "eval.test_conditions[0]: unknown condition 'rain'",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "hyperparams": {"sac": {"lr": 1}}},
            "hyperparams.sac.lr: unknown",
        ),
        ({"name": "g", "axes": {"algo": ["sac"]}, "baselines": ["pid7"]}, "baselines[0]: unknown baseline"),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "resources": {"workers": 0}},
            "resources.workers: expected a positive integer",
        ),
        ({"axes": {"algo": ["sac"]}}, "name: expected a non-empty name"),
        ({"name": "g", "axes": {"algo": ["sac"]}, "speed": 3}, "speed: unknown key"),
        (
            {"name": "g", "axes": {"algo": ["sac", "td3"]}, "total_steps": {"sac": 1000}},
            "total_steps.td3: missing; the axes train td3",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "total_steps": {"sac": 1000, "sax": 10}},
            "total_steps.sax: unknown algorithm",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "overshoot_penalty": -1},
            "overshoot_penalty: expected a weight >= 0, got -1",
        ),
        (
            {"name": "g", "axes": {"algo": ["sac"]}, "lr_schedule": "cosine"},
            "lr_schedule: unknown value 'cosine'; expected one of constant, linear",
        ),
        (
            {"name": "g", "axes": [{"algo": ["sac"], "lr_schedule": ["linear", "cosine"]}]},
            "axes[0].lr_schedule[1]: unknown value 'cosine'; expected one of constant",
        ),
    ],
)
def test_malformed_grids_name_the_yaml_path(grid, message):
    with pytest.raises(GridError) as info:
        parse_grid(grid)
    assert message in str(info.value)


def test_cli_rejects_a_bad_grid_without_traceback_or_output(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "g", "axes": {"algo": ["sac", "td3", "sax"]}}))
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(bad), "--out", str(out)])
    assert result.exit_code == 2
    assert result.output.strip() == (
        "error: axes.algo[2]: unknown algorithm 'sax'; expected one of sac, td3, ddpg, ppo, crossq, tqc, droq"
    )
    assert not out.exists()
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    result = runner.invoke(app, ["run", str(broken)])
    assert result.exit_code == 2 and "not valid YAML" in result.output


def tiny_grid(tmp_path: Path, **extra) -> Path:
    grid = {
        "name": "tiny",
        "axes": {"algo": ["td3"], "layers": [[8]], "seed": [0, 1]},
        "total_steps": 300,
        "checkpoints": 3,
        "hyperparams": {"td3": {"learning_starts": 50, "batch_size": 32}},
        "eval": {"queries": 3, "horizon_s": 2.0},
        "baselines": ["pid2"],
        "resources": {"workers": 1},
        **extra,
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(grid))
    return path


def sweep_cmd(grid: Path, out: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "quadsweep", "run", str(grid), "--out", str(out), *args]


def status_json_of(out: Path) -> str:
    result = runner.invoke(app, ["status", str(out), "--json"])
    assert result.exit_code == 0, result.output
    return result.output


PLAIN_LINE = re.compile(
    r"^\[\s*\d+s\] \d+/\d+ done \(\d+ stopped\), \d+ running, \d+ failed, \d+ left "
    r"\| \d+ steps/s \| best .+ \| ETA .+ \| .+$"
)


def db_rows(out: Path, sql: str):
    con = duckdb.connect(str(out / "sweep.duckdb"), read_only=True)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def start_sweep(grid: Path, out: Path) -> subprocess.Popen:
    """A sweep in a session of its own (so that killpg reaches it and its Ray), output piped."""
    return subprocess.Popen(
        sweep_cmd(grid, out),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_resume_after_kill_9_completes_without_duplicates(tmp_path):
    grid, out = tiny_grid(tmp_path), tmp_path / "out"
    proc = start_sweep(grid, out)
    deadline = time.time() + 240
    try:
        # A second sweep on the live out dir is refused at once, naming the owner: tried as
        # soon as the first has claimed it (after its first trial, a loaded machine could
        # let the tiny sweep finish before the second command has started).
        while time.time() < deadline and live_owner(out) is None:
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.2)
        t0 = time.time()
        second = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=60)
        assert time.time() - t0 < 30 and second.returncode == 2, second.stdout + second.stderr
        (line,) = second.stderr.strip().splitlines()
        assert f"host {socket.gethostname()} pid " in line and "already running" in line
        while time.time() < deadline:  # wait for the first trial to complete
            done = (
                [p for p in (out / "results").glob("*/trial.parquet") if b"completed" in p.read_bytes()]
                if (out / "results").exists()
                else []
            )
            if done:
                break
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.5)
        else:
            pytest.fail("no trial completed within 240 s")
        live = json.loads(status_json_of(out))
        assert live["owner"] is not None and live["counts"]["completed"] >= 1
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its Ray processes
        proc.wait()
    # Status after the driver's death: read from disk, the running trial is interrupted.
    dead = json.loads(status_json_of(out))
    assert dead["owner"] is None and dead["counts"]["running"] == 0
    assert dead["counts"]["completed"] >= 1 and sum(dead["counts"].values()) == 3
    assert dead["counts"]["interrupted"] + dead["counts"]["pending"] + dead["counts"]["completed"] == 3
    rerun = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=400)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert "3/3 trials completed" in rerun.stdout and "already completed" in rerun.stdout
    assert db_rows(out, "SELECT status, count(*) FROM trials GROUP BY 1") == [("completed", 3)]
    assert db_rows(out, "SELECT count(*) FROM evaluations") == [(2 * 3 + 1,)]
    assert db_rows(
        out,
        "SELECT count(*) FROM (SELECT trial_id, checkpoint_step, test_condition FROM "
        "evaluations GROUP BY ALL HAVING count(*) > 1)",
    ) == [(0,)]
    assert db_rows(out, "SELECT count(*) FROM episodes") == [(7 * 3 * 3,)]
    done = json.loads(status_json_of(out))
    assert done["counts"]["completed"] == 3 and done["owner"] is None
    assert all(t["last_step"] == t["total_steps"] for t in done["trials"])
    text = runner.invoke(app, ["status", str(out)]).output
    assert text.startswith("tiny: no sweep running; 3 completed")
    # running it once more does nothing and changes nothing
    third = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=120)
    assert third.returncode == 0 and "(3 already completed)" in third.stdout
    assert not (Path.home() / ".ray" / "auth_token").exists() or "RAY_AUTH" in os.environ


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_failing_trial_is_retried_then_recorded_while_the_rest_complete(tmp_path):
    grid = tiny_grid(
        tmp_path,
        axes={"algo": ["td3", "sac"], "layers": [[8]], "seed": [0]},
        hyperparams={
            "td3": {"learning_starts": 50, "batch_size": 32},
            "sac": {"learning_starts": 50, "target_entropy": "bogus"},
        },
    )
    out = tmp_path / "out"
    home = tmp_path / "home"  # where litter would go: a home, and a system temp dir short
    home.mkdir()  # enough for Ray's sockets, as /tmp is
    systemp = Path(tempfile.mkdtemp(prefix="qs-test-", dir="/tmp"))
    try:
        result = subprocess.run(
            sweep_cmd(grid, out, "--max-failures", "1"),
            capture_output=True,
            text=True,
            timeout=400,
            env={**os.environ, "HOME": str(home), "TMPDIR": str(systemp)},
        )
        left_in_temp = list(systemp.iterdir())
    finally:
        shutil.rmtree(systemp, ignore_errors=True)
    assert result.returncode == 1, result.stdout + result.stderr
    # Nothing left in ~ or the system temp dir (a deep out dir like this one needs a short dir
    # there for Ray's sockets during the run: its sessions are folded back under out/.ray).
    assert list(home.iterdir()) == [] and left_in_temp == []
    assert not (out / ".ray").is_symlink() and list((out / ".ray").glob("session_*/logs"))
    assert not list((out / "ray_results").rglob("*.zip"))  # no checkpoint copies kept by Tune
    (log,) = out.glob("trials/*/error.log")  # the failed trial's whole traceback
    assert "Traceback (most recent call last)" in log.read_text() and "bogus" in log.read_text()
    assert "2/3 trials completed, 1 failed" in result.stdout
    rows = db_rows(out, "SELECT algo, status, attempts, error FROM trials ORDER BY algo")
    by_algo = {r[0]: r[1:] for r in rows}
    assert by_algo["sac"][:2] == ("failed", 2)  # the first try and one retry
    assert "bogus" in by_algo["sac"][2]
    assert by_algo["td3"][0] == by_algo["pid2"][0] == "completed"
    assert db_rows(
        out, "SELECT count(*) FROM evaluations e JOIN trials t USING (trial_id) WHERE t.algo = 'sac'"
    ) == [(0,)]


def free_port() -> int:
    """A port the OS says is free now (not one derived from our pid, which can collide)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextmanager
def local_cluster(tmp_path: Path, cpus: int):
    """A Ray head on 127.0.0.1 started by this test in a session of its own (``ray start
    --block``), and stopped by signalling that session only: never ``ray stop``, which would
    kill every Ray process on the machine, a user's cluster included."""
    ray_cli = str(Path(sys.executable).parent / "ray")
    token = tmp_path / "token"
    token.write_text("quadsweep-test-token-" + os.urandom(8).hex())
    env = {
        **os.environ,
        "RAY_AUTH_TOKEN_PATH": str(token),
        "RAY_USAGE_STATS_ENABLED": "0",
        LOCK_DIR_VARIABLE: str(tmp_path / "cpu-locks"),  # where its trials would claim CPUs
    }
    port = free_port()
    temp = Path(f"/tmp/qs-cluster-{port}")  # Ray's sockets need a short path
    head = subprocess.Popen(
        [
            ray_cli,
            "start",
            "--head",
            "--block",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            f"--num-cpus={cpus}",
            "--include-dashboard=false",
            f"--temp-dir={temp}",
            "--disable-usage-stats",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 120
        while True:  # ready once the GCS accepts connections
            assert head.poll() is None, "ray start --head exited"
            with socket.socket() as sock:
                if sock.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert time.time() < deadline, "the Ray head did not come up within 120 s"
            time.sleep(0.5)
        yield f"127.0.0.1:{port}", env
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(head.pid, sig)
            except ProcessLookupError:
                break
            try:
                head.wait(timeout=30)
                break
            except subprocess.TimeoutExpired:
                pass
        # Ray's daemons may outlive the head a moment, or leave its process group: the ones
        # naming this cluster's own temp dir are ours, and only those are waited for (or ended).
        deadline = time.time() + 30
        while processes_naming(temp) and time.time() < deadline:
            time.sleep(0.5)
        for pid in processes_naming(temp):
            os.kill(pid, signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)


def processes_naming(path: Path) -> list[int]:
    """Pids of the processes whose command line mentions ``path``."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                if str(path) in proc.joinpath("cmdline").read_bytes().replace(b"\0", b" ").decode():
                    found.append(int(proc.name))
            except OSError:
                pass
    return found


def max_overlap(out: Path) -> int:
    """The most trials that ran at the same time, from their start and finish times."""
    spans = db_rows(out, "SELECT started_at, finished_at FROM trials")
    return max(sum(1 for s, f in spans if s <= start < f) for start, _ in spans)


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
@pytest.mark.skipif(not (Path(sys.executable).parent / "ray").exists(), reason="no ray CLI")
def test_sweep_on_an_existing_cluster_uses_the_clusters_cpus(tmp_path):
    # No workers in the grid: concurrency follows the cluster (4 CPUs), not this machine (2).
    grid = tiny_grid(
        tmp_path, axes={"algo": ["td3"], "layers": [[8]], "seed": [0, 1, 2, 3]}, baselines=[], resources={}
    )
    out = tmp_path / "out"
    with local_cluster(tmp_path, cpus=4) as (address, env):
        result = subprocess.run(
            sweep_cmd(grid, out, "--address", address), env=env, capture_output=True, text=True, timeout=600
        )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "4 concurrent trials of 1 CPU(s) on a runtime of 4 CPUs" in result.stdout
    assert db_rows(out, "SELECT count(*) FROM trials WHERE status = 'completed'") == [(4,)]
    assert max_overlap(out) >= 3  # more than this 2-core machine's count would allow
    assert not (out / ".ray").exists()  # the cluster's temp dir, not ours
    assert not (tmp_path / "cpu-locks").exists()  # a cluster's CPUs are not this machine's to claim


def held_locks(directory: Path) -> set[str]:
    """The CPU claims that some process holds in ``directory`` now."""
    held = set()
    for path in directory.glob("cpu*.lock"):
        with path.open("a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                held.add(path.name)
            else:
                fcntl.flock(f, fcntl.LOCK_UN)
    return held


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
@pytest.mark.skipif(not CAN_BIND or len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs to bind")
def test_trials_of_the_embedded_runtime_run_on_cpus_they_claim_and_give_back(tmp_path):
    grid = tiny_grid(
        tmp_path,
        total_steps=3000,
        checkpoints=3,
        baselines=[],
        axes={"algo": ["td3"], "layers": [[8]], "seed": [0]},
    )
    out, locks = tmp_path / "out", tmp_path / "cpu-locks"
    proc = subprocess.Popen(
        sweep_cmd(grid, out),
        env={**os.environ, LOCK_DIR_VARIABLE: str(locks)},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    seen: set[str] = set()
    while proc.poll() is None:
        seen |= held_locks(locks)
        time.sleep(0.1)
    output = proc.stdout.read()
    assert proc.returncode == 0, output
    assert len(seen) == 1, output  # the one trial held one CPU's claim while it ran
    assert held_locks(locks) == set()  # and gave it back
    assert db_rows(out, "SELECT count(*) FROM trials WHERE status = 'completed'") == [(1,)]


@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_ctrl_c_stops_cleanly_and_the_rerun_resumes(tmp_path):
    grid = tiny_grid(tmp_path, total_steps=3000, checkpoints=3, baselines=[])
    out = tmp_path / "out"
    proc = subprocess.Popen(sweep_cmd(grid, out), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:  # wait for the first reported checkpoint
        lines.append(line)
        if "checkpoint 1000" in line:
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.stdout.read()
    progress = [ln for ln in lines if ln.startswith("[")]
    assert progress and all(PLAIN_LINE.match(ln.rstrip("\n")) for ln in progress), lines  # no TTY
    assert proc.wait(timeout=120) == 1
    text = "".join(lines) + rest
    assert "not every trial completed: run the same command again to resume" in text
    assert "Traceback" not in text
    rerun = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=400)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert db_rows(out, "SELECT count(*), sum(CASE WHEN status = 'completed' THEN 1 END) FROM trials") == [
        (2, 2)
    ]
    assert db_rows(out, "SELECT count(*) FROM evaluations") == [(2 * 3,)]


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_a_reader_never_breaks_the_writer_and_running_trials_are_live(tmp_path):
    grid = tiny_grid(tmp_path, total_steps=3000, checkpoints=3, baselines=[])
    out, db = tmp_path / "out", tmp_path / "out" / "sweep.duckdb"
    proc = subprocess.Popen(sweep_cmd(grid, out), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    stop, live_rows, held = threading.Event(), [], []

    def notebook():  # holds a read-only connection 1.5 s at a time, as a user's notebook does
        while not stop.is_set():
            try:
                con = duckdb.connect(str(db), read_only=True)
            except duckdb.Error:  # not created yet, or the writer is in: try again
                time.sleep(0.1)
                continue
            try:
                held.append(1)
                live_rows.append(
                    con.execute(
                        "SELECT count(*) FROM evaluations e JOIN trials t USING (trial_id) "
                        "WHERE t.status = 'running'"
                    ).fetchall()[0][0]
                )
            except duckdb.Error:  # the tables are not there yet
                pass
            time.sleep(1.5)
            con.close()
            time.sleep(0.1)

    reader = threading.Thread(target=notebook)
    reader.start()
    try:
        text, _ = proc.communicate(timeout=400)
    finally:
        stop.set()
        reader.join()
    assert proc.returncode == 0, text
    assert len(held) >= 5  # the reader really held the file during the sweep
    assert max(live_rows, default=0) >= 1, live_rows  # a running trial's checkpoints, before it ended
    assert db_rows(out, "SELECT status, count(*) FROM trials GROUP BY 1") == [("completed", 2)]
    assert db_rows(out, "SELECT count(*) FROM evaluations") == [(2 * 3,)]


def children_of(pid: int) -> list[int]:
    """Direct children of a process, from /proc."""
    kids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                stat = proc.joinpath("stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(proc.name))
    return kids


def start_and_wait_for_checkpoint(grid: Path, out: Path, step: str) -> tuple[subprocess.Popen, list[str]]:
    proc = start_sweep(grid, out)
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if f"checkpoint {step}," in line:
            return proc, lines
    pytest.fail("the sweep ended before its first checkpoint:\n" + "".join(lines))


def embedded_raylet(out: Path) -> int:
    temp = Path(os.path.realpath(out / ".ray"))  # the embedded runtime's temp dir (or its short link)
    (raylet,) = [p for p in processes_naming(temp) if b"raylet" in Path(f"/proc/{p}/cmdline").read_bytes()]
    return raylet


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_kill_9_of_the_trials_worker_is_retried_from_its_checkpoint(tmp_path):
    grid = tiny_grid(
        tmp_path, total_steps=6000, checkpoints=3, baselines=[], axes={"algo": ["td3"], "seed": [0]}
    )
    out = tmp_path / "out"
    proc, lines = start_and_wait_for_checkpoint(grid, out, "2000")
    try:
        (worker,) = [
            p
            for p in children_of(embedded_raylet(out))
            if Path(f"/proc/{p}/cmdline").read_bytes().startswith(b"ray::ImplicitFunc")
        ]
        os.kill(worker, signal.SIGKILL)
        rest, _ = proc.communicate(timeout=400)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, "".join(lines) + rest
    assert db_rows(out, "SELECT status, attempts FROM trials") == [("completed", 2)]
    assert db_rows(out, "SELECT count(*) FROM evaluations") == [(3,)]  # each checkpoint once


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_a_dead_runtime_ends_the_sweep_with_a_message_and_the_rerun_completes(tmp_path):
    grid = tiny_grid(
        tmp_path, total_steps=6000, checkpoints=3, baselines=[], axes={"algo": ["td3"], "seed": [0]}
    )
    out = tmp_path / "out"
    proc, lines = start_and_wait_for_checkpoint(grid, out, "2000")
    temp = Path(os.path.realpath(out / ".ray"))
    try:
        os.kill(embedded_raylet(out), signal.SIGKILL)
        t0 = time.time()
        rest, _ = proc.communicate(timeout=90)
        took = time.time() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = "".join(lines) + rest
    assert proc.returncode != 0 and took < 60, text
    assert "error: the Ray runtime died (its raylet process exited)" in text
    assert "run the same command again to resume" in text
    deadline = time.time() + 30
    while processes_naming(temp) and time.time() < deadline:  # the runtime's other processes go too
        time.sleep(0.5)
    assert processes_naming(temp) == []
    rerun = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=400)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert db_rows(out, "SELECT status FROM trials") == [("completed",)]
    assert db_rows(out, "SELECT count(*) FROM evaluations") == [(3,)]


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_asha_stops_some_trials_early_and_a_rerun_trains_nothing(tmp_path):
    grid = tiny_grid(
        tmp_path,
        axes={"algo": ["td3"], "layers": [[8]], "seed": [0, 1, 2, 3]},
        total_steps=900,
        checkpoints=3,
        query_mode="multi_axis",
        tune={"scheduler": "asha", "grace_period": 1, "reduction_factor": 2},
    )
    out = tmp_path / "out"
    result = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    states = dict(db_rows(out, "SELECT status, count(*) FROM trials GROUP BY 1"))
    assert states.get("stopped", 0) >= 1 and states.get("stopped", 0) + states.get("completed", 0) == 5
    assert f"{states['stopped']} stopped early" in result.stdout
    # A stopped trial keeps its evaluated checkpoints, and stopped before its last step.
    assert db_rows(
        out,
        "SELECT bool_and(s < 900) FROM (SELECT max(checkpoint_step) s FROM evaluations e "
        "JOIN trials t USING (trial_id) WHERE t.status = 'stopped' GROUP BY trial_id)",
    ) == [(True,)]
    # Every trial, stopped ones too, keeps what its training cost: the bill adds up, and the
    # dry run's history takes their rates (per algorithm and backend).
    assert db_rows(
        out,
        "SELECT bool_and(train_wall_s > 0 AND train_cpu_s > 0 AND steps_per_s > 0) FROM trials "
        "WHERE algo = 'td3'",
    ) == [(True,)]
    from quadsweep.sweep.estimate import _history

    assert set(_history(out)[0]) == {("td3", "sb3")}
    report = runner.invoke(app, ["report", str(out), "--format", "json"])
    assert report.exit_code == 0 and "pids_and_best_networks" in report.output
    before = sorted(p.name for p in out.rglob("*.zip"))
    rerun = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0 and "(5 already completed)" in rerun.stdout
    assert sorted(p.name for p in out.rglob("*.zip")) == before  # trained nothing
    dry = runner.invoke(app, ["run", str(grid), "--out", str(out), "--dry-run"])
    assert dry.exit_code == 0, dry.output
    assert f"completed {states['completed']}, stopped {states['stopped']}" in dry.output
    assert "training steps left: 0\n" in dry.output
    # The grid grows by two seeds: the re-run replays the four done trials to ASHA first (its
    # rungs as in one run), trains the new two, and changes nothing that was done.
    before = dict(db_rows(out, "SELECT trial_id, status FROM trials"))
    grown = tiny_grid(
        tmp_path,
        axes={"algo": ["td3"], "layers": [[8]], "seed": [0, 1, 2, 3, 4, 5]},
        total_steps=900,
        checkpoints=3,
        query_mode="multi_axis",
        tune={"scheduler": "asha", "grace_period": 1, "reduction_factor": 2},
    )
    rerun = subprocess.run(sweep_cmd(grown, out), capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert "replaying 4 done trials to the asha scheduler first" in rerun.stdout
    after = dict(db_rows(out, "SELECT trial_id, status FROM trials"))
    assert len(after) == 7 and {k: after[k] for k in before} == before
    newest = max((out / "ray_results").iterdir(), key=lambda d: d.stat().st_mtime)
    assert len([d for d in newest.iterdir() if d.is_dir() and d.name.startswith("_trainable")]) == 6


@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_brackets_run_one_scheduler_per_bracket_in_one_sweep(tmp_path):
    grid = tiny_grid(
        tmp_path,
        axes={"algo": ["td3", "sac"], "layers": [[8]], "seed": [0, 1]},
        hyperparams={
            "td3": {"learning_starts": 50, "batch_size": 32},
            "sac": {"learning_starts": 50, "batch_size": 32},
        },
        total_steps=600,
        checkpoints=3,
        query_mode="multi_axis",
        tune={"scheduler": "asha", "grace_period": 1, "reduction_factor": 2, "brackets": ["algo"]},
        resources={"workers": 2},
    )
    out = tmp_path / "out"
    result = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    states = dict(db_rows(out, "SELECT status, count(*) FROM trials GROUP BY 1"))
    assert states.get("completed", 0) + states.get("stopped", 0) == 5, states
    runs = sorted((out / "ray_results").iterdir())
    sizes = sorted(
        len([d for d in r.iterdir() if d.is_dir() and d.name.startswith("_trainable")]) for r in runs
    )
    assert sizes == [2, 3]  # a Tune run (an ASHA) per algorithm; the PID goes with the first


def test_ray_sockets_fit_below_the_temp_dir_for_out_dirs_of_any_length():
    """A run's out dir of any length gives Ray a temp dir whose longest socket path (a 7-digit
    pid, today's session name) fits Unix's 107 bytes."""
    from quadsweep.sweep.runtime import fold_temp_dir, temp_dir

    session = time.strftime("session_%Y-%m-%d_%H-%M-%S_") + "123456_4194304"
    root = Path(tempfile.mkdtemp(prefix="qs-", dir="/tmp"))
    try:
        for length in range(len(str(root)) + 2, 80):
            out = root / ("o" * (length - len(str(root)) - 1))
            out.mkdir()
            temp = temp_dir(out)
            assert len(f"{temp}/{session}/sockets/plasma_store") <= 107, out
            fold_temp_dir(out)
    finally:
        shutil.rmtree(root)


def test_dry_run_starts_no_ray_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADSWEEP_CACHE_DIR", str(tmp_path / "cache"))
    grid, out = tiny_grid(tmp_path), tmp_path / "out"
    command = ["run", str(grid), "--out", str(out), "--dry-run", "--workers", "2"]
    result = runner.invoke(app, command)
    assert result.exit_code == 0, result.output
    assert "trials: 3 (new 3, completed 0, stopped 0, to resume 0, failed 0)" in result.output
    assert "training steps left: 600" in result.output  # two TD3 seeds of 300 steps
    assert re.search(r"td3 \(sb3\): \d+ steps per CPU-second \(measured here on 8\)", result.output)
    assert re.search(
        r"estimate: [\d.,]+ CPU-hours; [\d.,]+ h of wall time on 2 concurrent trials", result.output
    )
    assert not out.exists()  # no .ray, no plan, nothing
    # Again: the machine's kept rate and evaluation time price it, to the digit.
    again = runner.invoke(app, command)
    assert again.exit_code == 0, again.output
    assert re.search(r"\(measured here on 8, \d{4}-\d\d-\d\d \d\d:\d\d UTC, kept: --remeasure", again.output)
    estimate_line = next(line for line in result.output.splitlines() if line.startswith("estimate:"))
    assert estimate_line in again.output.splitlines()
    fresh = runner.invoke(app, [*command, "--remeasure"])
    assert fresh.exit_code == 0 and "(measured here on 8)" in fresh.output and "kept" not in fresh.output
    assert not out.exists()
    alone = runner.invoke(app, ["run", str(grid), "--out", str(out), "--remeasure"])
    assert alone.exit_code != 0 and "--remeasure: expected together with --dry-run" in alone.output


@pytest.mark.parametrize(
    "tune, message",
    [
        ({"scheduler": "hyperband"}, "tune.scheduler: unknown value 'hyperband'; expected one of none, asha"),
        (
            {"scheduler": "asha", "grace_period": 5},
            "tune.grace_period: 5 checkpoints is longer than the trials' 3",
        ),
        ({"scheduler": "asha", "metric": "stl_score/wind"}, "tune.metric: 'stl_score/wind' is not reported"),
        ({"scheduler": "asha", "reduction_factor": 1}, "tune.reduction_factor: expected an integer >= 2"),
        ({"scheduler": "asha", "mode": "best"}, "tune.mode: unknown value 'best'; expected one of max, min"),
    ],
)
def test_bad_tune_blocks_name_the_field(tune, message):
    base = {"name": "g", "axes": {"algo": ["td3"]}, "total_steps": 300, "checkpoints": 3}
    with pytest.raises(GridError, match=re.escape(message)):
        parse_grid({**base, "tune": tune})


def test_a_tune_block_is_another_study_with_trials_of_its_own():
    base = {
        "name": "g",
        "axes": {"algo": ["td3"]},
        "total_steps": 300,
        "checkpoints": 3,
        "baselines": ["pid2"],
    }
    plain, asha = parse_grid(base), parse_grid({**base, "tune": {"scheduler": "asha"}})
    median = parse_grid({**base, "tune": {"scheduler": "median"}})
    assert plain.trials[0].trial_id == parse_grid({**base, "tune": {"scheduler": "none"}}).trials[0].trial_id
    assert len({plain.trials[0].trial_id, asha.trials[0].trial_id, median.trials[0].trial_id}) == 3
    assert plain.baselines[0].trial_id == asha.baselines[0].trial_id  # a PID is not stopped early


def test_under_a_scheduler_trials_start_in_a_seeded_shuffle_of_the_grid():
    from quadsweep.sweep.orchestrate import scheduling_order

    base = {
        "name": "g",
        "axes": {"algo": ["td3"], "depths": [1, 2], "widths": [8, 16, 32, 64]},
        "total_steps": 300,
        "checkpoints": 3,
        "baselines": ["pid1", "pid2"],
    }

    def order(tune):
        grid = parse_grid({**base, "tune": tune} if tune else base)
        specs = list(grid.baselines) + list(grid.trials)
        return [s.trial_id for s in specs], [s.trial_id for s in scheduling_order(grid.tune, specs)]

    listed, started = order(None)
    assert started == listed  # no scheduler: the grid's order
    listed, started = order({"scheduler": "asha", "seed": 3})
    assert started[:2] == listed[:2]  # the baselines first
    assert sorted(started) == sorted(listed) and started != listed
    assert order({"scheduler": "asha", "seed": 3})[1] == started  # the same seed, the same order
    other = order({"scheduler": "asha", "seed": 4})
    assert other[0][:2] == listed[:2]  # the PIDs are the same trials in any study
    assert set(other[0][2:]).isdisjoint(listed[2:])  # another seed's is another study


def searched_values(out: Path) -> list[float]:
    return [
        r[0]
        for r in db_rows(
            out,
            "SELECT h.value FROM hyperparams h JOIN trials t USING (trial_id) "
            "WHERE h.name = 'learning_rate' ORDER BY t.started_at",
        )
    ]


@pytest.mark.slow
@pytest.mark.ray  # starts Ray runtimes: one at a time (conftest)
def test_an_optuna_search_is_seeded_filterable_and_resumable(tmp_path):
    grid = tiny_grid(
        tmp_path,
        axes={"algo": ["td3"], "layers": [[8]], "seed": [0]},
        checkpoints=1,
        baselines=[],
        hyperparams={
            "td3": {"learning_starts": 50, "batch_size": 32, "learning_rate": {"loguniform": [1e-4, 1e-3]}}
        },
        tune={"search": "optuna", "num_samples": 3, "seed": 7},
    )
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        result = subprocess.run(sweep_cmd(grid, out), capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "3/3 trials completed" in result.stdout
    first = searched_values(a)
    assert len(first) == 3 and len(set(first)) == 3 and all(1e-4 <= v <= 1e-3 for v in first)
    assert searched_values(b) == first  # the same seed proposes the same values
    # The values are columns to filter on, in SQL and in the dashboard.
    assert db_rows(a, "SELECT count(*) FROM hyperparams WHERE name = 'learning_rate' AND value < 1e-3") == [
        (3,)
    ]
    from quadsweep.dashboards.hiplot_app import dashboard_rows

    rows, hp_columns = dashboard_rows(a)
    assert "hp.learning_rate" in hp_columns and {r["hp.learning_rate"] for r in rows} == set(first)
    # A re-run replays the study: the same proposals find their results, nothing trains.
    zips = sorted(p.name for p in a.rglob("*.zip"))
    rerun = subprocess.run(sweep_cmd(grid, a), capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert sorted(p.name for p in a.rglob("*.zip")) == zips and searched_values(a) == first


@pytest.mark.parametrize(
    "hyper, tune, message",
    [
        (
            {"learning_rate": {"loguniform": [1e-4, 1e-3]}},
            None,
            "hyperparams.td3.learning_rate: a distribution needs a search",
        ),
        (
            {"learnign_rate": {"uniform": [0.1, 0.2]}},
            {"search": "optuna"},
            "hyperparams.td3.learnign_rate: unknown",
        ),
        (
            {"learning_rate": {"normal": [0, 1]}},
            {"search": "optuna"},
            "hyperparams.td3.learning_rate: unknown distribution 'normal'",
        ),
        (
            {"learning_rate": {"loguniform": [0, 1]}},
            {"search": "optuna"},
            "learning_rate.loguniform: expected [low, high] with low < high and low > 0",
        ),
        ({}, {"search": "hyperopt"}, "tune.search: unknown value 'hyperopt'; expected one of none, optuna"),
        ({}, {"search": "optuna"}, "tune.search: optuna needs at least one hyperparameter distribution"),
    ],
)
def test_bad_searches_name_the_field(hyper, tune, message):
    base = {
        "name": "g",
        "axes": {"algo": ["td3"]},
        "total_steps": 300,
        "checkpoints": 3,
        "hyperparams": {"td3": hyper},
    }
    with pytest.raises(GridError, match=re.escape(message)):
        parse_grid({**base, **({"tune": tune} if tune else {})})


def test_the_best_so_far_metric_is_a_running_maximum():
    from quadsweep.pipeline.spec import TrialSpec
    from quadsweep.sweep.orchestrate import tune_metrics

    spec, best = TrialSpec(algo="td3", total_steps=300, checkpoints=3), {}
    reports = [
        tune_metrics(spec, step, {"nominal": {"stl_score": v}}, 0.0, best)
        for step, v in ((100, 50.0), (200, float("nan")), (300, 60.0))
    ]
    assert [r["stl_score_best/nominal"] for r in reports] == [50.0, 50.0, 60.0]
    assert reports[1]["stl_score/nominal"] == float("-inf")  # ranks last: a NaN passes every cutoff
    base = {"name": "g", "axes": {"algo": ["td3"]}, "total_steps": 300, "checkpoints": 3}
    assert parse_grid(
        {**base, "tune": {"scheduler": "asha", "metric": "stl_score_best/nominal"}}
    ).tune.metric == ("stl_score_best/nominal")
