"""A resumed trial is its uninterrupted run to the bit (``quadsweep.pipeline.resume``): killed
before its first checkpoint, between two, or right after one, it resumes to the same
evaluation rows, for SBX's TD3, SAC and CrossQ (its batch statistics too) and SB3's SAC and
PPO; a resume under other code says so in the trial's row."""

from __future__ import annotations

import pytest
from test_pipelines import TINY, tiny_spec

import quadsweep.pipeline.resume as resume_module
import quadsweep.pipeline.train as train_module
from quadsweep.pipeline.trial import run_trial
from quadsweep.store import results as R
from quadsweep.store.outdir import OutDir

# Wall-clock columns: the only ones a resume may change.
TIMING = {"simulate_s", "stl_s"}
CASES = [("sbx", "td3"), ("sbx", "sac"), ("sb3", "sac"), ("sb3", "ppo"), ("sbx", "crossq")]


def spec_of(backend: str, algo: str):
    hyper = dict(TINY[algo])
    if algo == "ppo":
        hyper.update(n_steps=64, batch_size=32)  # rollouts that end off the checkpoints
    else:
        hyper.update(train_freq=4, gradient_steps=2)  # updates that do not fall on every step
    return tiny_spec(algo, backend=backend, total_steps=300, checkpoints=3, hyperparams=hyper)


def rows(out, spec) -> list[dict]:
    """The evaluation rows, NaN as a string (NaN equals nothing, itself included)."""
    got = R.read_evaluations(out, spec.trial_id)
    return [{k: "nan" if v != v else v for k, v in r.items() if k not in TIMING} for r in got]


class Killed(BaseException):
    """What a kill does to a trial: nothing after it runs (not an Exception: no retry)."""


def killed_at(monkeypatch, step: int):
    """The training stops dead when it reaches ``step`` (before that step's checkpoint work)."""
    real = train_module._Checkpointing._on_step

    def on_step(self):
        if self.num_timesteps == step:
            raise Killed(step)
        return real(self)

    monkeypatch.setattr(train_module._Checkpointing, "_on_step", on_step)
    return lambda: monkeypatch.setattr(train_module._Checkpointing, "_on_step", real)


class Uninterrupted(dict):
    """Each case's rows trained without a kill, trained once when a test first asks for them."""

    def __init__(self, tmp_path_factory):
        super().__init__()
        self.tmp_path_factory = tmp_path_factory

    def __missing__(self, case: tuple[str, str]) -> list[dict]:
        backend, algo = case
        out = self.tmp_path_factory.mktemp(f"whole-{backend}-{algo}")
        spec = spec_of(backend, algo)
        run_trial(spec, out, raise_errors=True, curves=False)
        self[case] = rows(out, spec)
        return self[case]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    return Uninterrupted(tmp_path_factory)


# 50: before the first checkpoint (100); 150: between two; 101: right after one, before the
# update that follows it (the resume state of that checkpoint is not written yet). CrossQ,
# whose resume differs from SAC's only by its batch statistics, is killed between two.
KILLS = [
    (backend, algo, kill)
    for backend, algo in CASES
    for kill in (50, 150, 101)
    if algo != "crossq" or kill == 150
]


# A kill between two checkpoints runs in `make test`; the two at a checkpoint's edges in
# `make test-all` and CI.
@pytest.mark.parametrize(
    ("backend", "algo", "kill"),
    [k if k[2] == 150 else pytest.param(*k, marks=pytest.mark.slow) for k in KILLS],
)
def test_a_resumed_trial_gives_the_uninterrupted_rows_to_the_bit(
    tmp_path, monkeypatch, uninterrupted, backend, algo, kill
):
    spec = spec_of(backend, algo)
    undo = killed_at(monkeypatch, kill)
    with pytest.raises(Killed):
        run_trial(spec, tmp_path, curves=False)
    undo()
    result = run_trial(spec, tmp_path, raise_errors=True, curves=False)
    assert result.status == "completed"
    assert rows(tmp_path, spec) == uninterrupted[(backend, algo)]
    assert R.read_trial_row(tmp_path, spec.trial_id)["resume_note"] == ""
    # an ended trial keeps no resume state (tens of MB each)
    assert resume_module.latest_state(OutDir(tmp_path).checkpoints(spec.trial_id)) is None


def test_a_resume_under_other_code_is_said_in_the_trials_row(tmp_path, monkeypatch):
    spec = spec_of("sbx", "td3")
    undo = killed_at(monkeypatch, 150)
    with pytest.raises(Killed):
        run_trial(spec, tmp_path, curves=False)
    undo()
    monkeypatch.setattr(resume_module, "code_fingerprint", lambda: "another-code")
    run_trial(spec, tmp_path, raise_errors=True, curves=False)
    note = R.read_trial_row(tmp_path, spec.trial_id)["resume_note"]
    assert "under other code" in note and "another-code" in note
    # ... and the report marks the trial's rows and says why in its notes
    from quadsweep.dashboards.tables import build_report
    from quadsweep.store.database import ingest

    ingest(tmp_path)
    report = build_report(tmp_path)
    assert any(f"(resumed*) trial {spec.trial_id}" in n and "another-code" in n for n in report.notes)
