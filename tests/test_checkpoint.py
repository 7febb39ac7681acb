"""Checkpoints read without running their code (``quadsweep.pipeline.checkpoint``): the
safe actor against the live model, the zip's entries checked, and checkpoints written
before the quadsweep namespace upgraded and judged to the figures they gave then."""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_pipelines import tiny_spec

from quadsweep.env.policy import PolicyController
from quadsweep.errors import InputError
from quadsweep.pipeline import checkpoint as C
from quadsweep.pipeline import trusted
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.train import make_env

OLD = Path(__file__).resolve().parent / "data" / "old-layout"
EXPECTED = json.loads((OLD / "expected.json").read_text())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_an_old_layout_checkpoint_upgrades_and_evaluates_to_its_recorded_figures(tmp_path, name):
    record = EXPECTED[name]
    path = tmp_path / f"{name}.zip"
    shutil.copy(OLD / f"{name}.zip", path)
    backend = record["spec"].get("backend", "sb3")
    if backend == "sbx":  # its weights are pickled: refused until its user upgrades it
        with pytest.raises(InputError, match="sweep checkpoint upgrade"):
            C.read_checkpoint(path)
    ck = trusted.upgrade(path)
    assert (ck.backend, ck.algo) == (backend, record["spec"]["algo"])
    again = trusted.upgrade(path)  # idempotent
    assert C.actor_bytes(again.actor) == C.actor_bytes(ck.actor) and again.spec == ck.spec
    spec = TrialSpec.from_stored(record["spec"])
    assert spec.trial_id == record["trial_id"]  # the trial id did not move either
    controller = PolicyController(ck.actor, spec.obs, spec.train_condition, model=spec.model)
    metrics = evaluate_controller(controller, spec.eval, spec.eval.test_conditions[0], spec.model).metrics
    want = record["metrics"]
    # The STL figures to the bit; the means of commands and rewards within float32 rounding
    # (SB3's torch and SBX's JAX summed the layers in another order than numpy's).
    assert [metrics[k] for k in ("ok_rise", "ok_offset", "ok_overshoot", "stl_score")] == [
        want[k] for k in ("ok_rise", "ok_offset", "ok_overshoot", "stl_score")
    ]
    assert metrics["chatter"] == pytest.approx(want["chatter"], rel=1e-6)
    assert metrics["mean_reward"] == pytest.approx(want["mean_reward"], rel=1e-6)


@pytest.mark.parametrize(
    ("backend", "algo"),
    [(b, a) for b in ("sb3", "sbx") for a in ("sac", "td3", "ppo")]
    + [("sbx", a) for a in ("crossq", "tqc", "droq")],
)
def test_the_safe_actor_acts_as_the_model_does(backend, algo):
    spec = tiny_spec(algo, backend=backend, layers=(16, 8))
    model = build_model(spec, make_env(spec))
    model.learn(120)
    actor = C.actor_of_model(model, algo)
    assert actor.layers == (16, 8) and actor.obs_dim == 3
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32)
    mine = np.clip(actor(obs), -1, 1)
    theirs = np.clip(model.predict(obs, deterministic=True)[0], -1, 1)
    np.testing.assert_allclose(mine, theirs, rtol=1e-5, atol=1e-6)


def _zip_with(tmp_path: Path, source: Path, name: str, data: bytes) -> Path:
    path = tmp_path / "crafted.zip"
    shutil.copy(source, path)
    with zipfile.ZipFile(path, "a") as z:
        z.writestr(name, data)
    return path


@pytest.mark.parametrize("entry", ["extra.py", "../escape.txt", "/abs/path", "dir/nested"])
def test_a_zip_with_an_unexpected_entry_is_refused_in_one_line(tmp_path, entry):
    path = _zip_with(tmp_path, OLD / "sb3-sac.zip", entry, b"x")
    with pytest.raises(InputError) as info:
        C.read_checkpoint(path)
    assert "\n" not in str(info.value) and repr(entry) in str(info.value)


# --- crafted checkpoints: nothing from a zip runs ---------------------------------------


class Payload:
    """Unpickled, it creates the marker file: what a crafted checkpoint would run."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _pickled(marker: Path) -> str:
    import base64
    import pickle

    return base64.b64encode(pickle.dumps(Payload(marker))).decode()


def _rewritten(source: Path, dest: Path, change) -> Path:
    """A copy of a zip whose entries ``change(name, bytes)`` rewrites (None drops one)."""
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(dest, "w") as out:
        for info in src.infolist():
            data = change(info.filename, src.read(info.filename))
            if data is not None:
                out.writestr(info.filename, data)
    return dest


@pytest.fixture(scope="module")
def safe_zip(tmp_path_factory) -> Path:
    """A real checkpoint as a trial writes it (SBX TD3: its weights otherwise only pickled)."""
    path = tmp_path_factory.mktemp("safe") / "sbx-td3.zip"
    shutil.copy(OLD / "sbx-td3.zip", path)
    trusted.upgrade(path)
    return path


def _evaluate(path: Path):
    from typer.testing import CliRunner

    from quadsweep.cli.app import app

    return CliRunner().invoke(app, ["evaluate", "--controller", str(path), "--queries", "2"])


@pytest.mark.parametrize("where", ["lr_schedule", "observation_space", "policy", "new_key"])
def test_a_payload_in_data_never_runs(tmp_path, safe_zip, where):
    marker = tmp_path / "ran"

    def change(name, data):
        if name != "data":
            return data
        doc = json.loads(data)
        doc.setdefault(where, {":type:": "<class 'object'>"})[":serialized:"] = _pickled(marker)
        return json.dumps(doc)

    result = _evaluate(_rewritten(safe_zip, tmp_path / "crafted.zip", change))
    assert result.exit_code == 0, result.output  # evaluated from its safe entries alone
    assert not marker.exists()


def test_a_payload_in_the_weights_never_runs(tmp_path):
    import io

    import torch

    marker = tmp_path / "ran"

    def change(name, data):
        if name != "policy.pth":
            return data
        buffer = io.BytesIO()
        torch.save({"actor.mu.0.weight": Payload(marker)}, buffer)
        return buffer.getvalue()

    result = _evaluate(_rewritten(OLD / "sb3-sac.zip", tmp_path / "crafted.zip", change))
    assert result.exit_code == 2 and "policy.pth is not a plain state dict" in result.output
    assert "Traceback" not in result.output and not marker.exists()


def test_a_payload_in_the_actor_arrays_never_runs(tmp_path, safe_zip):
    import io

    marker = tmp_path / "ran"

    def change(name, data):
        if name != C.ACTOR_ENTRY:
            return data
        buffer = io.BytesIO()
        np.savez(buffer, W0=np.array([Payload(marker)], dtype=object), b0=np.zeros(3, np.float32))
        return buffer.getvalue()

    result = _evaluate(_rewritten(safe_zip, tmp_path / "crafted.zip", change))
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert not marker.exists()


@pytest.mark.parametrize("entry", ["payload.pkl", "../../escape.py"])
def test_an_extra_or_escaping_entry_is_refused_before_anything_is_read(tmp_path, safe_zip, entry):
    import pickle

    marker = tmp_path / "ran"
    path = _zip_with(tmp_path, safe_zip, entry, pickle.dumps(Payload(marker)))
    result = _evaluate(path)
    assert result.exit_code == 2 and result.output.count("\n") == 1 and repr(entry) in result.output
    assert not marker.exists() and not (tmp_path.parent / "escape.py").exists()
