"""The grid's table of hyperparameter names is the constructors' signatures (the reference),
and parsing a grid imports neither torch nor JAX."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quadsweep.errors import InputError
from quadsweep.pipeline import hyperparam_names as H

ROOT = Path(__file__).resolve().parent.parent


def test_the_table_is_every_constructors_signature():
    from quadsweep.pipeline.classes import algo_classes

    keys = {(backend, algo) for backend in ("sb3", "sbx") for algo in algo_classes(backend)}
    assert set(H.ACCEPTED) == keys
    for backend, algo in sorted(keys):
        assert H.ACCEPTED[backend, algo] == H.signature_names(backend, algo), (backend, algo)


@pytest.mark.parametrize("backend, algo", sorted(H.ACCEPTED))
def test_table_and_reference_accept_and_refuse_alike(backend, algo):
    for name in sorted(H.ACCEPTED[backend, algo] | {"learning_rte", "seed", "critic_layers"}):
        verdicts = []
        for reference in (False, True):
            try:
                H.check_hyperparam_names(algo, backend, [name], reference=reference)
                verdicts.append("ok")
            except InputError as exc:
                verdicts.append(str(exc))
        assert verdicts[0] == verdicts[1], (backend, algo, name)


def test_a_name_missing_from_the_table_is_refused(monkeypatch):
    table = dict(H.ACCEPTED)
    table["sb3", "td3"] = table["sb3", "td3"] - {"policy_delay"}
    monkeypatch.setattr(H, "ACCEPTED", table)
    with pytest.raises(InputError, match=r"^hyperparams\.td3\.policy_delay: unknown or managed"):
        H.check_hyperparam_names("td3", "sb3", ["policy_delay"])
    H.check_hyperparam_names("td3", "sb3", ["policy_delay"], reference=True)


def test_parsing_a_grid_imports_no_learning_library():
    code = (
        "import sys; from quadsweep.sweep.grid import load_grid; "
        f"g = load_grid({str(ROOT / 'grids' / 'paper-fast.yaml')!r}); assert g.all_trials; "
        "print(sorted(m for m in ('torch', 'jax', 'sbx', 'stable_baselines3') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
