"""The exported C is the policy that was judged: on random networks of every activation and
depth against numpy and against a float64 evaluation within a float32 rounding bound; its
int16 commands; the shipped example in closed loop; the Cortex-M4 build run in an emulator;
the minimal firmware headers' layouts; and the refusals."""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.env.observations import observation_bounds
from quadsweep.env.params import CMD_LIMITS
from quadsweep.env.policy import PolicyController
from quadsweep.errors import InputError
from quadsweep.firmware.app import FIRMWARE_LAYOUT, MINIMAL_HEADERS
from quadsweep.firmware.bounds import float64_with_bound
from quadsweep.firmware.build import ArmPolicy, CController, HostPolicy, arm_available, compile_arm
from quadsweep.firmware.export import c_float, export_policy
from quadsweep.pipeline.checkpoint import MlpActor, read_checkpoint
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.spec import EvalSpec, TrialSpec

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "controllers"
EXAMPLE = EXAMPLES / "td3-64x64-err3.zip"
FOUR_LAYERS = EXAMPLES / "td3-32x32x32x32-err_int6.zip"  # docs/firmware.md says how it was trained
OBS_SETS = ("err3", "rates_err6", "err_int6", "rates_err_thrust7", "err3+cmd", "err3+cmd+stack2")
# Closed loop: a verdict may differ only where the Python policy's margin is this close to 0.
MARGIN_TOLERANCE = 1e-3


@st.composite
def networks(draw):
    obs_set = draw(st.sampled_from(OBS_SETS))
    low, high = observation_bounds(obs_set)
    dim = len(low)
    depth = draw(st.integers(1, 4))
    widths = [dim, *[draw(st.sampled_from([1, 8, 32, 64])) for _ in range(depth)], 3]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    scale = draw(st.sampled_from([0.3, 1.0, 3.0]))  # 3.0: pre-tanh values in the hundreds
    weights = tuple(
        (rng.normal(0, scale / math.sqrt(a), (a, b))).astype(np.float32)
        for a, b in zip(widths, widths[1:], strict=False)
    )
    biases = tuple(rng.normal(0, 0.1, b).astype(np.float32) for b in widths[1:])
    actor = MlpActor(
        weights, biases, draw(st.sampled_from(["relu", "tanh"])), draw(st.sampled_from(["tanh", "identity"]))
    )
    return actor, obs_set, low, high, rng


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks())
def test_the_c_network_is_numpys_within_the_rounding_bound(case):
    actor, obs_set, low, high, rng = case
    host = HostPolicy(export_policy(actor, obs_set))
    obs = rng.uniform(low, high, (10_000, len(low))).astype(np.float32)
    c = host.forward(obs)
    exact, bound = float64_with_bound(actor, obs)
    assert np.all(np.abs(c - exact) <= bound), np.max(np.abs(c - exact) - bound)
    assert np.all(np.abs(actor(obs) - exact) <= bound)  # the bound holds numpy too: it is a bound
    assert np.max(np.abs(c - actor(obs))) <= 1e-4 * max(1.0, float(np.max(np.abs(exact))))


def test_the_bound_is_tight_enough_to_catch_a_perturbed_weight():
    """Mutation: the last bias moved by 1e-3 in the C alone leaves the bound (the worst-case
    bound is about n u sum |x w|: 4e-4 here where the output is not saturated)."""
    ck = read_checkpoint(EXAMPLE)
    biases = list(ck.actor.biases)
    biases[-1] = biases[-1] + np.float32(1e-3)
    host = HostPolicy(export_policy(ck.actor._replace(biases=tuple(biases)), "err3"))
    low, high = observation_bounds("err3")
    obs = np.random.default_rng(1).uniform(low / 20, high / 20, (10_000, 3)).astype(np.float32)
    exact, bound = float64_with_bound(ck.actor, obs)
    assert np.any(np.abs(host.forward(obs) - exact) > bound)


def test_the_weights_are_written_bit_for_bit():
    for v in (np.float32(0.1), np.float32(-3.3e-39), np.float32(65504.0), np.float32(-0.0)):
        literal = c_float(v).removesuffix("f")
        back = np.float32(float.fromhex(literal)) if literal not in ("0.0", "-0.0") else np.float32(literal)
        assert back.tobytes() == v.tobytes()


def test_the_int16_commands_are_within_one_of_numpys():
    ck = read_checkpoint(EXAMPLE)
    host = HostPolicy(export_policy(ck.actor, "err3"))
    rng = np.random.default_rng(2)
    n = 10_000
    rate = rng.uniform(-8, 8, (n, 3))
    setpoint = rng.uniform(-8, 8, (n, 3))
    cmd = host.step(host.new_states(n), rate, setpoint, np.zeros(n))
    obs = np.clip(setpoint - rate, *observation_bounds("err3")).astype(np.float32)
    ours = np.rint(np.clip(ck.actor(obs), -1, 1) * np.asarray(CMD_LIMITS, dtype=np.float32))
    theirs = np.where(cmd >= 0, np.floor(cmd + 0.5), np.ceil(cmd - 0.5))  # the app's rounding
    assert np.max(np.abs(theirs - ours)) <= 1


def closed_loop(actor: MlpActor, obs_set: str, model: str):
    ev = EvalSpec(queries=100, query_class="easy")
    python = evaluate_controller(PolicyController(actor, obs_set, model=model), ev, "nominal", model)
    c = evaluate_controller(CController(HostPolicy(export_policy(actor, obs_set))), ev, "nominal", model)
    return python, c


def assert_same_verdicts(python, c):
    flipped = []
    for clause in ("overshoot_ok_min_rob", "offset_ok_min_rob", "rising_ok_min_rob"):
        a, b = python.episodes[clause], c.episodes[clause]
        flips = np.flatnonzero((a >= 0) != (b >= 0))
        assert np.all(np.abs(a[flips]) <= MARGIN_TOLERANCE), (clause, a[flips])
        flipped += [(clause, int(python.episodes["episode"][i]), float(a[i])) for i in flips]
    for column in ("ok_rise", "ok_offset", "ok_overshoot"):
        assert abs(python.metrics[column] - c.metrics[column]) <= 0.05 + 0.5 * len(flipped), column
    return flipped


def test_the_c_policy_flies_the_shipped_example_as_the_python_one():
    ck = read_checkpoint(EXAMPLE)
    spec = TrialSpec.from_stored(ck.spec)
    python, c = closed_loop(ck.actor, spec.obs, spec.model)
    flipped = assert_same_verdicts(python, c)
    assert len(flipped) <= 3, flipped


def test_a_four_layer_network_with_memory_flies_as_in_python():
    """A trained 4-layer network that reads the integrated error: every part of qs_step."""
    ck = read_checkpoint(FOUR_LAYERS)
    spec = TrialSpec.from_stored(ck.spec)
    assert len(ck.actor.layers) == 4 and spec.obs == "err_int6"
    python, c = closed_loop(ck.actor, spec.obs, spec.model)
    assert_same_verdicts(python, c)


needs_arm = pytest.mark.skipif(not arm_available(), reason="arm-none-eabi-gcc is not installed")


@needs_arm
def test_the_cortex_m4_build_fits_and_its_emulated_outputs_are_the_host_cs(tmp_path):
    ck = read_checkpoint(EXAMPLE)
    policy = export_policy(ck.actor, "err3")
    sizes = compile_arm(policy, tmp_path / "objects")  # -Werror with the firmware's flags
    assert sizes["qs_policy.c"].flash <= 24 * 1024 and sizes["qs_policy.c"].ram <= 2 * 1024
    arm = ArmPolicy(policy, tmp_path / "elf")
    host = HostPolicy(policy)
    low, high = observation_bounds("err3")
    obs = np.random.default_rng(4).uniform(low / 20, high / 20, (20, 3)).astype(np.float32)  # off saturation
    for o, h in zip(obs, host.forward(obs), strict=True):
        emulated, instructions = arm.forward(o)
        assert np.max(np.abs(emulated - h)) <= 1e-6
        assert 1_000 < instructions < 200_000


def test_the_minimal_headers_have_the_firmwares_layouts(tmp_path):
    for name, text in MINIMAL_HEADERS.items():
        (tmp_path / name).write_text(text)
    checks = "\n".join(
        f'_Static_assert({expr} == {value}, "{expr} is {value} in the firmware");'
        for expr, value in FIRMWARE_LAYOUT.items()
    )
    (tmp_path / "layout.c").write_text(
        f'#include <stddef.h>\n#include "stabilizer_types.h"\n#include "log.h"\n{checks}\n'
    )
    compilers = [["gcc", "-std=gnu11"]] + (
        [["arm-none-eabi-gcc", "-std=gnu11", "-mcpu=cortex-m4", "-mthumb"]] if arm_available() else []
    )
    for cc in compilers:
        done = subprocess.run(
            [*cc, "-fsyntax-only", "layout.c"], cwd=tmp_path, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
    # mutation: a layout the firmware does not have fails the same check
    (tmp_path / "bad.c").write_text(
        '#include <stddef.h>\n#include "stabilizer_types.h"\n'
        '_Static_assert(offsetof(control_t, thrust) == 6, "x");\n'
    )
    assert (
        subprocess.run(["gcc", "-fsyntax-only", "bad.c"], cwd=tmp_path, capture_output=True).returncode != 0
    )


@pytest.mark.parametrize(
    ("obs_set", "activation", "says"),
    [
        ("err3+wind", "relu", "observes 'wind'"),
        ("err3+failure", "relu", "observes 'failure'"),
        ("err3+paper", "relu", "observes 'paper'"),
        ("err3", "gelu", "activation: 'gelu'"),
    ],
)
def test_what_the_vehicle_cannot_run_is_refused_in_one_line(obs_set, activation, says):
    ck = read_checkpoint(EXAMPLE)
    low, _ = observation_bounds(obs_set)
    actor = ck.actor._replace(
        weights=(np.zeros((len(low), 3), np.float32),),
        biases=(np.zeros(3, np.float32),),
        activation=activation,
    )
    with pytest.raises(InputError, match=says):
        export_policy(actor, obs_set)


def test_the_command_writes_the_app_or_refuses_with_no_file(tmp_path):
    done = CliRunner().invoke(app, ["export-c", str(EXAMPLE), "--out", str(tmp_path / "app")])
    assert done.exit_code == 0, done.output
    expected = {"Makefile", "Kbuild", "app-config", "README.md", "src/Kbuild", "src/quadsweep_controller.c"}
    expected |= {"src/qs_policy.c", "src/qs_policy.h", "src/qs_policy_weights.h"}
    assert {
        str(p.relative_to(tmp_path / "app")) for p in (tmp_path / "app").rglob("*") if p.is_file()
    } == expected
    assert "CONFIG_CONTROLLER_OOT=y" in (tmp_path / "app" / "app-config").read_text()
    bad = tmp_path / "bad.zip"
    shutil.copy(EXAMPLE, bad)
    bad.write_bytes(b"not a zip")
    refused = CliRunner().invoke(app, ["export-c", str(bad), "--out", str(tmp_path / "none")])
    assert refused.exit_code != 0 and len(refused.output.strip().splitlines()) == 1
    assert not (tmp_path / "none").exists()
